"""`logtool tune`: the next parameters to fly, from the rate-loop model of the log."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from logtool.cli._common import JsonFlag, LogPath, MappingOption, cli_errors
from logtool.errors import LogtoolError

SUFFIXES = {'.params': 'px4', '.parm': 'ardupilot'}


def tune(
    log: LogPath,
    out: Annotated[Path | None, typer.Option(
        '-o', '--out', help='Parameter file to write: .params (PX4, QGroundControl) or .parm '
        '(ArduPilot).')] = None,
    as_json: JsonFlag = False,
    mapping: MappingOption = None,
) -> None:
    """Propose the autopilot's next rate-loop, filter and hover parameters from LOG."""
    suffix = out.suffix.lower() if out is not None else None
    if out is not None and suffix not in SUFFIXES:
        raise typer.BadParameter(f'{out}: use a .params (PX4) or .parm (ArduPilot) file',
                                 param_hint='-o')
    with cli_errors():
        from logtool.cli.inspect import load
        from logtool.jsonutil import json_safe
        from logtool.tuning.params_file import write_parm, write_qgc
        from logtool.tuning.plan import tuning_plan
        from reports.sections.noise import gyro_peaks

        flight = load(log, mapping)
        plan = tuning_plan(flight, gyro_peaks(flight))
        if plan.model is None or plan.recommendation is None:
            msg = f'nothing to tune: {plan.error}'
            raise LogtoolError(msg)
        rec = plan.recommendation
        if out is not None:
            want = SUFFIXES[suffix]  # type: ignore[index]
            if rec.autopilot != want:
                msg = (f'{out.name}: a {want} parameter file, but the log is from '
                       f'{rec.autopilot or "an unknown autopilot"}')
                raise LogtoolError(msg)
            if not rec.proposals:
                msg = f'no parameters to propose: {"; ".join(rec.notes)}'
                raise LogtoolError(msg)
            writer = write_qgc if want == 'px4' else write_parm
            out.write_text(writer(rec.proposals, source=log.name), encoding='utf-8')
    if as_json:
        typer.echo(json.dumps(json_safe(plan.to_dict()), indent=2, allow_nan=False))
        return
    _print(plan, out)


def _print(plan: object, out: Path | None) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from logtool.tuning.validate import highlighted_notes

    console = Console()
    rec = plan.recommendation  # type: ignore[attr-defined]
    model = plan.model  # type: ignore[attr-defined]
    val = plan.validation or {}  # type: ignore[attr-defined]
    axes = Table('axis', 'b [rad/s² per unit]', 'delay [ms]', 'lag [ms]', 'fit R²',
                 'closed-loop R²', 'identified')
    for name, a in model.axes.items():
        v = (val.get('axes') or {}).get(name) or {}
        def f(x: float | None, scale: float = 1.0, fmt: str = '.3g') -> str:
            return '-' if x is None else format(x * scale, fmt)
        axes.add_row(name, f(a.b), f(a.delay_s, 1000, '.1f'), f(a.tau_s, 1000, '.1f'),
                     f(a.r2, fmt='.2f'), f(v.get('r2'), fmt='.2f'),
                     'yes' if a.identifiable else escape(f'no: {a.reason}'))
    console.print(axes)
    table = Table('parameter', 'current', 'proposed', 'why')
    for p in rec.proposals:
        mark = '[bold]' if p.changed else ''
        table.add_row(p.name, f'{p.current:.4g}', f'{mark}{p.proposed:.4g}', escape(p.rule))
    console.print(table)
    for note in (*rec.notes, *highlighted_notes(val)):
        console.print(f'[dim]note:[/] {escape(note)}')
    if out is not None:
        console.print(f'wrote {out}')
