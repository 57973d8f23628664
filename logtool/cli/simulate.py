"""`logtool simulate`: fly a known airframe with the reference PID and write a log + truth.json.

Faults and realism come from the airframe file's [simulation] table (logtool/sim/settings.py);
the options below override it.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Annotated, Any

import typer

from logtool.cli._common import cli_errors, err_console


def _numbers(text: str, option: str, n: int, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(','))
    except ValueError:
        values = ()
    if len(values) != n:
        msg = f'{option} takes {"two" if n == 2 else "three"} comma-separated numbers ({what}), ' \
              f'got {text!r}'
        raise typer.BadParameter(msg)
    return values


def _vector(text: str, option: str, axes: str = 'north,east,down') -> tuple[float, float, float]:
    return _numbers(text, option, 3, axes)  # type: ignore[return-value]


def _gust(text: str) -> dict[str, Any]:
    m = re.fullmatch(r'([^@]+)@([0-9.eE+-]+):([0-9.eE+-]+)', text.strip())
    try:
        if m is None:
            raise ValueError
        start, duration = float(m[2]), float(m[3])
    except ValueError:
        msg = f'--gust takes N,E,D@START:DURATION (m/s, s), got {text!r}'
        raise typer.BadParameter(msg) from None
    if not (start >= 0 and duration > 0):
        msg = f'--gust {text!r}: the start must be >= 0 s and the duration > 0 s'
        raise typer.BadParameter(msg)
    return {'gust': _vector(m[1], '--gust'), 'gust_start': start, 'gust_duration': duration}


def _torque(text: str) -> dict[str, Any]:
    vec, _, at = text.partition('@')
    try:
        start = float(at) if at else 0.0
    except ValueError:
        start = -1.0
    if not start >= 0:
        msg = f'--torque takes X,Y,Z[@T] (N m body FRD, from T s), got {text!r}'
        raise typer.BadParameter(msg)
    return {'step_torque': _vector(vec, '--torque', 'x,y,z in N m, body FRD'),
            'step_time': start}


def _override(obj: Any, **values: Any) -> Any:
    given = {k: v for k, v in values.items() if v is not None}
    return dataclasses.replace(obj, **given) if given else obj


def simulate(
    airframe: Annotated[Path, typer.Option('--airframe', help='Airframe TOML.', exists=True,
                                           dir_okay=False)],
    output: Annotated[Path, typer.Option('-o', '--output',
                                         help='Output log: .ulg, .bin or .csv (+ mapping).')],
    manoeuvre: Annotated[str, typer.Option(
        '--manoeuvre', help='hover, takeoff_hover_land, ground_idle, vertical_steps, '
        'collective_steps, '
        'attitude_doublets, '
        'rate_doublets, chirps, yaw_steps, velocity_steps, u_track, identification, '
        'identification_takeoff, identification_flight (armed on the ground to landed).',
    )] = 'identification',
    duration: Annotated[float, typer.Option('--duration', help='Flight time [s].')] = 60.0,
    seed: Annotated[int, typer.Option('--seed', help='Random seed.')] = 0,
    imu_rate: Annotated[float, typer.Option('--imu-rate', help='IMU log rate [Hz].')] = 250.0,
    esc_rate: Annotated[float, typer.Option('--esc-rate', help='ESC RPM rate [Hz].')] = 100.0,
    esc_delay: Annotated[float, typer.Option('--esc-delay', help='ESC delay [s].')] = 0.01,
    esc_quantum: Annotated[float, typer.Option(
        '--esc-quantum', help='ESC RPM telemetry quantisation [rpm].')] = 10.0,
    raw_gyro: Annotated[bool, typer.Option(
        '--raw-gyro', help='Also log every raw gyro sample (DataFlash GYR, ULog '
        'sensor_gyro_fifo); needs a raw IMU (--imu-sample-rate or vibration).')] = False,
    ctrl_rate: Annotated[float, typer.Option('--ctrl-rate', help='Controller rate [Hz].')] = 250.0,
    log_rate: Annotated[float, typer.Option(
        '--log-rate', help='Rate-loop topics log rate [Hz].')] = 250.0,
    slow_log_rate: Annotated[float, typer.Option(
        '--slow-log-rate', help='Setpoint topics log rate [Hz].')] = 50.0,
    est_rate: Annotated[float, typer.Option(
        '--est-rate', help='Attitude/position estimate log rate [Hz].')] = 50.0,
    battery_rate: Annotated[float, typer.Option(
        '--battery-rate', help='Battery log rate [Hz].')] = 10.0,
    wind: Annotated[str, typer.Option('--wind', help='Mean wind N,E,D [m/s].')] = '0,0,0',
    gust: Annotated[str | None, typer.Option(
        '--gust', help='1-cos gust peak N,E,D@START:DURATION [m/s, s].')] = None,
    turbulence: Annotated[float, typer.Option(
        '--turbulence', help='Turbulence std [m/s].')] = 0.0,
    torque: Annotated[str | None, typer.Option(
        '--torque', help='Constant disturbance torque X,Y,Z[@T] [N m, body FRD] from T s '
        '(a yaw trim, a twisted motor mount).')] = None,
    turbulence_tau: Annotated[float, typer.Option(
        '--turbulence-tau', help='Turbulence correlation time [s].')] = 1.0,
    fault: Annotated[list[str] | None, typer.Option(
        '--fault', help='Repeatable: rotor_loss:mN:P%[@T] (damaged propeller from T s) or '
        'motor_failure:mN@T[:output|:motor] (output to floor / motor dies at T s).')] = None,
    cg_offset: Annotated[str | None, typer.Option(
        '--cg-offset', help='True CG offset x,y,z [m, body FRD] unknown to the controller.',
    )] = None,
    added_mass: Annotated[float | None, typer.Option(
        '--added-mass', help='Payload [kg] unknown to the controller.')] = None,
    vibration: Annotated[float | None, typer.Option(
        '--vibration', help='Accelerometer vibration at the blade-pass frequency [g].')] = None,
    vibration_gyro: Annotated[float | None, typer.Option(
        '--vibration-gyro', help='Gyro vibration at the blade-pass frequency [rad/s].')] = None,
    frame_resonance: Annotated[str | None, typer.Option(
        '--frame-resonance', help='Frame resonance HZ,RAD_S that every gyro reading carries, '
        "the rate controller's included.")] = None,
    accel_range: Annotated[float | None, typer.Option(
        '--accel-range', help='Accelerometer full scale, clipping beyond [g] (16).')] = None,
    battery_sag: Annotated[bool | None, typer.Option(
        '--battery-sag/--no-battery-sag',
        help='Motors slowed by the sagging pack voltage (ESC not compensated).')] = None,
    esc_compensated: Annotated[bool | None, typer.Option(
        '--esc-compensated/--no-esc-compensated',
        help='With --battery-sag: the ESCs hold their speed.')] = None,
    battery_r: Annotated[float | None, typer.Option(
        '--battery-r', help='Pack internal resistance [ohm] (0.03).')] = None,
    rotor_inertia: Annotated[float | None, typer.Option(
        '--rotor-inertia', help="Rotor inertia J_r [kg m^2] (overrides the airframe's).")] = None,
    thr_mdl_fac: Annotated[float | None, typer.Option(
        '--thr-mdl-fac', help='PX4 THR_MDL_FAC-style thrust curve in [0, 1] (1: affine speed).',
    )] = None,
    ct_spread: Annotated[float | None, typer.Option(
        '--ct-spread', help='Per-rotor c_T spread, std as a fraction (0.03 = 3 %).')] = None,
    motor_down_ratio: Annotated[float | None, typer.Option(
        '--motor-down-ratio', help='Spin-down / spin-up motor time constant (1).')] = None,
    motor_delay: Annotated[float | None, typer.Option(
        '--motor-delay', help='Output-to-motor transport delay [s].')] = None,
    imu_sample_rate: Annotated[float | None, typer.Option(
        '--imu-sample-rate', help='Raw IMU rate [Hz] (kHz; aliases into the logged rate).')] = None,
    imu_average: Annotated[bool | None, typer.Option(
        '--imu-average/--imu-latest', help='Logged IMU = mean of the raw samples / latest.',
    )] = None,
    blades: Annotated[int | None, typer.Option(
        '--blades', help='Blades per propeller (2).')] = None,
    gravity: Annotated[float | None, typer.Option(
        '--gravity', help='Local gravity [m/s^2] (9.780-9.832 on Earth; default: the normal '
        'gravity at --home, else 9.80665).')] = None,
    home: Annotated[str | None, typer.Option(
        '--home', help='LAT,LON,ALT of the local origin [deg, deg, m above sea level]: logs '
        'the global position.')] = None,
    ground: Annotated[bool | None, typer.Option(
        '--ground/--no-ground', help='A ground plane the altitude below the start (default); '
        'without it a falling vehicle falls on.',
    )] = None,
    groundtruth: Annotated[bool, typer.Option(
        '--groundtruth/--no-groundtruth', help='Also log the true state.')] = True,
) -> None:
    """Simulate a flight of AIRFRAME and write OUTPUT plus truth.json beside it."""
    with cli_errors():
        from logtool.validate import check_options, check_output, staged_outputs

        check_options(locals())  # numeric options in range (logtool/validate.py), exit 2
        check_output(output)
        from logtool.airframe import airframe_from_dict, load_airframe
        from logtool.sim.disturbances import Disturbances
        from logtool.sim.flight import SimConfig
        from logtool.sim.flight import simulate as run_flight
        from logtool.sim.output import save_flight
        from logtool.sim.sensors import SensorConfig
        from logtool.sim.settings import airframe_settings

        frame = load_airframe(airframe)
        try:
            if rotor_inertia is not None:
                data = frame.to_dict()
                data.setdefault('propulsion', {})['J_r'] = rotor_inertia
                frame = airframe_from_dict(data)
            faults, realism = airframe_settings(frame.extra)
            faults = _override(
                faults, cg_offset=None if cg_offset is None else _vector(
                    cg_offset, '--cg-offset', 'x,y,z in m, body FRD'),
                added_mass=added_mass, vibration_g=vibration, vibration_gyro=vibration_gyro,
                frame_resonance=None if frame_resonance is None else _numbers(
                    frame_resonance, '--frame-resonance', 2, 'HZ,RAD_S'),
                accel_range_g=accel_range, battery_sag=battery_sag,
                esc_compensated=esc_compensated)
            if fault:
                from logtool.sim.faults import with_faults
                faults = with_faults(faults, fault)
            realism = _override(realism, thr_mdl_fac=thr_mdl_fac, ct_spread=ct_spread,
                                motor_delay_s=motor_delay, motor_down_ratio=motor_down_ratio,
                                imu_sample_rate_hz=imu_sample_rate, imu_average=imu_average,
                                blades=blades, ground=ground, gravity=gravity,
                                home=None if home is None else _numbers(
                                    home, '--home', 3, 'LAT,LON,ALT in deg, deg, m'))
            sensors = _override(SensorConfig(imu_rate_hz=imu_rate, esc_rate_hz=esc_rate,
                                             esc_delay_s=esc_delay, esc_rpm_quantum=esc_quantum,
                                             est_rate_hz=est_rate, battery_rate_hz=battery_rate,
                                             raw_gyro_log=raw_gyro),
                                r_internal=battery_r)
            config = SimConfig(
                manoeuvre=manoeuvre, duration=duration, seed=seed, ctrl_rate_hz=ctrl_rate,
                log_rate_hz=log_rate, slow_log_rate_hz=slow_log_rate, sensors=sensors,
                disturbances=Disturbances(wind=_vector(wind, '--wind'),
                                          turbulence_std=turbulence,
                                          turbulence_tau=turbulence_tau,
                                          **(_gust(gust) if gust else {}),
                                          **(_torque(torque) if torque else {})),
                faults=faults, realism=realism)
            faults.check_motors(frame.n_rotors)
        except ValueError as err:
            from logtool.sim.manoeuvres import ManoeuvreError
            if isinstance(err, ManoeuvreError):
                raise
            raise typer.BadParameter(str(err)) from None
        result = run_flight(frame, config)
        with staged_outputs(output) as staged:  # no partial log without its truth.json
            log, truth = save_flight(result, staged, groundtruth=groundtruth)
        log, truth = output.parent / log.name, output.parent / truth.name
    err_console.print(f'wrote {log} and {truth} ({duration:g} s, mixer saturated '
                      f'{100 * result.saturation_fraction:.1f} % of ticks)')
