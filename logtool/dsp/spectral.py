"""Spectral estimates and helpers: scipy.signal's get_window (hann, tukey), detrend, welch,
spectrogram and correlate (method 'fft'), and scipy.fft.next_fast_len.

welch and spectrogram transform every segment at once (one rfft over a strided view);
scipy's own loops over segments in Python. float64 in, float64 out.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np


def _hann(m: int, sym: bool) -> np.ndarray:
    """scipy.signal.windows.hann (general_cosine with a = [0.5, 0.5])."""
    if m <= 1:
        return np.ones(m)
    n = m if sym else m + 1
    fac = np.linspace(-np.pi, np.pi, n)
    w = np.zeros(n)
    for k, ak in enumerate((0.5, 0.5)):
        w += ak * np.cos(k * fac)
    return w if sym else w[:-1]


def _tukey(m: int, alpha: float, sym: bool) -> np.ndarray:
    """scipy.signal.windows.tukey: flat top, cosine tapers over alpha of the length."""
    if m <= 1 or alpha <= 0:
        return np.ones(m)
    if alpha >= 1.0:
        return _hann(m, sym)
    n = m if sym else m + 1
    k = np.arange(0, n, dtype=np.float64)
    width = int(np.floor(alpha * (n - 1) / 2.0))
    k1, k2, k3 = k[0:width + 1], k[width + 1:n - width - 1], k[n - width - 1:]
    w1 = 0.5 * (1 + np.cos(np.pi * (-1 + 2.0 * k1 / alpha / (n - 1))))
    w3 = 0.5 * (1 + np.cos(np.pi * (-2.0 / alpha + 1 + 2.0 * k3 / alpha / (n - 1))))
    w = np.concatenate((w1, np.ones(k2.shape), w3))
    return w if sym else w[:-1]


def get_window(window: str | tuple[str, float], nx: int, fftbins: bool = True) -> np.ndarray:
    """scipy.signal.get_window for 'hann' and ('tukey', alpha), names optionally suffixed
    '_periodic' / '_symmetric'; periodic (fftbins) by default."""
    if not (nx > 0 and isinstance(nx, int | np.integer)):
        raise ValueError(f'Parameter Nx={nx!r} is not a positive integer')
    name, args = (window, ()) if isinstance(window, str) else (window[0], tuple(window[1:]))
    sym = not fftbins
    if name.endswith('_symmetric'):
        sym, name = True, name[:-10]
    elif name.endswith('_periodic'):
        sym, name = False, name[:-9]
    if name in ('hann', 'han') and not args:
        return _hann(int(nx), sym)
    if name == 'tukey':
        return _tukey(int(nx), float(args[0]) if args else 0.5, sym)
    raise ValueError(f'window {window!r} is not one logtool.dsp.get_window makes')


def detrend(data: Any, axis: int = -1, type: str = 'linear') -> np.ndarray:
    """scipy.signal.detrend without breakpoints: the mean ('constant') or the least-squares
    line ('linear', scipy's design matrix and LAPACK least squares) removed along axis."""
    if type not in ('linear', 'l', 'constant', 'c'):
        raise ValueError("Trend type must be 'linear' or 'constant'.")
    data = np.asarray(data, dtype=np.float64)
    if type in ('constant', 'c'):
        return data - np.mean(data, axis, keepdims=True)
    moved = np.moveaxis(data, axis, 0)
    n = moved.shape[0]
    d = moved.reshape(n, -1).copy()
    a = np.ones((n, 2))
    a[:, 0] = np.arange(1, n + 1, dtype=np.float64) / n
    coef = np.linalg.lstsq(a, d, rcond=None)[0]
    return np.moveaxis((d - a @ coef).reshape(moved.shape), 0, axis)


def _segments(x: np.ndarray, nperseg: int, noverlap: int) -> np.ndarray:
    """The mean-detrended segments (..., segment, sample) of x along its last axis, x kept in
    the memory order scipy's np.pad gives it (so the means are summed in scipy's order)."""
    x = np.asfortranarray(x) if x.flags.fnc else np.ascontiguousarray(x)
    segs = np.lib.stride_tricks.sliding_window_view(x, nperseg, axis=-1)
    segs = segs[..., ::nperseg - noverlap, :]
    return segs - segs.mean(axis=-1, keepdims=True)


def _one_sided(p: np.ndarray, nfft: int) -> np.ndarray:
    """Double the bins of a one-sided spectrum (last axis) but DC and an even nfft's Nyquist."""
    p[..., 1:-1 if nfft % 2 == 0 else None] *= 2
    return p


def _nperseg(nperseg: int | None, n: int) -> int:
    nper = 256 if nperseg is None else int(nperseg)
    if nper < 1:
        raise ValueError(f'Parameter nperseg={nper} is not a positive integer!')
    if n < nper:
        warnings.warn(f'nperseg = {nper:d} is greater than input length  = {n:d}, using '
                      f'nperseg = {n:d}', stacklevel=3)
        nper = n
    return nper


def welch(x: Any, fs: float = 1.0, nperseg: int | None = None, axis: int = -1
          ) -> tuple[np.ndarray, np.ndarray]:
    """scipy.signal.welch with its defaults (periodic Hann, noverlap nperseg // 2, detrend
    'constant', density scaling, one-sided, mean): (f [Hz], Pxx [unit^2/Hz])."""
    x = np.asarray(x, dtype=np.float64)
    if x.size == 0:
        return np.empty(x.shape), np.empty(x.shape)
    xm = np.moveaxis(x, axis, -1)
    nper = _nperseg(nperseg, xm.shape[-1])
    win = get_window('hann', nper)
    win = win * (1 / np.sqrt(sum(win.real**2 + win.imag**2) / (1 / fs)))  # scipy's ShortTimeFFT
    spec = np.fft.rfft(_segments(xm, nper, nper // 2) * win, axis=-1)
    p = _one_sided(spec.real**2 + spec.imag**2, nper)
    p = np.ascontiguousarray(np.swapaxes(p, -1, -2)).mean(axis=-1)   # scipy's summation order
    return np.fft.rfftfreq(nper, 1 / fs), np.moveaxis(p, -1, axis)


def spectrogram(x: Any, fs: float = 1.0, nperseg: int | None = None,
                noverlap: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """scipy.signal.spectrogram of a 1-D x with its defaults (window ('tukey_periodic',
    0.25), detrend 'constant', density, mode 'psd'): (f [Hz], t [s] segment centres,
    Sxx (frequency, segment))."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError('logtool.dsp.spectrogram takes a 1-D x')
    nper = _nperseg(nperseg, len(x))
    nover = nper // 8 if noverlap is None else int(noverlap)
    if nover >= nper:
        raise ValueError('noverlap must be less than nperseg.')
    win = get_window(('tukey_periodic', 0.25), nper)
    spec = np.fft.rfft(win * _segments(x, nper, nover), axis=-1)
    p = (np.conjugate(spec) * spec).real * (1.0 / (fs * (win * win).sum()))
    p = _one_sided(p, nper)
    t = np.arange(nper / 2, x.shape[-1] - nper / 2 + 1, nper - nover) / float(fs)
    return np.fft.rfftfreq(nper, 1 / fs), t, p.T


def _smooth(target: int, primes: tuple[int, ...]) -> int:
    """The least product of powers of `primes` >= target (target >= 1)."""
    if len(primes) == 1:
        m = 1
        while m < target:
            m *= primes[0]
        return m
    best, q = _smooth(target, primes[1:]), 1
    while q < best:
        best = min(best, q * _smooth(-(-target // q), primes[1:]))
        q *= primes[0]
    return best


def next_fast_len(target: int, real: bool = False) -> int:
    """scipy.fft.next_fast_len: the least length >= target that pocketfft transforms fast
    (5-smooth for real transforms, 11-smooth for complex)."""
    target = int(target)
    if target < 0:
        raise ValueError('Target cannot be negative')
    if target <= 6:
        return target
    return _smooth(target, (5, 3, 2) if real else (11, 7, 5, 3, 2))


def correlate(in1: Any, in2: Any, mode: str = 'full', method: str = 'fft') -> np.ndarray:
    """scipy.signal.correlate of 1-D float inputs, mode 'full', method 'fft' (fftconvolve
    of in1 with in2 reversed, zero-padded to next_fast_len): lags -(len(in2) - 1) ..
    len(in1) - 1."""
    if mode != 'full' or method != 'fft':
        raise ValueError("logtool.dsp.correlate computes mode='full', method='fft' only")
    a = np.asarray(in1, dtype=np.float64)
    b = np.asarray(in2, dtype=np.float64)[::-1]
    if a.ndim != 1 or b.ndim != 1:
        raise ValueError('logtool.dsp.correlate takes 1-D inputs')
    if a.size == 0 or b.size == 0:
        return np.asarray([])
    if a.size == 1 or b.size == 1:            # scipy multiplies, no transform
        return a * b
    shape = len(a) + len(b) - 1
    nfft = next_fast_len(shape, real=True)
    return np.fft.irfft(np.fft.rfft(a, nfft) * np.fft.rfft(b, nfft), nfft)[:shape].copy()
