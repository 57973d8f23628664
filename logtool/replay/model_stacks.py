"""Open-loop replay of the design documents' stacks on a log, with the identified plant.

The observers (CFO of 000, LESO of 001, INDI's filtered input) are fed what the airframe was
really given: the logged torque setpoint through the identified delay and actuator lag
(logtool.replay.observers.applied_command), never the replayed controller's own command. The
input gain b is the identified effectiveness [rad/s^2 per unit normalised torque], so every
command is in the autopilot's normalised torque units; gains follow the rules of
logtool.replay.whatif (bandwidth omega_b from the plant). A gains TOML still selects the
documents' own numbers: 'airframe' / per-axis tables for MCC (Table 6), 'inertia' for LADRC (b =
1/J, N m), 'fan_speed' for the ducted-fan vane law of INDI.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Final

import numpy as np
from numba import njit

from logtool.control.indi import IndiRate, butter2, indi_multirotor_run
from logtool.control.ladrc import Ladrc
from logtool.control.mcc import Cfo2, Cfo3, Hod, Mcc2, Mcc3, table6_channel
from logtool.control.pid import N_STATE, S_INIT, CascadeGains, RateGains, VelocityGains, rate_step
from logtool.errors import LogtoolError
from logtool.model.flightlog import FlightLog
from logtool.replay.inputs import ReplayInputs
from logtool.replay.observers import applied_command, unexplained_torque
from logtool.replay.plant import RatePlant
from logtool.replay.result import AxisReplay, ReplayResult
from logtool.replay.whatif import (
    KNOWN_HZ,
    _lowpass,
    bandwidth,
    model_plant,
    tune,
    undetermined_axes,
)

RPY: Final = ('roll', 'pitch', 'yaw')
Gains = Mapping[str, Any]


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def log_plant(log: FlightLog, inputs: ReplayInputs) -> RatePlant | None:
    """The log's rate-loop plant for setting a stack's gains: its tuning rate model
    (logtool.replay.whatif.model_plant), an axis below the model's identifiability floor
    with its fitted b where that is positive (`reasons` keeps why; the stack's metrics on it
    are the what-if's, null there); None without a torque setpoint or a positive b per axis."""
    if not inputs.has('torque_setpoint'):
        return None
    try:
        plant = model_plant(log, fitted=True)
    except LogtoolError:
        return None
    return None if not np.all(np.isfinite(plant.b) & (plant.b > 0)) else plant


def _applied(inputs: ReplayInputs, plant: RatePlant) -> np.ndarray:
    return applied_command(inputs.t, inputs['torque_setpoint'], plant)


def _need_plant(log: FlightLog, inputs: ReplayInputs, stack: str,
                notes: list[str]) -> RatePlant:
    plant = log_plant(log, inputs)
    if plant is None:
        msg = (f'{stack}: the rate loop is not identifiable from this log on every axis (needs '
               'the torque setpoint and in-air rates that determine b); give the documents\' '
               'gains in --gains')
        raise LogtoolError(msg)
    for a, why in undetermined_axes(plant).items():
        notes.append(f'{a}: gains set from the fitted b = {plant.b[RPY.index(a)]:.3g}, which '
                     f'the log does not determine ({why}); indicative only')
    return plant


def _attitude_inputs(log: FlightLog) -> ReplayInputs:
    inputs = ReplayInputs.from_log(log, ('euler', 'euler_setpoint', 'rate_setpoint'),
                                   ('torque_setpoint',))
    eul, sp = inputs['euler'].copy(), inputs['euler_setpoint'].copy()
    eul[:, 2] = np.unwrap(eul[:, 2])
    sp[:, 2] = eul[:, 2] + _wrap(sp[:, 2] - eul[:, 2])  # yaw reference on the unwrapped branch
    return inputs.with_signal('euler', eul, RPY).with_signal('euler_setpoint', sp, RPY)


def _angle_axes(inputs: ReplayInputs) -> dict[str, AxisReplay]:
    err = inputs['euler_setpoint'] - inputs['euler']
    return {ax: AxisReplay(err[:, j], f'u_{ax}') for j, ax in enumerate(RPY)}


def _mcc_table(g: Gains, axis: str) -> Mcc3 | Mcc2:
    row = g.get(axis)
    if row is None:
        return table6_channel(str(g.get('airframe', 'FX450')), axis)
    if axis == 'yaw':
        return Mcc2(Hod.from_bandwidth(row['a_h'], 2), Cfo2.from_bandwidth(row['a_c'], row['b']),
                    row['c'])
    return Mcc3(Hod.from_bandwidth(row['a_h'], 3), Cfo3.from_bandwidth(row['a_c'], row['b']),
                row['c'] ** 2, 2 * row['c'])


def replay_mcc(log: FlightLog, gains: Gains | None = None) -> ReplayResult:
    """MCC of 000 on roll/pitch angles (3rd order) and the yaw rate (2nd order).

    Default: b identified, a_h = omega_b, a_c = omega_b / 4, c = omega_b / 2, CFOs fed the
    applied command. gains 'airframe' (Table 6 row) or per-axis {a_h, a_c, c, b} use the
    document's numbers instead (then the CFO sees the applied command only with
    'torque_scale' [b units per unit torque setpoint]).
    """
    g = dict(gains or {})
    inputs = _attitude_inputs(log)
    t, dt = inputs.t, inputs.dt
    documents = 'airframe' in g or any(a in g for a in RPY)
    notes = list(inputs.notes)
    if documents:
        applied = None
        if 'torque_scale' in g and inputs.has('torque_setpoint'):
            applied = float(g['torque_scale']) * inputs['torque_setpoint']
        chans = [_mcc_table(g, a) for a in RPY]
        notes.append('gains from the gains file (000 Table 6 / given tables)')
    else:
        plant = _need_plant(log, inputs, 'mcc', notes)
        applied = _applied(inputs, plant)
        wb = bandwidth(plant, dt)
        chans = [Mcc3.from_bandwidth(wb[j], wb[j] / 4, wb[j] / 2, float(plant.b[j]))
                 for j in range(2)]
        chans.append(Mcc2.from_bandwidth(wb[2], wb[2] / 4, wb[2] / 2, float(plant.b[2])))
        notes.append('b identified from the log, Table 1 rule at omega_b '
                     f'{"/".join(f"{w:.1f}" for w in wb)} rad/s; CFOs fed the applied command')
    outputs, states = {}, {}
    axes = _angle_axes(inputs)
    for j, (ax, ch) in enumerate(zip(RPY, chans, strict=True)):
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
    return ReplayResult(t, outputs, states, axes, 'mcc', notes=tuple(notes))


def replay_ladrc(log: FlightLog, gains: Gains | None = None, *,
                 model_compensation: bool = False) -> ReplayResult:
    """(MC-)LADRC of 001 on roll/pitch/yaw angles, LESO fed the applied command.

    Default: b identified, omega_c = omega_b / 4, omega_o = omega_b, r = b, h = 5 dt, u in
    [-1, 1]; MC-LADRC's w0 = the reconstructed unexplained command low-passed at KNOWN_HZ.
    gains 'inertia' [J_x, J_y, J_z] kg m^2 switches to b = 1/J (u in N m) with 'omega_o',
    'omega_c', 'r', 'h', 'u_max', 'w0' [N m] as given (no applied command).
    """
    g = dict(gains or {})
    inputs = _attitude_inputs(log)
    t, dt = inputs.t, inputs.dt
    notes = list(inputs.notes)
    n = len(t)
    if 'inertia' in g:
        inertia = np.asarray(g['inertia'], dtype=np.float64)
        b = 1.0 / inertia
        wo = np.full(3, float(g.get('omega_o', 40.0)))
        wc = np.full(3, float(g.get('omega_c', 10.0)))
        r = np.full(3, float(g.get('r', 50.0)))
        u_max = float(g.get('u_max', np.inf))
        w0 = np.tile(np.asarray(g.get('w0', (0.0, 0.0, 0.0)), np.float64), (n, 1))
        applied = None
        notes.append('b = 1/J from the given inertia, gains as given')
    else:
        plant = _need_plant(log, inputs, 'ladrc', notes)
        applied = _applied(inputs, plant)
        b = np.asarray(plant.b)
        wb = bandwidth(plant, dt)
        wc, wo, r, u_max = wb / 4, wb, b * plant.u_limit, plant.u_limit
        dist = unexplained_torque(t, inputs['gyro'], inputs['torque_setpoint'], plant)
        w0 = _lowpass(dist.command, KNOWN_HZ, 1.0 / dt)
        notes.append(f'b identified from the log; {tune("ladrc", plant, dt).rule}; LESO fed '
                     'the applied command')
    if not model_compensation:
        w0 = np.zeros((n, 3))
    elif applied is not None:
        notes.append(f'w0: reconstructed unexplained command low-passed at {KNOWN_HZ} Hz')
    outputs, states = {}, {}
    for j, ax in enumerate(RPY):
        ch = Ladrc.from_bandwidth(float(wo[j]), float(wc[j]), float(b[j]), float(r[j]),
                                  float(g.get('h', 5.0 * dt)), -u_max, u_max)
        ch.reset(inputs['euler'][0, j], inputs['gyro'][0, j])
        res = ch.run(inputs['euler_setpoint'][:, j], inputs['euler'][:, j], dt, w0=w0[:, j],
                     u_applied=None if applied is None else applied[:, j])
        outputs[f'u_{ax}'] = res.pop('u')
        states.update({f'{k}_{ax}': v for k, v in res.items()})
    name = 'mc-ladrc' if model_compensation else 'ladrc'
    return ReplayResult(t, outputs, states, _angle_axes(inputs), name, notes=tuple(notes))


def replay_indi(log: FlightLog, gains: Gains | None = None) -> ReplayResult:
    """INDI rate loop (003's law) on the log's rates.

    Default (multirotor): the identified effectiveness b, K_w = omega_b, the applied command
    filtered synchronously with the rate derivative (30 Hz 2nd-order Butterworth, capped at
    0.4 f_s). gains 'fan_speed' [rad/s] runs the ducted-fan vane law of 003 instead
    ('priority', 'feedback_in_nu', 'cutoff_hz').
    """
    g = dict(gains or {})
    needs = ('rate_setpoint',)
    inputs = ReplayInputs.from_log(log, needs, ('torque_setpoint',))
    t, dt = inputs.t, inputs.dt
    err = inputs['rate_setpoint'] - inputs['gyro']
    notes = list(inputs.notes)
    cutoff = min(float(g.get('cutoff_hz', 30.0)), 0.4 / dt)
    if 'fan_speed' in g:
        fan = np.full(len(t), float(g['fan_speed']))
        law = IndiRate(priority=bool(g.get('priority', True)),
                       feedback_in_nu=bool(g.get('feedback_in_nu', False)), cutoff_hz=cutoff)
        res = law.run(inputs['gyro'], inputs['rate_setpoint'], fan, fan, dt)
        outputs = {k: v for k, v in res.items() if k.startswith(('delta', 'nu_'))
                   and not k.startswith(('nu_i', 'nu_f', 'nu_gyro'))}
        states = {k: v for k, v in res.items() if k not in outputs}
        axes = {ax: AxisReplay(err[:, j], f'nu_{ax}') for j, ax in enumerate(RPY)}
        notes.append('ducted-fan vane law of 003 at the given fan speed')
        return ReplayResult(t, outputs, states, axes, 'indi', notes=tuple(notes))
    plant = _need_plant(log, inputs, 'indi', notes)
    wb = bandwidth(plant, dt)
    out = indi_multirotor_run(np.ascontiguousarray(inputs['gyro']),
                              np.ascontiguousarray(inputs['rate_setpoint']),
                              np.ascontiguousarray(_applied(inputs, plant)),
                              np.asarray(plant.b, np.float64), wb, butter2(cutoff, 1.0 / dt),
                              dt, -plant.u_limit, plant.u_limit)
    outputs = {f'u_{ax}': out[:, j] for j, ax in enumerate(RPY)}
    states = {f'{k}_{ax}': out[:, i * 3 + j] for i, k in enumerate(('u', 'base', 'wdot_s'))
              for j, ax in enumerate(RPY) if i > 0}
    notes.append(f'multirotor INDI with the identified b, K_w = omega_b '
                 f'{"/".join(f"{w:.1f}" for w in wb)} rad/s, {cutoff:.1f} Hz filter')
    axes = {ax: AxisReplay(err[:, j], f'u_{ax}') for j, ax in enumerate(RPY)}
    return ReplayResult(t, outputs, states, axes, 'indi', notes=tuple(notes))


@njit(cache=True)
def pid_rate_loop(g: np.ndarray, w: np.ndarray, sp: np.ndarray, dt: float) -> np.ndarray:
    """The 002 rate PID (logtool.control.pid.rate_step) over whole signals (n, 3)."""
    s = np.zeros(N_STATE)
    out = np.empty((w.shape[0], 3))
    tau = np.empty(3)
    for k in range(w.shape[0]):
        rate_step(g, s, w[k], sp[k], dt, tau)
        s[S_INIT] = 1.0
        out[k] = tau
    return out


def replay_pid(log: FlightLog, gains: Gains | None = None) -> ReplayResult:
    """Rate PID of 002 on the log's rates.

    Default: the what-if rule on the identified plant (k_p = omega_b / b, ...), output in
    normalised torque; gains 'kp', 'ki', 'kd' (3 values each), 'a9', 'a10' as given instead.
    """
    g = dict(gains or {})
    inputs = ReplayInputs.from_log(log, ('rate_setpoint',), ('torque_setpoint',))
    notes = list(inputs.notes)
    if 'kp' in g:
        rate = RateGains(tuple(g['kp']), tuple(g.get('ki', (0.0,) * 3)),
                         tuple(g.get('kd', (0.0,) * 3)), a9=float(g.get('a9', 3.0)),
                         a10=float(g.get('a10', 1.0)))
        packed = CascadeGains(VelocityGains(mass=1.0, f_max=20.0), rate).pack()
        notes.append('gains as given')
    else:
        plant = _need_plant(log, inputs, 'pid', notes)
        tuned = tune('pid', plant, inputs.dt)
        packed = tuned.gpid
        notes.append(tuned.rule)
    w = np.ascontiguousarray(inputs['gyro'])
    sp = np.ascontiguousarray(inputs['rate_setpoint'])
    tau = pid_rate_loop(packed, w, sp, inputs.dt)
    outputs = {f'u_{ax}': tau[:, j] for j, ax in enumerate(RPY)}
    err = sp - w
    axes = {ax: AxisReplay(err[:, j], f'u_{ax}') for j, ax in enumerate(RPY)}
    return ReplayResult(inputs.t, outputs, {}, axes, 'pid', notes=tuple(notes))
