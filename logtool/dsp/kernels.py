"""Numba kernels of logtool.dsp: the recursive filters and peak walks, float64 only.

Each kernel repeats the arithmetic of the scipy routine it mirrors operation for operation
(scipy.signal's C/Cython loops), so the results agree to rounding. Signals are (n, m): n
samples along axis 0, m independent columns. This module imports numba; logtool.dsp imports it
only inside the functions that need it (the CLI's start-up stays numba-free).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def lfilter_cols(b: np.ndarray, a: np.ndarray, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """scipy.signal.lfilter's direct form II transposed along axis 0 of x (n, m).

    b, a: equal length K + 1, a[0] == 1 (normalised). z (K, m): the state, updated in place to
    the final state. Returns y (n, m).
    """
    n, m = x.shape
    order = b.shape[0] - 1
    y = np.empty_like(x)
    for k in range(n):
        for j in range(m):
            xk = x[k, j]
            if order == 0:
                y[k, j] = xk * b[0]
                continue
            yk = z[0, j] + b[0] * xk
            for i in range(order - 1):
                z[i, j] = z[i + 1, j] + xk * b[i + 1] - yk * a[i + 1]
            z[order - 1, j] = xk * b[order] - yk * a[order]
            y[k, j] = yk
    return y


@njit(cache=True)
def sosfilt_cols(sos: np.ndarray, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """scipy.signal.sosfilt's biquad cascade (each section direct form II transposed) along
    axis 0 of x (n, m). sos (S, 6) with sos[:, 3] == 1; z (S, 2, m): the state, updated in
    place. Returns y (n, m)."""
    n, m = x.shape
    y = np.empty_like(x)
    for k in range(n):
        for j in range(m):
            xc = x[k, j]
            for s in range(sos.shape[0]):
                xn = sos[s, 0] * xc + z[s, 0, j]
                z[s, 0, j] = sos[s, 1] * xc - sos[s, 4] * xn + z[s, 1, j]
                z[s, 1, j] = sos[s, 2] * xc - sos[s, 5] * xn
                xc = xn
            y[k, j] = xc
    return y


@njit(cache=True)
def sosfiltfilt_cols(sos: np.ndarray, zi: np.ndarray, x: np.ndarray, pad: int) -> np.ndarray:
    """scipy.signal.sosfiltfilt (padtype 'odd') along axis 0 of x (n, m), n > pad: odd
    extension by pad samples each end, a forward and a backward pass each started at the
    sosfilt_zi state zi (S, 2) times the first sample it sees. Returns the backward pass
    (n + 2 pad, m) in its own (reversed) time order: the result is its [::-1][pad:pad + n]."""
    n, m = x.shape
    ext = np.empty((n + 2 * pad, m))
    for k in range(pad):
        for j in range(m):
            ext[k, j] = 2.0 * x[0, j] - x[pad - k, j]
            ext[n + pad + k, j] = 2.0 * x[n - 1, j] - x[n - 2 - k, j]
    ext[pad:pad + n] = x
    z = np.empty((sos.shape[0], 2, m))
    for s in range(sos.shape[0]):
        for j in range(m):
            z[s, 0, j] = zi[s, 0] * ext[0, j]
            z[s, 1, j] = zi[s, 1] * ext[0, j]
    y = sosfilt_cols(sos, ext, z)
    back = np.ascontiguousarray(y[::-1])
    for s in range(sos.shape[0]):
        for j in range(m):
            z[s, 0, j] = zi[s, 0] * back[0, j]
            z[s, 1, j] = zi[s, 1] * back[0, j]
    return sosfilt_cols(sos, back, z)


@njit(cache=True)
def local_maxima(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """scipy.signal._peak_finding_utils._local_maxima_1d: (midpoints, left_edges,
    right_edges) of the strict local maxima of x, flat tops counted once at their middle."""
    n = x.shape[0]
    mid = np.empty(n // 2, np.intp)
    left = np.empty(n // 2, np.intp)
    right = np.empty(n // 2, np.intp)
    m = 0
    i = 1
    i_max = n - 1
    while i < i_max:
        if x[i - 1] < x[i]:
            ahead = i + 1
            while ahead < i_max and x[ahead] == x[i]:
                ahead += 1
            if x[ahead] < x[i]:
                left[m] = i
                right[m] = ahead - 1
                mid[m] = (i + ahead - 1) // 2
                m += 1
                i = ahead
        i += 1
    return mid[:m].copy(), left[:m].copy(), right[:m].copy()


@njit(cache=True)
def prominences(x: np.ndarray, peaks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """scipy.signal.peak_prominences without wlen: (prominences, left_bases, right_bases)."""
    p = peaks.shape[0]
    prom = np.empty(p)
    lb = np.empty(p, np.intp)
    rb = np.empty(p, np.intp)
    for q in range(p):
        peak = peaks[q]
        i = peak
        lb[q] = peak
        left_min = x[peak]
        while i >= 0 and x[i] <= x[peak]:
            if x[i] < left_min:
                left_min = x[i]
                lb[q] = i
            i -= 1
        i = peak
        rb[q] = peak
        right_min = x[peak]
        while i <= x.shape[0] - 1 and x[i] <= x[peak]:
            if x[i] < right_min:
                right_min = x[i]
                rb[q] = i
            i += 1
        prom[q] = x[peak] - max(left_min, right_min)
    return prom, lb, rb


@njit(cache=True)
def widths(x: np.ndarray, peaks: np.ndarray, rel_height: float, prom: np.ndarray,
           lb: np.ndarray, rb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                     np.ndarray]:
    """scipy.signal.peak_widths from prominence data: (widths, width_heights, left_ips,
    right_ips) [samples], the crossings interpolated linearly between samples."""
    p = peaks.shape[0]
    w = np.empty(p)
    h = np.empty(p)
    left_ips = np.empty(p)
    right_ips = np.empty(p)
    for q in range(p):
        peak = peaks[q]
        height = x[peak] - prom[q] * rel_height
        h[q] = height
        i = peak
        while lb[q] < i and height < x[i]:
            i -= 1
        left_ip = float(i)
        if x[i] < height:
            left_ip += (height - x[i]) / (x[i + 1] - x[i])
        i = peak
        while i < rb[q] and height < x[i]:
            i += 1
        right_ip = float(i)
        if x[i] < height:
            right_ip -= (height - x[i]) / (x[i - 1] - x[i])
        w[q] = right_ip - left_ip
        left_ips[q] = left_ip
        right_ips[q] = right_ip
    return w, h, left_ips, right_ips
