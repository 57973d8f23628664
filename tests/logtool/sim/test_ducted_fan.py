"""Ducted fan of 003: hover speed, exit velocity, vane moments and the digest's computed table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from logtool.airframe import AirframeError, load_airframe
from logtool.sim.ducted_fan import (
    df_derivative,
    ducted_fan_params,
    exit_velocity,
    hover_fan_speed,
    simulate_ducted_fan,
)

AIRFRAMES = Path(__file__).resolve().parents[3] / 'fixtures' / 'airframes'
DF = load_airframe(AIRFRAMES / 'dfuav003.toml')
TABLE = DF.extra['ducted_fan']
VANES = TABLE['vanes']


def _hover_x(omega):
    x = np.zeros(14)
    x[6] = 1.0
    x[13] = omega
    return x


def _deriv(x, omega, delta):
    dx = np.empty(14)
    df_derivative(x, omega, np.asarray(delta, dtype=float), np.zeros(3), ducted_fan_params(DF),
                  dx)
    return dx


def test_hover_numbers_of_the_digest():
    omega = hover_fan_speed(DF)
    assert omega == pytest.approx(1348.5, abs=0.5)          # 12 878 r/min (E003-08)
    area = np.pi * TABLE['R'] ** 2
    ve = exit_velocity(TABLE['k_fan'] * omega**2, 0.0, TABLE['sigma_d'], TABLE['rho'], area)
    assert ve == pytest.approx(22.77, abs=0.01)
    assert TABLE['k_q'] * omega**2 == pytest.approx(0.206, abs=1e-3)
    max_yaw = 4 * VANES['k_delta'] * ve**2 * VANES['delta_max'] * VANES['l_2']
    assert max_yaw == pytest.approx(0.0697, abs=1e-4)         # vanes cannot trim k_q Omega^2


def test_hover_balances_weight_and_fan_torque_yaws():
    omega = hover_fan_speed(DF)
    dx = _deriv(_hover_x(omega), omega, np.zeros(4))
    np.testing.assert_allclose(dx[3:6], 0.0, atol=1e-9)
    np.testing.assert_allclose(dx[10:12], 0.0, atol=1e-12)
    assert dx[12] == pytest.approx(-TABLE['k_q'] * omega**2 / DF.J_zz, rel=1e-12)


def test_vane_moments_follow_eq_1_36():
    omega = hover_fan_speed(DF)
    x = _hover_x(omega)
    ve2 = exit_velocity(TABLE['k_fan'] * omega**2, 0.0, TABLE['sigma_d'], TABLE['rho'],
                        np.pi * TABLE['R'] ** 2) ** 2
    base = _deriv(x, omega, np.zeros(4))
    roll = _deriv(x, omega, [0.1, 0.0, -0.1, 0.0])
    force = VANES['k_delta'] * ve2 * 0.1
    assert roll[10] == pytest.approx(-VANES['l_1'] * 2 * force / DF.J_xx, rel=1e-9)
    assert roll[4] - base[4] == pytest.approx(2 * force / DF.mass, rel=1e-9)  # F_y = F1 - F3
    pitch = _deriv(x, omega, [0.0, -0.1, 0.0, 0.1])
    assert pitch[11] == pytest.approx(VANES['l_1'] * 2 * force / DF.J_yy, rel=1e-9)
    yaw = _deriv(x, omega, [0.1] * 4)
    assert yaw[12] - base[12] == pytest.approx(VANES['l_2'] * 4 * force / DF.J_zz, rel=1e-9)
    clipped = _deriv(x, omega, [2.0, 0.0, 0.0, 0.0])           # beyond the 40 deg stall limit
    limit = _deriv(x, omega, [VANES['delta_max'], 0.0, 0.0, 0.0])
    assert clipped[10] == limit[10]


def test_fan_gyro_couples_pitch_rate_into_roll():
    omega = hover_fan_speed(DF)
    x = _hover_x(omega)
    x[11] = 0.5
    dx = _deriv(x, omega, np.zeros(4))
    expected = (-TABLE['J_fan'] * omega * 0.5 + (DF.J_yy - DF.J_zz) * 0.5 * 0.0) / DF.J_xx
    assert dx[10] == pytest.approx(expected, rel=1e-9)


def test_forward_flight_drag_and_lip_moment():
    omega = hover_fan_speed(DF)
    x = _hover_x(omega)
    x[3] = 5.0
    dx = _deriv(x, omega, np.zeros(4))
    rho, area = TABLE['rho'], np.pi * TABLE['R'] ** 2
    thrust = TABLE['k_fan'] * omega**2
    v_ind = np.sqrt(thrust * TABLE['sigma_d'] / (rho * area))           # (1-17), V_0 = 0
    drag = 0.5 * rho * TABLE['C_D_x'] * TABLE['S_x'] * 25.0 + v_ind * rho * area * 5.0
    assert dx[3] == pytest.approx(-drag / DF.mass, rel=1e-9)             # (1-20) + (1-30)
    lip = -TABLE['C_duct'] * rho * TABLE['R'] * 25.0                     # (1-31) as printed
    aero = -TABLE['l_a'] * 0.5 * rho * TABLE['C_D_x'] * TABLE['S_x'] * 25.0   # (1-21)
    assert dx[11] == pytest.approx((lip + aero) / DF.J_yy, rel=1e-9)
    t = np.arange(0, 0.2 + 1e-9, 1e-3)
    states = simulate_ducted_fan(DF, t, np.full(len(t) - 1, omega), np.zeros((len(t) - 1, 4)),
                                 x0=x)
    assert np.all(np.isfinite(states))
    assert states[-1, 11] < 0   # open loop the lip moment pitches it (no controller here)


def test_airframe_without_ducted_fan_table_is_refused():
    with pytest.raises(AirframeError, match='ducted_fan'):
        ducted_fan_params(load_airframe(AIRFRAMES / 'fx450.toml'))
