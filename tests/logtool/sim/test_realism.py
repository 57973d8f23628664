"""Realism switches against their physics: rotor inertia, wind drag, thrust curve, c_T spread,
motor delay; random airframes that fly."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from logtool.airframe import load_airframe
from logtool.control.pid import R_POS
from logtool.model.frames import quat_to_dcm
from logtool.sim import Disturbances, Realism, SimConfig, simulate
from logtool.sim.random_frames import random_airframe, random_realism, random_wind
from logtool.sim.rigid_body import GRAVITY, N_BODY
from logtool.sim.rotors import hover_speed
from tests.logtool.sim.test_faults import TRIM_TOL, trim_commands

REPO = Path(__file__).resolve().parents[3]
FX450 = load_airframe(REPO / 'fixtures' / 'airframes' / 'fx450.toml')


def _fly(frame, manoeuvre='hover', duration=20.0, **kw):
    return simulate(frame, SimConfig(manoeuvre=manoeuvre, duration=duration, seed=2, **kw))


def _settled(result, t0):
    return result.sigma[result.reference.t >= t0].mean(axis=0)


def test_rotor_inertia_yaw_reaction_is_jr_times_rotor_acceleration():
    frame = dataclasses.replace(FX450, J_r=3e-4)
    res = _fly(frame, 'yaw_steps', 8.0)
    dt = res.t[1] - res.t[0]
    w = res.state[:, N_BODY:]
    wdot = np.gradient(w, dt, axis=0)
    rdot = np.gradient(res.state[:, 12], dt)
    p, q = res.state[:, 10], res.state[:, 11]
    spin = np.array([r.spin for r in frame.rotors])
    # FRD, thrust axis -z: J_zz r' = sum s_i (c_M w_i^2 + J_r w_i') - (J_yy - J_xx) p q
    # (CCW s = +1 pushes the body +yaw; the gyroscopic p h_y - q h_x is 0: h is along z)
    rest = frame.J_zz * rdot - (spin * frame.c_M * w**2).sum(axis=1) \
        + (frame.J_yy - frame.J_xx) * p * q
    regressor = (spin * wdot).sum(axis=1)
    sel = slice(50, -50)
    slope = np.dot(regressor[sel], rest[sel]) / np.dot(regressor[sel], regressor[sel])
    resid = rest[sel] - slope * regressor[sel]
    assert slope == pytest.approx(frame.J_r, rel=0.02)
    assert 1 - np.var(resid) / np.var(rest[sel]) > 0.95           # it dominates the remainder
    assert np.abs(regressor[sel]).max() * frame.J_r > 0.1 * np.abs(rest[sel]).max()


def test_wind_drag_follows_the_air_relative_velocity():
    wind = (6.0, -3.0, 0.0)
    res = _fly(FX450, disturbances=Disturbances(wind=wind))
    k = res.t > 12.0
    assert np.abs(res.state[k, 3:6]).max() < 0.05                   # holding position
    r_bn = quat_to_dcm(res.state[k, 6:10])                          # body -> NED
    v_rel_b = np.einsum('nji,j->ni', r_bn, -np.asarray(wind))
    c_d = np.array([FX450.C_d_x, FX450.C_d_y, FX450.C_d_z])
    drag_b = -c_d * v_rel_b * np.abs(v_rel_b)
    # balance: R (thrust e_z + drag) + m g e3 = 0, so drag_xy = -(R^T m g e3)_xy
    need = -np.einsum('nji,j->ni', r_bn, [0.0, 0.0, FX450.mass * GRAVITY])
    np.testing.assert_allclose(drag_b[:, :2].mean(axis=0), need[:, :2].mean(axis=0), rtol=0.03)
    assert np.linalg.norm(drag_b[:, :2].mean(axis=0)) > 0.3          # a real force [N]


def test_local_gravity_sets_the_hover_thrust():
    # at the pole (9.832 m/s^2) the hover needs 0.26 % more thrust than at the standard G: the
    # rotors spin 0.13 % faster, and the truth keeps the value flown
    res = _fly(FX450, realism=Realism(gravity=9.832))
    k = res.t > 12.0
    w = res.state[k, N_BODY:].mean()
    assert w == pytest.approx(hover_speed(FX450, g=9.832), rel=2e-4)
    assert w / hover_speed(FX450) - 1 == pytest.approx(0.5 * (9.832 / GRAVITY - 1), abs=3e-4)
    assert res.truth['realism']['gravity'] == 9.832
    assert 9.780 <= random_realism(3).g <= 9.832
    with pytest.raises(ValueError, match='gravity'):
        Realism(gravity=1.6)


def test_thrust_curve_changes_the_hover_command_as_px4_models_it():
    f = 0.5
    res = _fly(FX450, realism=Realism(thr_mdl_fac=f))
    s = (hover_speed(FX450) - FX450.w_b) / FX450.C_r
    expected = (-(1 - f) + np.sqrt((1 - f) ** 2 + 4 * f * s * s)) / (2 * f)
    np.testing.assert_allclose(_settled(res, 8.0), expected, atol=TRIM_TOL)


def test_ct_spread_gives_each_rotor_its_own_trim():
    res = _fly(FX450, realism=Realism(ct_spread=0.03))
    factors = np.array([r['thrust_factor'] for r in res.truth['rotors']])
    assert np.ptp(factors) > 0.005 and np.abs(factors - 1).max() < 0.15
    expected = trim_commands(FX450, c_t=FX450.c_T * factors)
    np.testing.assert_allclose(_settled(res, 8.0), expected, atol=TRIM_TOL)


def test_motor_delay_shifts_the_rotor_response():
    res = _fly(FX450, 'rate_doublets', 6.0, realism=Realism(motor_delay_s=0.008))
    w = res.state[:, N_BODY]
    dt = res.t[1] - res.t[0]
    wdot = (w[1:] - w[:-1]) / dt
    errors = []
    for lag in range(0, 16):
        cmd = res.speed_cmd[np.clip(np.arange(len(wdot)) - lag, 0, None), 0]
        model = (cmd - 0.5 * (w[1:] + w[:-1])) / FX450.T_m
        errors.append(np.sqrt(np.mean((wdot[100:] - model[100:]) ** 2)))
    assert int(np.argmin(errors)) == 8


def test_motors_spin_down_with_their_own_time_constant():
    from logtool.sim import Faults, MotorFailure
    res = _fly(FX450, duration=6.0, realism=Realism(motor_down_ratio=2.0),
               faults=Faults(motor_failure=(MotorFailure(2, 5.0),)))
    k0 = np.searchsorted(res.t, 5.0)
    w = res.state[:, N_BODY + 1]
    k1 = np.searchsorted(res.t, 5.0 + 2.0 * FX450.T_m)
    assert w[k1] / w[k0] == pytest.approx(np.exp(-1.0), rel=0.02)
    up = _fly(FX450, 'vertical_steps', 4.0, realism=Realism(motor_down_ratio=2.0))
    plain = _fly(FX450, 'vertical_steps', 4.0)
    rising = np.diff(plain.state[:, N_BODY]) > 0
    assert not np.array_equal(up.state, plain.state) and rising.any()


def test_default_realism_is_the_identification_model():
    a = _fly(FX450, 'chirps', 3.0)
    b = _fly(FX450, 'chirps', 3.0, realism=Realism(thr_mdl_fac=1.0, ct_spread=0.0))
    np.testing.assert_array_equal(a.state, b.state)
    assert a.truth['imu']['raw_rate_hz'] is None


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_random_airframes_fly_with_realism_and_wind(seed):
    frame = random_airframe(seed)
    assert frame == random_airframe(seed) and frame.J_r > 0
    assert random_airframe(seed, rotor_inertia=False).J_r == 0.0
    res = simulate(frame, SimConfig(manoeuvre='identification', duration=30.0, seed=seed,
                                    realism=random_realism(seed),
                                    disturbances=random_wind(seed)))
    assert res.saturation_fraction < 0.03
    pos = res.state[:-1:4, :3][:len(res.reference.t)] - res.reference.ref[:, R_POS:R_POS + 3]
    assert np.abs(pos[:, :2]).max() < 1.5
    assert np.linalg.norm(res.truth['wind_mean_m_s_ned']) > 0.5
