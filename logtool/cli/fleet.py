"""`logtool fleet`: analyse every log of a fleet on Dask; a Parquet table and a fleet page."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from logtool.cli._common import MappingOption, cli_errors, err_console


def fleet(
    inputs: Annotated[list[Path], typer.Argument(help='Log folders (walked recursively), files '
                                                 'or glob patterns.', show_default=False)],
    out: Annotated[Path, typer.Option('-o', '--out', help='Output folder: fleet.parquet, '
                                      'drift.parquet, fleet.html, cache/.')],
    scheduler: Annotated[str | None, typer.Option(
        '--scheduler', help='Running Dask scheduler address (default: a LocalCluster).')] = None,
    workers: Annotated[int | None, typer.Option(
        '--workers', help='LocalCluster worker processes (default 2).', min=1, max=256)] = None,
    names: Annotated[Path | None, typer.Option(
        '--names', help='TOML [vehicles] table: path pattern -> vehicle name.')] = None,
    airframe: Annotated[Path | None, typer.Option(
        '--airframe', help='Airframe TOML of every log (a one-vehicle fleet).')] = None,
    mapping: MappingOption = None,
    identify: Annotated[bool, typer.Option('--identify', help='Also identify each airframe '
                                           '(slow).')] = False,
    quiet: Annotated[bool, typer.Option('--quiet', '-q', help='No progress bar.')] = False,
) -> None:
    """Analyse a fleet's logs in parallel on Dask: Parquet table, drift, fleet HTML page."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from logtool.fleets.run import fleet as run
    from logtool.validate import check_output

    with cli_errors(), Progress(BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                                console=err_console, disable=quiet, transient=True) as bar:
        check_output(out, folder=True, need_parent=False)
        task = bar.add_task('logs', total=None)

        def step(done: int, total: int, path: str) -> None:
            bar.update(task, completed=done, total=total)

        table = run(inputs, out, scheduler=scheduler, workers=workers, names=names,
                    mapping=mapping, airframe=airframe, identify=identify, progress=step)
    bad = int(table['error'].notna().sum()) if len(table) else 0
    typer.echo(f'{len(table)} logs ({bad} not analysed) -> {out / "fleet.parquet"}, '
               f'{out / "fleet.html"}')
    for f in table.attrs.get('findings', []):
        typer.echo(f'{f["code"]}: {f["title"]}')
