"""HOD and CFO of manual 000: placed poles (continuous and discrete kernels), type-III CFO."""

from __future__ import annotations

import numpy as np
import pytest

from logtool.control.cfo import Cfo2, Cfo3
from logtool.control.hod import Hod

DT = 0.004


def _char(a: np.ndarray) -> np.ndarray:
    return np.real(np.poly(a))


def _kernel_map(step, n: int) -> np.ndarray:
    """Transition matrix of a linear one-step kernel, column by column from basis states."""
    cols = []
    for i in range(n):
        z = np.zeros(n)
        z[i] = 1.0
        step(z)
        cols.append(z.copy())
    return np.column_stack(cols)


@pytest.mark.parametrize(('order', 'a_h'), [(3, 10.0), (2, 5.0), (3, 2.0)])
def test_hod_error_dynamics_have_placed_poles(order: int, a_h: float) -> None:
    hod = Hod.from_bandwidth(a_h, order)
    np.testing.assert_allclose(_char(hod.error_matrix()), np.poly([-a_h] * order), rtol=1e-12)

    def step(z: np.ndarray) -> None:
        hod.state[:] = z
        hod.run(np.zeros(1), DT)
        z[:] = hod.state

    m = _kernel_map(step, order)
    np.testing.assert_allclose(m, hod.discrete_matrix(DT), atol=1e-12)
    np.testing.assert_allclose(_char(m), np.poly([1.0 - DT * a_h] * order), atol=1e-12)


def test_hod_table6_values_are_the_documented_rules() -> None:
    assert Hod.from_bandwidth(10.0, 3).gains == (30.0, 300.0, 1000.0)
    np.testing.assert_allclose(Hod.flown_second_order(5.0).gains, (20.0, 75.0))
    np.testing.assert_allclose(Hod.flown_second_order(8.0).gains, (32.0, 192.0))


def test_hod_differentiates_a_sine() -> None:
    t = np.arange(0, 10, 0.001)
    hod = Hod.from_bandwidth(30.0, 3)
    hod.reset(0.0)
    out = hod.run(np.sin(t), 0.001)
    late = t > 3
    np.testing.assert_allclose(out[late, 1], np.cos(t[late]), atol=2e-3)
    np.testing.assert_allclose(out[late, 2], -np.sin(t[late]), atol=2e-2)


@pytest.mark.parametrize('a_c', [1.0, 2.3, 10.0])
def test_cfo3_error_dynamics_have_placed_poles(a_c: float) -> None:
    cfo = Cfo3.from_bandwidth(a_c, b=50.0)
    poles = [-a_c, -4 * a_c, -4 * a_c]
    np.testing.assert_allclose(_char(cfo.error_matrix()), np.poly(poles), rtol=1e-12)

    def step(z: np.ndarray) -> None:  # measurements and input zero: z follows the error map
        cfo.state[:] = z
        cfo.run(np.zeros(1), np.zeros(1), np.zeros(1), DT)
        z[:] = cfo.state

    m = _kernel_map(step, 3)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(m).real),
                               np.sort(1.0 + DT * np.array(poles)), atol=1e-4)
    np.testing.assert_allclose(_char(m), np.poly(1.0 + DT * np.array(poles)), atol=1e-12)


def test_cfo3_table6_values_and_rounded_lambda() -> None:
    cfo = Cfo3.from_bandwidth(2.3, 1 / 0.0039)
    np.testing.assert_allclose((cfo.l_c1, cfo.l_c2, cfo.lam), (20.7, 63.48, 4 * 2.3 / 3))
    flown = Cfo3(20.7, 63.48, 3.0, 1 / 0.0039)  # Table 6 rounds lambda to 3 (digest 1.16)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(flown.error_matrix()).real),
                               [-10.317, -8.106, -2.277], atol=2e-3)
    back = Cfo3.from_poles([-2.3, -9.2, -9.2], 1.0)
    np.testing.assert_allclose((back.l_c1, back.l_c2, back.lam), (20.7, 63.48, 3.0667), rtol=1e-3)
    with pytest.raises(ValueError, match='not reachable'):
        Cfo3.from_poles([-10.0, -0.1 + 1j, -0.1 - 1j], 1.0)


@pytest.mark.parametrize(('a_c', 'lc', 'lam'), [(6.0, 12.0, 3.0)])
def test_cfo2_poles(a_c: float, lc: float, lam: float) -> None:
    cfo = Cfo2.from_bandwidth(a_c, b=1.0)
    assert (cfo.l_c, cfo.lam) == (lc, lam)
    np.testing.assert_allclose(_char(cfo.error_matrix()), np.poly([-a_c, -a_c]), rtol=1e-12)
    flown = Cfo2(12.0, 2.25, 1.0)  # (s + 3)(s + 9), digest 1.16
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(flown.error_matrix()).real), [-9, -3])

    def step(z: np.ndarray) -> None:
        cfo.state[:] = z
        cfo.run(np.zeros(1), np.zeros(1), DT)
        z[:] = cfo.state

    np.testing.assert_allclose(_char(_kernel_map(step, 2)), np.poly([1 - DT * a_c] * 2),
                               atol=1e-12)


def _cfo_closed_loop(f: np.ndarray, dt: float, b: float = 20.0) -> np.ndarray:
    """Double integrator y'' = f + b u under MCC-like PD with CFO compensation (Euler plant)."""
    cfo = Cfo3.from_bandwidth(3.0, b)
    x1 = x2 = 0.0
    err = np.empty(len(f))
    one = np.zeros(1)
    for k in range(len(f)):
        f_hat = cfo.state[2] + cfo.l_c2 * (x1 - cfo.state[0]) + cfo.l_c1 * (x2 - cfo.state[1])
        u = (-4.0 * x1 - 4.0 * x2 - f_hat) / b
        err[k] = f[k] - f_hat
        one[0] = u
        cfo.run(np.array([x1]), np.array([x2]), one, dt)
        x1, x2 = x1 + dt * x2, x2 + dt * (f[k] + b * u)
    return err


@pytest.mark.parametrize('kind', ['constant', 'ramp', 'parabola'])
def test_cfo3_type_three_zero_steady_state_error(kind: str) -> None:
    dt = 0.002
    t = np.arange(0.0, 40.0, dt)
    f = {'constant': np.full_like(t, 2.0), 'ramp': 0.5 * t, 'parabola': 0.05 * t**2}[kind]
    err = _cfo_closed_loop(f, dt)
    assert abs(err[-1]) < 1e-6 * max(1.0, abs(f[-1]))
    assert np.max(np.abs(err[t > 30])) < 1e-5 * max(1.0, abs(f[-1]))


def test_cfo3_cubic_disturbance_gives_a_bounded_nonzero_error() -> None:
    dt = 0.002
    t = np.arange(0.0, 40.0, dt)
    err = _cfo_closed_loop(0.01 * t**3, dt)
    late = err[t > 30]
    # e3 = s^3 / det(sI - A_c) F: a cubic leaves f''' / (lambda l_c2) = 6 c / (16 a_c^3)
    np.testing.assert_allclose(late, 6 * 0.01 / (16 * 3.0**3), rtol=1e-6)
