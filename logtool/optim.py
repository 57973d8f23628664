"""The three scipy.optimize minimisers and root finder logtool uses, without scipy.optimize.

Importing scipy.optimize costs 0.25-0.35 s per process (it pulls in scipy.sparse.linalg,
scipy.spatial and scipy.special), more than some of the commands' work. These are scipy's own
algorithms ported operation for operation (scipy 1.17, BSD licence), so they return the same
floats; tests/test_optim.py compares them with scipy.optimize:

- `minimize_bounded`: `minimize_scalar(method='bounded')` (Brent's method on an interval,
  `fminbound`);
- `nelder_mead`: `minimize(method='Nelder-Mead')` without bounds;
- `brentq`: `brentq` (Brent's root finder, scipy's brentq.c).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from logtool.errors import LogtoolError


class Minimum(NamedTuple):
    """Where a minimiser stopped."""

    x: float | np.ndarray
    fun: float
    nfev: int
    success: bool


def minimize_bounded(func: Callable[[float], float], bounds: tuple[float, float], *,
                     xatol: float = 1e-5, maxiter: int = 500) -> Minimum:
    """The minimum of a scalar function on [lo, hi] (golden section with parabolic steps);
    scipy.optimize.minimize_scalar(func, bounds=bounds, method='bounded',
    options={'xatol': xatol, 'maxiter': maxiter})."""
    a, b = bounds
    if not (math.isfinite(a) and math.isfinite(b)) or a > b:
        msg = f'bounds must be finite with lo <= hi, got {bounds}'
        raise ValueError(msg)
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    fulc = a + golden_mean * (b - a)
    nfc, xf = fulc, fulc
    rat = e = 0.0
    x = xf
    fx = func(x)
    num = 1
    fu = np.inf
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * np.abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    flag = 0
    while np.abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = 1
        if np.abs(e) > tol1:   # try a parabolic fit
            golden = 0
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = np.abs(q)
            r = e
            e = rat
            if (np.abs(p) < np.abs(0.5 * q * r)) and (p > q * (a - xf)) and (p < q * (b - xf)):
                rat = (p + 0.0) / q
                x = xf + rat
                if ((x - a) < tol2) or ((b - x) < tol2):
                    si = np.sign(xm - xf) + ((xm - xf) == 0)
                    rat = tol1 * si
            else:
                golden = 1
        if golden:   # a golden-section step
            e = a - xf if xf >= xm else b - xf
            rat = golden_mean * e
        si = np.sign(rat) + (rat == 0)
        x = xf + si * np.maximum(np.abs(rat), tol1)
        fu = func(x)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if (fu <= fnfc) or (nfc == xf):
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif fu <= ffulc or fulc in (xf, nfc):
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * np.abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxiter:
            flag = 1
            break
    if np.isnan(xf) or np.isnan(fx) or np.isnan(fu):
        flag = 2
    return Minimum(float(xf), float(fx), num, flag == 0)


def nelder_mead(func: Callable[[np.ndarray], float], x0: np.ndarray, *,
                initial_simplex: np.ndarray | None = None, xatol: float = 1e-4,
                fatol: float = 1e-4, maxfev: int | None = None,
                maxiter: int | None = None) -> Minimum:
    """The downhill simplex minimum of func from x0; scipy.optimize.minimize(func, x0,
    method='Nelder-Mead', options={...}) with the same options, no bounds."""
    x0 = np.asarray(np.atleast_1d(x0).flatten(), dtype=np.float64)
    n = len(x0)
    if initial_simplex is None:
        sim = np.empty((n + 1, n), dtype=x0.dtype)
        sim[0] = x0
        for k in range(n):
            y = np.array(x0, copy=True)
            y[k] = (1 + 0.05) * y[k] if y[k] != 0 else 0.00025
            sim[k + 1] = y
    else:
        sim = np.asarray(np.atleast_2d(initial_simplex).copy(), dtype=np.float64)
        if sim.shape != (n + 1, n):
            msg = f'initial_simplex must have shape ({n + 1}, {n}), got {sim.shape}'
            raise ValueError(msg)
    if maxiter is None and maxfev is None:
        maxiter = maxfev = n * 200
    elif maxiter is None:
        maxiter = n * 200 if maxfev == np.inf else np.inf
    elif maxfev is None:
        maxfev = n * 200 if maxiter == np.inf else np.inf
    rho, chi, psi, sigma = 1, 2, 0.5, 0.5
    calls = [0]

    class _Spent(Exception):
        """maxfev function calls are spent (scipy's _MaxFuncCallError)."""

    def f(x: np.ndarray) -> float:
        if calls[0] >= maxfev:
            raise _Spent
        calls[0] += 1
        fx = func(np.copy(x))
        return fx if np.isscalar(fx) else np.asarray(fx).item()

    fsim = np.full((n + 1,), np.inf, dtype=float)
    try:
        for k in range(n + 1):
            fsim[k] = f(sim[k])
    except _Spent:   # the budget ran out on the first simplex: sort what was evaluated
        pass
    finally:
        ind = np.argsort(fsim)
        sim = np.take(sim, ind, 0)
        fsim = np.take(fsim, ind, 0)
    ind = np.argsort(fsim)
    fsim = np.take(fsim, ind, 0)
    sim = np.take(sim, ind, 0)
    iterations = 1
    while calls[0] < maxfev and iterations < maxiter:
        try:
            if (np.max(np.ravel(np.abs(sim[1:] - sim[0]))) <= xatol
                    and np.max(np.abs(fsim[0] - fsim[1:])) <= fatol):
                break
            xbar = np.add.reduce(sim[:-1], 0) / n
            xr = (1 + rho) * xbar - rho * sim[-1]
            fxr = f(xr)
            shrink = False
            if fxr < fsim[0]:
                xe = (1 + rho * chi) * xbar - rho * chi * sim[-1]
                fxe = f(xe)
                if fxe < fxr:
                    sim[-1], fsim[-1] = xe, fxe
                else:
                    sim[-1], fsim[-1] = xr, fxr
            elif fxr < fsim[-2]:
                sim[-1], fsim[-1] = xr, fxr
            elif fxr < fsim[-1]:   # outside contraction
                xc = (1 + psi * rho) * xbar - psi * rho * sim[-1]
                fxc = f(xc)
                if fxc <= fxr:
                    sim[-1], fsim[-1] = xc, fxc
                else:
                    shrink = True
            else:   # inside contraction
                xcc = (1 - psi) * xbar + psi * sim[-1]
                fxcc = f(xcc)
                if fxcc < fsim[-1]:
                    sim[-1], fsim[-1] = xcc, fxcc
                else:
                    shrink = True
            if shrink:
                for j in range(1, n + 1):
                    sim[j] = sim[0] + sigma * (sim[j] - sim[0])
                    fsim[j] = f(sim[j])
            iterations += 1
        except _Spent:   # the budget ran out mid-step: the loop condition ends it
            pass
        ind = np.argsort(fsim)
        sim = np.take(sim, ind, 0)
        fsim = np.take(fsim, ind, 0)
    return Minimum(sim[0], float(np.min(fsim)), calls[0],
                   calls[0] < maxfev and iterations < maxiter)


def brentq(func: Callable[[float], float], a: float, b: float, *, xtol: float = 2e-12,
           rtol: float = 8.881784197001252e-16, maxiter: int = 100) -> float:
    """A root of func in [a, b], where func(a) and func(b) differ in sign (Brent's method);
    scipy.optimize.brentq with the same tolerances.

    Raises:
        ValueError: func(a) and func(b) have the same sign.
        LogtoolError: No convergence in maxiter iterations.
    """
    xpre, xcur = float(a), float(b)
    xblk = fblk = spre = scur = 0.0
    fpre, fcur = float(func(xpre)), float(func(xcur))
    if math.isnan(fpre) or math.isnan(fcur):
        msg = 'brentq: the function is NaN at a bound'
        raise ValueError(msg)
    if fpre == 0:
        return xpre
    if fcur == 0:
        return xcur
    if math.copysign(1.0, fpre) == math.copysign(1.0, fcur):
        msg = 'f(a) and f(b) must have different signs'
        raise ValueError(msg)
    for _ in range(maxiter):
        if fpre != 0 and fcur != 0 and math.copysign(1.0, fpre) != math.copysign(1.0, fcur):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:   # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:   # extrapolate
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):
                spre, scur = scur, stry   # a good short step
            else:
                spre = scur = sbis
        else:
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        xcur += scur if abs(scur) > delta else (delta if sbis > 0 else -delta)
        fcur = float(func(xcur))
        if math.isnan(fcur):
            msg = 'brentq: the function is NaN inside the bracket'
            raise ValueError(msg)
    msg = f'brentq: no root within {maxiter} iterations'
    raise LogtoolError(msg)
