"""Closed-loop flights with the reference PID on every quad airframe: hover, tracking, streams."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from logtool.airframe import AirframeError, load_airframe
from logtool.control.pid import R_POS
from logtool.model.frames import quat_to_euler
from logtool.sim import Disturbances, ManoeuvreError, SensorConfig, SimConfig, simulate
from logtool.sim.manoeuvres import MANOEUVRES, make_reference
from logtool.sim.sensors import esc_rpm

AIRFRAMES = Path(__file__).resolve().parents[3] / 'fixtures' / 'airframes'
QUADS = ['fx200', 'fx310', 'fx350', 'fx450', 'sunqi002']


def _frame(name):
    return load_airframe(AIRFRAMES / f'{name}.toml')


def _tracking_error(result):
    div = round(result.config.physics_rate_hz / result.config.ctrl_rate_hz)
    pos = result.state[:-1:div, :3][:len(result.reference.t)]
    return pos - result.reference.ref[:, R_POS:R_POS + 3]


@pytest.mark.parametrize('name', QUADS)
def test_pid_holds_hover_within_10_cm(name):
    result = simulate(_frame(name), SimConfig(manoeuvre='hover', duration=20.0, seed=3))
    err = _tracking_error(result)
    settled = result.reference.t > 2.0
    assert np.abs(err[settled]).max() < 0.1
    assert result.saturation_fraction == 0.0


@pytest.mark.parametrize('name', QUADS)
def test_pid_tracks_identification_without_saturating(name):
    result = simulate(_frame(name), SimConfig(manoeuvre='identification', duration=60.0, seed=1))
    assert result.saturation_fraction < 0.03
    err = _tracking_error(result)
    assert np.sqrt(np.mean(err**2, axis=0)).max() < 0.35   # vertical steps dominate: 1.5 m steps
    assert np.abs(err[:, :2]).max() < 1.5
    state = result.state
    assert np.abs(state[:, 3]).max() > 5.0                 # fast forward flight (drag)
    assert np.abs(state[:, 12]).max() > 0.5                # yaw excited
    spread = np.std(result.sigma, axis=0) / np.mean(result.sigma, axis=0)
    assert spread.min() > 0.03                             # motor commands vary
    assert np.all(np.isfinite(state))


@pytest.mark.parametrize('name', ['fx450', 'sunqi002'])   # the two with the least yaw authority
def test_every_manoeuvre_flies_without_saturating(name):
    frame = _frame(name)
    for manoeuvre in MANOEUVRES:
        result = simulate(frame, SimConfig(manoeuvre=manoeuvre, duration=20.0, seed=0))
        assert result.saturation_fraction < 0.03, manoeuvre
        assert np.abs(_tracking_error(result)[:, :2]).max() < 1.5, manoeuvre


def test_wind_gust_and_step_force_are_rejected():
    dist = Disturbances(wind=(3.0, 0.0, 0.0), gust=(0.0, 4.0, 0.0), gust_start=5.0,
                        gust_duration=2.0, step_force=(0.0, 0.0, -3.0), step_time=10.0)
    result = simulate(_frame('fx450'), SimConfig(manoeuvre='hover', duration=20.0, seed=0,
                                                 disturbances=dist))
    err = _tracking_error(result)
    t = result.reference.t
    assert np.abs(err[t > 2.0]).max() < 0.6                 # it is disturbed ...
    assert np.abs(err[t > 2.0]).max() > 0.05
    assert np.abs(err[t > 17.0]).max() < 0.1                # ... and recovers


def test_same_seed_same_flight_other_seed_other_noise():
    frame = _frame('fx200')
    a = simulate(frame, SimConfig(manoeuvre='chirps', duration=5.0, seed=7))
    b = simulate(frame, SimConfig(manoeuvre='chirps', duration=5.0, seed=7))
    c = simulate(frame, SimConfig(manoeuvre='chirps', duration=5.0, seed=8))
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.streams['imu']['gyro_x'], b.streams['imu']['gyro_x'])
    assert not np.array_equal(a.streams['imu']['gyro_x'], c.streams['imu']['gyro_x'])


def test_streams_carry_rates_and_truth():
    cfg = SimConfig(manoeuvre='identification', duration=10.0, seed=2,
                    sensors=SensorConfig(imu_rate_hz=500.0, esc_rate_hz=50.0))
    result = simulate(_frame('fx450'), cfg)
    s = result.streams
    assert np.median(np.diff(s['imu']['t'])) == pytest.approx(1 / 500)
    assert np.median(np.diff(s['rotor_speed']['t'])) == pytest.approx(1 / 50)
    assert np.median(np.diff(s['angular_velocity']['t'])) == pytest.approx(1 / 250)
    # the IMU measures the true specific force plus bias and noise
    k = np.round(s['imu']['t'] * 1000).astype(int)
    resid = s['imu']['accel_z'] - result.specific_force[k, 2]
    assert abs(np.std(resid) - cfg.sensors.accel_noise) < 0.1 * cfg.sensors.accel_noise
    assert abs(np.mean(resid) - result.truth['imu_accel_bias_m_s2'][2]) < 0.01
    # hover: specific force is -g along body z
    assert np.median(result.specific_force[:500, 2]) == pytest.approx(-9.80665, abs=0.05)
    truth = result.truth
    assert truth['airframe']['propulsion']['c_T'] == 1.105e-5
    assert truth['seed'] == 2 and truth['sensors']['esc_rate_hz'] == 50.0
    assert set(truth['gains']) == {'position', 'velocity', 'attitude', 'rate'}
    batt = s['battery']
    assert batt['voltage'][-1] < 4 * 4.2 and np.all(batt['current'] > 0)


def test_esc_telemetry_is_delayed_and_quantised():
    t = np.arange(0, 1.0001, 0.001)
    w = np.column_stack([100.0 + 1000.0 * t])
    cfg = SensorConfig(esc_rate_hz=100.0, esc_delay_s=0.02, esc_rpm_quantum=50.0)
    out = esc_rpm(t, w, 1000.0, cfg)
    rpm = out['m1'] * 60 / (2 * np.pi)
    np.testing.assert_allclose(rpm, np.round(rpm / 50.0) * 50.0, atol=1e-6)
    expected = (100.0 + 1000.0 * np.clip(out['t'] - 0.02, 0, None)) * 60 / (2 * np.pi)
    assert np.abs(rpm - expected).max() <= 25.0 + 1e-6


def test_manoeuvre_catalogue():
    t = np.arange(0, 60, 0.004)
    for name in MANOEUVRES:
        ref = make_reference(name, t)
        assert ref.ref.shape == (len(t), 19) and np.all(np.isfinite(ref.ref))
    vel = make_reference('velocity_steps', t)
    assert abs(vel.ref[-1, 0]) < 0.05            # out and back to the start
    u = make_reference('u_track', t)
    assert u.ref[:, 0].max() == pytest.approx(30.0, abs=0.1)
    assert u.ref[-1, 1] == pytest.approx(4.0, abs=0.05)
    with pytest.raises(ManoeuvreError, match='unknown manoeuvre'):
        make_reference('loop', t)


def test_non_quad_airframes_are_refused_clearly():
    with pytest.raises(AirframeError, match='needs C_r'):
        simulate(_frame('dfuav003'), SimConfig(duration=1.0))
    with pytest.raises(AirframeError, match='quad-X'):
        simulate(_frame('tiltrotor001').__class__(**{
            **{f: getattr(_frame('tiltrotor001'), f) for f in ('name', 'mass', 'rotors', 'J_xx',
                                                               'J_yy', 'J_zz')},
            'c_T': 1e-4, 'c_M': 1e-6, 'C_r': 500.0, 'w_b': 50.0, 'T_m': 0.05}),
            SimConfig(duration=1.0))


def test_bad_config_is_a_value_error():
    with pytest.raises(ValueError, match='ctrl_rate_hz'):
        SimConfig(ctrl_rate_hz=300.0)


def test_closed_loop_yaw_steps_leave_roll_and_pitch_alone():
    result = simulate(_frame('fx450'), SimConfig(manoeuvre='yaw_steps', duration=10.0, seed=0))
    euler = quat_to_euler(result.state[:, 6:10])
    assert np.abs(euler[:, 2]).max() > 0.45           # it yaws by pi/6 ...
    assert np.abs(euler[:, :2]).max() < 0.005         # ... without rolling or pitching
