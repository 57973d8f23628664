"""The report's figures in one consistent style (reports.svgplot), returned as inline SVG."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from contextvars import ContextVar

from reports.svgplot import Axes, Figure

WIDTH_IN = 9.0    # figure width [in]; height 2.2 + 1.6 per row unless given
COLORS = ('#1f77b4', '#d62728', '#2ca02c', '#ff7f0e', '#9467bd', '#8c564b', '#e377c2', '#7f7f7f')
MAX_POINTS = 4000  # a series longer than this is thinned to its envelope (decimate)
BUCKETS = 900     # runs per series when thinned: about one per pixel column of a figure
MARKER_COLORS = {'critical': '#b00020', 'should_change': '#e07b00', 'worth_a_look': '#607d8b'}
# (t0 [s], t1 [s], label, severity) of the findings, drawn on every plot with a time axis
_MARKERS: ContextVar[tuple[tuple[float, float, str, str], ...]] = ContextVar('markers',
                                                                               default=())


@contextmanager
def time_markers(marks: Sequence[tuple[float, float, str, str]]) -> Iterator[None]:
    """Inside this block every figure with a time axis marks these spans (the findings)."""
    token = _MARKERS.set(tuple(marks))
    try:
        yield
    finally:
        _MARKERS.reset(token)


def _mark(fig: Figure) -> None:
    """Shade each marked span on the axes of a time-axis figure; label the top axes once per
    group of markers that start close together (labels joined, staggered when near)."""
    marks = _MARKERS.get()
    if not marks or not any(a.get_xlabel().startswith('time') for a in fig.axes):
        return
    for k, ax in enumerate(fig.axes):
        lo, hi = ax.get_xlim()
        near = 0.03 * (hi - lo)
        groups: list[list[object]] = []   # [t0, label, severity]
        for t0, t1, label, severity in sorted(marks):
            if t1 < lo or t0 > hi:
                continue
            color = MARKER_COLORS.get(severity, '#607d8b')
            if t1 - t0 > 0.02 * (hi - lo):
                ax.axvspan(t0, t1, color=color, alpha=0.12)
            ax.axvline(t0, color=color, lw=0.9, ls='--')
            if groups and t0 - groups[-1][0] < near:
                groups[-1][1] += f', {label}'
            else:
                groups.append([t0, label, severity])
        if k == 0:
            for j, (t0, label, severity) in enumerate(groups):
                stagger = 9 * (j % 2) if j and t0 - groups[j - 1][0] < 4 * near else 0
                ax.note(t0, label, MARKER_COLORS.get(severity, '#607d8b'), stagger)
        ax.set_xlim(lo, hi)


@contextmanager
def figure(nrows: int = 1, *, height: float | None = None,
           sharex: bool = True) -> Iterator[tuple[Figure, list[Axes]]]:
    """Yield (fig, axes): nrows stacked axes, the figure 9 in wide and `height` in high."""
    fig = Figure(nrows, WIDTH_IN, height or 2.2 + 1.6 * nrows, sharex=sharex)
    yield fig, fig.axes


def to_svg(fig: Figure) -> str:
    """Render a figure (with the findings' time markers) as an inline <svg> element."""
    _mark(fig)
    return fig.svg()


def decimate(t, *ys, buckets: int = BUCKETS):
    """Thin (t, y...) for plotting, keeping each series' envelope: the samples are cut into
    `buckets` equal runs (about one per pixel column of a report figure) and in each run the
    minimum and maximum sample of every series are kept, in time order; NaN gaps stay gaps.
    Series of at most MAX_POINTS samples are returned whole."""
    import numpy as np

    n = len(t)
    if n <= MAX_POINTS:
        return (t, *ys)
    m = int(np.ceil(n / buckets))
    rows = int(np.ceil(n / m))
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    base = np.arange(rows) * m
    for y in ys:
        v = np.full(rows * m, np.nan)
        v[:n] = np.asarray(y, dtype=np.float64)
        v = v.reshape(rows, m)
        nan = np.isnan(v)
        keep[np.minimum(base + np.argmin(np.where(nan, np.inf, v), axis=1), n - 1)] = True
        keep[np.minimum(base + np.argmax(np.where(nan, -np.inf, v), axis=1), n - 1)] = True
        # a gap inside a run stays a gap: keep its first NaN sample
        gap = nan.any(axis=1) & ~nan.all(axis=1)
        keep[np.minimum(base[gap] + np.argmax(nan[gap], axis=1), n - 1)] = True
    return (t[keep], *(np.asarray(y)[keep] for y in ys))
