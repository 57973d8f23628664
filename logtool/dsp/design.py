"""Digital Butterworth design (scipy.signal.butter's algorithm) and sosfreqz.

The path is scipy's, step for step: the analog prototype's poles (buttap), the critical
frequencies pre-warped for the bilinear transform, lp2lp / lp2hp / lp2bp in pole-zero form,
the bilinear transform, then zpk2tf ('ba') or zpk2sos with 'nearest' pairing ('sos').
Frequencies: normalised to Nyquist (0..1) without fs, in Hz with fs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

BTYPES = {'low': 'lowpass', 'lowpass': 'lowpass', 'l': 'lowpass',
          'high': 'highpass', 'highpass': 'highpass', 'h': 'highpass',
          'band': 'bandpass', 'bandpass': 'bandpass', 'pass': 'bandpass', 'bp': 'bandpass'}


def _poly(zeros: np.ndarray) -> np.ndarray:
    """Polynomial coefficients (highest power first) from its roots (scipy's _pu.poly)."""
    zeros = np.atleast_1d(np.asarray(zeros))
    if zeros.shape[0] == 0:
        return np.asarray(1.0, dtype=np.real(zeros).dtype)
    a = np.ones((1,), dtype=zeros.dtype)
    one = np.ones_like(zeros[0])
    for zero in zeros:
        a = np.convolve(a, np.stack((one, -zero)), mode='full')
    if np.iscomplexobj(a):
        roots = np.asarray(zeros, dtype=np.complex128)
        if np.all(np.sort(roots.imag) == np.sort(np.conj(roots).imag)):
            a = np.real(a).copy()
    return a


def _zpk2tf(z: np.ndarray, p: np.ndarray, k: float) -> tuple[np.ndarray, np.ndarray]:
    """scipy.signal.zpk2tf for 1-D z: (b, a)."""
    k = np.asarray(k, dtype=np.result_type(np.real(z), np.real(p), k))
    b = np.multiply(np.atleast_1d(k), _poly(z))
    return b, np.atleast_1d(_poly(p))


def _cplxreal(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """scipy's _cplxreal: (one of each conjugate pair, the real values), both sorted."""
    z = np.atleast_1d(z)
    if z.size == 0:
        return z, z
    tol = 100 * np.finfo((1.0 * z).dtype).eps
    z = z[np.lexsort((abs(z.imag), z.real))]
    real = abs(z.imag) <= tol * abs(z)
    zr = z[real].real
    if len(zr) == len(z):
        return np.array([]), zr
    z = z[~real]
    zp, zn = z[z.imag > 0], z[z.imag < 0]
    if len(zp) != len(zn):
        raise ValueError('Array contains complex value with no matching conjugate.')
    same_real = np.diff(zp.real) <= tol * abs(zp[:-1])
    diffs = np.diff(np.concatenate(([0], same_real, [0])))
    for start, stop in zip(np.nonzero(diffs > 0)[0], np.nonzero(diffs < 0)[0] + 1, strict=True):
        for chunk in (zp[start:stop], zn[start:stop]):
            chunk[...] = chunk[np.lexsort([abs(chunk.imag)])]
    if any(abs(zp - zn.conj()) > tol * abs(zn)):
        raise ValueError('Array contains complex value with no matching conjugate.')
    return (zp + zn.conj()) / 2, zr


def _nearest(fro: np.ndarray, to: complex, which: str) -> int:
    """scipy's _nearest_real_complex_idx: index in fro nearest `to` ('real', 'complex', 'any')."""
    order = np.argsort(np.abs(fro - to))
    if which == 'any':
        return int(order[0])
    mask = np.isreal(fro[order])
    if which == 'complex':
        mask = ~mask
    return int(order[np.nonzero(mask)[0][0]])


def _section(z: list[Any], p: list[Any]) -> np.ndarray:
    """One second-order section (b0 b1 b2 1 a1 a2) from up to two zeros and poles, gain 1."""
    sos = np.zeros(6)
    b, a = _zpk2tf(np.asarray(z), np.asarray(p), 1)
    sos[3 - len(b):3] = b
    sos[6 - len(a):6] = a
    return sos


def _zpk2sos(z: np.ndarray, p: np.ndarray, k: float) -> np.ndarray:
    """scipy.signal.zpk2sos for a digital filter with its default pairing 'nearest'."""
    if len(z) == len(p) == 0:
        return np.array([[k, 0., 0., 1., 0., 0.]])
    p = np.concatenate((p, np.zeros(max(len(z) - len(p), 0))))
    z = np.concatenate((z, np.zeros(max(len(p) - len(z), 0))))
    n_sections = (max(len(p), len(z)) + 1) // 2
    if len(p) % 2 == 1:
        p, z = np.concatenate((p, [0.])), np.concatenate((z, [0.]))
    z = np.concatenate(_cplxreal(z))
    p = np.concatenate(_cplxreal(p))
    k = np.asarray(k).real

    def worst(p: np.ndarray) -> int:            # nearest the unit circle
        return int(np.argmin(np.abs(1 - np.abs(p))))

    sos = np.zeros((n_sections, 6))
    for si in range(n_sections - 1, -1, -1):
        i = worst(p)
        p1 = p[i]
        p = np.delete(p, i)
        if np.isreal(p1) and np.isreal(p).sum() == 0:           # the last real pole
            i = _nearest(z, p1, 'real')
            z1, z = z[i], np.delete(z, i)
            sos[si] = _section([z1, 0], [p1, 0])
        elif (len(p) + 1 == len(z) and not np.isreal(p1) and np.isreal(p).sum() == 1
              and np.isreal(z).sum() == 1):                     # must take a complex zero
            i = _nearest(z, p1, 'complex')
            z1, z = z[i], np.delete(z, i)
            sos[si] = _section([z1, z1.conj()], [p1, p1.conj()])
        else:
            if np.isreal(p1):
                real = np.flatnonzero(np.isreal(p))
                i = int(real[worst(p[real])])
                p2, p = p[i], np.delete(p, i)
            else:
                p2 = p1.conj()
            if len(z) > 0:
                i = _nearest(z, p1, 'any')
                z1, z = z[i], np.delete(z, i)
                if not np.isreal(z1):
                    sos[si] = _section([z1, z1.conj()], [p1, p2])
                elif len(z) > 0:
                    i = _nearest(z, p1, 'real')
                    z2, z = z[i], np.delete(z, i)
                    sos[si] = _section([z1, z2], [p1, p2])
                else:
                    sos[si] = _section([z1], [p1, p2])
            else:
                sos[si] = _section([], [p1, p2])
    sos[0][:3] *= k
    return sos


def butter(N: int, Wn: float | Any, btype: str = 'low', output: str = 'ba',
           fs: float | None = None) -> Any:
    """scipy.signal.butter for digital filters: (b, a) with output 'ba', the (S, 6) array
    with output 'sos'. btype low / high / band (and scipy's aliases); Wn [Hz] with fs,
    otherwise normalised to Nyquist."""
    wn = np.asarray(Wn, dtype=np.float64)
    if fs is not None:
        wn = wn / (fs / 2)
    if np.any(wn <= 0):
        raise ValueError('filter critical frequencies must be greater than 0')
    if wn.size > 1 and not wn[0] < wn[1]:
        raise ValueError('Wn[0] must be less than Wn[1]')
    if btype.lower() not in BTYPES:
        raise ValueError(f"'{btype}' is not a band type logtool.dsp.butter designs.")
    kind, output = BTYPES[btype.lower()], output.lower()
    if output not in ('ba', 'sos'):
        raise ValueError(f"'{output}' is not a valid output form.")
    if abs(int(N)) != N:
        raise ValueError('Filter order must be a nonnegative integer')
    if np.any(wn >= 1):
        if fs is not None:
            raise ValueError('Digital filter critical frequencies must be 0 < Wn < fs/2 '
                             f'(fs={fs} -> fs/2={fs / 2})')
        raise ValueError('Digital filter critical frequencies must be 0 < Wn < 1')
    m = np.arange(-N + 1, N, 2, dtype=np.float64)
    z, p, k = np.asarray([], dtype=np.float64), -np.exp(1j * np.pi * m / (2 * N)), 1.0
    warped = 2 * 2.0 * np.tan(np.pi * wn / 2.0)
    degree = len(p) - len(z)
    if kind in ('lowpass', 'highpass'):
        if wn.size != 1:
            raise ValueError('Must specify a single critical frequency Wn for lowpass or '
                             'highpass filter')
        wo = float(warped)
        if kind == 'lowpass':
            z, p, k = wo * z, wo * p, k * wo**degree
        else:
            z, p, k = (np.concatenate((wo / z, np.zeros(degree))), wo / p,
                       k * np.real(np.prod(-z) / np.prod(-p)))
    else:
        if wn.size != 2:
            raise ValueError('Wn must specify start and stop frequencies for bandpass filter')
        bw, wo = float(warped[1] - warped[0]), float(np.sqrt(warped[0] * warped[1]))
        z_lp = (z * bw / 2).astype(np.complex128)
        p_lp = (p * bw / 2).astype(np.complex128)
        z = np.concatenate((z_lp + np.sqrt(z_lp**2 - wo**2), z_lp - np.sqrt(z_lp**2 - wo**2),
                            np.zeros(degree)))
        p = np.concatenate((p_lp + np.sqrt(p_lp**2 - wo**2), p_lp - np.sqrt(p_lp**2 - wo**2)))
        k = k * bw**degree
    fs2 = 2.0 * 2.0                                   # the bilinear transform at fs = 2
    degree = len(p) - len(z)
    z_z = np.concatenate(((fs2 + z) / (fs2 - z), -np.ones(degree)))
    p_z = (fs2 + p) / (fs2 - p)
    k_z = k * np.real(np.prod(fs2 - z) / np.prod(fs2 - p))
    if output == 'ba':
        return _zpk2tf(z_z, p_z, k_z)
    return _zpk2sos(z_z, p_z, k_z)


def _polyval(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """c[0] + c[1] x + c[2] x^2 + ... by Horner (numpy.polynomial's polyval)."""
    c0 = np.full(x.shape, c[-1], dtype=np.result_type(c, x))
    for i in range(2, c.shape[0] + 1):
        c0 = c[-i] + c0 * x
    return c0


def sosfreqz(sos: np.ndarray, worN: Any = 512, fs: float = 2 * np.pi
             ) -> tuple[np.ndarray, np.ndarray]:
    """scipy.signal.sosfreqz (freqz_sos): (w, h), h the cascade's complex response at
    frequencies worN (array, in units of fs) or at worN (int) points over [0, Nyquist)."""
    sos = np.atleast_2d(np.asarray(sos))
    if sos.shape[0] == 0:
        raise ValueError('Cannot compute frequencies with no sections')
    if not np.all(sos[:, 3] == 1):
        raise ValueError('sos[:, 3] should be all ones')
    if isinstance(worN, int | np.integer):
        w = np.linspace(0, np.pi, int(worN), endpoint=False)
    else:
        w = 2 * np.pi * np.atleast_1d(np.asarray(worN, dtype=np.float64)) / fs
    zm1 = np.exp(-1j * w)
    h: Any = 1.
    for row in sos:
        h *= _polyval(zm1, row[:3]) / _polyval(zm1, row[3:])
    return w * (fs / (2 * np.pi)), h
