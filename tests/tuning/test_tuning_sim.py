"""Simulated flights of random airframes: the rate-loop model against the simulator's truth, and
proposed gains flown in the simulator from a badly tuned start."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from logtool.control.mixer import tau_sigma_gains
from logtool.control.pid import O_EULER_SP
from logtool.errors import LogImportWarning
from logtool.io import open_log
from logtool.sim.flight import SimConfig, default_gains, simulate
from logtool.sim.output import save_flight
from logtool.sim.random_frames import random_airframe
from logtool.sim.realism import Realism
from logtool.sim.rotors import hover_speed
from logtool.tuning.plant import rate_model
from logtool.tuning.recommend import recommend
from logtool.tuning.validate import validate_closed_loop

AX = ('ROLL', 'PITCH', 'YAW')
AP = ('RLL', 'PIT', 'YAW')


def true_b(frame) -> np.ndarray:
    """Angular acceleration per unit Sigma_2..4 at hover [rad/s^2]: d tau / d sigma through the
    quad-X mixer (sigma_i = Sigma_1 + M_ki Sigma_k), speed affine in throttle."""
    g = 2.0 * frame.c_T * hover_speed(frame) * frame.C_r
    return np.array([g * sum(abs(r.y) for r in frame.rotors) / frame.J_xx,
                     g * sum(abs(r.x) for r in frame.rotors) / frame.J_yy,
                     8.0 * frame.c_M * hover_speed(frame) * frame.C_r / frame.J_zz])


def true_lead(frame) -> float:
    """Yaw rate per unit Sigma_4 from the rotors' reaction torque J_r dw_i/dt [rad/s]: each
    rotor's speed moves by C_r Sigma_4 with its spin sign, so 4 J_r C_r / J_zz (quad X)."""
    return 4.0 * frame.J_r * frame.C_r / frame.J_zz


def _open(path):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        return open_log(path)


@pytest.mark.parametrize(('seed', 'suffix'), [(1, '.ulg'), (2, '.bin'), (3, '.ulg'), (4, '.bin'),
                                           (6, '.ulg'), (6, '.bin')])
def test_b_and_delay_match_the_simulator(seed: int, suffix: str, tmp_path) -> None:
    """b within 10 % and delay within 5 ms of truth on roll, pitch and yaw, PX4 (.ulg, flown by
    PX4's rate law) and ArduPilot (.bin, the 002 cascade's rate PID: D on the error, as AC_PID)
    logs; the lag within 30 % of T_m. Truth: the airframe's hover effectiveness (`true_b`), not
    a fit (J_r = 0: no reaction lead, none fitted). Measured roll/pitch b -0.3..+0.5 %, delay
    -0.6..+0.6 ms; yaw b -0.9..-6.7 %, delay +0.4..+2.5 ms (the yaw fits pick the rate domain
    where gyro noise dominates; the low yaw b is the rotor speed: b ~ w, lower during the yaw
    excitation than at hover)."""
    frame = random_airframe(seed, rotor_inertia=False)
    delay = float(np.random.default_rng(seed).uniform(0.0, 0.01))
    cfg = SimConfig(manoeuvre='identification', duration=40.0, seed=seed,
                    realism=Realism(motor_delay_s=delay))
    gains = default_gains(frame)   # the 002 law: D on the error, like ArduPilot's AC_PID
    if suffix == '.ulg':           # a PX4 log is flown by PX4's law
        gains = dataclasses.replace(gains, rate=dataclasses.replace(gains.rate, law='px4'))
    path, _ = save_flight(simulate(frame, cfg, gains=gains), tmp_path / f'flight{suffix}')
    model = rate_model(_open(path))
    # the controller's output is held over its tick: on average half a tick of dead time
    d_true = delay + 0.5 / cfg.ctrl_rate_hz
    for j, axis in enumerate(('roll', 'pitch', 'yaw')):
        a = model.axes[axis]
        assert a.identifiable, (axis, a.reason)
        assert a.b == pytest.approx(true_b(frame)[j], rel=0.10), axis
        assert a.delay_s == pytest.approx(d_true, abs=0.005), axis
        assert a.tau_s == pytest.approx(frame.T_m, rel=0.3), axis


@pytest.mark.parametrize(('seed', 'suffix'), [(1, '.ulg'), (1, '.bin'), (2, '.ulg'), (2, '.bin'),
                                           (3, '.ulg'), (3, '.bin')])
def test_yaw_with_rotor_inertia(seed: int, suffix: str, tmp_path) -> None:
    """Rotors with inertia (the reaction torque J_r dw/dt dominates the yaw above 0.6-1.5 Hz on
    these airframes, 2 c_M w_h / J_r): yaw b within 10 %, delay within 5 ms, the reaction lead
    within 15 % of 4 J_r C_r / J_zz. Without the lead term the same fits gave b +24..+153 %
    at tau 0. Measured b -8.3..-0.1 %, lead -2.5..+2.0 %, delay +0.0..+1.2 ms."""
    frame = random_airframe(seed)
    delay = float(np.random.default_rng(seed).uniform(0.0, 0.01))
    cfg = SimConfig(manoeuvre='identification', duration=40.0, seed=seed,
                    realism=Realism(motor_delay_s=delay))
    path, _ = save_flight(simulate(frame, cfg), tmp_path / f'flight{suffix}')
    yaw = rate_model(_open(path)).axes['yaw']
    assert yaw.identifiable, yaw.reason
    assert yaw.b == pytest.approx(true_b(frame)[2], rel=0.10)
    assert yaw.delay_s == pytest.approx(delay + 0.5 / cfg.ctrl_rate_hz, abs=0.005)
    assert yaw.lead is not None and yaw.lead == pytest.approx(true_lead(frame), rel=0.15)


def _px4_params(gains, frame) -> dict[str, float]:
    """The 002 cascade's rate/attitude gains in PX4's names (normalised torque = Sigma)."""
    mix = tau_sigma_gains(frame.c_T, frame.c_M, frame.C_r, frame.arm_length)
    s = (mix.tx2s, mix.ty2s, mix.tz2s)
    p: dict[str, float] = {'IMU_GYRO_RATEMAX': 250, 'IMU_DGYRO_CUTOFF': gains.rate.d_cutoff_hz,
                           'IMU_GYRO_CUTOFF': 0.0}
    for j, a in enumerate(AX):
        p |= {f'MC_{a}RATE_P': gains.rate.kp[j] * s[j], f'MC_{a}RATE_I': gains.rate.ki[j] * s[j],
              f'MC_{a}RATE_D': gains.rate.kd[j] * s[j], f'MC_{a}RATE_K': 1.0,
              f'MC_{a}RATE_FF': 0.0, f'MC_{a}_P': gains.attitude.k[j]}
    for j, name in enumerate(('MC_RR_INT_LIM', 'MC_PR_INT_LIM', 'MC_YR_INT_LIM')):
        p[name] = gains.rate.i_max[j] * s[j]
    return p


def _ardupilot_params(gains, frame) -> dict[str, float]:
    """The same gains in ArduPilot's names (AC_PID: D on the error, FLTD its filter)."""
    mix = tau_sigma_gains(frame.c_T, frame.c_M, frame.C_r, frame.arm_length)
    s = (mix.tx2s, mix.ty2s, mix.tz2s)
    p: dict[str, float] = {'SCHED_LOOP_RATE': 250.0, 'INS_GYRO_FILTER': 0.0}
    for j, a in enumerate(AP):
        p |= {f'ATC_RAT_{a}_P': gains.rate.kp[j] * s[j], f'ATC_RAT_{a}_I': gains.rate.ki[j] * s[j],
              f'ATC_RAT_{a}_D': gains.rate.kd[j] * s[j], f'ATC_RAT_{a}_FF': 0.0,
              f'ATC_RAT_{a}_FLTD': gains.rate.d_cutoff_hz, f'ATC_RAT_{a}_FLTE': 0.0,
              f'ATC_RAT_{a}_FLTT': 0.0, f'ATC_RAT_{a}_IMAX': gains.rate.i_max[j] * s[j],
              f'ATC_ANG_{a}_P': gains.attitude.k[j]}
    return p


def _to_px4(p: dict[str, float]) -> dict[str, float]:
    """ArduPilot names back to the PX4 names `_from_px4` reads."""
    out = dict(p)
    for a, b in zip(AP, AX, strict=True):
        for term in ('P', 'I', 'D'):
            if f'ATC_RAT_{a}_{term}' in p:
                out[f'MC_{b}RATE_{term}'] = p[f'ATC_RAT_{a}_{term}']
        if f'ATC_ANG_{a}_P' in p:
            out[f'MC_{b}_P'] = p[f'ATC_ANG_{a}_P']
    return out


def _from_px4(gains, frame, p):
    mix = tau_sigma_gains(frame.c_T, frame.c_M, frame.C_r, frame.arm_length)
    s = (mix.tx2s, mix.ty2s, mix.tz2s)
    rate = dataclasses.replace(
        gains.rate, kp=tuple(p[f'MC_{a}RATE_P'] / s[j] for j, a in enumerate(AX)),
        ki=tuple(p[f'MC_{a}RATE_I'] / s[j] for j, a in enumerate(AX)),
        kd=tuple(p[f'MC_{a}RATE_D'] / s[j] for j, a in enumerate(AX)))
    att = dataclasses.replace(gains.attitude, k=tuple(p[f'MC_{a}_P'] for a in AX))
    return dataclasses.replace(gains, rate=rate, attitude=att)


def _attitude_rms(res) -> np.ndarray:
    q = res.measured[:, 6:10]
    eul = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_euler('ZYX')[:, ::-1]
    err = res.ctrl[:, O_EULER_SP:O_EULER_SP + 3] - eul
    err[:, 2] = (err[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return np.sqrt(np.mean(err**2, axis=0))


@pytest.mark.parametrize(('factor', 'suffix', 'inertia'),
                         [(0.5, '.ulg', False), (2.0, '.ulg', False), (0.5, '.bin', False),
                          (2.0, '.bin', False), (0.5, '.ulg', True), (2.0, '.bin', True)])
def test_proposed_gains_improve_a_bad_start(factor: float, suffix: str, inertia: bool,
                                            tmp_path) -> None:
    """Half / double the good rate gains: the proposal flown again tracks the attitude setpoint
    at least as well (RMS within 2 % or better on every axis) and stays stable; also with rotor
    inertia (the yaw plant then carries the reaction-torque lead the proposals are designed on).
    The PX4 cases fly PX4's rate law, the one the proposals are designed for."""
    frame = random_airframe(5, rotor_inertia=inertia)
    good = default_gains(frame)
    if suffix == '.ulg':   # a PX4 log is flown by PX4's law (.bin: 002's, D on the error)
        good = dataclasses.replace(good, rate=dataclasses.replace(good.rate, law='px4'))
    r = good.rate
    bad = dataclasses.replace(good, rate=dataclasses.replace(
        r, kp=tuple(factor * np.array(r.kp)), ki=tuple(factor * np.array(r.ki)),
        kd=tuple(factor * np.array(r.kd))))
    cfg = SimConfig(manoeuvre='identification', duration=40.0, seed=5)
    before = simulate(frame, cfg, gains=bad)
    path, _ = save_flight(before, tmp_path / f'bad{suffix}')
    log = _open(path)
    named = _px4_params(bad, frame) if suffix == '.ulg' else _ardupilot_params(bad, frame)
    log = dataclasses.replace(log, parameters={**log.parameters, **named})
    model = rate_model(log)
    validation = validate_closed_loop(log, model)
    assert validation['passed'], validation['axes']
    rec = recommend(log.parameters, model, validation=validation)
    changed = {p.name: p.proposed for p in rec.proposals if p.changed}
    rate_p = {'MC_ROLLRATE_P', 'MC_PITCHRATE_P', 'ATC_RAT_RLL_P', 'ATC_RAT_PIT_P'}
    if factor < 1.0:   # a timid start: the proposal must raise the rate P
        assert any(changed.get(k, 0.0) > log.parameters.get(k, np.inf) for k in rate_p), \
            rec.proposals     # (a set: only the autopilot's own names are in the log)
    after = simulate(frame, cfg, gains=_from_px4(bad, frame, _to_px4({**_px4_params(bad, frame),
                                                                       **named, **changed})))
    assert np.all(np.isfinite(after.state)) and np.max(np.abs(after.state[:, 10:13])) < 10.0
    assert np.all(_attitude_rms(after) <= 1.02 * _attitude_rms(before))


def test_a_rate_log_that_aliases_a_frame_resonance_is_rebuilt(tmp_path) -> None:
    """A 70 Hz frame resonance of 0.4 rad/s (three tones 56-88 Hz) reaches the controller's gyro
    and the 250 Hz IMU; the rates and the torque are logged at 50 Hz, so the resonance folds
    into their band. The aliased share is measured (59 / 46 % roll / pitch; < 1 % without the
    resonance), the rates and the command are rebuilt from the IMU (logtool.tuning.alias), and
    on them b is within 10 % of truth (measured +1.2 / +1.1 %) and the closed loop validates
    (R^2 0.97 / 0.98; 0.40 / 0.53 against the aliased rates). The flight is flown by PX4's
    rate law (RateGains law='px4'), which the rebuilt command replays: seeds 1, 3, 6 gave
    rebuilt b -4.0..+1.2 %; flown by the 002 law (D on the error) -5.3..+11.8 %."""
    from logtool.sim.faults import Faults
    from logtool.sim.sensors import SensorConfig

    frame = random_airframe(1, rotor_inertia=False)
    delay = float(np.random.default_rng(1).uniform(0.0, 0.01))
    gains = default_gains(frame)
    gains = dataclasses.replace(gains, rate=dataclasses.replace(gains.rate, law='px4'))
    named = _px4_params(gains, frame)
    got = {}
    for amp in (0.0, 0.4):
        cfg = SimConfig(manoeuvre='identification', duration=40.0, seed=1, log_rate_hz=50.0,
                        sensors=SensorConfig(imu_rate_hz=250.0),
                        realism=Realism(motor_delay_s=delay),
                        faults=Faults(frame_resonance=(70.0, amp)))
        path, _ = save_flight(simulate(frame, cfg, gains=gains), tmp_path / f'flight{amp}.ulg')
        log = _open(path)
        log = dataclasses.replace(log, parameters={**log.parameters, **named})
        model = rate_model(log)
        got[amp] = (model, validate_closed_loop(log, model))
    clean, _ = got[0.0]
    assert clean.data.logged_gyro is None and max(clean.data.aliased_share) < 0.02
    model, val = got[0.4]
    assert model.data.logged_gyro is not None
    assert model.data.aliased_share[0] > 0.4 and model.data.aliased_share[1] > 0.3
    for j, axis in enumerate(('roll', 'pitch')):
        assert model.axes[axis].b == pytest.approx(true_b(frame)[j], rel=0.10), axis
        assert val['axes'][axis]['r2'] >= 0.9 > val['axes'][axis]['r2_logged_rates']


@pytest.mark.parametrize('seed', [1, 3, 6])
def test_a_command_logged_at_10_hz_is_rebuilt_by_the_rate_law(seed: int, tmp_path) -> None:
    """Rates and setpoints at 250 Hz, the torque command kept only every 25th sample (10 Hz,
    PX4's default profile before v1.10), the flight flown by PX4's rate law (RateGains
    law='px4'). The command rebuilt by PX4's rate law on the 250 Hz rates
    (logtool.tuning.slow_command) reproduces the snapshots at R^2 1.00 and b is within 2 % of
    truth (measured -0.6..+0.2 %). Flown by the 002 law instead (D on the error, first-order
    filter), the replay reproduces them at R^2 0.78-0.90 and b comes out -1.4..+9.6 % off."""
    frame = random_airframe(seed, rotor_inertia=False)
    gains = default_gains(frame)
    gains = dataclasses.replace(gains, rate=dataclasses.replace(gains.rate, law='px4'))
    cfg = SimConfig(manoeuvre='identification', duration=40.0, seed=seed, log_rate_hz=250.0)
    path, _ = save_flight(simulate(frame, cfg, gains=gains), tmp_path / 'flight.ulg')
    log = _open(path)
    log = dataclasses.replace(log, parameters={**log.parameters, **_px4_params(gains, frame)})
    slow = {'vehicle_torque_setpoint': log.topics['vehicle_torque_setpoint'].iloc[::25]}
    log = log.with_topics(**slow).with_channels(
        torque_setpoint=log.channel('torque_setpoint').iloc[::25])
    model = rate_model(log)
    assert model.data.rate_hz > 200 and 'reproduces at R^2 1.00 / 1.00' in model.data.command_source
    for j, axis in enumerate(('roll', 'pitch')):
        assert model.axes[axis].identifiable, model.axes[axis].reason
        assert model.axes[axis].b == pytest.approx(true_b(frame)[j], rel=0.02), axis
