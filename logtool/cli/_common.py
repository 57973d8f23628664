"""Shared CLI pieces: argument aliases, console, and the one error boundary.

Nothing here imports Typer or rich at import time (the `info` fast path of `logtool.cli.main`
runs without them): the Typer aliases LogPath, MappingOption and JsonFlag and the rich
`err_console` are built on first access (module `__getattr__`).
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, Final

from logtool.errors import ConfigError, LogReadError, LogtoolError

if TYPE_CHECKING:
    from pathlib import Path
    from typing import Annotated

    import typer
    from rich.console import Console

    err_console: Console
    LogPath = Annotated[Path, typer.Argument()]
    MappingOption = Annotated[Path | None, typer.Option()]
    JsonFlag = Annotated[bool, typer.Option()]

# The options' names and help, written once: the Typer aliases below and the `info` fast path
# (logtool.cli.info_core) both read them.
LOG_HELP: Final = ('Flight log (.ulg .bin .log .tlog .bag .mcap .csv .parquet) or ROS2 bag '
                   'folder.')
MAPPING_FLAG: Final = '--mapping'
MAPPING_HELP: Final = 'Mapping TOML for CSV/Parquet logs (default: <log>.mapping.toml).'
JSON_FLAG: Final = '--json'
JSON_HELP: Final = 'Print machine-readable JSON.'


def __getattr__(name: str) -> Any:
    """Build the Typer aliases and the rich console on first use (they import Typer / rich)."""
    if name == 'err_console':
        from rich.console import Console

        value: Any = Console(stderr=True, highlight=False, soft_wrap=True)
    elif name in {'LogPath', 'MappingOption', 'JsonFlag'}:
        from pathlib import Path
        from typing import Annotated

        import typer

        value = {
            'LogPath': Annotated[Path, typer.Argument(help=LOG_HELP, show_default=False)],
            'MappingOption': Annotated[Path | None, typer.Option(MAPPING_FLAG,
                                                                 help=MAPPING_HELP)],
            'JsonFlag': Annotated[bool, typer.Option(JSON_FLAG, help=JSON_HELP)],
        }[name]
    else:
        msg = f'module {__name__!r} has no attribute {name!r}'
        raise AttributeError(msg)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def print_error(markup: str) -> None:
    """Print one line of rich markup on stderr (the shared `err_console`)."""
    console = globals().get('err_console') or __getattr__('err_console')
    console.print(markup)


def _exit(code: int) -> BaseException:
    """typer.Exit under Typer (click ends the process with the code), else SystemExit."""
    typer = sys.modules.get('typer')
    return typer.Exit(code=code) if typer is not None else SystemExit(code)


@contextmanager
def cli_errors() -> Iterator[None]:
    """Turn logtool errors into one red line: exit 2 for unreadable logs, 1 for the rest."""
    try:
        yield
    except (LogReadError, ConfigError) as err:  # not a log / bad usage: exit 2
        _fail(err, 2)
    except LogtoolError as err:
        _fail(err, 1)
    except (PermissionError, IsADirectoryError) as err:
        _fail(err, 2)
    except OSError as err:  # the system refused (disk full, I/O error): one line, exit 1
        _fail(err, 1)


def _fail(err: BaseException, code: int) -> None:
    from rich.markup import escape

    print_error(f'[red]error:[/] {escape(str(err))}')
    raise _exit(code) from None
