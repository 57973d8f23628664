"""`logtool replay`: what the controller saw and did, and what another one would have done."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from logtool.airframe import load_airframe
from logtool.cli._common import JsonFlag, LogPath, cli_errors
from logtool.errors import LogtoolError
from logtool.io import open_log
from logtool.jsonutil import dumps
from logtool.model import FlightLog
from logtool.replay import STACKS, ReplayResult, run_closed_loop, run_open_loop
from logtool.sim.disturbances import Disturbances
from logtool.validate import check_gains

CONTROLLERS = ('pid', 'mcc', 'ladrc', 'mc-ladrc', 'indi', 'px4', 'ardupilot')


def _load_gains(path: Path | None) -> dict[str, Any]:
    if path is None:
        return {}
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        msg = f'{path}: cannot read gains TOML: {err}'
        raise LogtoolError(msg) from None
    check_gains(data, path)  # a non-numeric gain must not fall back silently to a default
    return data


def _closed_loop(flight: FlightLog, controller: str, gains: dict[str, Any],
                 airframe: Path | None) -> ReplayResult:
    """Without --airframe: the stack on the rate-loop plant identified from the log. With a
    quad-X airframe: the 6-DOF simulator; gains TOML: stack gains at top level,
    [disturbances] = logtool.sim Disturbances fields, optional ctrl_rate_hz, max_duration [s],
    seed. A tilt-rotor or ducted-fan airframe runs its documented closed loop instead."""
    from logtool.replay.whatif_results import what_if_result

    if airframe is None:
        return what_if_result(flight, controller, max_duration=gains.get('max_duration'))
    frame = load_airframe(airframe)
    special = _special_airframe(frame, controller, gains)
    if special is not None:
        return special
    g = dict(gains)
    table = g.pop('disturbances', {})
    try:
        dist = Disturbances(**{k: tuple(v) if isinstance(v, list) else v
                               for k, v in table.items()})
    except TypeError as err:
        msg = f'[disturbances]: {err}'
        raise LogtoolError(msg) from None
    return run_closed_loop(flight, controller, frame, g,
                           ctrl_rate_hz=float(g.pop('ctrl_rate_hz', 250.0)),
                           max_duration=g.pop('max_duration', None),
                           seed=int(g.pop('seed', 0)), disturbances=dist)


def _special_airframe(frame: Any, controller: str, gains: dict[str, Any]) -> ReplayResult | None:
    """001 tilt-rotor (yaw disturbance test) and 003 ducted fan (INDI gust test), else None."""
    if 'tiltrotor' in frame.extra:
        from logtool.replay.airframe_loops import tiltrotor_result

        return tiltrotor_result(frame, controller, gains)
    if 'ducted_fan' in frame.extra:
        from logtool.replay.airframe_loops import ducted_fan_result

        return ducted_fan_result(frame, controller, gains)
    return None


def fmt(v: float | None) -> str:
    """A metric for the table ('-' when not determinable)."""
    return '-' if v is None else f'{v:.4g}'


def _print(result: ReplayResult) -> None:
    console = Console()
    console.print(f'[bold]{result.controller}[/] replay ({result.mode} loop), '
                  f'{len(result.t)} samples, {result.t[-1] - result.t[0]:.1f} s')
    table = Table('axis', 'rms error', 'max error', 'fidelity R^2', 'fidelity NRMSE')
    for axis, m in result.metrics().items():
        table.add_row(axis, fmt(m['rms_error']), fmt(m['max_error']), fmt(m['fidelity_r2']),
                      fmt(m['fidelity_nrmse']))
    console.print(table)
    if result.as_flown is not None:
        flown = Table('axis', 'as flown: rms error', 'max error', 'effort', 'saturated [s]')
        for axis, m in result.as_flown.items():
            flown.add_row(axis, *(fmt(m.get(k)) for k in ('rms_error', 'max_error',
                                                            'effort_rms', 'saturation_s')))
        console.print(flown)
    units = result.extra.get('units')
    if units:
        console.print(f'[dim]units:[/] errors {units["rms_error"]}, effort '
                      f'{units["effort_rms"]}')
    for note in result.notes:
        console.print(f'[dim]note:[/] {escape(note)}')


def replay(
    log: LogPath,
    controller: Annotated[str, typer.Option(
        '--controller', '-c', help=f'Stack to replay: {"|".join(CONTROLLERS)}.')],
    gains: Annotated[Path | None, typer.Option(
        '--gains', help='Gains TOML (parameter overrides for px4/ardupilot).')] = None,
    mode: Annotated[str, typer.Option('--mode', help='open | closed.')] = 'open',
    airframe: Annotated[Path | None, typer.Option(
        '--airframe', help='Airframe TOML (closed loop).')] = None,
    as_json: JsonFlag = False,
    out: Annotated[Path | None, typer.Option(
        '-o', '--out', help='Write the replayed signals to this .parquet file.')] = None,
) -> None:
    """Replay a controller on the log's setpoints and measurements; report error and fidelity."""
    if controller not in STACKS:
        raise typer.BadParameter(f'{controller!r}; choose from {", ".join(CONTROLLERS)}',
                                 param_hint='--controller')
    if mode not in ('open', 'closed'):
        raise typer.BadParameter(f'{mode!r}; choose open or closed', param_hint='--mode')
    with cli_errors():
        flight = open_log(log)
        gain_map = _load_gains(gains)
        if mode == 'open':
            result = run_open_loop(flight, controller, gain_map)
        else:
            result = _closed_loop(flight, controller, gain_map, airframe)
        if out is not None:
            if out.suffix.lower() != '.parquet':
                msg = f'{out}: output must end in .parquet'
                raise LogtoolError(msg)
            result.to_frame().to_parquet(out)
    if as_json:
        typer.echo(dumps(result.summary(), indent=2))  # null, never NaN
    else:
        _print(result)
