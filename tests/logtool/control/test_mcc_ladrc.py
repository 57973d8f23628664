"""MCC (000), tau-Sigma conversion, TD/LESO/LADRC/MC-LADRC (001)."""

from __future__ import annotations

import numpy as np
import pytest

from logtool.control.ladrc import Ladrc, Leso, TrackingDifferentiator, fhan, nozzle_torque
from logtool.control.mcc import Mcc3, position_p, table6_channel, throttles
from logtool.control.mixer import QUAD_X_MATRIX as MIX
from logtool.control.mixer import tau_sigma_gains


def test_mcc3_rule_and_error_poles() -> None:
    mcc = Mcc3.from_bandwidth(a_h=10.0, a_c=2.3, c=4.0, b=1 / 0.0039)
    assert (mcc.k_p, mcc.k_d) == (16.0, 8.0)
    np.testing.assert_allclose(np.linalg.eigvals(mcc.error_matrix()), [-4.0, -4.0], atol=1e-6)


def test_table6_flown_mcc_gains_fit_neither_reading() -> None:
    """E000-12: k_p = k_d = 16 under s^2 + k_d s + k_p gives poles -1.072 and -14.928."""
    roll = table6_channel('FX200', 'roll')
    assert isinstance(roll, Mcc3)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(roll.error_matrix()).real),
                               [-14.928, -1.072], atol=1e-3)


def test_mcc3_tracks_a_step_on_a_disturbed_double_integrator() -> None:
    """Roll channel J phi'' = tau + d: MCC rejects the unknown constant d (FX200 inertia)."""
    dt, j = 0.004, 0.0039
    mcc = Mcc3.from_bandwidth(a_h=10.0, a_c=5.0, c=6.0, b=1 / j)
    n = 2500
    ref = np.where(np.arange(n) * dt > 1.0, 0.2, 0.0)
    phi = p = 0.0
    d = 0.01  # N m unknown disturbance
    log_phi, log_f = np.empty(n), np.empty(n)
    one = np.zeros(1)
    for k in range(n):
        out = mcc.run(ref[k:k + 1], np.array([phi]), np.array([p]), dt)
        one[0] = out['u'][0]
        log_phi[k], log_f[k] = phi, out['f_hat'][0]
        phi, p = phi + dt * p, p + dt * (one[0] + d) / j
    assert abs(log_phi[-1] - 0.2) < 1e-3
    np.testing.assert_allclose(log_f[-1], d / j, rtol=1e-3)  # f_hat -> d / J [rad/s^2]


def test_mcc_run_is_identical_in_one_call_or_many() -> None:
    rng = np.random.default_rng(0)
    y_r, y, yd = rng.normal(size=(3, 400))
    a = table6_channel('FX450', 'roll')
    b = table6_channel('FX450', 'roll')
    whole = a.run(y_r, y, yd, 0.004)
    parts = [b.run(y_r[i:i + 100], y[i:i + 100], yd[i:i + 100], 0.004) for i in range(0, 400, 100)]
    np.testing.assert_allclose(whole['u'], np.concatenate([p['u'] for p in parts]))
    a.reset()
    np.testing.assert_allclose(a.run(y_r, y, yd, 0.004)['f_hat'], whole['f_hat'])


def test_tau_sigma_gains_reproduce_fx200_table() -> None:
    """Eq. (3-37) with Table 3 (FX200) reproduces the flown 0.04058 / 0.574 / 2.17248."""
    g = tau_sigma_gains(2.2e-6, 4.11e-8, 1673.29, 0.1).as_array()
    np.testing.assert_allclose(g, [0.040586, 0.57397, 0.57397, 2.17248], rtol=1e-4)


def test_throttles_invert_the_quad_x_matrix() -> None:
    np.testing.assert_allclose(MIX @ MIX.T, 4 * np.eye(4))
    sigma = np.array([[0.4, 0.5, 0.45, 0.55]])
    sigma_cap = 0.25 * sigma @ MIX.T                       # Sigma = M sigma / 4 (3-34)
    gains = np.array([0.04, 0.5, 0.5, 2.0])
    np.testing.assert_allclose(throttles(sigma_cap / gains, gains), sigma)
    assert throttles(np.array([[100.0, 0, 0, 0]]), gains).max() == 1.0  # clipped to [0, 1]


def test_position_p() -> None:
    np.testing.assert_allclose(position_p(np.array([1.0, 2.0]), np.array([0.5, 2.5]), 0.8, 0.1),
                               [0.5, -0.3])


@pytest.mark.parametrize('omega_o', [5.0, 40.0])
def test_leso_poles_at_minus_omega_o(omega_o: float) -> None:
    leso = Leso(omega_o, b=10.0)
    np.testing.assert_allclose(np.real(np.poly(leso.error_matrix())), np.poly([-omega_o] * 3),
                               rtol=1e-12)
    dt = 0.001
    cols = []
    for i in range(3):
        leso.state[:] = np.eye(3)[i]
        leso.run(np.zeros(1), np.zeros(1), dt)
        cols.append(leso.state.copy())
    np.testing.assert_allclose(np.real(np.poly(np.column_stack(cols))),
                               np.poly([1 - dt * omega_o] * 3), atol=1e-12)


def test_fhan_td_reaches_a_step_with_bounded_acceleration() -> None:
    dt, r = 0.001, 20.0
    td = TrackingDifferentiator(r=r, h=0.01)
    out = td.run(np.ones(4000), dt)
    acc = np.diff(out[:, 1]) / dt
    assert np.max(np.abs(acc)) <= r * (1 + 1e-9)
    assert abs(out[-1, 0] - 1.0) < 1e-4 and abs(out[-1, 1]) < 1e-3
    assert out[:, 0].max() < 1.0 + 5e-3                  # (near) time-optimal, no overshoot
    t_reach = np.argmax(out[:, 0] > 0.99) * dt
    assert t_reach < 1.2 * 2 / np.sqrt(r)                 # bang-bang time 2 sqrt(1/r)
    assert fhan(0.0, 0.0, r, 0.01) == 0.0


def test_nozzle_torque_reproduces_paper_value() -> None:
    np.testing.assert_allclose(nozzle_torque(20000.0, 20000.0, 7.5e-5), -12.566, atol=1e-3)


def _yaw_loop(ctrl: Ladrc, w0_known: float, w_true: np.ndarray, j: float, dt: float) -> np.ndarray:
    psi = r = 0.0
    out = np.empty(len(w_true))
    ref = np.zeros(1)
    for k in range(len(w_true)):
        u = ctrl.run(ref, np.array([psi]), dt, w0=np.array([w0_known * (k * dt >= 10.0)]))['u'][0]
        out[k] = psi
        psi, r = psi + dt * r, r + dt * (u + w_true[k]) / j
    return out


def test_mc_ladrc_rejects_a_known_nozzle_torque_better_than_ladrc() -> None:
    dt, j = 0.002, 0.5
    t = np.arange(0.0, 14.0, dt)
    w0 = -12.56
    w_true = np.where(t >= 10.0, w0, 0.0)

    def make() -> Ladrc:
        return Ladrc.from_bandwidth(omega_o=20.0, omega_c=5.0, b=1 / j, r=50.0, h=0.01,
                                    u_min=-40.0, u_max=40.0)

    plain = _yaw_loop(make(), 0.0, w_true, j, dt)
    mc = _yaw_loop(make(), w0, w_true, j, dt)
    peak_plain, peak_mc = np.abs(plain).max(), np.abs(mc).max()
    assert peak_mc < 1e-6 < peak_plain
    assert abs(plain[-1]) < 0.01 * peak_plain             # LADRC still recovers via the LESO
