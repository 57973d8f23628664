"""`logtool info`: the command's body, and its fast path without Typer.

`logtool info LOG [--mapping FILE] [--json]` is what users run most, so `logtool.cli.main` runs
it directly (`fast_info`), importing neither Typer (and the pydantic it loads) nor rich (for
JSON) nor pandas (a ULog is summarised from numpy arrays): the process costs little more than
decoding the file. Anything else after `info` (--help, an unknown option, a missing or extra
argument) goes to Typer, which answers with click's usage and errors. The Typer command
(logtool.cli.inspect.info) calls the same `run_info`, with the option names and help of
logtool.cli._common.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from logtool.cli._common import JSON_FLAG, MAPPING_FLAG, cli_errors, print_error
from logtool.errors import LogImportWarning

if TYPE_CHECKING:
    from logtool.model import FlightLog


def load(log: Path, mapping: Path | None) -> FlightLog:
    """Open a log for a command, printing import warnings as one yellow line each."""
    from logtool.io import open_log

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always', LogImportWarning)
        flight = open_log(log, mapping=mapping)
    for w in caught:
        if issubclass(w.category, LogImportWarning):
            from rich.markup import escape

            print_error(f'[yellow]warning:[/] {escape(str(w.message))}')
    return flight


def parse_info_args(args: list[str]) -> tuple[Path, Path | None, bool] | None:
    """(LOG, --mapping, --json) of the arguments after `info`, as click would parse them; None
    for anything else (help, unknown options, a missing or extra argument, a value that looks
    like an option or is empty), which Typer answers."""
    log: str | None = None
    mapping: str | None = None
    as_json, positional, i = False, False, 0
    while i < len(args):
        arg = args[i]
        if positional or not arg.startswith('-'):
            if log is not None or not arg:
                return None
            log = arg
        elif arg == '--':
            positional = True
        elif arg == JSON_FLAG:
            as_json = True
        elif arg == MAPPING_FLAG and i + 1 < len(args):
            i += 1
            mapping = args[i]
        elif arg.startswith(MAPPING_FLAG + '='):
            mapping = arg[len(MAPPING_FLAG) + 1:]
        else:
            return None
        if mapping is not None and (not mapping or mapping.startswith('-')):
            return None
        i += 1
    if log is None:
        return None
    return Path(log), None if mapping is None else Path(mapping), as_json


def fast_info(args: list[str]) -> bool:
    """Run `logtool info` with the arguments after 'info' if they are plain; False (nothing
    done) when Typer must parse them. Errors exit as the Typer command's do."""
    parsed = parse_info_args(args)
    if parsed is None:
        return False
    try:
        run_info(*parsed)
    except BrokenPipeError:  # as Typer: output cut off by a closed pipe (`| head`) ends quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no flush error at exit
        raise SystemExit(1) from None
    except KeyboardInterrupt:  # as Typer: Ctrl-C ends quietly, exit 130
        raise SystemExit(130) from None
    return True


def run_info(log: Path, mapping: Path | None = None, as_json: bool = False) -> None:
    """Show format, duration, topics with counts and rates, and the canonical channels present."""
    with cli_errors():
        flight = load(log, mapping)
        summary = flight.summary()
    if as_json:
        from logtool.jsonutil import dumps

        sys.stdout.write(dumps(summary, indent=2) + '\n')  # null, never NaN
        sys.stdout.flush()
        return
    _print_text(log, flight, summary)


def _print_text(log: Path, flight: FlightLog, summary: dict) -> None:
    """The human-readable `info` (rich tables)."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from logtool.model.channels import CHANNELS

    console = Console()
    src = flight.source
    console.print(f'[bold]{log}[/]  format {src.format}, autopilot {src.autopilot or "?"}, '
                  f'vehicle {src.vehicle or "?"}, '
                  f'{"SITL" if src.sitl else "hardware" if src.sitl is False else "?"}')
    console.print(f'duration {summary["duration_s"]:.2f} s, {summary["parameters"]} parameters, '
                  f'{"TRUNCATED, " if summary["truncated"] else ""}{len(flight.issues)} issues')
    console.print(_flight_line(flight, summary))
    table = Table('topic', 'count', 'rate [Hz]')
    for name, stats in summary['topics'].items():
        rate = stats['rate_hz']
        table.add_row(name, str(stats['count']), '-' if rate is None else f'{rate:.1f}')
    console.print(table)
    channels = Table('channel', 'unit', 'frame', 'present')
    for name, spec in CHANNELS.items():
        present = 'yes' if flight.has(name) else '[dim]absent[/]'
        channels.add_row(name, spec.unit, spec.frame, present)
    console.print(channels)
    for issue in flight.issues:
        console.print(f'[yellow]issue:[/] {escape(str(issue))}')


def _flight_line(flight: FlightLog, summary: dict) -> str:
    """One line: armed and in-air time with the in-air intervals, and the message count."""
    from rich.markup import escape

    phases, air = flight.phases, summary['flight']
    spans = ', '.join(f'{a:.1f}-{b:.1f} s' for a, b in air['in_air'][:6])
    more = f' and {len(air["in_air"]) - 6} more' if len(air['in_air']) > 6 else ''
    where = (f'in the air {air["in_air_s"]:.1f} s ({spans}{more})' if air['in_air'] else
             'in the air: not determinable' if not phases.known else 'never in the air')
    return (f'flight: armed {air["armed_s"]:.1f} s, {where}; {summary["messages"]} messages'
            f' [dim]({escape(phases.source)})[/]')
