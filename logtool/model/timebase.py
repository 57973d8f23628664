"""Time base: native stamps to seconds from log start, and resampling onto a common grid.

This is the only module that converts native timestamps and the only one that interpolates.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Final

import numpy as np

from logtool._typing import Float1D
from logtool.errors import LogtoolError

if TYPE_CHECKING:
    import pandas as pd

MAX_GRID_SAMPLES: Final = 20_000_000  # one uniform grid at most: 160 MB of float64, 5.5 h at 1 kHz
BULK_QUANTILES: Final = (0.005, 0.995)  # the log's bulk: where 99 % of its samples lie
FENCE_MARGIN_S: Final = 0.5  # slack [s] of the outlier fence beyond FENCE_SPANS of the bulk
FENCE_SPANS: Final = 0.5  # the fence lies this many bulk lengths beyond the bulk, each side
GAP_PERIODS: Final = 20.0  # a gap of more median periods than this splits a topic's samples
STALE_MAX_S: Final = 3 * 3600.0  # a topic's leading samples may be this much older than the bulk
_INT64: Final = (-(2**63), 2**63 - 1)
_JOIN_MAX: Final = 512  # topics up to this many samples are handled end to end, at once (a copy)


def to_seconds(stamp: np.ndarray, *, scale: float, t0: float) -> Float1D:
    """Convert native stamps to float64 seconds from log start.

    Args:
        stamp: Native timestamps (e.g. microseconds, nanoseconds), any numeric dtype.
        scale: Seconds per native unit (1e-6 for us, 1e-9 for ns).
        t0: Native stamp of the log start, in the same unit as `stamp`.
    """
    # Subtract in integer arithmetic first where possible so that ns stamps keep precision.
    # A damaged start stamp outside int64 (>= 2**63) falls back to float arithmetic; stamps
    # that wrap are garbage either way and are excluded later as time outliers.
    s = np.asarray(stamp)
    exact = isinstance(t0, int | np.integer) or float(t0).is_integer()
    if s.dtype.kind in 'iu' and exact and _INT64[0] <= int(t0) <= _INT64[1]:
        # (np.issubdtype is slow for the thousands of topics of a log; integer arrays wrap
        # silently, only a 0-d one warns, and np.errstate costs more than a small conversion)
        if s.ndim:  # in place on the copies: the same floats, half the temporary memory
            d = s.astype(np.int64)
            d -= np.int64(int(t0))
            out = d.astype(np.float64)
            out *= scale
            return out
        with np.errstate(over='ignore'):
            return (s.astype(np.int64) - np.int64(int(t0))).astype(np.float64) * scale
    return (s.astype(np.float64) - float(t0)) * scale


class GridTooLargeError(LogtoolError):
    """A uniform grid would hold more than MAX_GRID_SAMPLES samples."""


def uniform_grid(t_start: float, t_end: float, rate_hz: float, *,
                 max_samples: int = MAX_GRID_SAMPLES) -> Float1D:
    """Return a uniform time grid [s] from t_start to t_end (end included if on it) at rate_hz.

    Raises:
        GridTooLargeError: the span or rate is not finite, or the grid would hold more than
            `max_samples` samples (the time base of a damaged log must not allocate GiBs).
    """
    span = (t_end - t_start) * rate_hz
    if not np.isfinite(span) or not np.isfinite(t_start) or not rate_hz > 0:
        msg = (f'cannot make a time grid from {t_start:g} s to {t_end:g} s at {rate_hz:g} Hz '
               '(span and rate must be finite and positive)')
        raise GridTooLargeError(msg)
    n = int(np.floor(span + 1e-9)) + 1
    if n > max_samples:
        msg = (f'a {rate_hz:g} Hz grid from {t_start:.6g} s to {t_end:.6g} s needs {n} samples, '
               f'more than the maximum of {max_samples} (a {max_samples / rate_hz / 3600:.2g} h '
               'span at this rate); the log\'s time stamps are probably damaged')
        raise GridTooLargeError(msg)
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
    import pandas as pd

    src_t = frame.index.to_numpy(dtype=np.float64)
    out: dict[str, np.ndarray] = {}
    if method == 'linear':
        for col in frame.columns:
            out[col] = interp_linear(src_t, frame[col].to_numpy(dtype=np.float64), t)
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


def interp_linear(src_t: np.ndarray, y: np.ndarray, t: Float1D) -> Float1D:
    """Linear interpolation of one column y(src_t) at the times t [s] over its finite samples;
    NaN outside their span, all NaN with fewer than two (the 'linear' method of `resample`)."""
    ok = np.isfinite(y)
    if ok.sum() < 2:
        return np.full(len(t), np.nan)
    return np.interp(t, src_t[ok], y[ok], left=np.nan, right=np.nan)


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
    import pandas as pd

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


def percentile(x: np.ndarray, q: float | Float1D) -> float | Float1D:
    """np.nanpercentile(x, q) with numpy's default 'linear' method, the same floats, without
    np.unique (which loads numpy.ma: a cost the CLI start-up does not pay); NaN when x holds
    no number."""
    a = np.asarray(x, dtype=np.float64).ravel()
    a = np.sort(a[~np.isnan(a)])
    qs = np.asarray(q, dtype=np.float64) / 100
    if not len(a):
        out = np.full(qs.shape, np.nan)
    else:
        virtual = (len(a) - 1) * qs
        lo = np.floor(virtual).astype(np.intp)
        below, above = a[lo], a[np.minimum(lo + 1, len(a) - 1)]
        gamma = virtual - lo
        diff = above - below
        out = np.where(gamma >= 0.5, above - diff * (1 - gamma), below + diff * gamma)
    return float(out) if out.ndim == 0 else out


def median_rate(t: np.ndarray) -> float:
    """Sample rate [Hz] from the median sample period: robust to gaps; NaN if undefined."""
    dt = np.diff(np.asarray(t, dtype=np.float64))
    median = float(np.median(dt)) if len(dt) else 0.0
    return 1.0 / median if median > 0 else float('nan')


@dataclass(frozen=True, slots=True)
class TimeFence:
    """Where a log's samples lie [s from log start].

    Attributes:
        start, end: The bulk: weighted quantiles BULK_QUANTILES of every topic's samples.
        lo, hi: The fence: FENCE_SPANS bulk lengths (plus FENCE_MARGIN_S) beyond the bulk each
            side. A topic's run of samples lying wholly outside it is a time outlier (so a
            damaged stamp that is kept stretches a log by at most 1.5x).
        stale_lo: How far back a topic's leading samples may lie: ten bulk lengths or
            STALE_MAX_S before the bulk, whichever is longer (PX4's logger writes the last
            message of each topic, stamped when it was published, before the log start).
    """

    start: float
    end: float
    lo: float
    hi: float
    stale_lo: float


def time_fence(times: Iterable[np.ndarray], *, points: int = 200) -> TimeFence | None:
    """The bulk and outlier fence of a log from its topics' sample times (None if no samples).

    Each topic enters with `points` samples at evenly spaced mid-ranks (its extremes left out),
    weighted by its sample count, so one damaged stamp per topic (or a few thousand in a
    million) moves neither quantile. Small topics are handled at once, end to end (per-topic
    numpy calls cost more than the work for the hundred small topics of a log).
    """
    parts = [t for t in times if len(t)]
    clean = _clean(parts)
    sizes = [len(t) for t in parts]
    picked: list[np.ndarray | None] = [None] * len(parts)
    for i, ok in enumerate(clean):
        if not ok:  # out of order, or a NaN or inf: its finite times sorted (then let go)
            finite = _sorted_finite(parts[i])
            sizes[i] = len(finite)
            picked[i] = _mid_ranks(finite, points) if len(finite) else None
    listed = [i for i, k in enumerate(sizes) if k]
    if not listed:
        return None
    small = [i for i in listed if clean[i] and sizes[i] <= _JOIN_MAX]
    if small:  # the small topics' mid-ranks at once
        t, bounds = joined([parts[i] for i in small])
        ns = np.diff(bounds)
        ms = np.minimum(ns, points)
        first = np.cumsum(ms) - ms
        rank = np.arange(int(ms.sum())) - np.repeat(first, ms)
        p = t[((rank + 0.5) * np.repeat(ns / ms, ms)).astype(np.int64)
              + np.repeat(bounds[:-1], ms)]
        for i, a, b in zip(small, first.tolist(), (first + ms).tolist(), strict=True):
            picked[i] = p[a:b]
    n = np.array([sizes[i] for i in listed])
    m = np.minimum(n, points)
    p = np.concatenate([_mid_ranks(parts[i], points) if picked[i] is None else picked[i]
                        for i in listed])
    w = np.repeat(n / m, m)  # each topic's points weigh n / m (float64, as n / m)
    order = np.argsort(p, kind='stable')
    cum = np.cumsum(w[order])
    idx = np.searchsorted(cum, np.asarray(BULK_QUANTILES) * cum[-1])
    start, end = (float(v) for v in p[order][np.minimum(idx, len(p) - 1)])
    width = FENCE_SPANS * (end - start) + FENCE_MARGIN_S
    return TimeFence(start, end, start - width, end + width,
                     start - max(10 * width, STALE_MAX_S))


def _clean(parts: list[np.ndarray], fence: TimeFence | None = None) -> list[bool]:
    """Per topic: its times are in order and their ends finite (inside `fence` if given); the
    small topics checked at once (end to end: a copy of at most _JOIN_MAX samples each)."""
    lo, hi = (-np.inf, np.inf) if fence is None else (fence.lo, fence.hi)
    out = [False] * len(parts)
    small = [i for i, t in enumerate(parts) if 0 < len(t) <= _JOIN_MAX]
    if small:
        t, bounds = joined([parts[i] for i in small])
        first, last = t[bounds[:-1]], t[bounds[1:] - 1]
        ok = in_order(t, bounds) & np.isfinite(first) & np.isfinite(last)
        if fence is not None:
            ok &= (lo <= first) & (last <= hi)
        for i, good in zip(small, ok.tolist(), strict=True):
            out[i] = good
    for i, t in enumerate(parts):
        if len(t) > _JOIN_MAX:
            out[i] = (bool(np.isfinite(t[0]) and np.isfinite(t[-1]) and lo <= t[0]
                           and t[-1] <= hi) and bool((t[1:] >= t[:-1]).all()))
    return out


def _mid_ranks(t: np.ndarray, points: int) -> np.ndarray:
    """`points` samples of a topic at evenly spaced mid-ranks (all of them if fewer)."""
    n = len(t)
    m = min(n, points)
    return t[((np.arange(m) + 0.5) * (n / m)).astype(np.int64)]


def _sorted_finite(t: np.ndarray) -> np.ndarray:
    """A topic's finite times, sorted (the times as given where they are in order)."""
    if len(t) > 1 and not bool((t[1:] >= t[:-1]).all()):
        return np.sort(t[np.isfinite(t)])
    return t[np.isfinite(t)]


def joined(times: Sequence[np.ndarray]) -> tuple[Float1D, np.ndarray]:
    """Several topics' times [s] end to end as float64, and where each begins and ends.

    Returns:
        (t, bounds): topic i is t[bounds[i]:bounds[i + 1]]; bounds has len(times) + 1 entries.
    """
    bounds = np.zeros(len(times) + 1, dtype=np.int64)
    np.cumsum([len(t) for t in times], out=bounds[1:])
    if not len(times):
        return np.zeros(0), bounds
    return np.concatenate(times, dtype=np.float64, casting='same_kind'), bounds


def in_order(t: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """For each topic of `joined`'s (t, bounds): True where its times never decrease (so hold
    no NaN; one sample or none is in order), shape (len(bounds) - 1,)."""
    out = np.ones(len(bounds) - 1, dtype=bool)
    if len(t) < 2:
        return out
    bad = np.greater_equal(t[1:], t[:-1])
    bad = np.flatnonzero(np.logical_not(bad, out=bad))  # pair (j, j + 1) decreases or is NaN
    topic = np.searchsorted(bounds, bad, side='right') - 1  # the topic holding sample j
    out[topic[bad + 1 < bounds[topic + 1]]] = False  # both samples in that topic
    return out


def count_in(mask: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """How many of each topic's samples `mask` (over `joined`'s t) selects, shape (k,)."""
    return np.diff(np.searchsorted(np.flatnonzero(mask), bounds))


def time_outliers_each(times: Sequence[np.ndarray],
                       fence: TimeFence) -> list[np.ndarray | None]:
    """`time_outliers` of each topic's times: the common case (in order and inside the fence:
    None) found for the small topics at once, the others checked one by one."""
    parts = [np.asarray(t) for t in times]
    return [None if not len(p) or ok else time_outliers(p, fence)
            for p, ok in zip(parts, _clean(parts, fence), strict=True)]


def time_outliers(t: np.ndarray, fence: TimeFence) -> np.ndarray | None:
    """Mask of a topic's time outliers, or None when there are none (the common, O(n) case).

    Outliers: non-finite times, and every run of samples (split where the gap between sorted
    samples exceeds GAP_PERIODS median periods) lying wholly outside the fence. A topic that
    keeps publishing past the others is one run and stays; an isolated damaged stamp goes.
    Leading samples (in the topic's own order) before the fence stay down to `stale_lo`.
    """
    n = len(t)
    if n == 0:
        return None
    if n == 1 or bool((t[1:] >= t[:-1]).all()):
        if fence.lo <= t[0] and t[-1] <= fence.hi:
            return None
        order = None
        s = t
    else:
        order = np.argsort(t, kind='stable')  # NaN sorts last
        s = t[order]
    finite = np.isfinite(s)
    inside = finite & (s >= fence.lo) & (s <= fence.hi)
    if inside.all():
        return None
    fs = s[finite]
    dt = np.diff(fs)
    period = float(np.median(dt)) if len(dt) else 0.0
    gap = max(GAP_PERIODS * period, 1e-3 * (fence.end - fence.start), 1e-6)
    keep = np.zeros(n, dtype=bool)
    if len(fs):
        run = np.concatenate([[0], np.cumsum(dt > gap)])
        keep[np.flatnonzero(finite)] = (np.bincount(run, weights=inside[finite]) > 0)[run]
    out = ~keep
    if order is not None:
        mask = np.empty(n, dtype=bool)
        mask[order] = out
        out = mask
    early = t < fence.lo
    lead = (int(np.argmin(early)) or n) if early[0] else 0  # argmin 0: all early
    if lead:  # stale leading samples
        out[:lead] = ~(t[:lead] >= fence.stale_lo)
    return out if out.any() else None


def late_start(start: float, end: float) -> bool:
    """True when a log's samples begin far from its t = 0 (a damaged start stamp).

    Args:
        start: Where the bulk of the samples begins [s] (TimeFence.start).
        end: The last sample [s].

    Far: all samples before t = 0, or the bulk beginning more than FENCE_SPANS of its own span
    (and 1 s) after t = 0. (Samples before t = 0 are normal: PX4 logs stale messages.)
    """
    return end < 0 or start > max(FENCE_SPANS * (end - start) + FENCE_MARGIN_S, 1.0)


def log_duration(times: list[np.ndarray]) -> float:
    """A log's duration [s] from its topics' (non-empty, outlier-free) sample times: to the
    last sample from t = 0, or from the first sample inside the fence when t = 0 lies far from
    the bulk (see late_start: a damaged start stamp, or one damaged early sample)."""
    if not times:
        return 0.0
    end = max(float(t[-1]) for t in times)
    fence = time_fence(times)
    if fence is None or not late_start(fence.start, end):
        return end
    start = min(float(t[t >= fence.lo].min(initial=end)) for t in times)
    return end - start
