"""`logtool info` and `logtool export`: what is in a log, and the log as Parquet/CSV."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from logtool.cli._common import JsonFlag, LogPath, MappingOption, cli_errors
from logtool.cli.info_core import load, run_info
from logtool.errors import ConfigError

__all__ = ['export', 'info', 'load']


def info(log: LogPath, mapping: MappingOption = None, as_json: JsonFlag = False) -> None:
    """Show format, duration, topics with counts and rates, and the canonical channels present."""
    run_info(log, mapping, as_json)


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
