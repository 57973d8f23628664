"""`logtool info` and `logtool export`: what is in a log, and the log as Parquet/CSV."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from logtool.cli._common import JsonFlag, LogPath, MappingOption, cli_errors, err_console
from logtool.errors import ConfigError, LogImportWarning
from logtool.io import open_log
from logtool.jsonutil import dumps
from logtool.model import CHANNELS, FlightLog


def load(log: Path, mapping: Path | None) -> FlightLog:
    """Open a log for a command, printing import warnings as one yellow line each."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always', LogImportWarning)
        flight = open_log(log, mapping=mapping)
    for w in caught:
        if issubclass(w.category, LogImportWarning):
            err_console.print(f'[yellow]warning:[/] {escape(str(w.message))}')
    return flight


def info(log: LogPath, mapping: MappingOption = None, as_json: JsonFlag = False) -> None:
    """Show format, duration, topics with counts and rates, and the canonical channels present."""
    with cli_errors():
        flight = load(log, mapping)
        summary = flight.summary()
    if as_json:
        typer.echo(dumps(summary, indent=2))  # null, never NaN
        return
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
    phases, air = flight.phases, summary['flight']
    spans = ', '.join(f'{a:.1f}-{b:.1f} s' for a, b in air['in_air'][:6])
    more = f' and {len(air["in_air"]) - 6} more' if len(air['in_air']) > 6 else ''
    where = (f'in the air {air["in_air_s"]:.1f} s ({spans}{more})' if air['in_air'] else
             'in the air: not determinable' if not phases.known else 'never in the air')
    return (f'flight: armed {air["armed_s"]:.1f} s, {where}; {summary["messages"]} messages'
            f' [dim]({escape(phases.source)})[/]')


def export(
    log: LogPath,
    out: Annotated[Path, typer.Option('-o', '--out', help='Output .parquet or .csv (a folder '
                                      'with one file per channel/topic is written for CSV).')],
    mapping: MappingOption = None,
    topics: Annotated[bool, typer.Option('--topics',
                                         help='Also export every source topic.')] = False,
) -> None:
    """Write the canonical channels (and optionally all topics) to Parquet or CSV."""
    from logtool.export import write_export  # only export writes files
    from logtool.validate import check_output

    with cli_errors():
        flight = load(log, mapping)
        if out.suffix.lower() not in {'.parquet', '.csv'}:
            msg = f'{out}: output must end in .parquet or .csv'
            raise ConfigError(msg)
        csv = out.suffix.lower() == '.csv'  # CSV: a folder of files named after OUT
        check_output(out.with_suffix('') if csv else out, folder=csv, need_parent=False)
        written = write_export(flight, out, include_topics=topics)
    for path in written:
        typer.echo(str(path))
