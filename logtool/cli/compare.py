"""`logtool compare`: what changed between two flights, with its uncertainty."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from logtool.cli._common import LogPath, MappingOption, cli_errors
from logtool.validate import check_output


def compare(
    baseline: LogPath,
    other: LogPath,
    out: Annotated[Path | None, typer.Option('-o', '--out', help='HTML file to write '
                                             '(default: compare.html).')] = None,
    as_json: Annotated[bool, typer.Option('--json', help='Print the JSON to stdout instead of '
                                          'writing HTML.')] = False,
    airframe: Annotated[Path | None, typer.Option(
        '--airframe', help="Airframe TOML (rotor layout, motor map: the owner's file).")] = None,
    airframe_other: Annotated[Path | None, typer.Option(
        '--airframe-other', help='Airframe TOML of OTHER when it differs.')] = None,
    mapping: MappingOption = None,
    identify: Annotated[bool, typer.Option('--identify', help='Also identify both airframes '
                                           '(slow).')] = False,
) -> None:
    """Compare two flights: which motor changed, hover command, vibration, parameters."""
    from logtool.comparison import compare_logs
    from logtool.comparison.html import render
    from logtool.jsonutil import dumps

    with cli_errors():
        if not as_json:
            out = out or Path('compare.html')
            check_output(out)
        result = compare_logs(baseline, other, airframe=airframe, airframe_other=airframe_other,
                              mapping=mapping, identify=identify)
        data = result.to_dict()
        if as_json:
            typer.echo(dumps(data, indent=2))
            return
        assert out is not None
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(render(data), encoding='utf-8')
    typer.echo(str(out))
