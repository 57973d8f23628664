"""scipy.signal.find_peaks with the conditions logtool uses: prominence and width."""

from __future__ import annotations

from typing import Any

import numpy as np


def _bounds(interval: Any) -> tuple[Any, Any]:
    """(min, max) of a condition: a number is a lower bound, a pair both (None: open)."""
    try:
        lo, hi = interval
    except (TypeError, ValueError):
        lo, hi = interval, None
    return lo, hi


def _keep(values: np.ndarray, interval: Any) -> np.ndarray:
    lo, hi = _bounds(interval)
    keep = np.ones(values.size, dtype=bool)
    if lo is not None:
        keep &= lo <= values
    if hi is not None:
        keep &= values <= hi
    return keep


def find_peaks(x: Any, prominence: Any = None, width: Any = None,
               rel_height: float = 0.5) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """scipy.signal.find_peaks(x, prominence=..., width=..., rel_height=...) of a 1-D x:
    the local maxima (flat tops at their middle sample) kept by prominence, then by width
    [samples] at rel_height of the prominence; properties as scipy names them
    ('prominences', 'left_bases', 'right_bases', 'widths', 'width_heights', 'left_ips',
    'right_ips'). Condition bounds are scalars or (min, max) pairs, not per-sample arrays."""
    x = np.asarray(x, order='C', dtype=np.float64)
    if x.ndim != 1:
        raise ValueError('`x` must be a 1-D array')
    from logtool.dsp import kernels

    peaks = kernels.local_maxima(x)[0]
    props: dict[str, np.ndarray] = {}
    if prominence is not None or width is not None:
        props.update(zip(('prominences', 'left_bases', 'right_bases'),
                         kernels.prominences(x, peaks), strict=True))
    if prominence is not None:
        keep = _keep(props['prominences'], prominence)
        peaks, props = peaks[keep], {k: v[keep] for k, v in props.items()}
    if width is not None:
        props.update(zip(('widths', 'width_heights', 'left_ips', 'right_ips'),
                         kernels.widths(x, peaks, float(rel_height), props['prominences'],
                                        props['left_bases'], props['right_bases']),
                         strict=True))
        keep = _keep(props['widths'], width)
        peaks, props = peaks[keep], {k: v[keep] for k, v in props.items()}
    return peaks, props
