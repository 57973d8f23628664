"""Time intervals [s] as sorted tuples of disjoint closed (t0, t1) pairs, and their algebra."""

from __future__ import annotations

import numpy as np

Interval = tuple[float, float]
Intervals = tuple[Interval, ...]


def normalise(spans: list[Interval] | Intervals) -> Intervals:
    """Sort, drop empty spans and merge overlapping or touching ones."""
    out: list[list[float]] = []
    for t0, t1 in sorted((float(a), float(b)) for a, b in spans if b > a):
        if out and t0 <= out[-1][1]:
            out[-1][1] = max(out[-1][1], t1)
        else:
            out.append([t0, t1])
    return tuple((a, b) for a, b in out)


def runs(t: np.ndarray, state: np.ndarray, end: float) -> Intervals:
    """Intervals where a sample-and-hold boolean signal is True.

    Args:
        t: Sample times [s], ascending, shape (n,).
        state: Boolean state from each sample until the next, shape (n,).
        end: Time [s] until which the last sample holds.
    """
    t = np.asarray(t, dtype=np.float64)
    s = np.asarray(state, dtype=bool)
    if not len(t):
        return ()
    edges = np.diff(np.r_[False, s, False].astype(np.int8))
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1)
    bounds = np.r_[t, max(float(end), float(t[-1]))]
    return normalise([(float(bounds[a]), float(bounds[b])) for a, b in zip(starts, stops,
                                                                            strict=True)])


def intersect(a: Intervals, b: Intervals) -> Intervals:
    """Time in both `a` and `b`."""
    out: list[Interval] = []
    i = j = 0
    while i < len(a) and j < len(b):
        lo, hi = max(a[i][0], b[j][0]), min(a[i][1], b[j][1])
        if hi > lo:
            out.append((lo, hi))
        if a[i][1] < b[j][1]:
            i += 1
        else:
            j += 1
    return tuple(out)


def complement(a: Intervals, start: float, end: float) -> Intervals:
    """Time in [start, end] outside `a`."""
    out: list[Interval] = []
    cursor = start
    for t0, t1 in a:
        if t0 > cursor:
            out.append((cursor, min(t0, end)))
        cursor = max(cursor, t1)
    if end > cursor:
        out.append((cursor, end))
    return normalise(out)


def subtract(a: Intervals, b: Intervals) -> Intervals:
    """Time in `a` but not in `b`."""
    if not a or not b:
        return a
    return intersect(a, complement(b, a[0][0], a[-1][1]))


def drop_short(a: Intervals, min_s: float) -> Intervals:
    """Intervals of at least `min_s` seconds."""
    return tuple(span for span in a if span[1] - span[0] >= min_s)


def bridge(a: Intervals, max_gap_s: float) -> Intervals:
    """Merge intervals separated by at most `max_gap_s` seconds."""
    out: list[Interval] = []
    for span in a:
        if out and span[0] - out[-1][1] <= max_gap_s:
            out[-1] = (out[-1][0], span[1])
        else:
            out.append(span)
    return tuple(out)


def total(a: Intervals) -> float:
    """Total duration [s]."""
    return float(sum(t1 - t0 for t0, t1 in a))


def mask(a: Intervals, t: np.ndarray) -> np.ndarray:
    """Boolean array: True where t [s] lies inside one of the closed intervals."""
    t = np.asarray(t, dtype=np.float64)
    if not a:
        return np.zeros(t.shape, dtype=bool)
    starts = np.array([s[0] for s in a])
    ends = np.array([s[1] for s in a])
    return (np.searchsorted(starts, t, side='right') - np.searchsorted(ends, t, side='left')) == 1
