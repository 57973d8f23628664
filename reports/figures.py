"""Matplotlib figures in one consistent style, returned as inline SVG strings."""

from __future__ import annotations

import io
import re
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from contextvars import ContextVar

import matplotlib as mpl

mpl.use('Agg')
import matplotlib.pyplot as plt

STYLE = {
    'figure.figsize': (9.0, 3.2),
    'figure.dpi': 100,
    'axes.grid': True,
    'grid.alpha': 0.3,
    'axes.spines.top': False,
    'axes.spines.right': False,
    'axes.titlesize': 10,
    'axes.labelsize': 9,
    'xtick.labelsize': 8,
    'ytick.labelsize': 8,
    'legend.fontsize': 8,
    'legend.frameon': False,
    'lines.linewidth': 1.0,
    'svg.fonttype': 'none',
    'svg.hashsalt': 'logtool',
    'path.simplify': True,
    'path.simplify_threshold': 0.5,
    'agg.path.chunksize': 10000,
}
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


def _mark(fig: object) -> None:
    """Shade each marked span on the axes of a time-axis figure; label the top axes once per
    group of markers that start close together (labels joined, staggered when near)."""
    marks = _MARKERS.get()
    axes = list(fig.axes)
    if not marks or not any(a.get_xlabel().startswith('time') for a in axes):
        return
    for k, ax in enumerate(axes):
        lo, hi = ax.get_xlim()
        near = 0.03 * (hi - lo)
        groups: list[list[object]] = []   # [t0, label, severity]
        for t0, t1, label, severity in sorted(marks):
            if t1 < lo or t0 > hi:
                continue
            color = MARKER_COLORS.get(severity, '#607d8b')
            if t1 - t0 > 0.02 * (hi - lo):
                ax.axvspan(t0, t1, color=color, alpha=0.12, lw=0)
            ax.axvline(t0, color=color, lw=0.9, ls='--')
            if groups and t0 - groups[-1][0] < near:
                groups[-1][1] += f', {label}'
            else:
                groups.append([t0, label, severity])
        if k == 0:
            for j, (t0, label, severity) in enumerate(groups):
                stagger = 9 * (j % 2) if j and t0 - groups[j - 1][0] < 4 * near else 0
                ax.annotate(label, (t0, 1.0), xycoords=('data', 'axes fraction'),
                            xytext=(2, stagger), textcoords='offset points',
                            color=MARKER_COLORS.get(severity, '#607d8b'), fontsize=7,
                            ha='left', va='bottom', annotation_clip=False)
        ax.set_xlim(lo, hi)


@contextmanager
def figure(nrows: int = 1, ncols: int = 1, *, height: float | None = None,
           sharex: bool = True) -> Iterator[tuple[object, object]]:
    """Yield (fig, axes) inside the report style; the figure is closed afterwards."""
    with mpl.rc_context(STYLE):
        size = (STYLE['figure.figsize'][0], height or 2.2 + 1.6 * nrows)
        fig, axes = plt.subplots(nrows, ncols, figsize=size, sharex=sharex, squeeze=False)
        try:
            yield fig, axes
        finally:
            plt.close(fig)


_SUPERSCRIPT = str.maketrans('-0123456789', '\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076'
                             '\u2077\u2078\u2079')


def _decade(value: float, _pos: object = None) -> str:
    """'10⁻³' for a power of ten in plain Unicode text, '' between decades."""
    import math

    if value <= 0:
        return ''
    exp = math.log10(value)
    if abs(exp - round(exp)) > 1e-9:
        return ''
    return '10' + str(round(exp)).translate(_SUPERSCRIPT)


def _plain_log_labels(fig: object) -> None:
    """Log-axis labels as Unicode text instead of mathtext (same look; mathtext parsing was
    most of a spectrum figure's rendering time)."""
    from matplotlib.ticker import FuncFormatter, NullFormatter

    for ax in fig.axes:
        for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
            if scale == 'log':
                axis.set_major_formatter(FuncFormatter(_decade))
                axis.set_minor_formatter(NullFormatter())


def to_svg(fig: object) -> str:
    """Render a figure as an inline <svg> element (no XML prolog, no external references)."""
    buf = io.StringIO()
    _mark(fig)
    _plain_log_labels(fig)
    with mpl.rc_context(STYLE):
        fig.tight_layout()
        fig.savefig(buf, format='svg', metadata={'Date': None})
    svg = buf.getvalue()
    svg = svg[svg.index('<svg'):]
    return re.sub(r'<!--.*?-->', '', svg, flags=re.DOTALL)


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
