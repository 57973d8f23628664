"""Linear recursive filtering: scipy.signal's lfilter, lfilter_zi, filtfilt, sosfilt,
sosfilt_zi and sosfiltfilt (float64; filtfilt / sosfiltfilt with scipy's defaults: padtype
'odd', padlen 3 x taps, method 'pad').

The per-sample loops run in logtool.dsp.kernels (numba), imported on first use.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def _columns(x: np.ndarray, axis: int) -> tuple[np.ndarray, tuple[int, ...]]:
    """x as a C-contiguous float64 (n, m) array with `axis` first, and the other axes' shape."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 0:
        raise ValueError('x must be at least 1-D')
    moved = np.moveaxis(x, axis, 0)
    return np.ascontiguousarray(moved.reshape(moved.shape[0], -1)), moved.shape[1:]


# The outputs keep the memory layout scipy's own give them (C order for lfilter, the filtered
# axis contiguous for sosfilt, reversed views for the filtfilts), so that later reductions
# over them sum in the same order and whole analyses reproduce to the last bit.

def _c_order(y: np.ndarray, rest: tuple[int, ...], axis: int) -> np.ndarray:
    """(n, m) columns back to x's shape, C-contiguous (scipy's lfilter output)."""
    return np.ascontiguousarray(np.moveaxis(y.reshape((y.shape[0], *rest)), 0, axis))


def _axis_last(y: np.ndarray, rest: tuple[int, ...], axis: int) -> np.ndarray:
    """(n, m) columns back to x's shape, the filtered axis contiguous (scipy's sosfilt)."""
    return np.moveaxis(np.ascontiguousarray(y.T).reshape((*rest, y.shape[0])), -1, axis)


def _reversed_core(y: np.ndarray, axis: int, edge: int) -> np.ndarray:
    """y reversed along axis with `edge` samples cut from each end (views, as scipy's)."""
    cut = [slice(None)] * y.ndim
    cut[axis] = slice(None, None, -1)
    y = y[tuple(cut)]
    if edge > 0:
        cut[axis] = slice(edge, -edge)
        y = y[tuple(cut)]
    return y


def _normalised(b: Any, a: Any) -> tuple[np.ndarray, np.ndarray]:
    """b and a zero-padded to one length and divided by a[0] (as scipy's C lfilter)."""
    b = np.atleast_1d(np.asarray(b, dtype=np.float64))
    a = np.atleast_1d(np.asarray(a, dtype=np.float64))
    if b.ndim != 1 or b.size == 0 or a.ndim != 1 or a.size == 0:
        raise ValueError('b and a must be non-empty 1-D arrays')
    if a[0] == 0:
        raise ValueError('a[0] must not be zero')
    n = max(len(a), len(b))
    b = np.concatenate((b, np.zeros(n - len(b))))
    a = np.concatenate((a, np.zeros(n - len(a))))
    return b / a[0], a / a[0]


def lfilter(b: Any, a: Any, x: Any, axis: int = -1, zi: Any = None) -> Any:
    """scipy.signal.lfilter: y, or (y, zf) when the initial state zi is given (shape of x
    with max(len(a), len(b)) - 1 along axis; singleton axes broadcast)."""
    bn, an = _normalised(b, a)
    cols, rest = _columns(x, axis)
    order = len(bn) - 1
    from logtool.dsp.kernels import lfilter_cols

    if zi is None:
        return _c_order(lfilter_cols(bn, an, cols, np.zeros((order, cols.shape[1]))), rest, axis)
    want = list(np.shape(x))
    want[axis] = order
    z = _columns(np.broadcast_to(np.asarray(zi, dtype=np.float64), want), axis)[0].copy()
    y = lfilter_cols(bn, an, cols, z)
    return _c_order(y, rest, axis), _c_order(z, rest, axis)


def lfilter_zi(b: Any, a: Any) -> np.ndarray:
    """scipy.signal.lfilter_zi: lfilter's state at a unit step's steady state."""
    b = np.atleast_1d(np.asarray(b, dtype=np.float64))
    a = np.atleast_1d(np.asarray(a, dtype=np.float64))
    while a.shape[0] > 1 and a[0] == 0.0:
        a = a[1:]
    if a.size < 1:
        raise ValueError('There must be at least one nonzero `a` coefficient.')
    if a[0] != 1.0:
        b, a = b / a[0], a / a[0]
    n = max(a.shape[0], b.shape[0])
    a = np.concatenate((a, np.zeros(n - a.shape[0])))
    b = np.concatenate((b, np.zeros(n - b.shape[0])))
    companion = np.zeros((n - 1, n - 1))
    companion[0] = -a[1:] / (1.0 * a[0])
    companion[np.arange(1, n - 1), np.arange(0, n - 2)] = 1
    return np.linalg.solve(np.eye(n - 1) - companion.T, b[1:] - a[1:] * b[0])


def _odd_ext(cols: np.ndarray, n: int) -> np.ndarray:
    """scipy's odd_ext of (samples, m) by n samples at each end: 2 x[0] - x[n:0:-1], ..."""
    if n > cols.shape[0] - 1:
        raise ValueError(f'The extension length n ({n}) is too big. It must not exceed '
                         f'x.shape[axis]-1, which is {cols.shape[0] - 1}.')
    return np.concatenate((2 * cols[:1] - cols[n:0:-1], cols,
                           2 * cols[-1:] - cols[-2:-(n + 2):-1]), axis=0)


def _check_padlen(x: np.ndarray, axis: int, edge: int) -> None:
    if x.shape[axis] <= edge:
        raise ValueError('The length of the input vector x must be greater than padlen, '
                         f'which is {edge}.')


def filtfilt(b: Any, a: Any, x: Any, axis: int = -1) -> np.ndarray:
    """scipy.signal.filtfilt (padtype 'odd', padlen 3 max(len(a), len(b)), method 'pad'):
    forward-backward, zero phase, each pass started at lfilter_zi times its first sample."""
    x = np.asarray(x, dtype=np.float64)
    bn, an = _normalised(b, a)
    edge = 3 * max(np.size(a), np.size(b))
    _check_padlen(x, axis, edge)
    zi = lfilter_zi(b, a)
    cols, rest = _columns(x, axis)
    from logtool.dsp.kernels import lfilter_cols

    ext = _odd_ext(cols, edge) if edge > 0 else cols
    y = lfilter_cols(bn, an, ext, zi[:, None] * ext[:1])
    y = np.ascontiguousarray(y[::-1])
    y = lfilter_cols(bn, an, y, zi[:, None] * y[:1])
    return _reversed_core(_c_order(y, rest, axis), axis, edge)


def _validate_sos(sos: Any) -> np.ndarray:
    sos = np.atleast_2d(np.asarray(sos, dtype=np.float64))
    if sos.ndim != 2 or sos.shape[1] != 6:
        raise ValueError('sos array must be shape (n_sections, 6)')
    if not np.all(sos[:, 3] == 1):
        raise ValueError('sos[:, 3] should be all ones')
    return np.ascontiguousarray(sos)


def sosfilt(sos: Any, x: Any, axis: int = -1, zi: Any = None) -> Any:
    """scipy.signal.sosfilt: y, or (y, zf) when the initial state zi (n_sections, ..., 2, ...)
    is given (2 in place of x's axis)."""
    sos = _validate_sos(sos)
    x = np.asarray(x, dtype=np.float64)
    cols, rest = _columns(x, axis)
    from logtool.dsp.kernels import sosfilt_cols

    if zi is None:
        return _axis_last(sosfilt_cols(sos, cols, np.zeros((len(sos), 2, cols.shape[1]))), rest,
                          axis)
    want = (len(sos), *tuple(2 if i == axis % x.ndim else s for i, s in enumerate(x.shape)))
    zi = np.asarray(zi, dtype=np.float64)
    if zi.shape != want:
        raise ValueError(f'Invalid zi shape: expected {want}, got {zi.shape}.')
    moved = np.moveaxis(zi, axis % x.ndim + 1, 1)
    z = np.array(moved.reshape(len(sos), 2, -1), dtype=np.float64, order='C')  # a copy
    y = sosfilt_cols(sos, cols, z)
    zf = np.ascontiguousarray(z.transpose(2, 0, 1)).reshape((*rest, len(sos), 2))
    return _axis_last(y, rest, axis), np.moveaxis(zf, (-2, -1), (0, axis % x.ndim + 1))


def sosfilt_zi(sos: Any) -> np.ndarray:
    """scipy.signal.sosfilt_zi (n_sections, 2): each section's lfilter_zi scaled by the DC
    gain of the sections before it."""
    sos = np.asarray(sos, dtype=np.float64)
    if sos.ndim != 2 or sos.shape[1] != 6:
        raise ValueError('sos must be shape (n_sections, 6)')
    zi = np.empty((sos.shape[0], 2))
    scale = 1.0
    for s in range(sos.shape[0]):
        b, a = sos[s, :3], sos[s, 3:]
        zi[s] = scale * lfilter_zi(b, a)
        scale *= np.sum(b) / np.sum(a)
    return zi


def sos_padlen(sos: np.ndarray) -> int:
    """sosfiltfilt's default padlen: 3 x (2 n_sections + 1 - sections of order one)."""
    ntaps = 2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    return 3 * ntaps


def sosfiltfilt(sos: Any, x: Any, axis: int = -1) -> np.ndarray:
    """scipy.signal.sosfiltfilt (padtype 'odd', default padlen): zero phase, float64."""
    sos = _validate_sos(sos)
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 0:
        raise ValueError('x must be at least 1-D')
    pad = sos_padlen(sos)
    _check_padlen(x, axis, pad)
    cols, rest = _columns(x, axis)
    from logtool.dsp.kernels import sosfiltfilt_cols

    y = sosfiltfilt_cols(sos, sosfilt_zi(sos), cols, pad)
    return _reversed_core(_axis_last(y, rest, axis), axis, pad)
