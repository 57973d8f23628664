"""`logtool simulate`: fly a known airframe with the reference PID and write a log + truth.json."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from logtool.airframe import load_airframe
from logtool.cli._common import cli_errors, err_console
from logtool.sim.disturbances import Disturbances
from logtool.sim.flight import SimConfig
from logtool.sim.flight import simulate as run_flight
from logtool.sim.manoeuvres import MANOEUVRES
from logtool.sim.output import save_flight
from logtool.sim.sensors import SensorConfig


def _vector(text: str, option: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(','))
    except ValueError:
        values = ()
    if len(values) != 3:
        msg = f'{option} takes three comma-separated numbers (north,east,down), got {text!r}'
        raise typer.BadParameter(msg)
    return values  # type: ignore[return-value]


def simulate(
    airframe: Annotated[Path, typer.Option('--airframe', help='Airframe TOML.', exists=True,
                                           dir_okay=False)],
    output: Annotated[Path, typer.Option('-o', '--output',
                                         help='Output log: .ulg, .bin or .csv (+ mapping).')],
    manoeuvre: Annotated[str, typer.Option(
        '--manoeuvre', help=f'One of: {", ".join(MANOEUVRES)}.')] = 'identification',
    duration: Annotated[float, typer.Option('--duration', help='Flight time [s].')] = 60.0,
    seed: Annotated[int, typer.Option('--seed', help='Random seed.')] = 0,
    imu_rate: Annotated[float, typer.Option('--imu-rate', help='IMU log rate [Hz].')] = 250.0,
    esc_rate: Annotated[float, typer.Option('--esc-rate', help='ESC RPM rate [Hz].')] = 100.0,
    esc_delay: Annotated[float, typer.Option('--esc-delay', help='ESC delay [s].')] = 0.01,
    ctrl_rate: Annotated[float, typer.Option('--ctrl-rate', help='Controller rate [Hz].')] = 250.0,
    log_rate: Annotated[float, typer.Option(
        '--log-rate', help='Rate-loop topics log rate [Hz].')] = 250.0,
    slow_log_rate: Annotated[float, typer.Option(
        '--slow-log-rate', help='Setpoint topics log rate [Hz].')] = 50.0,
    est_rate: Annotated[float, typer.Option(
        '--est-rate', help='Attitude/position estimate log rate [Hz].')] = 50.0,
    battery_rate: Annotated[float, typer.Option(
        '--battery-rate', help='Battery log rate [Hz].')] = 10.0,
    wind: Annotated[str, typer.Option('--wind', help='Constant wind N,E,D [m/s].')] = '0,0,0',
    turbulence: Annotated[float, typer.Option(
        '--turbulence', help='Turbulence std [m/s].')] = 0.0,
    groundtruth: Annotated[bool, typer.Option(
        '--groundtruth/--no-groundtruth', help='Also log the true state.')] = True,
) -> None:
    """Simulate a flight of AIRFRAME and write OUTPUT plus truth.json beside it."""
    with cli_errors():
        frame = load_airframe(airframe)
        try:
            config = SimConfig(
                manoeuvre=manoeuvre, duration=duration, seed=seed, ctrl_rate_hz=ctrl_rate,
                log_rate_hz=log_rate, slow_log_rate_hz=slow_log_rate,
                sensors=SensorConfig(imu_rate_hz=imu_rate, esc_rate_hz=esc_rate,
                                     esc_delay_s=esc_delay, est_rate_hz=est_rate,
                                     battery_rate_hz=battery_rate),
                disturbances=Disturbances(wind=_vector(wind, '--wind'),
                                          turbulence_std=turbulence))
        except ValueError as err:
            raise typer.BadParameter(str(err)) from None
        result = run_flight(frame, config)
        log, truth = save_flight(result, output, groundtruth=groundtruth)
    err_console.print(f'wrote {log} and {truth} ({duration:g} s, mixer saturated '
                      f'{100 * result.saturation_fraction:.1f} % of ticks)')
