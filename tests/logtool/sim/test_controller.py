"""Reference PID (002) and quad-X mixer (000 eqs. 3-33..3-38): signs, saturation, gains."""

from __future__ import annotations

import numpy as np
import pytest

from logtool.control.mixer import QUAD_X_MATRIX, mix_quad_x, quad_x_matrix, tau_sigma_gains
from logtool.control.pid import (
    N_OUT,
    N_REF,
    R_MASK,
    R_POS,
    R_VFF,
    R_YAW,
    CascadeGains,
    RateGains,
    VelocityGains,
    attitude_step,
    cascade_step,
    init_state,
    rate_step,
    sat_gd,
    velocity_step,
)

GAINS = CascadeGains(VelocityGains(mass=2.0, f_max=40.0),
                     RateGains(kp=(0.2, 0.2, 0.1), ki=(0.1, 0.1, 0.05), kd=(0.0, 0.0, 0.0)))


def test_sat_gd_preserves_direction():
    u = np.array([3.0, -6.0, 1.5])
    sat_gd(u, 2.0)
    np.testing.assert_allclose(u, [1.0, -2.0, 0.5])
    v = np.array([0.5, -0.2])
    sat_gd(v, 2.0)
    np.testing.assert_allclose(v, [0.5, -0.2])


def test_mixer_matrix_identity_of_000():
    np.testing.assert_array_equal(QUAD_X_MATRIX @ QUAD_X_MATRIX.T, 4 * np.eye(4))  # E000-20
    with pytest.raises(ValueError, match='quad-X'):
        quad_x_matrix(np.ones(3), np.ones(3), np.ones(3))


def test_tau_sigma_gains_reproduce_fx200_table():
    g = tau_sigma_gains(2.2e-6, 4.11e-8, 1673.29, 0.1)
    # 000 control table for FX200 (E000-25): th2s 0.04058, tx2s 0.574, tz2s 2.17248
    assert g.th2s == pytest.approx(0.040586, rel=1e-4)
    assert g.tx2s == pytest.approx(0.57397, rel=1e-4)
    assert g.tz2s == pytest.approx(2.17248, rel=1e-4)


def _mix(force, tau, gains=(0.05, 1.0, 1.0, 1.0)):
    sigma, sig = np.empty(4), np.empty(4)
    acted = mix_quad_x(force, np.asarray(tau, dtype=float), np.asarray(gains), QUAD_X_MATRIX,
                       sigma, sig)
    return sigma, sig, acted


def test_mixer_signs_follow_px4_geometry():
    sigma, _, acted = _mix(10.0, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(sigma, 0.5)
    assert acted == 0
    sigma, _, _ = _mix(10.0, [0.1, 0.0, 0.0])   # roll right: left motors (2 RL, 3 FL) up
    assert sigma[1] > 0.5 and sigma[2] > 0.5 and sigma[0] < 0.5 and sigma[3] < 0.5
    sigma, _, _ = _mix(10.0, [0.0, 0.1, 0.0])   # pitch up: front motors (1, 3) up
    assert sigma[0] > 0.5 and sigma[2] > 0.5
    sigma, _, _ = _mix(10.0, [0.0, 0.0, 0.1])   # yaw right: CCW motors (1, 2) up
    assert sigma[0] > 0.5 and sigma[1] > 0.5
    # Sigma = M sigma / 4 (3-34/3-35) gives back diag(gains) [F, tau] (3-36)
    np.testing.assert_allclose(QUAD_X_MATRIX @ sigma / 4, [0.5, 0.0, 0.0, 0.1], atol=1e-12)


def test_mixer_desaturates_yaw_first_and_stays_in_range():
    sigma, sig, acted = _mix(19.0, [0.2, 0.0, 0.3])   # collective 0.95, large roll and yaw
    assert acted == 1
    assert np.all((sigma >= 0) & (sigma <= 1))
    assert sig[1] == pytest.approx(0.2)          # roll kept
    assert 0 <= sig[3] < 0.3                     # yaw shed
    sigma, sig, _ = _mix(10.0, [2.0, 0.0, 0.0])  # roll alone beyond the range: scaled
    assert np.ptp(sigma) == pytest.approx(1.0)


def test_rate_step_sign_and_integrator():
    g, s, tau = GAINS.pack(), init_state(), np.empty(3)
    rate_step(g, s, np.array([0.5, 0.0, 0.0]), np.zeros(3), 0.004, tau)
    assert tau[0] < 0 and tau[1] == 0 and tau[2] == 0   # too fast a roll rate: brake
    first = tau[0]
    s[18] = 1.0
    rate_step(g, s, np.array([0.5, 0.0, 0.0]), np.zeros(3), 0.004, tau)
    assert tau[0] < first                                # the integrator adds up


def test_velocity_step_tilts_against_the_velocity_error():
    g, s, out = GAINS.pack(), init_state(), np.empty(3)
    velocity_step(g, s, np.array([1.0, 0.0, 0.0]), np.zeros(3), np.zeros(3), 0.0, 1.0, 0.004, out)
    assert out[1] > 0 and abs(out[0]) < 1e-12            # moving north too fast: pitch up
    s = init_state()
    velocity_step(g, s, np.array([0.0, 1.0, 0.0]), np.zeros(3), np.zeros(3), 0.0, 1.0, 0.004, out)
    assert out[0] < 0                                    # moving east too fast: roll left
    s = init_state()
    velocity_step(g, s, np.array([1.0, 0.0, 0.0]), np.zeros(3), np.zeros(3), np.pi / 2, 1.0,
                  0.004, out)
    assert out[0] > 0 and abs(out[1]) < 1e-12            # facing east: north error is a roll
    s = init_state()
    velocity_step(g, s, np.array([0.0, 0.0, 50.0]), np.zeros(3), np.zeros(3), 0.0, 1.0, 0.004,
                  out)
    # error saturated at a3 = 2: f = m (g + k_p e + k_i e dt)
    assert out[2] == pytest.approx(2.0 * (9.80665 + 3.0 * 2.0 + 1.0 * 2.0 * 0.004))
    low = CascadeGains(VelocityGains(mass=2.0, f_max=25.0), GAINS.rate).pack()
    velocity_step(low, init_state(), np.array([0.0, 0.0, 50.0]), np.zeros(3), np.zeros(3), 0.0,
                  1.0, 0.004, out)
    assert out[2] == pytest.approx(25.0)                  # clamped to f_max (E002-04)
    s = init_state()
    velocity_step(g, s, np.zeros(3), np.zeros(3), np.zeros(3), 0.0, 1.0, 0.004, out)
    assert out[2] == pytest.approx(2.0 * 9.80665)        # hover thrust m g


def test_attitude_step_wraps_yaw():
    g, rate = GAINS.pack(), np.empty(3)
    attitude_step(g, np.array([0.0, 0.0, 3.1]), np.array([0.0, 0.0, -3.1]), np.zeros(3), rate)
    assert rate[2] > 0 and rate[2] < 1.0   # the short way round (+0.083 rad), not -6.2 rad


def test_cascade_holds_level_at_the_setpoint():
    g, s, out = GAINS.pack(), init_state(), np.empty(N_OUT)
    ref = np.zeros(N_REF)
    ref[R_POS + 2] = -5.0
    ref[R_MASK:R_MASK + 3] = 1.0
    q = np.array([1.0, 0.0, 0.0, 0.0])
    cascade_step(g, s, np.array([0.0, 0.0, -5.0]), np.zeros(3), q, np.zeros(3), ref, 0.004, out)
    np.testing.assert_allclose(out[:9], 0.0, atol=1e-12)
    assert out[9] == pytest.approx(2.0 * 9.80665)
    ref[R_VFF] = 1.0
    ref[R_MASK] = 0.0
    ref[R_YAW] = 0.3
    cascade_step(g, s, np.array([5.0, 0.0, -5.0]), np.zeros(3), q, np.zeros(3), ref, 0.004, out)
    assert out[0] == pytest.approx(1.0)   # velocity mode: no position term
    assert out[1 + 3] < 0                 # pitch down to accelerate north
    assert out[8] > 0                     # yaw rate towards +0.3 rad


def test_mixer_survives_zero_yaw_on_a_saturated_collective() -> None:
    """Regression: with the collective at its lower limit, rounding left a motor a hair below 0
    with zero yaw share, and the yaw-shedding step divided by zero (numba ZeroDivisionError)."""
    gains = np.array([1.0, 1.0, 1.0, 1.0])
    sigma, sig = np.empty(4), np.empty(4)
    tau = np.array([-0.12465489250747044, 0.00826519586944872, 0.0])  # found by random search
    mix_quad_x(-10.0, tau, gains, QUAD_X_MATRIX, sigma, sig)
    assert np.all((sigma >= 0.0) & (sigma <= 1.0))
