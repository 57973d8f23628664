"""Compiled inner loops of the motor fit (identification.motor): the first-order lag through
the thrust curve, and its interpolation to the RPM sample times.

Both reproduce the numpy / scipy.signal.lfilter arithmetic operation for operation, so the
fit's results do not depend on which runs.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def lag_response(sigma: np.ndarray, f: float, a: float) -> np.ndarray:
    """ZOH-exact first-order response g[i] = a g[i-1] + (1 - a) h[i-1], g[0] = h[0], of each
    column of h = sqrt(f s^2 + (1 - f) s) (s itself at f = 1), sigma shape (n, N), a =
    exp(-dt / T_m): scipy.signal.lfilter([0, 1 - a], [1, -a], h, zi=h[0]) (its transposed
    direct form, the same rounding)."""
    n, m = sigma.shape
    out = np.empty((n, m))
    b1 = 1.0 - a
    g1 = 1.0 - f
    z = np.empty(m)   # the rotors' recursions side by side (independent chains, row order)
    for i in range(n):
        for j in range(m):
            s = sigma[i, j]
            h = s if f == 1.0 else np.sqrt(max(f * s * s + g1 * s, 0.0))
            if i == 0:
                z[j] = h
            y = z[j]
            out[i, j] = y
            z[j] = h * b1 - y * (-a)
    return out


@njit(cache=True)
def interpolate_rows(g: np.ndarray, pos: np.ndarray, shift: float) -> np.ndarray:
    """Rows of g (n, N) linearly interpolated at the fractional positions pos - shift (clipped
    to the grid), flattened rotor-minor: shape (len(pos) * N,)."""
    n, m = g.shape
    k = len(pos)
    out = np.empty(k * m)
    top = n - 1.000001
    for r in range(k):
        p = min(max(pos[r] - shift, 0.0), top)
        i0 = int(p)
        fr = p - i0
        for j in range(m):
            out[r * m + j] = (1 - fr) * g[i0, j] + fr * g[i0 + 1, j]
    return out


@njit(cache=True)
def curve_shape(sigma: np.ndarray, f: float) -> np.ndarray:
    """sqrt(max((s^2 - s) f + s, 0)) elementwise (motor_integral._shape's rounding), one pass."""
    flat = sigma.ravel()
    out = np.empty(flat.size)
    for i in range(flat.size):
        s = flat[i]
        out[i] = np.sqrt(max((s * s - s) * f + s, 0.0))
    return out.reshape(sigma.shape)
