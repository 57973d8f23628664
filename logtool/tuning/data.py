"""Rate-loop signals of a log on one clock: rates, setpoints, torque command, in-air mask.

The torque command is the autopilot's own rate-controller output where it is logged (canonical
`torque_setpoint`: PX4 vehicle_torque_setpoint / actuator_controls_0, ArduPilot RATE.ROut/POut/
YOut), otherwise the motor commands mapped through the rotor layout (pseudo-inverse of the
normalised mixer, PX4's effectiveness convention) after scaling them to the autopilot's real
output range. Body FRD, rad/s, commands dimensionless; time [s] from log start.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.errors import LogtoolError
from logtool.model import FlightLog, median_rate, resample
from logtool.model.limits import output_limits, saturated
from logtool.tuning.slow_command import REBUILT, SLOW_HZ, replayed_command


class TuningDataError(LogtoolError):
    """The log lacks what the rate-loop model needs (the message says what)."""


@dataclass(frozen=True, slots=True)
class RateData:
    """Rate-loop signals on the gyro sample times (all arrays length n).

    Attributes:
        t: Gyro sample times [s]. gyro: rates as the controller saw them [rad/s] (n, 3).
        setpoint: Rate setpoint [rad/s] (n, 3), held; None if not logged.
        command: Torque command (n, 3), dimensionless (linearly interpolated).
        command_source: Which data the command came from.
        in_air: True in flight. saturated: True where a motor is at its floor or ceiling.
        collective: Collective thrust command in [0, 1] (n,) or None. voltage: [V] or None.
        accel_z: Body z specific force [m/s^2] (n,) or None. rate_hz: median gyro rate [Hz].
        in_air_source, limits_source: Which signals defined the flight and the output range.
        aliased_share: Per axis, the share of the logged rates' in-air variance that is
            vibration aliased by their sampling (logtool.tuning.alias), None where unknown.
        rates_source: Which data `gyro` came from. logged_gyro: the logged rates where `gyro`
            and `command` were rebuilt without aliasing (logtool.tuning.alias.unaliased).
    """

    t: Float1D
    gyro: Float2D
    setpoint: Float2D | None
    command: Float2D
    command_source: str
    in_air: np.ndarray
    saturated: np.ndarray
    collective: Float1D | None
    voltage: Float1D | None
    accel_z: Float1D | None
    rate_hz: float
    in_air_source: str
    limits_source: str
    aliased_share: tuple[float | None, ...] = (None, None, None)
    rates_source: str = 'logged rates (gyro channel)'
    logged_gyro: Float2D | None = None


def rebuilt(data: RateData) -> str | None:
    """How `data`'s rates and command were rebuilt instead of the logged ones (without the
    aliasing of the rate log, logtool.tuning.alias; a command logged too slowly, replayed by
    the rate law, logtool.tuning.slow_command), or None where they are the logged ones."""
    if data.logged_gyro is not None:
        return (f'rates and torque command rebuilt without the aliasing of the rate log '
                f'(logtool.tuning.alias; rates: {data.rates_source}; command: '
                f'{data.command_source})')
    if data.command_source.startswith(REBUILT):
        return (f'torque command logged too slowly for the rate loop, rebuilt by the rate law '
                f'(logtool.tuning.slow_command): {data.command_source}')
    return None


def in_air_mask(log: FlightLog, t: Float1D) -> tuple[np.ndarray, str]:
    """In-air mask on t from the log's flight phases, and which signals defined them."""
    phases = log.phases
    if not phases.known:
        return np.ones(len(t), bool), f'whole log (flight phases unknown: {phases.source})'
    return np.asarray(phases.in_air_mask(t), dtype=bool), f'flight phases ({phases.source})'


def flight_parameters(log: FlightLog) -> tuple[dict[str, Any], tuple[str, ...]]:
    """The parameters in force during the flight window validated and tuned on, and notes.

    Window: first take-off to last landing of the flight phases (the whole log where they are
    unknown). Values: the log's first values updated by every logged change up to the window's
    start; a change inside or after the window of a parameter the tuning reads or proposes
    (logtool.tuning.ranges.RANGES) is named in a note (it was not flown, or not throughout).
    """
    from logtool.tuning.ranges import RANGES

    phases = log.phases
    air = list(phases.in_air) if phases.known else []
    t0, t1 = (air[0][0], air[-1][1]) if air else (0.0, float('inf'))
    params = dict(log.parameters)
    notes = []
    for t, name, value in sorted(log.metadata.get('parameter_changes', ()), key=lambda c: c[0]):
        if t <= t0:
            params[name] = value
        elif params.get(name) != value and name in RANGES:
            when = 'during' if t <= t1 else 'after'
            notes.append(f'{name} changed to {value:g} at {t:.1f} s, {when} the flight window '
                         f'{t0:.1f}-{min(t1, log.duration):.1f} s: the values in force at its '
                         'start are used' if isinstance(value, (int, float)) else
                         f'{name} changed at {t:.1f} s ({when} the flight window)')
    return params, tuple(notes)


def layout_matrix(log: FlightLog, n: int) -> np.ndarray | None:
    """Rows roll, pitch, yaw of the pseudo-inverse of the normalised mixer (3, n), or None.

    Mixer row of motor i: roll -y_i / max|y|, pitch x_i / max|x|, yaw spin_i (+1 CCW seen from
    above: its reaction torque is +z in FRD), thrust 1.
    """
    from identification.geometry import rotors_from_log

    rotors, _ = rotors_from_log(log.parameters, arm_length=1.0, n_motors=n)
    if rotors is None or len(rotors) != n:
        return None
    x = np.array([r.x for r in rotors])
    y = np.array([r.y for r in rotors])
    spin = np.array([float(r.spin) for r in rotors])
    mix = np.column_stack([-y / max(np.abs(y).max(), 1e-9), x / max(np.abs(x).max(), 1e-9),
                           spin, np.ones(n)])
    return np.linalg.pinv(mix)[:3]


def rate_data(log: FlightLog) -> RateData:
    """Collect the rate-loop signals on the clock of the slower of gyro and torque command.

    Raises:
        TuningDataError: No gyro, or neither a torque setpoint nor motor commands with a known
            rotor layout.
    """
    if not log.has('gyro'):
        msg = 'no gyro channel: the rate-loop model needs the rates the controller used'
        raise TuningDataError(msg)
    gyro_frame = log.channel('gyro')[['x', 'y', 'z']]
    has_motor = log.has('motor')
    lim = output_limits(log) if has_motor else None
    if log.has('torque_setpoint'):
        cmd = log.channel('torque_setpoint')[['x', 'y', 'z']]
        source = f'logged rate-controller output (torque_setpoint from {_origin(log)})'
    elif lim is not None and (a := layout_matrix(log, log.channel('motor').shape[1])) is not None:
        mot = log.channel('motor')
        k = mot.shape[1]
        floor = np.r_[lim.floor, np.zeros(k)][:k]
        ceil = np.r_[lim.ceiling, np.ones(k)][:k]
        scaled = (mot.to_numpy() - floor) / np.maximum(ceil - floor, 1e-6)
        cmd = mot.iloc[:, :0].assign(x=scaled @ a[0], y=scaled @ a[1], z=scaled @ a[2])
        source = f'motor commands through the rotor layout, scaled to {lim.source}'
    else:
        msg = ('no torque setpoint and no motor commands with a known rotor layout: '
               'the rate-loop model needs the commanded torque')
        raise TuningDataError(msg)
    # the slower of gyro and command sets the clock: a slow command interpolated up to a fast
    # gyro would leave the fast rate changes unexplained
    t_gyro = gyro_frame.index.to_numpy(dtype=np.float64)
    t_cmd = cmd.index.to_numpy(dtype=np.float64)
    t = t_cmd if median_rate(t_cmd) < 0.8 * median_rate(t_gyro) else t_gyro
    t = t[(t >= max(t_cmd[0], t_gyro[0])) & (t <= min(t_cmd[-1], t_gyro[-1]))]
    if len(t) < 50:
        msg = 'the torque command and the gyro overlap in fewer than 50 samples'
        raise TuningDataError(msg)
    command = np.nan_to_num(resample(cmd, t).to_numpy())
    gyro = np.nan_to_num(resample(gyro_frame, t).to_numpy())
    setpoint = (np.nan_to_num(resample(log.channel('rate_setpoint'), t, method='previous')
                              .to_numpy()[:, :3]) if log.has('rate_setpoint') else None)
    rates_source = 'logged rates (gyro channel)'
    cmd_hz = median_rate(t_cmd)
    if cmd_hz < SLOW_HZ and log.has('torque_setpoint') and log.has('rate_setpoint'):
        # snapshots that alias the loop's dynamics: rebuilt on the rates' clock where the
        # autopilot's law, replayed, reproduces them (logtool.tuning.slow_command)
        rebuilt = replayed_command(log, cmd_hz)
        if isinstance(rebuilt, str):
            source += f' at {cmd_hz:.1f} Hz; not rebuilt faster: {rebuilt}'
        else:
            t, gyro, setpoint, command = (rebuilt.t, rebuilt.gyro, rebuilt.setpoint,
                                          rebuilt.command)
            source, rates_source = rebuilt.source, 'the rates the replayed rate law ran on'
    in_air, air_src = in_air_mask(log, t)
    at_limit = np.zeros(len(t), bool)
    lim_src = 'no motor commands logged'
    if lim is not None:
        sat = saturated(log.channel('motor'), lim).any(axis=1).astype(float).to_frame('s')
        at_limit = np.nan_to_num(resample(sat, t, method='previous').to_numpy()[:, 0]) > 0.5
        at_limit &= in_air
        lim_src = lim.source
    collective = None
    if log.has('thrust_setpoint'):
        collective = np.abs(resample(log.channel('thrust_setpoint'), t, method='previous')
                            .to_numpy()[:, 2])
    elif has_motor:
        collective = resample(log.channel('motor'), t).to_numpy().mean(axis=1)
    voltage = None
    if log.has('battery'):
        v = resample(log.channel('battery')[['voltage']], t).to_numpy()[:, 0]
        voltage = v if np.isfinite(v).mean() > 0.5 and np.nanmedian(v) > 1.0 else None
    accel_z = (resample(log.channel('accel'), t).to_numpy()[:, 2] if log.has('accel') else None)
    from logtool.tuning.alias import unaliased

    return unaliased(log, RateData(t, gyro, setpoint, command, source, in_air, at_limit,
                                   collective, voltage, accel_z, median_rate(t), air_src,
                                   lim_src, rates_source=rates_source))


def _origin(log: FlightLog) -> str:
    for topic in ('vehicle_torque_setpoint', 'actuator_controls_0', 'RATE', 'actuator_controls'):
        if topic in log.topics:
            return topic if topic != 'RATE' else 'RATE.ROut/POut/YOut'
    return 'the log'
