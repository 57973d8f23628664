"""Open-loop replay: drive a controller/observer stack with a log's setpoints and measurements.

Stacks (the CLI's --controller): 'px4' and 'ardupilot' (the autopilot's own rate controller with
the log's parameters; fidelity against the logged torque setpoint), 'mcc' (000), 'ladrc' and
'mc-ladrc' (001), 'indi' (003 rate loop with priority allocation) and 'pid' (002 rate PID).
Gains come from a mapping (a --gains TOML): autopilot stacks take parameter overrides
(e.g. {'MC_ROLLRATE_P': 0.2}) and 'integrator' = 'logged' | 'replay'; the others take the keys
documented in each `_stack_*` function.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Final

import numpy as np
from numba import njit

from logtool.control.ardupilot_rate import ArdupilotRateController, ArdupilotRateParams
from logtool.control.indi import IndiRate
from logtool.control.ladrc import Ladrc
from logtool.control.mcc import Cfo2, Cfo3, Hod, Mcc2, Mcc3, table6_channel
from logtool.control.pid import (
    N_STATE,
    S_INIT,
    CascadeGains,
    RateGains,
    VelocityGains,
    rate_step,
)
from logtool.control.px4_rate import CONTROL_STATE_LPF_HZ, Px4RateController, Px4RateParams
from logtool.errors import LogtoolError
from logtool.model.flightlog import FlightLog
from logtool.replay.inputs import ReplayInputError, ReplayInputs, topic_on
from logtool.replay.result import AxisReplay, ReplayResult

RPY: Final = ('roll', 'pitch', 'yaw')
XYZ: Final = ('x', 'y', 'z')
Gains = Mapping[str, Any]


class ReplayConfigError(LogtoolError, ValueError):
    """The requested stack or its gains are not usable."""


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _rate_axes(inputs: ReplayInputs, output: str, logged: np.ndarray | None,
               err: np.ndarray | None = None) -> dict[str, AxisReplay]:
    if err is None:
        err = inputs['rate_setpoint'] - inputs['gyro']
    return {ax: AxisReplay(err[:, j], f'{output}_{XYZ[j]}',
                           None if logged is None else logged[:, j])
            for j, ax in enumerate(RPY)}


def _px4_logged(log: FlightLog, t: np.ndarray) -> tuple[np.ndarray | None, str]:
    fields = [f'xyz[{i}]' for i in range(3)]
    out = topic_on(log, 'vehicle_torque_setpoint', fields, t, time_field='timestamp_sample')
    if out is not None:
        return out, 'vehicle_torque_setpoint'
    fields = [f'control[{i}]' for i in range(3)]
    out = topic_on(log, 'actuator_controls_0', fields, t, time_field='timestamp_sample')
    return out, 'actuator_controls_0'


def armed_mask(log: FlightLog, t: np.ndarray) -> np.ndarray | None:
    """True where PX4's vehicle_status.arming_state is ARMED (2); None if never armed."""
    state = topic_on(log, 'vehicle_status', ['arming_state'], t, method='previous')
    if state is None or not np.any(state[:, 0] == 2):
        return None
    return state[:, 0] == 2


def replay_px4(log: FlightLog, gains: Gains | None = None) -> ReplayResult:
    """Replay PX4's rate controller with the log's parameters (overridden by `gains`).

    gains: parameter overrides, plus 'integrator' = 'logged' (rate_ctrl_status, the default when
    logged) or 'replay' (own integration; misses allocator-saturation freezes).
    """
    g = dict(gains or {})
    mode = str(g.pop('integrator', 'logged'))
    inputs = ReplayInputs.from_log(log, ('rate_setpoint',), ('thrust_setpoint',))
    try:
        params = Px4RateParams.from_parameters({**inputs.parameters, **g})
    except ValueError as err:
        raise ReplayConfigError(str(err)) from None
    t = inputs.t
    notes = list(inputs.notes)
    wdot = topic_on(log, 'vehicle_angular_velocity', [f'xyz_derivative[{i}]' for i in range(3)],
                    t, time_field='timestamp_sample')
    if wdot is None:
        notes.append('rate derivative not logged: formed from the logged gyro at the log rate')
    integ = None
    if mode == 'logged':
        integ = topic_on(log, 'rate_ctrl_status',
                         ['rollspeed_integ', 'pitchspeed_integ', 'yawspeed_integ'], t)
        if integ is None:
            notes.append('rate_ctrl_status not logged: integrator replayed')
        else:
            notes.append('integrator taken from rate_ctrl_status (interpolated)')
    landed = topic_on(log, 'vehicle_land_detected', ['landed', 'maybe_landed'], t,
                      method='previous')
    freeze = None if landed is None else np.any(landed > 0.5, axis=1)
    thrust = (np.linalg.norm(inputs['thrust_setpoint'], axis=1)
              if inputs.has('thrust_setpoint') else None)
    lpf = None
    if params.generation == 'legacy' and 'control_state' in log.topics:
        lpf = CONTROL_STATE_LPF_HZ
        notes.append('legacy control_state rates: gyro low-passed at 30/30/20 Hz as ekf2 did')
    out = Px4RateController(params).run(inputs['gyro'], inputs['rate_setpoint'], t, wdot=wdot,
                                        freeze=freeze, logged_integrator=integ, thrust=thrust,
                                        rate_lpf_hz=lpf)
    logged, source = _px4_logged(log, t)
    if logged is None:
        notes.append('no torque setpoint / actuator_controls_0 logged: no fidelity')
    else:
        notes.append(f'fidelity against {source}')
    notes.append(f'PX4 generation {params.generation}')
    outputs = {f'torque_{a}': out['torque'][:, j] for j, a in enumerate(XYZ)}
    states = {f'{term}_{a}': out[term][:, j] for term in ('p', 'i', 'd') for j, a in enumerate(XYZ)}
    active = armed_mask(log, t)
    notes.append('metrics over the whole log (never armed, or arming not logged)' if active is None
                 else f'metrics over the {int(active.sum())} armed samples')
    return ReplayResult(t, outputs, states, _rate_axes(inputs, 'torque', logged), 'px4',
                        notes=tuple(notes), active=active)


def replay_ardupilot(log: FlightLog, gains: Gains | None = None) -> ReplayResult:
    """Replay ArduPilot's AC_PID rate loop (ATC_RAT_*) against RATE.ROut/POut/YOut.

    Uses the canonical rate_setpoint (RATE.*Des), gyro and torque_setpoint channels; the I term
    comes from PIDR/PIDP/PIDY.I when logged and gains['integrator'] != 'replay'.
    """
    g = dict(gains or {})
    mode = str(g.pop('integrator', 'logged'))
    # RATE carries target, AHRS rate and output together: replay on its own sample times
    inputs = ReplayInputs.from_log(log, ('rate_setpoint',), ('torque_setpoint', 'thrust_setpoint'),
                                   clock='rate_setpoint')
    try:
        params = ArdupilotRateParams.from_parameters({**inputs.parameters, **g})
    except ValueError as err:
        raise ReplayConfigError(str(err)) from None
    t = inputs.t
    notes = list(inputs.notes)
    integ = None
    if mode == 'logged':
        parts = [topic_on(log, name, ['I'], t) for name in ('PIDR', 'PIDP', 'PIDY')]
        if all(p is not None for p in parts):
            integ = np.column_stack([p[:, 0] for p in parts])  # type: ignore[index]
            notes.append('integrator taken from PIDR/PIDP/PIDY.I')
        else:
            notes.append('PIDR/PIDP/PIDY not logged: integrator replayed')
    rate, target = inputs['gyro'], inputs['rate_setpoint']
    own = [topic_on(log, name, ['Tar', 'Act'], t) for name in ('PIDR', 'PIDP', 'PIDY')]
    if all(p is not None for p in own):
        # AC_PID logs its own target and measurement in rad/s: the rates the loop really saw
        # (the AHRS rate, gyro minus the EKF bias estimate, not the raw IMU gyro)
        target = np.column_stack([p[:, 0] for p in own])  # type: ignore[index]
        rate = np.column_stack([p[:, 1] for p in own])  # type: ignore[index]
        notes.append('target and measured rate taken from PIDR/PIDP/PIDY.Tar/Act')
    elif (ahrs := topic_on(log, 'RATE', ['R', 'P', 'Y'], t)) is not None:
        # RATE.R/P/Y is the AHRS rate the loop used, logged in deg/s (LogStructure.h); the
        # canonical gyro is the raw IMU. The one unit conversion outside an importer, because
        # no canonical channel holds the controller's own measured rate.
        rate = np.radians(ahrs)
        notes.append('measured rate taken from RATE.R/P/Y (AHRS rate, deg/s -> rad/s)')
    # Copter zeroes the rate I terms on the ground (spool-down); throttle out < 0.05 marks it
    reset = (np.abs(inputs['thrust_setpoint'][:, 2]) < 0.05 if inputs.has('thrust_setpoint')
             else None)
    out = ArdupilotRateController(params).run(rate, target, t, logged_integrator=integ,
                                              reset=reset)
    logged = inputs['torque_setpoint'] if inputs.has('torque_setpoint') else None
    outputs = {f'torque_{a}': out['output'][:, j] for j, a in enumerate(XYZ)}
    states = {f'{term}_{a}': out[term][:, j] for term in ('p', 'i', 'd', 'ff')
              for j, a in enumerate(XYZ)}
    return ReplayResult(t, outputs, states, _rate_axes(inputs, 'torque', logged, target - rate),
                        'ardupilot', notes=tuple(notes))


def _attitude_inputs(log: FlightLog) -> ReplayInputs:
    inputs = ReplayInputs.from_log(log, ('euler', 'euler_setpoint', 'rate_setpoint'))
    eul, sp = inputs['euler'].copy(), inputs['euler_setpoint'].copy()
    eul[:, 2] = np.unwrap(eul[:, 2])
    sp[:, 2] = eul[:, 2] + _wrap(sp[:, 2] - eul[:, 2])  # yaw reference on the unwrapped branch
    return inputs.with_signal('euler', eul, RPY).with_signal('euler_setpoint', sp, RPY)


def _angle_axes(inputs: ReplayInputs) -> dict[str, AxisReplay]:
    err = inputs['euler_setpoint'] - inputs['euler']
    return {ax: AxisReplay(err[:, j], f'u_{ax}') for j, ax in enumerate(RPY)}


def _mcc_channel(g: Gains, axis: str) -> Mcc3 | Mcc2:
    row = g.get(axis)
    if row is None:
        return table6_channel(str(g.get('airframe', 'FX450')), axis)
    if axis == 'yaw':
        return Mcc2(Hod.from_bandwidth(row['a_h'], 2), Cfo2.from_bandwidth(row['a_c'], row['b']),
                    row['c'])
    return Mcc3(Hod.from_bandwidth(row['a_h'], 3), Cfo3.from_bandwidth(row['a_c'], row['b']),
                row['c'] ** 2, 2 * row['c'])


def replay_mcc(log: FlightLog, gains: Gains | None = None) -> ReplayResult:
    """MCC of 000 on roll/pitch angles (3rd order) and yaw rate (2nd order).

    gains: 'airframe' (Table 6 row, default FX450) or per-axis tables {a_h, a_c, c, b};
    'torque_scale' [N m per unit torque setpoint] feeds the CFOs the logged applied torque.
    """
    g = dict(gains or {})
    inputs = _attitude_inputs(log)
    t, dt = inputs.t, inputs.dt
    scale = g.get('torque_scale')
    applied = None
    if scale is not None:
        logged, _ = _px4_logged(log, t)
        applied = None if logged is None else float(scale) * logged
    outputs, states = {}, {}
    axes = _angle_axes(inputs)
    for j, ax in enumerate(RPY):
        ch = _mcc_channel(g, ax)
        ua = None if applied is None else applied[:, j]
        if isinstance(ch, Mcc3):
            ch.reset(inputs['euler'][0, j], inputs['gyro'][0, j], inputs['euler_setpoint'][0, j])
            res = ch.run(inputs['euler_setpoint'][:, j], inputs['euler'][:, j],
                         inputs['gyro'][:, j], dt, u_applied=ua)
        else:
            ch.reset(inputs['gyro'][0, j], inputs['rate_setpoint'][0, j])
            res = ch.run(inputs['rate_setpoint'][:, j], inputs['gyro'][:, j], dt, u_applied=ua)
            axes[ax] = AxisReplay(inputs['rate_setpoint'][:, j] - inputs['gyro'][:, j],
                                  f'u_{ax}')
        outputs[f'u_{ax}'] = res.pop('u')
        states.update({f'{k}_{ax}': v for k, v in res.items()})
    return ReplayResult(t, outputs, states, axes, 'mcc', notes=inputs.notes)


def replay_ladrc(log: FlightLog, gains: Gains | None = None, *,
                 model_compensation: bool = False) -> ReplayResult:
    """(MC-)LADRC of 001 on roll/pitch/yaw angles.

    gains: 'inertia' [J_x, J_y, J_z] kg m^2 (default FX450), 'omega_o' [rad/s] (40),
    'omega_c' [rad/s] (10), 'r' TD speed [rad/s^2] (50), 'h' TD filter [s] (5 dt),
    'u_max' [N m]; with model compensation 'w0' [N m] per axis (known disturbance).
    """
    g = dict(gains or {})
    inputs = _attitude_inputs(log)
    t, dt = inputs.t, inputs.dt
    inertia = np.asarray(g.get('inertia', (0.0211, 0.0219, 0.0366)), dtype=np.float64)
    w0 = np.asarray(g.get('w0', (0.0, 0.0, 0.0)), dtype=np.float64) if model_compensation \
        else np.zeros(3)
    u_max = float(g.get('u_max', np.inf))
    outputs, states = {}, {}
    for j, ax in enumerate(RPY):
        ch = Ladrc.from_bandwidth(float(g.get('omega_o', 40.0)), float(g.get('omega_c', 10.0)),
                                  1.0 / inertia[j], float(g.get('r', 50.0)),
                                  float(g.get('h', 5.0 * dt)), -u_max, u_max)
        ch.reset(inputs['euler'][0, j], inputs['gyro'][0, j])
        res = ch.run(inputs['euler_setpoint'][:, j], inputs['euler'][:, j], dt,
                     w0=np.full(len(t), w0[j]))
        outputs[f'u_{ax}'] = res.pop('u')
        states.update({f'{k}_{ax}': v for k, v in res.items()})
    name = 'mc-ladrc' if model_compensation else 'ladrc'
    return ReplayResult(t, outputs, states, _angle_axes(inputs), name, notes=inputs.notes)


def replay_indi(log: FlightLog, gains: Gains | None = None) -> ReplayResult:
    """INDI rate loop of 003 with priority allocation on the log's rates (virtual vanes).

    gains: 'fan_speed' [rad/s] (800, the reported hover), 'priority' (true), 'feedback_in_nu'
    (false; E003-14), 'cutoff_hz' (30). The quadrotor has no vanes: the outputs are what the
    DFUAV law would have commanded for these rates.
    """
    g = dict(gains or {})
    inputs = ReplayInputs.from_log(log, ('rate_setpoint',))
    t, dt = inputs.t, inputs.dt
    fan = np.full(len(t), float(g.get('fan_speed', 800.0)))
    cutoff = min(float(g.get('cutoff_hz', 30.0)), 0.45 / dt)
    law = IndiRate(priority=bool(g.get('priority', True)),
                   feedback_in_nu=bool(g.get('feedback_in_nu', False)), cutoff_hz=cutoff)
    res = law.run(inputs['gyro'], inputs['rate_setpoint'], fan, fan, dt)
    outputs = {k: v for k, v in res.items() if k.startswith(('delta', 'nu_'))
               and not k.startswith(('nu_i', 'nu_f', 'nu_gyro'))}
    states = {k: v for k, v in res.items() if k not in outputs}
    notes = inputs.notes
    if cutoff < float(g.get('cutoff_hz', 30.0)):
        notes = (*notes, f'filter cut-off lowered to {cutoff:.1f} Hz (below Nyquist)')
    err = inputs['rate_setpoint'] - inputs['gyro']
    axes = {ax: AxisReplay(err[:, j], f'nu_{ax}') for j, ax in enumerate(RPY)}
    return ReplayResult(t, outputs, states, axes, 'indi', notes=notes)


@njit(cache=True)
def _pid_rate_loop(g: np.ndarray, w: np.ndarray, sp: np.ndarray, dt: float) -> np.ndarray:
    s = np.zeros(N_STATE)
    out = np.empty((w.shape[0], 3))
    tau = np.empty(3)
    for k in range(w.shape[0]):
        rate_step(g, s, w[k], sp[k], dt, tau)
        s[S_INIT] = 1.0
        out[k] = tau
    return out


def replay_pid(log: FlightLog, gains: Gains | None = None) -> ReplayResult:
    """Rate PID of 002 (logtool.control.pid.rate_step) on the log's rates.

    gains: 'kp', 'ki', 'kd' (3 values each, N m s/rad, N m/rad, N m s^2/rad), 'a9', 'a10'.
    """
    g = dict(gains or {})
    inputs = ReplayInputs.from_log(log, ('rate_setpoint',))
    rate = RateGains(tuple(g.get('kp', (0.05, 0.05, 0.1))),
                         tuple(g.get('ki', (0.05, 0.05, 0.05))),
                         tuple(g.get('kd', (0.001, 0.001, 0.0))),
                         a9=float(g.get('a9', 3.0)), a10=float(g.get('a10', 1.0)))
    packed = CascadeGains(VelocityGains(mass=1.0, f_max=20.0), rate).pack()
    w = np.ascontiguousarray(inputs['gyro'])
    sp = np.ascontiguousarray(inputs['rate_setpoint'])
    tau = _pid_rate_loop(packed, w, sp, inputs.dt)
    outputs = {f'u_{ax}': tau[:, j] for j, ax in enumerate(RPY)}
    err = sp - w
    axes = {ax: AxisReplay(err[:, j], f'u_{ax}') for j, ax in enumerate(RPY)}
    return ReplayResult(inputs.t, outputs, {}, axes, 'pid', notes=inputs.notes)


STACKS: Final[dict[str, Callable[[FlightLog, Gains | None], ReplayResult]]] = {
    'ardupilot': replay_ardupilot,
    'indi': replay_indi,
    'ladrc': replay_ladrc,
    'mc-ladrc': lambda log, gains: replay_ladrc(log, gains, model_compensation=True),
    'mcc': replay_mcc,
    'pid': replay_pid,
    'px4': replay_px4,
}


def run_open_loop(log: FlightLog, controller: str, gains: Gains | None = None) -> ReplayResult:
    """Replay `controller` (a key of STACKS) open loop on the log.

    Raises:
        ReplayConfigError: Unknown controller or unusable gains.
        ReplayInputError: The log lacks a channel the stack needs.
    """
    try:
        stack = STACKS[controller]
    except KeyError:
        msg = f'unknown controller {controller!r}; choose from {", ".join(sorted(STACKS))}'
        raise ReplayConfigError(msg) from None
    try:
        return stack(log, gains)
    except (ReplayInputError, ReplayConfigError):
        raise
    except (ValueError, KeyError, TypeError) as err:
        msg = f'{controller}: unusable gains or inputs: {err}'
        raise ReplayConfigError(msg) from err
