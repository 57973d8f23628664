"""Injected faults, each against the physics it must produce: trims, floors, sag, vibration."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from logtool.airframe import load_airframe
from logtool.cli import app
from logtool.sim import (
    FaultError,
    Faults,
    MotorFailure,
    Realism,
    RotorLoss,
    SensorConfig,
    SimConfig,
    parse_fault,
    save_flight,
    simulate,
)
from logtool.sim.flight import IDLE_COMMAND
from logtool.sim.random_frames import random_airframe
from logtool.sim.rigid_body import GRAVITY, N_BODY
from logtool.sim.rotors import hover_speed, hover_throttle
from logtool.sim.settings import settings_from_table

REPO = Path(__file__).resolve().parents[3]
FX450 = load_airframe(REPO / 'fixtures' / 'airframes' / 'fx450.toml')
TRIM_TOL = 0.003   # command [0, 1]: steady hover trims from the static balance


def trim_commands(frame, *, cg=(0.0, 0.0), c_t=None, c_m=None, mass=None, tau_z=0.0):
    """Hover commands from the static balance of thrust, roll, pitch and yaw about the true CG
    (reaction torques s_i c_M w_i^2, +z FRD for CCW, cancel the external yaw torque tau_z)."""
    n = frame.n_rotors
    c_t = np.full(n, frame.c_T) if c_t is None else np.asarray(c_t)
    c_m = np.full(n, frame.c_M) if c_m is None else np.asarray(c_m)
    x = np.array([r.x for r in frame.rotors]) - cg[0]
    y = np.array([r.y for r in frame.rotors]) - cg[1]
    s = np.array([r.spin for r in frame.rotors])
    a = np.vstack([c_t, c_t * y, c_t * x, s * c_m])
    w2 = np.linalg.solve(a, [(mass or frame.mass) * GRAVITY, 0.0, 0.0, -tau_z])
    return (np.sqrt(w2) - frame.w_b) / frame.C_r


def _hover(frame, faults=None, *, duration=20.0, seed=1, realism=None, **kw):
    return simulate(frame, SimConfig(manoeuvre='hover', duration=duration, seed=seed,
                                     faults=faults or Faults(), realism=realism or Realism(),
                                     **kw))


def _mean_after(result, t0, t1=np.inf):
    t = result.reference.t
    return result.sigma[(t >= t0) & (t < t1)].mean(axis=0)


@pytest.mark.parametrize('frame', [FX450, random_airframe(3)], ids=['fx450', 'random-3'])
def test_rotor_loss_raises_that_motors_command_by_the_physics(frame):
    # thrust and drag torque both x 0.9: only motor 3 speeds up, by 1/sqrt(0.9)
    result = _hover(frame, Faults(rotor_loss=(RotorLoss(3, 0.10),)))
    sigma_h = hover_throttle(frame)
    expected = np.full(4, sigma_h)
    expected[2] = (hover_speed(frame) / math.sqrt(0.9) - frame.w_b) / frame.C_r
    np.testing.assert_allclose(_mean_after(result, 8.0), expected, atol=TRIM_TOL)
    assert result.truth['rotors'][2]['thrust_factor_end'] == pytest.approx(0.9)
    assert result.truth['faults']['rotor_loss'] == [{'motor': 3, 'percent': 10.0, 't_s': 0.0}]


def test_rotor_loss_starts_at_its_time():
    result = _hover(FX450, Faults(rotor_loss=(RotorLoss(2, 0.15, t=10.0),)))
    sigma_h = hover_throttle(FX450)
    before, after = _mean_after(result, 4.0, 10.0), _mean_after(result, 16.0)
    np.testing.assert_allclose(before, sigma_h, atol=TRIM_TOL)
    assert after[1] == pytest.approx((hover_speed(FX450) / math.sqrt(0.85) - FX450.w_b)
                                     / FX450.C_r, abs=TRIM_TOL)


def test_motor_failure_puts_the_output_at_its_floor_and_stops_the_motor():
    result = _hover(FX450, Faults(motor_failure=(MotorFailure(1, 8.0),)), duration=16.0,
                    realism=Realism(ground=True))
    t = result.reference.t
    assert result.sigma[t < 8.0, 0].min() > 0.5
    assert np.all(result.sigma[t >= 8.0, 0] == 0.0)                 # at the floor from t
    assert result.sigma[(t >= 8.0) & (t < 9.0), 1:].max() > hover_throttle(FX450) + 0.1
    k = np.searchsorted(result.t, 9.0)
    assert abs(result.state[k, N_BODY]) < 0.02 * hover_speed(FX450)   # 1 s = 16 T_m later
    # it falls and hits the ground (z = 0 NED): an impact spike, then rest on the ground
    assert result.state[-1, 2] == pytest.approx(0.0, abs=0.05)
    assert np.abs(result.specific_force[t[-1] > 0]).max() > 5 * GRAVITY
    assert result.truth['faults']['motor_failure'][0] == {'motor': 1, 't_s': 8.0,
                                                          'mode': 'output', 'floor': 0.0}


def test_dead_motor_leaves_the_output_free():
    result = _hover(FX450, Faults(motor_failure=(MotorFailure(2, 5.0, mode='motor'),)),
                    duration=7.0)
    t = result.reference.t
    assert result.sigma[(t > 5.0), 1].max() > hover_throttle(FX450) + 0.2   # the autopilot asks
    assert abs(result.state[-1, N_BODY + 1]) < 0.02 * hover_speed(FX450)


@pytest.mark.parametrize('frame', [FX450, random_airframe(5)], ids=['fx450', 'random-5'])
def test_cg_offset_gives_the_static_trim(frame):
    cg = (0.015, -0.01, 0.0)
    result = _hover(frame, Faults(cg_offset=cg))
    np.testing.assert_allclose(_mean_after(result, 10.0), trim_commands(frame, cg=cg[:2]),
                               atol=TRIM_TOL)


def test_yaw_torque_trim_is_not_a_weak_rotor():
    from logtool.sim import Disturbances
    dist = Disturbances(step_torque=(0.0, 0.0, 0.03), step_time=0.0)
    result = _hover(FX450, disturbances=dist)
    expected = trim_commands(FX450, tau_z=0.03)
    np.testing.assert_allclose(_mean_after(result, 10.0), expected, atol=TRIM_TOL)
    dev = expected - expected.mean()
    assert dev[0] == pytest.approx(dev[1]) and dev[2] == pytest.approx(dev[3])  # pairs move


def test_added_mass_is_carried_by_all_rotors():
    result = _hover(FX450, Faults(added_mass=0.4))
    expected = trim_commands(FX450, mass=FX450.mass + 0.4)
    np.testing.assert_allclose(_mean_after(result, 10.0), expected, atol=TRIM_TOL)
    assert result.truth['mass_true_kg'] == pytest.approx(FX450.mass + 0.4)


def test_battery_sag_slows_the_motors_and_the_command_rises():
    cfg = SensorConfig(capacity_mah=1500.0, r_internal=0.05)
    result = _hover(FX450, Faults(battery_sag=True), duration=60.0, sensors=cfg)
    batt = result.streams['battery']
    v = batt['voltage']
    assert v[-1] < v[0] - 0.5                                   # discharge + resistance
    v_end = v[batt['t'] > 59.0].mean()
    v_ref = result.truth['battery_v_ref']
    expected = (hover_speed(FX450) * v_ref / v_end - FX450.w_b) / FX450.C_r
    sigma_end = _mean_after(result, 59.0)
    np.testing.assert_allclose(sigma_end, expected, atol=0.002)
    assert sigma_end.mean() > _mean_after(result, 3.0, 5.0).mean() + 0.01
    held = _hover(FX450, Faults(battery_sag=True, esc_compensated=True), duration=60.0,
                  sensors=cfg)
    np.testing.assert_allclose(_mean_after(held, 59.0), hover_throttle(FX450), atol=0.002)
    assert held.streams['battery']['voltage'][-1] < v[0] - 0.5


def _peak_hz(x, rate):
    spec = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(len(x))))
    return np.fft.rfftfreq(len(x), 1 / rate)[np.argmax(spec)], spec


def test_vibration_at_blade_pass_with_its_level_and_no_clipping():
    amp = 2.0
    result = _hover(FX450, Faults(vibration_g=amp), duration=12.0,
                    sensors=SensorConfig(imu_rate_hz=1000.0))
    imu = result.streams['imu']
    sel = imu['t'] > 2.0
    az = imu['accel_z'][sel]
    rms = np.std(az)
    assert rms == pytest.approx(amp * GRAVITY / math.sqrt(2), rel=0.25)
    f_bp = 2 * hover_speed(FX450) / (2 * np.pi)
    assert _peak_hz(az, 1000.0)[0] == pytest.approx(f_bp, abs=3.0)
    vib = result.streams['vibration']
    assert vib['clip'][-1] == 0
    assert np.median(vib['vibe_z'][vib['t'] > 2]) == pytest.approx(rms, rel=0.35)
    quiet = _hover(FX450, duration=12.0)
    assert np.median(quiet.streams['vibration']['vibe_z']) < 0.1 * rms


def test_strong_vibration_clips_at_the_stated_range_and_is_counted():
    result = _hover(FX450, Faults(vibration_g=12.0, accel_range_g=8.0), duration=6.0)
    imu, vib = result.streams['imu'], result.streams['vibration']
    assert np.abs(imu['accel_z']).max() <= 8.0 * GRAVITY + 1e-9
    assert vib['clip'][-1] > 100 and np.all(np.diff(vib['clip']) >= 0)
    assert vib['clip_z'][-1] >= vib['clip_x'][-1] > 0           # z carries the most
    assert result.truth['imu']['clipped_samples'] >= vib['clip'][-1]   # the 10 Hz log lags


def test_logged_imu_aliases_the_blade_pass_unless_averaged():
    f_bp = 2 * hover_speed(FX450) / (2 * np.pi)
    alias = abs(f_bp - 250.0 * round(f_bp / 250.0))
    kw = {'duration': 12.0, 'sensors': SensorConfig(imu_rate_hz=250.0)}
    picked = _hover(FX450, Faults(vibration_g=1.0),
                    realism=Realism(imu_sample_rate_hz=2000.0), **kw)
    averaged = _hover(FX450, Faults(vibration_g=1.0),
                      realism=Realism(imu_sample_rate_hz=2000.0, imu_average=True), **kw)
    az = picked.streams['imu']['accel_z'][500:]
    assert _peak_hz(az, 250.0)[0] == pytest.approx(alias, abs=2.0)
    assert np.std(averaged.streams['imu']['accel_z'][500:]) < 0.5 * np.std(az)
    assert picked.truth['imu']['raw_rate_hz'] == 2000.0


def test_truth_json_is_valid_json_with_the_faults(tmp_path):
    faults = Faults(rotor_loss=(RotorLoss(4, 0.2, 1.0),), cg_offset=(0.01, 0.0, 0.0),
                    vibration_g=1.0, battery_sag=True)
    result = _hover(FX450, faults, duration=2.0)
    _, truth_path = save_flight(result, tmp_path / 'f.ulg')

    def no_constants(name):
        raise AssertionError(f'{name} in truth.json')

    truth = json.loads(truth_path.read_text(), parse_constant=no_constants)
    assert truth['faults']['rotor_loss'] == [{'motor': 4, 'percent': 20.0, 't_s': 1.0}]
    assert truth['faults']['battery_sag'] is True and truth['faults']['any'] is True
    assert truth['disturbances']['step_time'] is None
    assert truth['realism']['thr_mdl_fac'] == 1.0


def test_fault_specifications_parse_and_refuse_clearly():
    assert parse_fault('rotor_loss:m3:10%') == RotorLoss(3, 0.10, 0.0)
    assert parse_fault('rotor_loss:m2:25@12.5') == RotorLoss(2, 0.25, 12.5)
    assert parse_fault('motor_failure:m1@20') == MotorFailure(1, 20.0)
    assert parse_fault('motor_failure:m4@3:motor') == MotorFailure(4, 3.0, mode='motor')
    for bad in ('rotor_loss:m3', 'rotor_loss:m0:10%', 'rotor_loss:m1:100%', 'motor_failure:m1',
                'motor_failure:m1@-2', 'flip:m1@2', 'rotor_loss:m1:1e%'):
        with pytest.raises(FaultError):
            parse_fault(bad)
    with pytest.raises(FaultError, match='has 4 motors'):
        simulate(FX450, SimConfig(duration=1.0, faults=Faults(rotor_loss=(RotorLoss(5, 0.1),))))
    faults, realism = settings_from_table({'faults': ['motor_failure:m2@4'], 'added_mass': 0.1,
                                           'ct_spread': 0.02, 'ground': True})
    assert faults.motor_failure == (MotorFailure(2, 4.0),) and faults.added_mass == 0.1
    assert realism.ct_spread == 0.02 and realism.ground
    for table in ({'bogus': 1}, {'added_mass': 'x'}, {'faults': 'rotor_loss:m1:5%'},
                  {'cg_offset': [0, 0]}, {'ground': 1}):
        with pytest.raises(FaultError):
            settings_from_table(table)


runner = CliRunner()


def test_cli_faults_from_options_and_from_the_airframe_file(tmp_path):
    out = tmp_path / 'f.bin'
    res = runner.invoke(app, ['simulate', '--airframe', str(REPO / 'fixtures' / 'airframes' /
                                                           'fx450.toml'),
                              '--manoeuvre', 'hover', '--duration', '3', '-o', str(out),
                              '--fault', 'rotor_loss:m3:10%', '--fault', 'motor_failure:m1@2',
                              '--cg-offset', '0.01,0,0', '--added-mass', '0.2',
                              '--vibration', '1.5', '--battery-sag', '--ground',
                              '--torque', '0,0,0.02@1'])
    assert res.exit_code == 0, res.output
    truth = json.loads((tmp_path / 'truth.json').read_text())
    f = truth['faults']
    assert f['rotor_loss'][0]['motor'] == 3 and f['motor_failure'][0]['t_s'] == 2.0
    assert f['cg_offset_m_frd'] == [0.01, 0.0, 0.0] and f['added_mass_kg'] == 0.2
    assert f['vibration_g'] == 1.5 and f['battery_sag'] and truth['realism']['ground']
    assert truth['disturbances']['step_torque'] == [0.0, 0.0, 0.02]
    assert truth['disturbances']['step_time'] == 1.0
    frame = (REPO / 'fixtures' / 'airframes' / 'fx450.toml').read_text()
    af = tmp_path / 'faulty.toml'
    af.write_text(frame + '\n[simulation]\nfaults = ["rotor_loss:m2:8%@1"]\nct_spread = 0.02\n')
    res = runner.invoke(app, ['simulate', '--airframe', str(af), '--manoeuvre', 'hover',
                              '--duration', '2', '-o', str(tmp_path / 'g.ulg'),
                              '--thr-mdl-fac', '0.8'])
    assert res.exit_code == 0, res.output
    truth = json.loads((tmp_path / 'truth.json').read_text())
    assert truth['faults']['rotor_loss'] == [{'motor': 2, 'percent': 8.0, 't_s': 1.0}]
    assert truth['realism']['ct_spread'] == 0.02 and truth['realism']['thr_mdl_fac'] == 0.8
    for args in (['--fault', 'rotor_loss:m7:5%'], ['--fault', 'nonsense'],
                 ['--cg-offset', '1,2'], ['--thr-mdl-fac', '3'], ['--gust', '1,0,0'],
                 ['--added-mass', '-1'], ['--blades', '0'], ['--torque', '0,0,1@x'],
                 ['--torque', '0,1'], ['--battery-r', '-0.1'], ['--esc-quantum', '-1']):
        res = runner.invoke(app, ['simulate', '--airframe', str(af), '-o',
                                  str(tmp_path / 'h.ulg'), *args])
        assert res.exit_code == 2, (args, res.output)
        assert 'Traceback' not in res.output


@pytest.mark.parametrize('suffix', ['.ulg', '.bin'])
def test_logs_carry_land_detector_arming_and_vibration(tmp_path, suffix):
    from logtool.io import open_log
    quiet = _hover(FX450, duration=8.0)
    log = open_log(save_flight(quiet, tmp_path / f'q{suffix}')[0])
    assert log.phases.in_air == ((0.0, pytest.approx(8.0, abs=0.01)),)   # airborne throughout
    crash = _hover(FX450, Faults(motor_failure=(MotorFailure(1, 4.0),), vibration_g=10.0,
                                 accel_range_g=8.0), duration=10.0, realism=Realism(ground=True))
    t_crash = crash.truth['crash_disarm_s']
    assert t_crash is not None and 4.0 < t_crash < 7.0
    assert np.all(crash.sigma[crash.reference.t >= t_crash] == 0.0)        # disarmed
    log = open_log(save_flight(crash, tmp_path / f'c{suffix}')[0])
    assert log.phases.armed[0][1] == pytest.approx(t_crash, abs=0.01)
    assert log.phases.in_air[0][1] == pytest.approx(t_crash, abs=1.1)      # PX4: 1 Hz status
    assert len(log.phases.landings) == 1
    topic, field = ('VIBE', 'Clip') if suffix == '.bin' else ('vehicle_imu_status',
                                                               'accel_clipping[2]')
    assert np.asarray(log.topics.column(topic, field))[-1] > 0


def _assert_armed_idle_then_slew(result, t_up: float) -> None:
    """Armed on the ground before a take-off at t_up [s], as ArduPilot and PX4 hold it: every
    output at the idle command for the first half, then the collective slewed up to the hover
    command over the second (the attitude control running, the mean rising steadily)."""
    t = result.reference.t
    np.testing.assert_allclose(result.sigma[t < 0.5 * t_up - 0.01], IDLE_COMMAND)
    slew = result.sigma[(t >= 0.5 * t_up) & (t < t_up)].mean(axis=1)
    assert slew[0] < IDLE_COMMAND + 0.02 and np.all(np.diff(slew) > 0.0)
    assert slew[-1] == pytest.approx(hover_throttle(FX450), abs=0.01)


@pytest.mark.parametrize('suffix', ['.ulg', '.bin'])
def test_takeoff_hover_land_has_one_takeoff_one_landing_and_idles_on_the_ground(tmp_path,
                                                                               suffix):
    from logtool.io import open_log
    result = simulate(FX450, SimConfig(manoeuvre='takeoff_hover_land', duration=40.0, seed=4))
    t = result.reference.t
    assert result.state[0, 2] == 0.0 and result.state[:, 2].min() < -4.9
    _assert_armed_idle_then_slew(result, t_up=3.0)
    # the land detector decides 1.5 s after the touch-down (37 s): the outputs go to idle
    np.testing.assert_allclose(result.sigma[t > 38.6], IDLE_COMMAND)
    log = open_log(save_flight(result, tmp_path / f'f{suffix}')[0])
    ph = log.phases
    assert len(ph.takeoffs) == 1 and 3.0 < ph.takeoffs[0] < 8.0
    assert len(ph.landings) == 1 and 34.0 < ph.landings[0] < 39.0
    assert ph.hover and max(b - a for a, b in ph.hover) > 10.0


def test_identification_takeoff_idles_then_flies_the_sequence(tmp_path):
    from identification.segments import masks
    from identification.signals import build_signals
    from logtool.io import open_log
    result = simulate(FX450, SimConfig(manoeuvre='identification_takeoff', duration=30.0,
                                       seed=4))
    assert result.state[0, 2] == 0.0 and result.state[:, 2].min() < -4.5
    _assert_armed_idle_then_slew(result, t_up=3.0)
    log = open_log(save_flight(result, tmp_path / 'f.ulg')[0])
    assert len(log.phases.takeoffs) == 1 and 3.0 < log.phases.takeoffs[0] < 6.0
    sig = build_signals(log, 4)
    m = masks(sig, log.phases.armed, log.phases.in_air)
    spin = sig.t[m.ground_spin]
    # from 1 s after arming (ESC start-up) through the take-off up to the in-air data (which
    # begins 1 s after the land detector's take-off)
    air = sig.t[m.in_air]
    assert spin.min() == pytest.approx(1.0, abs=0.02)
    assert air[0] == pytest.approx(log.phases.takeoffs[0] + 1.0, abs=0.02)
    before = spin[spin < air[0]]
    assert before.max() == pytest.approx(air[0], abs=0.02)
    assert len(before) == pytest.approx((air[0] - 1.0) * sig.fs, abs=2)   # no gap
    assert not (m.ground_spin & m.in_air).any()
    assert not masks(sig).ground_spin.any()                          # no armed intervals


def test_cli_help_lists_every_manoeuvre():
    from logtool.sim.manoeuvres import MANOEUVRES
    res = runner.invoke(app, ['simulate', '--help'], terminal_width=200)
    text = ' '.join(res.output.split())
    for name in MANOEUVRES:
        assert name in text, name


@pytest.mark.parametrize('kind', ['rotor_loss', 'thrust_loss', 'motor_failure', 'cg_offset',
                                  'added_mass', 'vibration', 'clipping', 'battery_sag'])
def test_random_faults_fly_and_are_recorded(kind):
    from logtool.sim import FAULT_KINDS, random_fault
    assert kind in FAULT_KINDS
    frame = random_airframe(11)
    kw = random_fault(kind, 11, frame, duration=20.0)
    result = _hover(frame, duration=20.0, seed=11, faults=kw.pop('faults'), **kw)
    assert np.all(np.isfinite(result.state)) and result.truth['faults']['any']
    t = result.reference.t
    if kind == 'thrust_loss':
        loss = result.config.faults.rotor_loss[0]
        after = (t > loss.t) & (t < loss.t + 1.0)
        assert (result.sigma[after, loss.motor - 1] > 0.99).mean() > 0.3   # at its ceiling
        assert result.truth['crash_disarm_s'] is not None
    elif kind == 'motor_failure':
        assert result.truth['crash_disarm_s'] is not None
    elif kind == 'clipping':
        assert result.streams['vibration']['clip'][-1] > 100
    else:
        assert result.truth['crash_disarm_s'] is None and result.saturation_fraction == 0.0
    with pytest.raises(ValueError, match='unknown fault kind'):
        random_fault('gremlins', 1, frame)


def test_ground_idle_never_flies(tmp_path):
    from logtool.io import open_log
    result = simulate(FX450, SimConfig(manoeuvre='ground_idle', duration=10.0, seed=2))
    assert np.abs(result.state[:, 2]).max() < 0.05
    assert result.sigma[result.reference.t > 3.0].max() < 0.1
    for suffix in ('.ulg', '.bin'):
        log = open_log(save_flight(result, tmp_path / f'g{suffix}')[0])
        assert log.phases.armed and not log.phases.in_air
