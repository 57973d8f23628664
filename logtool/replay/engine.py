"""Open-loop replay: drive a controller/observer stack with a log's setpoints and measurements.

Stacks (the CLI's --controller): 'px4' and 'ardupilot' (the autopilot's own rate controller with
the log's parameters; fidelity against the logged torque setpoint), and the design documents'
'mcc' (000), 'ladrc' and 'mc-ladrc' (001), 'indi' (003's law with the identified effectiveness)
and 'pid' (002 rate PID) in logtool.replay.model_stacks. Gains come from a mapping (a --gains
TOML): autopilot stacks take parameter overrides (e.g. {'MC_ROLLRATE_P': 0.2}) and
'integrator' = 'logged' | 'replay'; the others take the keys documented in each replay_*.
Every result carries the stack's own tracking (a what-if flight on the identified rate-loop
plant, logtool.replay.whatif) and the logged one ('as_flown').
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Final

import numpy as np

from logtool.control.ardupilot_rate import ArdupilotRateController, ArdupilotRateParams
from logtool.control.px4_rate import (
    CONTROL_STATE_LPF_HZ,
    Px4RateController,
    Px4RateParams,
    param_float,
)
from logtool.errors import LogtoolError
from logtool.model.flightlog import FlightLog
from logtool.model.timebase import sample_rate
from logtool.replay.inputs import (
    ReplayInputError,
    ReplayInputs,
    from_topic,
    topic_at_samples,
    topic_on,
)
from logtool.replay.model_stacks import replay_indi, replay_ladrc, replay_mcc, replay_pid
from logtool.replay.result import AxisReplay, ReplayResult
from logtool.replay.whatif import in_air

RPY: Final = ('roll', 'pitch', 'yaw')
XYZ: Final = ('x', 'y', 'z')
Gains = Mapping[str, Any]


class ReplayConfigError(LogtoolError, ValueError):
    """The requested stack or its gains are not usable."""


def _rate_axes(inputs: ReplayInputs, output: str, logged: np.ndarray | None,
               err: np.ndarray | None = None) -> dict[str, AxisReplay]:
    if err is None:
        err = inputs['rate_setpoint'] - inputs['gyro']
    return {ax: AxisReplay(err[:, j], f'{output}_{XYZ[j]}',
                           None if logged is None else logged[:, j])
            for j, ax in enumerate(RPY)}


def _px4_logged(log: FlightLog, t: np.ndarray) -> tuple[np.ndarray | None, str]:
    """The logged controller output on t, and its topic. Logged below 0.75x the replay clock
    it is placed on its own input samples only (NaN elsewhere; `topic_at_samples`), as the
    metrics skip NaN; at the clock rate it is interpolated (each sample has its output)."""
    for topic, fields in (('vehicle_torque_setpoint', [f'xyz[{i}]' for i in range(3)]),
                          ('actuator_controls_0', [f'control[{i}]' for i in range(3)])):
        if topic not in log.topics:
            continue
        rate = sample_rate(log.topics.times(topic))
        clock = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 0.0
        if np.isfinite(rate) and rate < 0.75 * clock:
            out = topic_at_samples(log, topic, fields, t, time_field='timestamp_sample')
        else:
            out = topic_on(log, topic, fields, t, time_field='timestamp_sample')
        if out is not None:
            return out, topic
    return None, 'actuator_controls_0'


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
        # v1.11-1.13 published the D term's input as its own topic
        wdot = topic_on(log, 'vehicle_angular_acceleration', [f'xyz[{i}]' for i in range(3)],
                        t, time_field='timestamp_sample')
        if wdot is not None:
            notes.append('rate derivative from vehicle_angular_acceleration')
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
    if params.generation == 'legacy' and from_topic(log, 'gyro', 'rate_ctrl_status'):
        notes.append('rates from rate_ctrl_status: the ones the rate loop ran on, as it '
                     'logged them (no filter applied)')
    elif params.generation == 'legacy' and 'control_state' in log.topics:
        lpf = CONTROL_STATE_LPF_HZ
        notes.append('legacy control_state rates: gyro low-passed at 30/30/20 Hz as ekf2 did')
    elif params.generation == 'legacy' and 'IMU_GYRO_CUTOFF' in inputs.parameters:
        # v1.8-1.9 drivers publish sensor_gyro x/y/z low-passed at IMU_GYRO_CUTOFF (what the
        # rate loop read) but integrate the unfiltered samples into the delta angles that
        # sensor_combined logs
        fc = float(inputs.parameters['IMU_GYRO_CUTOFF'])
        if fc > 0:
            lpf = (fc, fc, fc)
            notes.append(f'sensor_combined gyro (unfiltered integrals) low-passed at '
                         f'IMU_GYRO_CUTOFF {fc:g} Hz as the driver filtered sensor_gyro '
                         '(skipped where that is above the log Nyquist)')
    ctl = Px4RateController(params)
    kw = {'wdot': wdot, 'freeze': freeze, 'logged_integrator': integ, 'thrust': thrust,
          'rate_lpf_hz': lpf}
    fc = float(inputs.parameters.get('IMU_GYRO_CUTOFF', 0.0) or 0.0)
    loop_hz = _legacy_loop_hz(log)
    if (params.generation == 'legacy' and lpf is not None and wdot is None and fc > 0
            and loop_hz is not None and 1.0 / inputs.dt < 2.0 * fc):
        from logtool.replay.px4_fidelity import aliased_gain_px4, decimated_legacy

        gain = aliased_gain_px4(params, loop_hz, fc, 0.5 / inputs.dt)
        out = decimated_legacy(ctl, inputs['gyro'], inputs['rate_setpoint'], t, gain, **kw)
        notes.append(f'gyro logged at {1.0 / inputs.dt:.1f} Hz, below twice IMU_GYRO_CUTOFF '
                     f'{fc:g} Hz, for a ~{loop_hz:.0f} Hz loop: the rate error above 0.5 Hz is '
                     "taken as aliased vibration with the loop's in-phase P+D gain "
                     + ', '.join(f'{a} {gain[j]:.3f}' for j, a in enumerate(RPY))
                     + ' (IMU_GYRO_CUTOFF and MC_DTERM_CUTOFF at the loop rate, vibration white '
                     'at the IMU; logtool.replay.px4_fidelity.decimated_legacy)')
    else:
        out = ctl.run(inputs['gyro'], inputs['rate_setpoint'], t, **kw)
    logged, source = _px4_logged(log, t)
    if logged is None:
        notes.append('no torque setpoint / actuator_controls_0 logged: no fidelity')
    else:
        n_own = int(np.isfinite(logged[:, 0]).sum())
        notes.append(f'fidelity against {source}' + (
            f' at its own {n_own} input samples (logged below the replay clock)'
            if n_own < len(t) else ''))
    notes.append(f'PX4 generation {params.generation}')
    outputs = {f'torque_{a}': out['torque'][:, j] for j, a in enumerate(XYZ)}
    states = {f'{term}_{a}': out[term][:, j] for term in ('p', 'i', 'd') for j, a in enumerate(XYZ)}
    active, source = in_air(log, t)
    if not source.startswith('in-air phases'):
        armed = armed_mask(log, t)
        active, source = (active, source) if armed is None else (armed, 'armed samples')
    notes.append(f'metrics over {source} ({int(active.sum())} samples)')
    extra = {}
    if params.generation == 'legacy' and logged is not None:
        from logtool.replay.px4_fidelity import raw_gyro_ceiling

        ceiling = raw_gyro_ceiling(log, params, logged, active, t)
        if ceiling is not None:
            extra['fidelity_ceiling'] = ceiling
            notes.append(
                f"before v1.10 the rate loop ran on every raw sensor_gyro sample "
                f"(~{ceiling['loop_hz']:g} Hz here); sensor_combined logs averages of "
                f"{ceiling['raw_samples_per_logged']:g} of them, so the D term of the raw-sample "
                'noise is not in the log: it caps R^2 at ' + ', '.join(
                    f"{a} {v['r2_ceiling']}" for a, v in ceiling['axes'].items()
                    if v['r2_ceiling'] is not None)
                + ' (D of the raw noise ' + ', '.join(
                    f"{a} {v['d_noise']:.4f}" for a, v in ceiling['axes'].items()
                    if v['r2_ceiling'] is not None)
                + ' vs logged output sd ' + ', '.join(
                    f"{a} {v['logged_std']:.4f}" for a, v in ceiling['axes'].items()
                    if v['r2_ceiling'] is not None) + '; logtool.replay.px4_fidelity)')
    return ReplayResult(t, outputs, states, _rate_axes(inputs, 'torque', logged), 'px4',
                        notes=tuple(notes), active=active, extra=extra)


def _legacy_loop_hz(log: FlightLog) -> float | None:
    """The legacy rate loop's rate [Hz]: one raw sensor_gyro interval (the 2nd percentile of
    sensor_combined.gyro_integral_dt), None where not logged."""
    if 'sensor_combined' not in log.topics:
        return None
    frame = log.topics['sensor_combined']
    if 'gyro_integral_dt' not in frame.columns:
        return None
    idt = frame['gyro_integral_dt'].to_numpy(dtype=np.float64)
    idt = idt[idt > 0]
    return 1e6 / float(np.percentile(idt, 2)) if len(idt) > 10 else None


def replay_ardupilot(log: FlightLog, gains: Gains | None = None) -> ReplayResult:
    """Replay ArduPilot's AC_PID rate loop (ATC_RAT_*) against RATE.ROut/POut/YOut.

    Uses the canonical rate_setpoint (RATE.*Des), gyro and torque_setpoint channels; the I term
    comes from PIDR/PIDP/PIDY.I when logged and gains['integrator'] != 'replay'. Otherwise the
    integrator is replayed with the mixer's limit flags (ardupilot_mixer); on axes logged far
    below the loop rate the aliased error gets the loop's in-phase gain and the integrator
    accumulates the attitude increments (ardupilot_fidelity), and extra['fidelity_estimated']
    carries the R^2 with the unlogged integrator estimated from the output.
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
    # AC_PID features the replay leaves out; each is off at 0 (all shared logs)
    unmodelled = [f'ATC_RAT_{ax}_{k}' for ax in ('RLL', 'PIT', 'YAW')
                  for k in ('SMAX', 'PDMX', 'D_FF', 'NTF', 'NEF')
                  if param_float({**inputs.parameters, **g}, f'ATC_RAT_{ax}_{k}', 0.0) != 0]
    if unmodelled:
        notes.append('not modelled (set in this log): ' + ', '.join(unmodelled)
                     + ' (slew limiter, P+D limit, target-derivative FF, notch filters)')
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
    # Copter zeroes the rate I terms on the ground (spool-down): the in-air phases mark it,
    # else a throttle output below 0.05
    active, source = in_air(log, t)
    notes.append(f'metrics over {source}')
    if source.startswith('in-air phases'):
        reset = ~active
    else:
        reset = (np.abs(inputs['thrust_setpoint'][:, 2]) < 0.05
                 if inputs.has('thrust_setpoint') else np.zeros(len(t), bool))
    limit = None
    if integ is None and inputs.has('torque_setpoint') and inputs.has('thrust_setpoint'):
        limit = _ardupilot_limits(log, inputs, active)
        if limit is None:
            notes.append('mixer limit flags not modelled for this frame (quad frames only): '
                         'the replayed integrator is never frozen')
        else:
            notes.append('mixer limit flags recomputed from RATE outputs and throttle '
                         '(logtool.control.ardupilot_mixer): limited in the air on roll/pitch/'
                         'yaw ' + '/'.join(str(int(limit[active, j].sum())) for j in range(3))
                         + f' of {int(active.sum())} samples')
    ctl = ArdupilotRateController(params)
    rate_hz = 1.0 / inputs.dt
    # logged far below the loop rate with the D term on the unfiltered error (4.x defaults):
    # the aliased vibration in the samples meets the loop's D filter, not a recursion at 10 Hz
    decimated = (integ is None and not all(p is not None for p in own)
                 and bool(params.decimated_axes(rate_hz).any()))
    if decimated:
        from logtool.replay.ardupilot_fidelity import attitude_error_integral

        ei = attitude_error_integral(log, t, target, rate)
        out = ctl.run_decimated(rate, target, t, reset=reset, limit=limit, error_integral=ei)
        gain = out['hf_gain'][0]
        notes.append('integrator on the aliased axes accumulated from the attitude increments '
                     '(KI x integral of target - rate, the rate integral being the logged '
                     "attitude's change, which the estimator integrated at the full gyro rate)"
                     if ei is not None else
                     'no attitude logged: integrator on the aliased axes from the sampled error')
        names = [a for j, a in enumerate(RPY) if gain[j] > 0]
        notes.append(f'logged at {rate_hz:.1f} Hz for a {params.loop_hz:.0f} Hz loop: on '
                     f'{"/".join(names)} the error above 0.5 Hz is taken as aliased vibration '
                     'with the loop\'s in-phase P+D gain ' + ', '.join(
                         f'{a} {gain[j]:.3f}' for j, a in enumerate(RPY) if gain[j] > 0)
                     + ' (vibration white at the IMU through INS_GYRO_FILTER '
                     f'{params.gyro_lpf_hz:g} Hz, FLTD at the loop rate); I and D on the '
                     'resolved error (ArdupilotRateController.run_decimated)')
    else:
        out = ctl.run(rate, target, t, logged_integrator=integ, reset=reset, limit=limit)
    logged = inputs['torque_setpoint'] if inputs.has('torque_setpoint') else None
    outputs = {f'torque_{a}': out['output'][:, j] for j, a in enumerate(XYZ)}
    states = {f'{term}_{a}': out[term][:, j] for term in ('p', 'i', 'd', 'ff')
              for j, a in enumerate(XYZ)}
    extra = {}
    if integ is None and logged is not None and active.sum() > 30:
        from logtool.replay.ardupilot_fidelity import estimate_slow_states, integrator_drift

        pred, block = estimate_slow_states(params, out, logged, target - rate, active, rate_hz)
        states.update({f'estimated_{a}': pred[:, j] for j, a in enumerate(XYZ)})
        extra['fidelity_estimated'] = block
        drift = integrator_drift(params, target - rate, active, rate_hz)
        why = ('the integrator is not logged (no PIDR/PIDP/PIDY)' if mode == 'logged'
               else "the integrator is replayed (gains integrator = 'replay')")
        notes.append(why + ': fidelity_r2 is the pure replay; integrated from the sampled '
                     'error, the aliased vibration would drift it as a random walk of sd '
                     + ', '.join(f'{a} {v}' for a, v in drift.items())
                     + ' over the in-air time; with the integrator'
                     + (' and the aliased-D gain' if decimated else '')
                     + ' estimated from the logged output (fidelity_estimated, one-step-ahead '
                     'Kalman prediction) R^2 is ' + ', '.join(
                         f'{a} {v["r2"]}' for a, v in block['axes'].items()))
    return ReplayResult(t, outputs, states, _rate_axes(inputs, 'torque', logged, target - rate),
                        'ardupilot', notes=tuple(notes), active=active, extra=extra)


def _ardupilot_limits(log: FlightLog, inputs: ReplayInputs,
                      active: np.ndarray) -> np.ndarray | None:
    """The mixer's limit.roll/pitch/yaw flags on the replay's samples (ardupilot_mixer)."""
    from logtool.control.ardupilot_mixer import limits_from_log

    t = inputs.t
    hover = topic_on(log, 'CTUN', ['ThH'], t, method='previous')
    motb = topic_on(log, 'MOTB', ['LiftMax', 'ThLimit'], t, method='previous')
    n_motors = log.channel('motor').shape[1] if log.has('motor') else None
    return limits_from_log(inputs.parameters, inputs['torque_setpoint'],
                           -inputs['thrust_setpoint'][:, 2], active,
                           None if hover is None else hover[:, 0],
                           None if motb is None else motb[:, 0],
                           None if motb is None else motb[:, 1], n_motors)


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
        result = stack(log, gains)
    except (ReplayInputError, ReplayConfigError):
        raise
    except (ValueError, KeyError, TypeError) as err:
        msg = f'{controller}: unusable gains or inputs: {err}'
        raise ReplayConfigError(msg) from err
    return with_own_tracking(result, log, controller)


def with_own_tracking(result: ReplayResult, log: FlightLog, controller: str) -> ReplayResult:
    """Attach the stack's own tracking (what-if flight on the identified plant) and the logged
    tracking ('as_flown'); where the flight cannot run, rms/max_error are None with the reason.
    """
    from dataclasses import replace

    from logtool.replay.whatif_results import blocks, own_flight

    try:
        w, f = own_flight(log, controller)
    except LogtoolError as err:
        none = {a: {'rms_error': None, 'max_error': None} for a in result.axes}
        return replace(result, tracking=none,
                       notes=(*result.notes, f'own tracking not determinable: {err}'))
    return replace(result, tracking=f.metrics, as_flown=w.as_flown,
                   extra={**result.extra, **blocks(w, f)},
                   notes=(*result.notes, 'rms_error/max_error: this stack flown closed loop on '
                          'the rate-loop plant identified from the log [rad/s]; as_flown: the '
                          'logged tracking [rad/s]'))
