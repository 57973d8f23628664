"""logtool.optim against scipy.optimize: the same floats on the forms logtool calls."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import optimize

from logtool.optim import brentq, minimize_bounded, nelder_mead

SCALAR = (
    (lambda x: (x - 0.3) ** 2, (0.0, 1.0)),
    (lambda x: math.cos(3 * x) + 0.1 * x, (-2.0, 2.0)),
    (lambda x: abs(x - 0.71), (0.0, 1.0)),
    (lambda x: -math.exp(-x) * math.sin(5 * x), (np.log(0.005), np.log(0.5))),
    (lambda x: x, (1.0, 2.0)),          # the minimum on a bound
    (lambda x: 1.0, (0.0, 1.0)),        # flat
)


@pytest.mark.parametrize('case', range(len(SCALAR)))
@pytest.mark.parametrize('xatol', [1e-5, 1e-3, 1e-8])
def test_minimize_bounded_is_scipy_bounded_brent(case: int, xatol: float) -> None:
    func, bounds = SCALAR[case]
    ours = minimize_bounded(func, bounds, xatol=xatol)
    ref = optimize.minimize_scalar(func, bounds=bounds, method='bounded',
                                   options={'xatol': xatol})
    assert ours.x == float(ref.x)
    assert ours.fun == float(ref.fun)
    assert ours.nfev == ref.nfev
    assert ours.success == ref.success


def _rosen(x: np.ndarray) -> float:
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1 - x[:-1]) ** 2))


def _bowl(x: np.ndarray) -> float:
    return float((x[0] - 1.2) ** 2 + 3 * (x[1] + 0.4) ** 2 + 0.5 * (x[2] - 0.1) ** 4)


@pytest.mark.parametrize('func', [_rosen, _bowl])
@pytest.mark.parametrize('opts', [
    {},
    {'xatol': 2e-3, 'fatol': 1e-7, 'maxfev': 300},
    {'xatol': 1e-8, 'fatol': 1e-12, 'maxfev': 40},     # stops on function evaluations
    {'maxiter': 25},
])
@pytest.mark.parametrize('simplex', [False, True])
def test_nelder_mead_is_scipy_nelder_mead(func, opts: dict, simplex: bool) -> None:
    x0 = np.array([-0.5, 0.8, 0.3])
    if simplex:
        opts = {**opts, 'initial_simplex': x0 + np.array(
            [[0, 0, 0], [0.2, 0, 0], [0, 1.0, 0], [0, 0, -0.1]])}
    ours = nelder_mead(func, x0, **opts)
    ref = optimize.minimize(func, x0=x0, method='Nelder-Mead', options=opts)
    np.testing.assert_array_equal(ours.x, ref.x)
    assert ours.fun == ref.fun
    assert ours.nfev == ref.nfev
    assert ours.success == ref.success


ROOTS = (
    (lambda x: x ** 3 - 2 * x - 5, 2.0, 3.0),
    (lambda x: math.cos(x) - x, 0.0, 1.0),
    (lambda x: math.atan(x - 0.123), -5.0, 40.0),
    (lambda x: 20 * math.log10(1 / abs(complex(1, x) * complex(0.2, 0.05 * x))), 1e-6, 64.0),
    (lambda x: x - 1.0, 1.0, 3.0),       # a root on a bound
)


@pytest.mark.parametrize('case', range(len(ROOTS)))
def test_brentq_is_scipy_brentq(case: int) -> None:
    func, a, b = ROOTS[case]
    assert brentq(func, a, b) == optimize.brentq(func, a, b)
    assert brentq(func, a, b, xtol=1e-4) == optimize.brentq(func, a, b, xtol=1e-4)


def test_brentq_refuses_a_bracket_without_a_sign_change() -> None:
    with pytest.raises(ValueError, match='different signs'):
        brentq(lambda x: x * x + 1, -1.0, 1.0)
