"""Shared CLI pieces: argument aliases, console, and the one error boundary."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape

from logtool.errors import ConfigError, LogReadError, LogtoolError

err_console = Console(stderr=True, highlight=False, soft_wrap=True)

LogPath = Annotated[Path, typer.Argument(
    help='Flight log (.ulg .bin .log .tlog .bag .mcap .csv .parquet) or ROS2 bag folder.',
    show_default=False)]
MappingOption = Annotated[Path | None, typer.Option(
    '--mapping', help='Mapping TOML for CSV/Parquet logs (default: <log>.mapping.toml).')]
JsonFlag = Annotated[bool, typer.Option('--json', help='Print machine-readable JSON.')]


@contextmanager
def cli_errors() -> Iterator[None]:
    """Turn logtool errors into one red line: exit 2 for unreadable logs, 1 for the rest."""
    try:
        yield
    except (LogReadError, ConfigError) as err:  # not a log / bad usage: exit 2
        err_console.print(f'[red]error:[/] {escape(str(err))}')
        raise typer.Exit(code=2) from None
    except LogtoolError as err:
        err_console.print(f'[red]error:[/] {escape(str(err))}')
        raise typer.Exit(code=1) from None
    except (PermissionError, IsADirectoryError) as err:
        err_console.print(f'[red]error:[/] {escape(str(err))}')
        raise typer.Exit(code=2) from None
    except OSError as err:  # the system refused (disk full, I/O error): one line, exit 1
        err_console.print(f'[red]error:[/] {escape(str(err))}')
        raise typer.Exit(code=1) from None
