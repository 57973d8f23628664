"""What-if flights: every stack flown closed loop on the rate-loop plant identified from the log,
tracking the logged rate setpoint, with the reconstructed disturbance injected.

Plant: the tuning rate model of the log (logtool.tuning.plan.tuning_model, b, delay, tau per
axis, as logtool.replay.plant.RatePlant). Disturbance: the CFO's unexplained
acceleration of logtool.replay.observers, injected as d(t) [rad/s^2]. Kernel:
logtool.control.rate_loop.fly_rate_loop (the one rate-loop kernel, also the tuning
validation's). Gains per stack, from the plant by the design documents' rules (`tune`), with
omega_b the rate-loop bandwidth that leaves 45 deg phase margin on b/s e^(-s delay)/(1 + s tau)
(atan(omega tau) + omega delay = pi/4):

* autopilot ('px4' / 'ardupilot'): the log's own gains and filters (no tuning); on the model it
  validates the model (R^2 of the flown rates against the logged ones);
* 'pid' (002 rate PID, no rule in 002): k_p = omega_b / b, k_i = k_p omega_b / 5,
  k_d = 0.3 k_p tau (the rule of logtool.sim.flight.default_gains);
* 'mcc' (000, 2nd-order channel on each rate, eq. 3-22, Table 1): k_p = c = omega_b / 2,
  CFO (s + a_c)^2 with a_c = omega_b / 4, HOD (s + a_h)^2 with a_h = omega_b (faster passes
  only the setpoint's steps and noise). The observer
  closes its own loop through the delay and lag, so it gets a quarter of the bandwidth (with
  a_c = omega_b the loop diverges on the sample's plant);
* 'ladrc' (001 on theta = int omega, reference int of the rate setpoint): Gao's rule
  k_p = omega_c^2 / b, k_d = 2 omega_c / b with omega_c = omega_b / 4 and the LESO at
  omega_o = 4 omega_c = omega_b (Gao's 3-5x spacing, the observer at the lag limit); TD
  r = b u_limit (never asks more acceleration than the airframe has), h = 5 dt;
* 'mc-ladrc': LADRC plus the known disturbance w0 = the reconstructed disturbance low-passed at
  KNOWN_HZ (trim, CG offset, slow wind: the repeatable part a model would predict, as 001's
  nozzle torque). It differs from LADRC because the known part is cancelled in the law and the
  observer at once, while LADRC's LESO must first estimate it (lag ~ 3 / omega_o);
* 'indi' (003's incremental law with the identified effectiveness b, not the vane model):
  first-order rate loop omega' = K_w (omega_d - omega) with K_w = omega_b, synchronous
  2nd-order Butterworth at 30 Hz (capped at 0.4 f_s) on the rate derivative and the applied input.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Final

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.control.ardupilot_rate import ArdupilotRateParams
from logtool.control.indi import butter2
from logtool.control.mixer import QUAD_X_MATRIX
from logtool.control.pid import CascadeGains, RateGains, VelocityGains
from logtool.control.px4_rate import Px4RateParams
from logtool.control.rate_loop import (
    KIND_AP,
    KIND_INDI,
    KIND_LADRC,
    KIND_MCC,
    KIND_MCLADRC,
    KIND_PID,
    KIND_PX4,
    N_CP,
    fly_rate_loop,
)
from logtool.errors import LogtoolError
from logtool.model.flightlog import FlightLog
from logtool.replay.inputs import ReplayInputs
from logtool.replay.metrics import none_if_nan, r2
from logtool.replay.observers import UnexplainedTorque, unexplained_torque
from logtool.replay.plant import AXES, RatePlant

KINDS: Final = {'px4': KIND_PX4, 'ardupilot': KIND_AP, 'pid': KIND_PID, 'mcc': KIND_MCC,
                'ladrc': KIND_LADRC, 'mc-ladrc': KIND_MCLADRC, 'indi': KIND_INDI}
MODEL_STACKS: Final = ('pid', 'mcc', 'ladrc', 'mc-ladrc', 'indi')
KNOWN_HZ: Final = 0.5
R2_FLOOR: Final = 0.1    # band-passed fit R^2 below which an axis's b is not determinable
PHYSICS_DIV: Final = 4
DIVERGED_RAD_S: Final = 35.0  # 2000 deg/s, past every autopilot's rate limit: a runaway loop
UNITS: Final = {'rms_error': 'rad/s', 'max_error': 'rad/s', 'effort_rms': 'normalised torque',
                'saturation_s': 's', 'fidelity_r2': '-', 'fidelity_nrmse': '-'}
MIX_SCALE: Final = 0.5   # motor command per unit normalised torque (quad-X, approximate)


@dataclass(frozen=True, slots=True)
class Flight:
    """One stack flown on the model: rates omega [rad/s], command u and applied u_app (n, 3)."""

    name: str
    rule: str
    omega: Float2D
    u: Float2D
    u_app: Float2D
    metrics: dict[str, dict[str, float | None]]


@dataclass(frozen=True, slots=True)
class WhatIf:
    """What-if flights of one log on one plant; t [s] uniform, setpoint/gyro logged (n, 3)."""

    t: Float1D
    setpoint: Float2D
    gyro: Float2D
    command: Float2D
    active: np.ndarray
    plant: RatePlant
    disturbance: UnexplainedTorque
    as_flown: dict[str, dict[str, float | None]]
    flights: dict[str, Flight]
    notes: tuple[str, ...] = field(default=())

    def rows(self) -> list[tuple[str, dict[str, dict[str, float | None]]]]:
        """("as flown", metrics) then one row per flight, in flying order."""
        return [('as flown', self.as_flown), *((k, f.metrics) for k, f in self.flights.items())]


def undetermined_axes(plant: RatePlant) -> dict[str, str]:
    """Axes whose b the log does not determine (the model's reason, b not > 0, or fit R^2
    below R2_FLOOR)."""
    out = {}
    for j, a in enumerate(AXES):
        b = float(plant.b[j])
        fit = None if plant.r2 is None else float(plant.r2[j])
        if plant.reasons is not None and plant.reasons[j] is not None:
            out[a] = plant.reasons[j]
        elif not (np.isfinite(b) and b > 0):
            out[a] = f'effectiveness b = {b:.3g}'
        elif fit is not None and not fit >= R2_FLOOR:
            out[a] = f'fit R^2 {fit:.3f} < {R2_FLOOR}'
    return out


def bandwidth(plant: RatePlant, dt: float) -> Float1D:
    """omega_b [rad/s] per axis: 45 deg phase margin of a P rate loop, capped at 1 / (4 dt)."""
    out = np.empty(3)
    for j in range(3):
        lo, hi = 0.1, 1.0 / (4.0 * dt)
        tau, d = float(plant.tau[j]), float(plant.delay[j])
        if np.arctan(hi * tau) + hi * d <= np.pi / 4:
            out[j] = hi
            continue
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if np.arctan(mid * tau) + mid * d > np.pi / 4:
                hi = mid
            else:
                lo = mid
        out[j] = lo
    return out


@dataclass(frozen=True, slots=True)
class _Tuned:
    cp: Float2D
    gpid: Float1D
    rule: str


def tune(stack: str, plant: RatePlant, dt: float) -> _Tuned:
    """Gains of a model stack for this plant by its design document's rule (module docstring)."""
    wb = bandwidth(plant, dt)
    b = np.asarray(plant.b, dtype=np.float64)
    cp = np.zeros((3, N_CP))
    gpid = np.zeros(1)
    fmt = '/'.join(f'{w:.1f}' for w in wb)
    if stack == 'pid':
        kp = wb / b
        rate = RateGains(tuple(kp), tuple(kp * wb / 5.0), tuple(0.3 * kp * plant.tau),
                         a9=3.0, a10=plant.u_limit, i_max=(0.3 * plant.u_limit,) * 3)
        gpid = CascadeGains(VelocityGains(mass=1.0, f_max=1.0), rate).pack()
        rule = f'002 rate PID: k_p = omega_b / b, k_i = k_p omega_b / 5, k_d = 0.3 k_p tau; ' \
               f'omega_b = {fmt} rad/s'
    elif stack == 'mcc':
        for j in range(3):
            a_h, a_c = wb[j], wb[j] / 4.0
            cp[j, :5] = (wb[j] / 2.0, 2 * a_h, a_h * a_h, 2 * a_c, a_c / 2)
        rule = ('000 Table 1, 2nd-order MCC per rate: c = omega_b / 2, a_c = omega_b / 4, '
                f'a_h = omega_b; omega_b = {fmt} rad/s')
    elif stack in ('ladrc', 'mc-ladrc'):
        for j in range(3):
            wc = wb[j] / 4.0
            cp[j, :5] = (wc * wc / b[j], 2 * wc / b[j], abs(b[j]) * plant.u_limit, 5 * dt,
                         4 * wc)
        rule = ('001 / Gao: omega_c = omega_b / 4, omega_o = 4 omega_c, TD r = b u_limit; '
                f'omega_b = {fmt} rad/s')
        if stack == 'mc-ladrc':
            rule += f'; w0 = reconstructed disturbance low-passed at {KNOWN_HZ} Hz'
    elif stack == 'indi':
        cp[:, 0] = wb
        rule = f'003 INDI with identified b: K_w = omega_b = {fmt} rad/s, 30 Hz sync filter'
    else:
        msg = f'no tuning rule for {stack!r}'
        raise LogtoolError(msg)
    return _Tuned(cp, gpid, rule)


def in_air(log: FlightLog, t: Float1D) -> tuple[np.ndarray, str]:
    """In-air mask on t: FlightLog.phases where present, else the collective > 0.15."""
    phases = getattr(log, 'phases', None)
    if phases is not None:
        try:
            mask = np.asarray(phases.in_air_mask(t), dtype=bool)
        except LogtoolError:
            mask = None
        if mask is not None and mask.sum() > 10:
            return mask, 'in-air phases of the log'
    if log.has('thrust_setpoint'):
        from logtool.model.timebase import resample

        thr = resample(log.channel('thrust_setpoint'), t, method='previous').to_numpy()
        mask = np.nan_to_num(np.linalg.norm(thr, axis=1)) > 0.15
        if mask.sum() > 10:
            return mask, 'collective thrust setpoint > 0.15'
    return np.ones(len(t), bool), 'whole log (no in-air phases or thrust logged)'


def _axis_metrics(err: Float2D, u: Float2D, u_app: Float2D, sat: np.ndarray, active: np.ndarray,
                  dt: float, omega: Float2D | None = None,
                  logged: Float2D | None = None) -> dict[str, dict[str, float | None]]:
    m = active
    out = {}
    for j, a in enumerate(AXES):
        row: dict[str, float | None] = {
            'rms_error': none_if_nan(float(np.sqrt(np.mean(err[m, j] ** 2)))),
            'max_error': none_if_nan(float(np.max(np.abs(err[m, j])))),
            'effort_rms': none_if_nan(float(np.sqrt(np.mean(u_app[m, j] ** 2)))),
            'saturation_s': float(np.sum(sat[m, j]) * dt)}
        if omega is not None and logged is not None:
            row['rate_r2'] = none_if_nan(r2(logged[m, j], omega[m, j]))
        out[a] = row
    return out


def model_plant(log: FlightLog, inertia: Float1D | None = None, *,
                fitted: bool = False) -> RatePlant:
    """The log's rate-loop plant: its tuning rate model (computed once per log); `fitted`
    keeps the fitted b of axes the model does not identify (RatePlant.from_rate_model).

    Raises:
        LogtoolError: The log lacks the gyro or any torque command.
    """
    from logtool.tuning.data import TuningDataError
    from logtool.tuning.plan import tuning_model

    try:
        return RatePlant.from_rate_model(tuning_model(log), inertia=inertia, fitted=fitted)
    except TuningDataError as err:
        raise LogtoolError(f'rate loop not identifiable: {err}') from None


def _autopilot(log: FlightLog, inputs: ReplayInputs) -> tuple[str | None, Any, str]:
    ap = inputs.autopilot
    params = inputs.parameters
    try:
        if ap == 'px4' or 'MC_ROLLRATE_P' in params:
            return 'px4', Px4RateParams.from_parameters(params), 'log gains (MC_*RATE_*)'
        if ap == 'ardupilot' or 'ATC_RAT_RLL_P' in params:
            return 'ardupilot', ArdupilotRateParams.from_parameters(params), \
                'log gains (ATC_RAT_*)'
    except ValueError as err:
        return None, None, str(err)
    return None, None, f'no rate-controller gains for autopilot {ap or "unknown"} in the log'


def fly(stack: str, inputs: ReplayInputs, plant: RatePlant, dist: Float2D, known: Float2D,
        params: Any = None, *, mixer: bool = True) -> tuple[Float2D, Float2D, Float2D, str]:
    """Fly one stack; returns omega, u command, u applied (n, 3) and the gains rule."""
    t, dt = inputs.t, float(inputs.t[1] - inputs.t[0])
    fs = 1.0 / dt
    sp = np.ascontiguousarray(inputs['rate_setpoint'])
    ang = np.concatenate([np.zeros((1, 3)), np.cumsum(sp[:-1] * dt, axis=0)])
    thrust = (np.linalg.norm(inputs['thrust_setpoint'], axis=1) if inputs.has('thrust_setpoint')
              else np.full(len(t), 0.5))
    g4, lim4, fap, gap, imax = np.zeros((4, 3)), np.zeros(3), np.zeros((3, 3)), \
        np.zeros((4, 3)), np.zeros(3)
    dfilt, yaw_fc, i_factor, rate_first = np.empty(0), 0.0, True, False
    if stack == 'px4':
        g4, lim4 = params.gains, params.int_limit
        fc = params.dgyro_cutoff_hz
        dfilt = butter2(fc, fs) if 0 < fc < 0.5 * fs else np.empty(0)
        yaw_fc, i_factor = params.yaw_torque_cutoff_hz, params.generation != 'legacy'
        rate_first = params.generation != 'v1.12+'
        tuned = _Tuned(np.zeros((3, N_CP)), np.zeros(1), 'log gains')
    elif stack == 'ardupilot':
        gap, fap, imax = params.gains, params.filters, params.imax
        tuned = _Tuned(np.zeros((3, N_CP)), np.zeros(1), 'log gains')
    else:
        tuned = tune(stack, plant, dt)
    sfilt = butter2(min(30.0, 0.4 * fs), fs)
    dk = np.round(np.asarray(plant.delay, np.float64) / dt)    # whole ticks (H's fidelity)
    gpid = tuned.gpid if len(tuned.gpid) > 1 else np.zeros(64)
    n = len(t)
    z3 = np.zeros((n, 3))
    out = fly_rate_loop(KINDS[stack], dt, PHYSICS_DIV, sp, np.ascontiguousarray(ang),
                        np.ascontiguousarray(dist), np.ascontiguousarray(known), thrust,
                        np.array(inputs['gyro'][0]), np.asarray(plant.b, np.float64),
                        np.asarray(plant.tau, np.float64), dk, float(plant.u_limit), mixer,
                        QUAD_X_MATRIX, np.array([1.0, MIX_SCALE, MIX_SCALE, MIX_SCALE]),
                        np.ascontiguousarray(g4), np.asarray(lim4, np.float64), i_factor,
                        float(yaw_fc), dfilt, rate_first, np.ascontiguousarray(gap),
                        np.ascontiguousarray(fap), np.asarray(imax, np.float64), gpid,
                        tuned.cp, sfilt, np.zeros(n, np.bool_), z3, z3, z3, np.zeros(3),
                        None if plant.lead is None else np.asarray(plant.lead, np.float64))
    return out[:, 0:3], out[:, 3:6], out[:, 6:9], tuned.rule


def what_if(log: FlightLog, stacks: Sequence[str] | None = None, *,
            plant: RatePlant | None = None, ctrl_rate_hz: float = 250.0,
            max_duration: float | None = None, inertia: Float1D | None = None) -> WhatIf:
    """Fly the autopilot's own controller and every model stack on the log's identified plant.

    inertia (J_x, J_y, J_z) [kg m^2], when known, puts the unexplained torque in N m.

    Raises:
        ReplayInputError: The log lacks rate_setpoint, gyro or torque_setpoint.
        LogtoolError: The rate loop is not identifiable (no in-air samples, b not > 0).
    """
    needs = ['gyro', 'rate_setpoint', 'torque_setpoint']
    if log.has('thrust_setpoint'):
        needs.append('thrust_setpoint')
    inputs = ReplayInputs.uniform(log, needs, ctrl_rate_hz, max_duration)
    t, dt = inputs.t, float(inputs.t[1] - inputs.t[0])
    active, act_src = in_air(log, t)
    notes = [f'metrics over {act_src} ({active.sum() * dt:.1f} s)']
    if plant is None:
        plant = model_plant(log, inertia)
    bad = undetermined_axes(plant)
    if len(bad) == 3:
        msg = f'rate loop not identifiable on any axis: {"; ".join(bad.values())}'
        raise LogtoolError(msg)
    if bad:
        notes.append('not determinable on ' + '; '.join(f'{a} ({why})' for a, why in bad.items())
                     + ': that axis is flown with a nominal b and its metrics are null')
        b = np.array(plant.b, dtype=np.float64)
        good = [j for j, a in enumerate(AXES) if a not in bad]
        for j, a in enumerate(AXES):
            if a in bad:
                b[j] = float(np.mean(b[good]))
        plant = replace(plant, b=b)
    notes.append(f'plant: {plant.source}')
    gyro, cmd = inputs['gyro'], inputs['torque_setpoint']
    rebuilt = _rebuilt(log, t)
    if rebuilt is not None:
        gyro, cmd, why = rebuilt
        notes.append(why)
    dist = unexplained_torque(t, gyro, cmd, plant, active=active)
    known = _lowpass(dist.command, KNOWN_HZ, 1.0 / dt)
    sp = inputs['rate_setpoint']
    u_lim = plant.u_limit
    as_flown = _axis_metrics(sp - gyro, cmd, cmd, np.abs(cmd) >= 0.999 * u_lim, active, dt)
    use_mix = _is_quad(log) and not bad
    if not use_mix:
        notes.append('commands clipped per axis, no mixer priorities (' +
                     ('an axis is not determinable)' if bad else 'not a 4-motor layout)'))
    flights: dict[str, Flight] = {}
    ap_name, ap_params, ap_why = _autopilot(log, inputs)
    order = list(stacks) if stacks is not None else [*(['autopilot'] if ap_name else []),
                                                      *MODEL_STACKS]
    if ap_name is None:
        notes.append(f'autopilot controller not flown: {ap_why}')
    for stack in order:
        name = ap_name if stack == 'autopilot' else stack
        if name is None:
            continue            # no autopilot gains: said in the notes above
        if name in ('px4', 'ardupilot'):
            if ap_name != name:
                notes.append(f'{name} not flown: {ap_why}')
                continue
            params = ap_params
        else:
            params = None
        omega, u, u_app, rule = fly(name, inputs, plant, dist.accel, known, params,
                                    mixer=use_mix)
        sat = np.abs(u_app - u) > 1e-9
        metrics = _axis_metrics(sp - omega, u, u_app, sat, active, dt, omega, gyro)
        for a in bad:
            metrics[a] = dict.fromkeys(metrics[a])
        for j, a in enumerate(AXES):
            peak = np.abs(omega[active, j])
            if a not in bad and (not np.all(np.isfinite(peak)) or peak.max(initial=0.0)
                                 > DIVERGED_RAD_S):
                metrics[a] = dict.fromkeys(metrics[a])
                notes.append(f'{name} on the model diverged on {a} (rate past '
                             f'{DIVERGED_RAD_S:g} rad/s): its metrics are null')
        flights[name] = Flight(name, rule, omega, u, u_app, metrics)
    return WhatIf(t, sp, gyro, cmd, active, plant, dist, as_flown, flights, tuple(notes))


def _rebuilt(log: FlightLog, t: Float1D) -> tuple[Float2D, Float2D, str] | None:
    """The tuning data's rates and command on t where they were rebuilt instead of the logged
    ones (logtool.tuning.data.rebuilt; else None): the observers, the metrics and the model's
    validation then read the same signals."""
    from logtool.tuning.alias import on_times
    from logtool.tuning.data import TuningDataError, rebuilt
    from logtool.tuning.plan import tuning_model

    try:
        data = tuning_model(log).data
    except TuningDataError:
        return None
    how = None if data is None else rebuilt(data)
    if how is None:
        return None
    return on_times(t, data.t, data.gyro), on_times(t, data.t, data.command), how


def with_inertia(w: WhatIf, inertia: Float1D | None) -> WhatIf:
    """The same flights with the airframe's inertia (J_x, J_y, J_z) [kg m^2]: the plant's
    inertia and the unexplained torque in N m. Nothing flown depends on it, so the flights can
    be computed before the inertia is identified."""
    if inertia is None:
        return w
    J = np.asarray(inertia, dtype=np.float64)
    return replace(w, plant=replace(w.plant, inertia=J),
                   disturbance=replace(w.disturbance, torque=w.disturbance.accel * J))


def _lowpass(x: Float2D, fc: float, fs: float) -> Float2D:
    from logtool.dsp import butter, filtfilt

    if len(x) < 30 or fc >= 0.45 * fs:
        return np.array(x)
    bb, aa = butter(2, fc / (0.5 * fs))
    return filtfilt(bb, aa, x, axis=0)


def _is_quad(log: FlightLog) -> bool:
    return bool(log.has('motor') and len(log.channel('motor').columns) == 4)
