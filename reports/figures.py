"""Matplotlib figures in one consistent style, returned as inline SVG strings."""

from __future__ import annotations

import io
import re
from collections.abc import Iterator
from contextlib import contextmanager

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
MAX_POINTS = 4000  # per line: keeps a 10-minute log's report small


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


def to_svg(fig: object) -> str:
    """Render a figure as an inline <svg> element (no XML prolog, no external references)."""
    buf = io.StringIO()
    with mpl.rc_context(STYLE):
        fig.tight_layout()
        fig.savefig(buf, format='svg', metadata={'Date': None})
    svg = buf.getvalue()
    svg = svg[svg.index('<svg'):]
    return re.sub(r'<!--.*?-->', '', svg, flags=re.DOTALL)


def decimate(t, *ys):
    """Thin (t, y...) to at most MAX_POINTS samples for plotting (every k-th sample)."""
    import numpy as np

    n = len(t)
    if n <= MAX_POINTS:
        return (t, *ys)
    step = int(np.ceil(n / MAX_POINTS))
    return (t[::step], *(y[::step] for y in ys))
