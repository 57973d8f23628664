"""Priority allocation (LP 2-60) against HiGHS, the 003 figure 2-8 set-up, INDI, filters."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.signal import butter

from logtool.control.allocation import (
    DFUAV_B,
    PriorityAllocator,
    decouple,
    tiltrotor_allocate,
    tiltrotor_effectiveness,
)
from logtool.control.indi import IndiRate, butter2, butter_run, indi_position, so3_error

DEG = np.pi / 180
LO = np.array([-15.0, -30.0, -40.0, -40.0]) * DEG   # 003 2.4.1.2: 40 deg minus the biases
HI = -LO
BIAS = np.array([25.0, 10.0, 0.0, 0.0]) * DEG


def _highs_alpha(b: np.ndarray, lo: np.ndarray, hi: np.ndarray, nu_i: np.ndarray,
                 nu_f: np.ndarray) -> float | None:
    """Reference: max alpha s.t. B delta - alpha nu_f = nu_i, box, 0 <= alpha <= 1 (HiGHS)."""
    p = b.shape[1]
    res = linprog(np.r_[np.zeros(p), -1.0], A_eq=np.c_[b, -nu_f], b_eq=nu_i,
                  bounds=[*zip(lo, hi, strict=True), (0.0, 1.0)], method='highs')
    return float(res.x[-1]) if res.status == 0 else None


def test_priority_allocation_matches_highs_on_random_demands() -> None:
    rng = np.random.default_rng(1)
    alloc = PriorityAllocator(DFUAV_B, LO, HI)
    nu_i = rng.uniform(-15, 15, size=(300, 3)) * DEG
    nu_f = rng.uniform(-30, 30, size=(300, 3)) * DEG
    delta, alpha, status = alloc.allocate(nu_i, nu_f)
    checked = 0
    for k in range(300):
        ref = _highs_alpha(DFUAV_B, LO, HI, nu_i[k], nu_f[k])
        if ref is None:
            assert status[k] != 0
            continue
        checked += 1
        assert status[k] == 0
        assert alpha[k] == pytest.approx(ref, abs=1e-7)
        np.testing.assert_allclose(DFUAV_B @ delta[k], nu_i[k] + alpha[k] * nu_f[k], atol=1e-9)
        assert np.all(delta[k] >= LO - 1e-12) and np.all(delta[k] <= HI + 1e-12)
    assert checked > 100


def test_priority_allocation_digest_demo() -> None:
    """Digest 4.12 demo: nu_i = -B bias; nu_f [10, 10, 5] -> alpha 1; [20, -15, 10] -> 0.75."""
    alloc = PriorityAllocator(DFUAV_B, LO, HI)
    nu_i = -DFUAV_B @ BIAS
    np.testing.assert_allclose(nu_i / DEG, [12.5, 5.0, -8.75])
    d, a, _ = alloc.allocate(nu_i, np.array([10.0, 10.0, 5.0]) * DEG)
    assert a[0] == pytest.approx(1.0)
    np.testing.assert_allclose(d[0] / DEG, [-15.0, -30.0, 30.0, 0.0], atol=1e-9)
    _, a, _ = alloc.allocate(nu_i, np.array([20.0, -15.0, 10.0]) * DEG)
    assert a[0] == pytest.approx(0.75)
    pinv = alloc.allocate_pinv(nu_i)                  # B+ nu_i violates vane 1 (E003-16)
    np.testing.assert_allclose((alloc.pinv @ nu_i) / DEG, [-21.25, -13.75, 3.75, -3.75])
    assert np.abs(alloc.error(nu_i, pinv)).max() > 1 * DEG


def _rate_sim(priority: bool, k_omega: tuple[float, float, float] = (0.3, 0.3, 0.18)
              ) -> dict[str, np.ndarray]:
    """003 2.4.1.2: vane biases 25 / 10 deg from t = 1 s, limits 15 / 30 / 40 / 40 deg, 2 s at
    0.01 s, attitude references 0 (attitude P K_R = 5.5 / 5.5 / 5.0, small angles); DFUAV rate
    dynamics omega' = H Omega^2 B (delta + bias) at the reported hover 800 rad/s."""
    dt, fan = 0.01, 800.0
    law = IndiRate(limits=np.vstack([LO, HI]), priority=priority, feedback_in_nu=True,
                   k_omega=k_omega, cutoff_hz=30.0)
    h = law.h_vane
    n = 200
    omega = np.zeros((n, 3))
    w = np.zeros(3)
    att = np.zeros(3)
    k_r = np.array([5.5, 5.5, 5.0])
    wd_hist = np.zeros((n, 3))
    out_cols: dict[str, list[float]] = {}
    hist = np.zeros((n, 3))
    for k in range(n):
        hist[k] = w
        wd_hist[k] = -k_r * att
        res = law.run(hist[k:k + 1], wd_hist[k:k + 1], np.full(1, fan), np.full(1, fan), dt)
        delta = np.array([res[f'delta{i}'][-1] for i in range(1, 5)])
        for key in ('alpha', 'status', 'alloc_error', 'nu_i_roll', 'nu_i_pitch', 'nu_i_yaw'):
            out_cols.setdefault(key, []).append(res[key][-1])
        bias = BIAS if k * dt >= 1.0 else np.zeros(4)
        att = att + dt * w
        w = w + dt * h * fan**2 * (DFUAV_B @ (delta + bias))
        omega[k] = att
    return {k: np.asarray(v) for k, v in out_cols.items()} | {'omega': omega}


@pytest.mark.parametrize(('k_omega', 'scaled'), [((0.3, 0.3, 0.18), False),
                                                 ((3.0, 3.0, 1.8), True)])
def test_priority_allocation_keeps_indi_part_and_beats_pinv_in_fig_2_8_setup(
        k_omega: tuple[float, float, float], scaled: bool) -> None:
    """Table 2-1 gains, and 10x gains where the feedback demand exceeds the reduced limits;
    200 ticks of 0.01 s as in 003, the INDI kernel stepped one tick at a time."""
    prio = _rate_sim(True, k_omega)
    pinv = _rate_sim(False, k_omega)
    # status 0: B delta = nu_i + alpha nu_f exactly, so e_i = nu_i - B delta' = 0 on every tick
    assert np.all(prio['status'] == 0)
    late = slice(100, 200)
    assert bool(prio['alpha'][late].min() < 0.9) == scaled  # feedback part scaled (or not)
    assert prio['alloc_error'][late].sum() < pinv['alloc_error'][late].sum()
    assert np.abs(prio['omega'][late]).max() < np.abs(pinv['omega'][late]).max()


def test_indi_run_in_pieces_equals_one_run() -> None:
    rng = np.random.default_rng(3)
    w, wd = rng.normal(0, 0.3, (2, 300, 3))
    fan = np.full(300, 800.0)
    a, b = IndiRate(feedback_in_nu=True), IndiRate(feedback_in_nu=True)
    whole = a.run(w, wd, fan, fan, 0.01)
    parts = [b.run(w[i:i + 50], wd[i:i + 50], fan[i:i + 50], fan[i:i + 50], 0.01)
             for i in range(0, 300, 50)]
    for key in ('delta1', 'alpha', 'nu_i_roll', 'nu_f_yaw'):
        np.testing.assert_allclose(whole[key], np.concatenate([p[key] for p in parts]))
    a.reset()
    np.testing.assert_allclose(a.run(w, wd, fan, fan, 0.01)['delta3'], whole['delta3'])


def test_butter2_matches_scipy_and_digest_table() -> None:
    for fs in (100.0, 500.0, 1000.0):
        b, a = butter(2, 30.0, fs=fs)
        np.testing.assert_allclose(butter2(30.0, fs), np.r_[b, a[1:]], rtol=1e-10)
    np.testing.assert_allclose(butter2(30.0, 100.0), [0.391336, 0.782672, 0.391336, 0.369527,
                                                      0.195816], atol=1e-6)
    y = butter_run(np.ones((50, 2)), butter2(30.0, 1000.0))
    np.testing.assert_allclose(y, 1.0)               # unit DC gain, starts in steady state


def test_so3_error_small_rotation_and_antisymmetry() -> None:
    a = 0.1
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    e = so3_error(rx, np.eye(3))
    np.testing.assert_allclose(e, [np.sin(a), 0, 0], atol=1e-12)
    np.testing.assert_allclose(so3_error(np.eye(3), rx), -e)


def test_indi_position_hover_gives_hover_fan_speed() -> None:
    m, k_fan, g = 1.85, 9.9796e-6, 9.81
    z = np.zeros((1, 3))
    a_u = np.array([[0.0, 0.0, -g]])                 # hover: thrust acceleration balances g
    out = indi_position(z, z, z, z, z, np.zeros((1, 3)), a_u, np.ones(3), np.ones(3), m, k_fan)
    np.testing.assert_allclose(out['fan_d'], np.sqrt(m * g / k_fan))   # 1348 rad/s (digest 4.7)
    np.testing.assert_allclose(out['z_bd'], [[0, 0, 1]])


def test_tiltrotor_allocation_round_trip() -> None:
    a = tiltrotor_effectiveness(3e-5, 2e-5, 5e-7, 4e-7, 0.1, 0.4, 1.4)
    wrench = np.array([[300.0, 2.0, -3.0, 1.0]])
    cmd = tiltrotor_allocate(a, wrench)
    n1, n2, n3, n4, a2, a3 = cmd[0]
    nvec = [n1**2, np.sin(a2) * n2**2, np.cos(a2) * n2**2, np.sin(a3) * n3**2,
            np.cos(a3) * n3**2, n4**2]
    np.testing.assert_allclose(a @ nvec, wrench[0], rtol=1e-9)


def test_decoupling_round_trip() -> None:
    """Eq. (24) [corrected, E001-09] inverts eq. (23): (phi, theta) = (-0.15, 0.10)."""
    m, g, fz, psi = 30.0, 9.81, 320.0, 0.7
    phi, th = -0.15, 0.10
    fx = (np.sin(phi) * np.cos(psi) + np.sin(th) * np.cos(phi) * np.sin(psi)) * fz
    fy = (np.sin(phi) * np.sin(psi) - np.sin(th) * np.cos(phi) * np.cos(psi)) * fz
    fzn = np.cos(th) * np.cos(phi) * fz - m * g
    out = decouple(np.array([[fx, fy, fzn]]), np.array([psi]), m, g)
    np.testing.assert_allclose(out[0], [th, phi, fz], rtol=1e-12)
