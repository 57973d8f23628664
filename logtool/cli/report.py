"""`logtool report`: the self-contained HTML tuning report (plus optional JSON and Markdown)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

from logtool.cli._common import LogPath, MappingOption, cli_errors, err_console
from logtool.cli.inspect import load
from logtool.jsonutil import dumps
from logtool.validate import check_options, check_output
from reports import build_report, render_html, render_markdown


def report(
    log: LogPath,
    airframe: Annotated[Path | None, typer.Option(
        '--airframe', help="Airframe TOML (at least mass and rotors: the owner's file).")] = None,
    mass: Annotated[float | None, typer.Option(
        '--mass', help='Mass [kg] without --airframe (rotor geometry from the log).')] = None,
    out: Annotated[Path | None, typer.Option('-o', '--out', help='HTML file to write '
                                             '(default: <log>.report.html).')] = None,
    as_json: Annotated[bool, typer.Option('--json', help='Also write <out>.json.')] = False,
    as_md: Annotated[bool, typer.Option('--md', help='Also write <out>.md.')] = False,
    quiet: Annotated[bool, typer.Option('--quiet', '-q', help='No progress output.')] = False,
    mapping: MappingOption = None,
) -> None:
    """Write a self-contained HTML tuning report for LOG."""
    out = out or Path(f'{log.name}.report.html')
    # redrawn at each stage, not by rich's refresh thread: the analysis forks its background
    # work only where no other thread runs (logtool.background)
    with cli_errors(), Progress(SpinnerColumn(), TextColumn('{task.description}'),
                                TimeElapsedColumn(), console=err_console, auto_refresh=False,
                                disable=quiet, transient=True) as bar:
        check_options({'mass': mass})
        task = bar.add_task('Importing', total=None)
        flight = load(log, mapping)
        result = build_report(flight, airframe=airframe, mass=mass,
                              progress=lambda stage: bar.update(task, description=stage,
                                                                refresh=True))
        bar.update(task, description='Rendering', refresh=True)
        out.parent.mkdir(parents=True, exist_ok=True)
        for path in (out, out.with_suffix('.json'), out.with_suffix('.md')):
            check_output(path)
        out.write_text(render_html(result), encoding='utf-8')
        written = [out]
        if as_json:
            written.append(out.with_suffix('.json'))
            written[-1].write_text(dumps(result.to_dict(), indent=2))  # null, never NaN
        if as_md:
            written.append(out.with_suffix('.md'))
            written[-1].write_text(render_markdown(result), encoding='utf-8')
    if not quiet:
        for path in written:
            typer.echo(str(path))

