"""Time base: native stamps to seconds from log start, and resampling onto a common grid.

This is the only module that converts native timestamps and the only one that interpolates.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from logtool._typing import Float1D


def to_seconds(stamp: np.ndarray, *, scale: float, t0: float) -> Float1D:
    """Convert native stamps to float64 seconds from log start.

    Args:
        stamp: Native timestamps (e.g. microseconds, nanoseconds), any numeric dtype.
        scale: Seconds per native unit (1e-6 for us, 1e-9 for ns).
        t0: Native stamp of the log start, in the same unit as `stamp`.
    """
    # Subtract in integer arithmetic first where possible so that ns stamps keep precision.
    s = np.asarray(stamp)
    if s.dtype.kind in 'iu':  # (np.issubdtype is slow for the thousands of topics of a log)
        return (s.astype(np.int64) - np.int64(t0)).astype(np.float64) * scale
    return (s.astype(np.float64) - float(t0)) * scale


def uniform_grid(t_start: float, t_end: float, rate_hz: float) -> Float1D:
    """Return a uniform time grid [s] from t_start to t_end (end included if on it) at rate_hz."""
    n = int(np.floor((t_end - t_start) * rate_hz + 1e-9)) + 1
    return t_start + np.arange(max(n, 0), dtype=np.float64) / rate_hz


def resample(frame: pd.DataFrame, t: Float1D, *, method: str = 'linear') -> pd.DataFrame:
    """Resample a frame indexed by 't' [s] onto the times `t`.

    Args:
        frame: Numeric columns indexed by increasing time [s].
        t: Target times [s], shape (n,).
        method: 'linear' interpolation, or 'previous' (zero-order hold, for commands/modes).

    Returns:
        A frame indexed by `t`; NaN outside the source's time span.
    """
    src_t = frame.index.to_numpy(dtype=np.float64)
    out: dict[str, np.ndarray] = {}
    if method == 'linear':
        for col in frame.columns:
            y = frame[col].to_numpy(dtype=np.float64)
            ok = np.isfinite(y)
            out[col] = (np.interp(t, src_t[ok], y[ok], left=np.nan, right=np.nan)
                        if ok.sum() >= 2 else np.full(len(t), np.nan))
    elif method == 'previous':
        idx = np.searchsorted(src_t, t, side='right') - 1
        valid = idx >= 0
        for col in frame.columns:
            y = frame[col].to_numpy()
            vals = y[np.clip(idx, 0, max(len(y) - 1, 0))] if len(y) else np.full(len(t), np.nan)
            if np.issubdtype(vals.dtype, np.floating):
                vals = np.where(valid & (t <= src_t[-1] + _hold_margin(src_t)), vals, np.nan)
            out[col] = vals
    else:
        msg = f"method must be 'linear' or 'previous', got {method!r}"
        raise ValueError(msg)
    return pd.DataFrame(out, index=pd.Index(np.asarray(t, dtype=np.float64), name='t'))


def _hold_margin(src_t: np.ndarray) -> float:
    """How long [s] a zero-order hold may extend past the last sample: one median period."""
    return float(np.median(np.diff(src_t))) if len(src_t) > 1 else 0.0


def align(frames: Mapping[str, pd.DataFrame], *, rate_hz: float,
          method: str = 'linear') -> pd.DataFrame:
    """Put several frames on one uniform grid over the span they all cover.

    Args:
        frames: Name -> frame indexed by 't' [s]; columns become 'name.column'.
        rate_hz: Grid rate [Hz].
        method: Passed to `resample`.

    Returns:
        One frame indexed by 't' on the common span; empty when the spans do not overlap.
    """
    if not frames:
        return pd.DataFrame(index=pd.Index([], name='t', dtype=np.float64))
    start = max(float(f.index[0]) for f in frames.values() if len(f))
    end = min(float(f.index[-1]) for f in frames.values() if len(f))
    grid = uniform_grid(start, end, rate_hz) if end > start else np.empty(0)
    parts = []
    for name, frame in frames.items():
        part = resample(frame, grid, method=method)
        part.columns = [f'{name}.{c}' for c in part.columns]
        parts.append(part)
    return pd.concat(parts, axis=1)


def sample_rate(t: np.ndarray) -> float:
    """Estimate a stream's sample rate [Hz] as (n - 1) / span; NaN for fewer than 2 samples."""
    t = np.asarray(t, dtype=np.float64)
    if len(t) < 2 or t[-1] <= t[0]:
        return float('nan')
    return float((len(t) - 1) / (t[-1] - t[0]))


def median_rate(t: np.ndarray) -> float:
    """Sample rate [Hz] from the median sample period: robust to gaps; NaN if undefined."""
    dt = np.diff(np.asarray(t, dtype=np.float64))
    median = float(np.median(dt)) if len(dt) else 0.0
    return 1.0 / median if median > 0 else float('nan')
