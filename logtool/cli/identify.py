"""`logtool identify`: airframe parameters (manual 000 tables 3-6) from a flight log."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from identification.airframe_id import METHODS, IdentificationResult, identify_airframe
from identification.geometry import airframe_from_log
from identification.outputs import airframe_toml, markdown_table
from logtool.airframe import load_airframe
from logtool.cli._common import JsonFlag, LogPath, cli_errors
from logtool.errors import LogtoolError
from logtool.io import open_log
from logtool.jsonutil import dumps
from logtool.validate import check_options


def _print(result: IdentificationResult) -> None:
    typer.echo(markdown_table(result.airframe, result.parameters, result.derived,
                              title=f'Identified airframe ({result.method})'))
    if result.ekf is not None:
        typer.echo(markdown_table(result.airframe, result.ekf, result.derived,
                                  title='Identified airframe (ekf)'))
    if result.throttle_map is not None:
        typer.echo('Throttle-to-thrust map (no usable RPM): ' + ', '.join(
            f'{k} = {v:.4g}' if isinstance(v, float) else f'{k}: {v}'
            for k, v in result.throttle_map.to_dict().items()))
    for finding in result.findings:
        typer.echo(f'finding: {finding.code}: {finding.detail}')


def identify(
    log: LogPath,
    airframe: Annotated[Path | None, typer.Option(
        '--airframe', help="Owner's airframe TOML (mass, rotor positions and spins).")] = None,
    method: Annotated[str, typer.Option(
        '--method', help='ls (least squares, default) | ekf | both.')] = 'ls',
    mass: Annotated[float | None, typer.Option(
        '--mass', help='Mass [kg] when no --airframe is given (geometry from the log).')] = None,
    arm_length: Annotated[float | None, typer.Option(
        '--arm-length',
        help='Arm length [m] for ArduPilot and pre-v1.13 PX4 logs without --airframe.')] = None,
    as_json: JsonFlag = False,
    out: Annotated[Path | None, typer.Option(
        '-o', '--out', help='Write the identified airframe TOML here.')] = None,
) -> None:
    """Identify c_T, c_M, C_r, w_b, T_m, inertia and drag; say what the log cannot determine."""
    if method not in METHODS:
        raise typer.BadParameter(f'{method!r}; choose from {", ".join(METHODS)}',
                                 param_hint='--method')
    with cli_errors():
        check_options({'mass': mass, 'arm_length': arm_length})
        flight = open_log(log)
        if airframe is not None:
            frame = load_airframe(airframe)
        else:
            frame = airframe_from_log(flight.parameters, mass=mass, arm_length=arm_length,
                                      name=log.stem)
        result = identify_airframe(flight, frame, method=method)
        if out is not None:
            try:
                out.write_text(airframe_toml(frame, result.parameters, result.derived))
            except OSError as err:
                msg = f'{out}: cannot write: {err}'
                raise LogtoolError(msg) from None
        if as_json:
            typer.echo(dumps(result.to_json(), indent=2))  # null, never NaN
        else:
            _print(result)
        if result.n_identified == 0 and result.throttle_map is None:
            first = next(iter(result.parameters.values()))
            msg = (f'{log}: no parameter is identifiable from this log '
                   f'(e.g. {first.name}: {first.reason})')
            raise LogtoolError(msg)

