"""A small SVG plotter for the report's figures: stacked axes with lines, log-y lines, shaded
spans, rules, bars, raster dots and images, nice ticks, grid, legends and labels, written as one
self-contained <svg> (images inline as PNG data). The Axes methods take the names and keywords
of matplotlib's, for the subset the report uses, and draw in the look of the report's former
matplotlib style; on the report's figures it is ~20x faster than matplotlib's SVG backend, and
it imports nothing but numpy.

Units: the SVG's user unit is the point (1/72 in); data paths are written as integer moves of
1/RES pt. Text is SVG text in the viewer's sans-serif font; its width is estimated for layout.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from html import escape

import numpy as np

from reports.svgraster import data_uri, image_png, scatter_png
from reports.svgticks import autoscale, decade, log_ticks, nice_ticks, text_width, tick_labels

FONT = "'DejaVu Sans','Bitstream Vera Sans',Verdana,Arial,sans-serif"
TICK_FS, LABEL_FS, LEGEND_FS, NOTE_FS = 8.0, 9.0, 8.0, 7.0    # font sizes [pt]
TICK_LEN, MINOR_LEN, PAD = 3.5, 2.0, 3.5                      # [pt]
RES = 10                 # data paths in integer 1/RES pt
DOTS_PX_PER_PT = 1.5     # resolution of the raster dots image [px/pt]
GRID = 'stroke="#b0b0b0" stroke-opacity="0.3" stroke-width="0.8"'
NAMED = {'k': '#000000', 'black': '#000000', 'white': '#ffffff'}
DASHES = {'-': None, '--': (3.7, 1.6), ':': (1.0, 1.65), '-.': (6.4, 1.6, 1.0, 1.6)}
Box = tuple[float, float, float, float]   # axes left, top, width, height [pt]
Limits = tuple[float, float]              # (log10 of the) axis limits


@dataclass
class _Line:
    x: np.ndarray
    y: np.ndarray
    color: str
    lw: float
    alpha: float
    label: str | None
    dash: tuple[float, ...] | None = None
    dots: float = 0.0    # dot diameter [pt]; 0: a line


@dataclass
class _Rect:             # data coordinates; None: the whole axes in that direction
    x0: float | None
    x1: float | None
    y0: float | None
    y1: float | None
    color: str
    alpha: float
    label: str | None = None


@dataclass
class _Image:
    z: np.ndarray        # rows = y upwards
    extent: tuple[float, float, float, float]


class Axes:
    """One plot area: its artists, labels and axis settings (matplotlib's names)."""

    def __init__(self, fig: Figure) -> None:
        self.fig = fig
        self.lines: list[_Line] = []
        self.rects: list[_Rect] = []          # spans and bars, drawn below the lines
        self.rules: list[_Line] = []          # vertical and horizontal rules, above them
        self.images: list[_Image] = []
        self.notes: list[tuple[float, str, str, float]] = []   # (x, text, colour, raise [pt])
        self.xlabel = self.ylabel = ''
        self.ylog = False
        self.yticks = True
        self.xlim: tuple[float, float] | None = None
        self.legend_at: tuple[str, int] | None = None

    def plot(self, x, y, fmt: str = '', *, color: str = '#1f77b4', label: str | None = None,
             alpha: float = 1.0, lw: float = 1.0, ms: float = 2.0) -> None:
        """A line through (x, y) (NaN: a gap), or dots of diameter ms [pt] with fmt '.'
        (dots are drawn as one raster image)."""
        self.lines.append(_Line(np.asarray(x, np.float64), np.asarray(y, np.float64),
                                NAMED.get(color, color), lw, alpha, label,
                                dots=ms if fmt == '.' else 0.0))

    def semilogy(self, x, y, **kw) -> None:
        """A line on a log-scaled y axis (non-positive values are gaps)."""
        self.ylog = True
        self.plot(x, y, **kw)

    def axvspan(self, x0: float, x1: float, *, color: str, alpha: float = 1.0,
                lw: float = 0.0) -> None:
        """Shade x0 <= x <= x1 over the whole height (lw: accepted, no edge is drawn)."""
        self.rects.append(_Rect(float(x0), float(x1), None, None, NAMED.get(color, color), alpha))

    def axvline(self, x: float, *, color: str, lw: float = 1.0, ls: str = '-') -> None:
        self.rules.append(_Line(np.array([x, x], np.float64), np.array([np.nan, np.nan]),
                                NAMED.get(color, color), lw, 1.0, None, DASHES[ls]))

    def axhline(self, y: float, *, color: str, lw: float = 1.0, ls: str = '-') -> None:
        self.rules.append(_Line(np.array([np.nan, np.nan]), np.array([y, y], np.float64),
                                NAMED.get(color, color), lw, 1.0, None, DASHES[ls]))

    def barh(self, y: float, width: float, *, left: float = 0.0, height: float = 0.8,
             color: str = '#1f77b4', label: str | None = None) -> None:
        self.rects.append(_Rect(left, left + width, y - height / 2, y + height / 2,
                                NAMED.get(color, color), 1.0, label))

    def imshow(self, z, *, extent: tuple[float, float, float, float], origin: str = 'lower',
               aspect: str = 'auto', cmap: str = 'viridis') -> None:
        """z (rows = y) colour-mapped with viridis over its range, filling extent."""
        if (origin, aspect, cmap) != ('lower', 'auto', 'viridis'):
            raise ValueError('imshow supports origin="lower", aspect="auto", cmap="viridis"')
        self.images.append(_Image(np.asarray(z, np.float64), tuple(map(float, extent))))

    def set_xlabel(self, s: str) -> None:
        self.xlabel = s

    def set_ylabel(self, s: str) -> None:
        self.ylabel = s

    def get_xlabel(self) -> str:
        return self.xlabel

    def set_xlim(self, lo: float, hi: float) -> None:
        self.xlim = (float(lo), float(hi))

    def get_xlim(self) -> tuple[float, float]:
        return self.fig.xlim(self)

    def set_yticks(self, ticks: list) -> None:
        """Only [] is supported: no y ticks (nor y grid)."""
        self.yticks = bool(ticks)

    def legend(self, loc: str = 'upper right', ncol: int = 1) -> None:
        """Legend of the labelled artists (each label once): loc 'upper right', 'upper
        left' or 'outside right' (beside the axes, vertically centred)."""
        self.legend_at = (loc, ncol)

    def note(self, x: float, text: str, color: str, rise: float = 0.0) -> None:
        """A small label just above the axes at data x (raised by rise [pt])."""
        self.notes.append((float(x), text, color, rise))

    def _xdata(self) -> tuple[list[np.ndarray], bool]:
        xs = [ln.x for ln in self.lines] + [ln.x for ln in self.rules]
        xs += [np.array([r.x0, r.x1], np.float64) for r in self.rects]
        xs += [np.array(im.extent[:2]) for im in self.images]
        return xs, bool(self.images)

    def ylim(self) -> tuple[float, float]:
        """Autoscaled y limits (log10 of them on a log axis)."""
        ys = [ln.y for ln in self.lines] + [ln.y for ln in self.rules]
        ys += [np.array([r.y0, r.y1], np.float64) for r in self.rects if r.y0 is not None]
        ys += [np.array(im.extent[2:]) for im in self.images]
        if not self.ylog:
            return autoscale(ys, margin=not self.images)
        lo, hi = autoscale([np.log10(y[y > 0]) for y in ys], margin=not self.images)
        # at least one labelled decade: a range inside one decade is widened to its ends
        return (math.floor(lo), math.ceil(hi)) if math.floor(hi) < math.ceil(lo) else (lo, hi)


class Figure:
    """Axes stacked in rows, sharing x when sharex; svg() lays them out and draws them."""

    def __init__(self, nrows: int, width_in: float, height_in: float, sharex: bool = True):
        self.width, self.height = 72.0 * width_in, 72.0 * height_in
        self.sharex = sharex
        self.axes = [Axes(self) for _ in range(nrows)]

    def xlim(self, ax: Axes) -> tuple[float, float]:
        """x limits of ax: set, else autoscaled (over all axes when sharex; no margin where an
        image fixes the edges)."""
        group = self.axes if self.sharex else [ax]
        for a in group:
            if a.xlim is not None:
                return a.xlim
        xs, exact = [], False
        for a in group:
            data, fixed = a._xdata()
            xs += data
            exact |= fixed
        return autoscale(xs, margin=not exact)

    def svg(self) -> str:
        """The figure as one <svg> element (no XML prolog, nothing external)."""
        w, h, n = self.width, self.height, len(self.axes)
        bottom_block = TICK_LEN + PAD + 1.2 * TICK_FS + 5.0 + (
            PAD + 1.2 * LABEL_FS if any(a.xlabel for a in self.axes) else 0.0)
        notes = any(a.notes for a in self.axes[:1])
        top = 6.0 + (1.3 * NOTE_FS + 9.0 if notes else 0.0)
        gap = TICK_LEN + 11.0 if self.sharex else bottom_block + 6.0
        axh = (h - top - bottom_block - gap * (n - 1)) / n
        ylims = [a.ylim() for a in self.axes]
        nbins_y = int(np.clip(axh // (2 * TICK_FS), 1, 9))
        yt = [_yticks(a, lim, nbins_y) for a, lim in zip(self.axes, ylims, strict=True)]
        label_w = max((text_width(s, TICK_FS) for t in yt for s in t[2]), default=0.0)
        left = 5.0 + (1.2 * LABEL_FS + PAD if any(a.ylabel for a in self.axes) else 0.0) \
            + label_w + PAD + TICK_LEN
        legend_w = max((_legend(a)[1] for a in self.axes
                        if a.legend_at and a.legend_at[0] == 'outside right'), default=0.0)
        right = 10.0 + (legend_w + 8.0 if legend_w else 0.0)
        axw = w - left - right
        out = []
        for i, a in enumerate(self.axes):
            y0 = top + i * (axh + gap)
            box = (left, y0, axw, axh)
            labelled = i == n - 1 or not self.sharex
            out.append(_draw_axes(a, box, self.xlim(a), ylims[i], yt[i], labelled, f'\0{i}'))
        body = ''.join(out)
        uid = hashlib.sha1(body.encode()).hexdigest()[:10]
        body = body.replace('\0', f'c{uid}')
        return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{_num(w)}pt" '
                f'height="{_num(h)}pt" viewBox="0 0 {_num(w)} {_num(h)}">'
                f'<g font-family="{escape(FONT)}" font-size="{_num(TICK_FS)}" fill="#000">'
                f'<rect width="100%" height="100%" fill="#fff"/>{body}</g></svg>')


def _yticks(a: Axes, lim: Limits, nbins: int) -> tuple:
    """(major positions, minor positions, labels, offset text) of a's y axis."""
    if not a.yticks:
        return np.array([]), np.array([]), [], ''
    if a.ylog:
        major, minor = log_ticks(*lim, nbins)
        return major, minor, [decade(k) for k in major], ''
    ticks, step = nice_ticks(*lim, nbins)
    labels, offset = tick_labels(ticks, step)
    return ticks, np.array([]), labels, offset


def _draw_axes(a: Axes, box: Box, xlim: Limits, ylim: Limits, yt: tuple, labelled: bool,
               cid: str) -> str:
    """SVG of one axes: its data (clipped to the axes, id cid) and then its frame."""
    x0, y0, w, h = box
    sx = w / (xlim[1] - xlim[0])
    sy = h / (ylim[1] - ylim[0])

    def px(x):
        return (np.asarray(x, np.float64) - xlim[0]) * sx

    def py(y):
        y = np.asarray(y, np.float64)
        if a.ylog:
            with np.errstate(divide='ignore', invalid='ignore'):
                y = np.where(y > 0, np.log10(y), np.nan)
        return h - (y - ylim[0]) * sy

    out = [f'<clipPath id="{cid}"><rect x="{_num(x0)}" y="{_num(y0)}" width="{_num(w)}" '
           f'height="{_num(h)}"/></clipPath><g clip-path="url(#{cid})">'
           f'<g transform="translate({_num(x0)} {_num(y0)})">']
    for im in a.images:
        e0, e1 = px(im.extent[:2]), py(im.extent[2:])
        uri = data_uri(image_png(im.z, int(2 * w), int(2 * h)))
        out.append(f'<image x="{_num(e0[0])}" y="{_num(e1[1])}" width="{_num(e0[1] - e0[0])}" '
                   f'height="{_num(e1[0] - e1[1])}" preserveAspectRatio="none" href="{uri}"/>')
    for r in a.rects:
        rx = np.clip(px([r.x0, r.x1]), -1, w + 1)
        ry = np.clip(py([r.y1, r.y0]), -1, h + 1) if r.y0 is not None else (0.0, h)
        out.append(f'<rect x="{_num(rx[0])}" y="{_num(ry[0])}" width="{_num(rx[1] - rx[0])}" '
                   f'height="{_num(ry[1] - ry[0])}" fill="{r.color}"{_opacity("fill", r.alpha)}/>')
    xt, xstep = nice_ticks(*xlim, int(np.clip(w // (3 * TICK_FS), 1, 9)))
    grid = [f'M{_num(v)} 0V{_num(h)}' for v in px(xt)]
    grid += [f'M0 {_num(v)}H{_num(w)}' for v in py(10.0 ** yt[0] if a.ylog else yt[0])]
    out.append(f'<path d="{"".join(grid)}" fill="none" {GRID}/>')
    dots = [ln for ln in a.lines if ln.dots and (np.isfinite(ln.x) & np.isfinite(ln.y)).any()]
    if dots:
        k = DOTS_PX_PER_PT     # one image for all dot series, at the first one's size
        png = scatter_png([(px(d.x) * k, py(d.y) * k, _rgb(d.color), d.alpha) for d in dots],
                          math.ceil(w * k), math.ceil(h * k), dots[0].dots / 2 * k)
        out.append(f'<image width="{_num(math.ceil(w * k) / k)}" '
                   f'height="{_num(math.ceil(h * k) / k)}" href="{data_uri(png)}"/>')
    paths = [(ln, px(ln.x), py(ln.y)) for ln in a.lines if not ln.dots]
    for rule in a.rules:
        vertical = bool(np.isfinite(rule.x).all())
        paths.append((rule, px(rule.x) if vertical else np.array([0.0, w]),
                      np.array([h, 0.0]) if vertical else py(rule.y)))
    for ln, x, y in paths:
        dash = '' if ln.dash is None else \
            f' stroke-dasharray="{" ".join(_num(d * ln.lw * RES) for d in ln.dash)}"'
        out.append(f'<path transform="scale({1 / RES:g})" d="{_path(x, y)}" fill="none" '
                   f'stroke="{ln.color}" stroke-width="{_num(ln.lw * RES)}"'
                   f'{_opacity("stroke", ln.alpha)}{dash} stroke-linejoin="round"/>')
    out.append('</g></g>')
    out.append(_frame(a, box, xlim, xt, xstep, yt, labelled, px, py))
    return ''.join(out)


def _frame(a: Axes, box: Box, xlim: Limits, xt: np.ndarray, xstep: float, yt: tuple,
           labelled: bool, px: Callable, py: Callable) -> str:
    """Spines, ticks, tick labels, axis labels, legend and notes of one axes."""
    x0, y0, w, h = box
    yb = y0 + h
    out = [f'<path d="M{_num(x0)} {_num(y0)}V{_num(yb)}H{_num(x0 + w)}" fill="none" '
           'stroke="#000" stroke-width="0.8"/>']
    ticks = [f'M{_num(x0 + v)} {_num(yb)}v{TICK_LEN}' for v in px(xt)]
    ymaj, ymin, ylabels, offset = yt
    yv = py(10.0 ** ymaj if a.ylog else ymaj)
    ticks += [f'M{_num(x0)} {_num(y0 + v)}h-{TICK_LEN}' for v in yv]
    ticks += [f'M{_num(x0)} {_num(y0 + v)}h-{MINOR_LEN}' for v in py(10.0 ** ymin)] \
        if len(ymin) else []
    out.append(f'<path d="{"".join(ticks)}" stroke="#000" stroke-width="0.8"/>')
    ty = yb + TICK_LEN + PAD + 0.8 * TICK_FS
    if labelled:
        xl, x_offset = tick_labels(xt, xstep)
        out += [f'<text x="{_num(x0 + v)}" y="{_num(ty)}" text-anchor="middle">{s}</text>'
                for v, s in zip(px(xt), xl, strict=True)]
        if x_offset:
            out.append(f'<text x="{_num(x0 + w)}" y="{_num(ty + 1.1 * TICK_FS)}" '
                       f'text-anchor="end">{x_offset}</text>')
        if a.xlabel:
            out.append(f'<text x="{_num(x0 + w / 2)}" y="{_num(ty + PAD + 1.1 * LABEL_FS)}" '
                       f'font-size="{LABEL_FS:g}" text-anchor="middle">{escape(a.xlabel)}</text>')
    lx = x0 - TICK_LEN - PAD
    out += [f'<text x="{_num(lx)}" y="{_num(y0 + v)}" dy="0.35em" text-anchor="end">{s}</text>'
            for v, s in zip(yv, ylabels, strict=True)]
    if offset:
        out.append(f'<text x="{_num(x0)}" y="{_num(y0 - 2)}">{offset}</text>')
    if a.ylabel:
        label_w = max((text_width(s, TICK_FS) for s in ylabels), default=0.0)
        yx = lx - label_w - PAD - 0.25 * LABEL_FS
        out.append(f'<text transform="translate({_num(yx)} {_num(y0 + h / 2)}) rotate(-90)" '
                   f'font-size="{LABEL_FS:g}" text-anchor="middle">{escape(a.ylabel)}</text>')
    if a.legend_at:
        out.append(_legend(a, box)[0])
    for x, text, color, rise in a.notes:
        if xlim[0] <= x <= xlim[1]:
            out.append(f'<text x="{_num(x0 + px(x) + 2)}" y="{_num(y0 - 2 - rise)}" '
                       f'font-size="{NOTE_FS:g}" fill="{color}">{escape(text)}</text>')
    return ''.join(out)


def _legend(a: Axes, box: Box | None = None) -> tuple[str, float]:
    """(SVG of a's legend placed in box, its width [pt]): each label once, columns filled
    top to bottom (matplotlib's layout: 2 em handles, 2 em between columns)."""
    loc, ncol = a.legend_at or ('upper right', 1)
    seen: dict[str, tuple[str, str, float, float]] = {}
    for ln in a.lines:
        if ln.label and ln.label not in seen:
            seen[ln.label] = ('dot' if ln.dots else 'line', ln.color, ln.lw, ln.alpha)
    for r in a.rects:
        if r.label and r.label not in seen:
            seen[r.label] = ('box', r.color, 0.0, r.alpha)
    entries = list(seen.items())
    if not entries:
        return '', 0.0
    fs, em = LEGEND_FS, LEGEND_FS
    rows = math.ceil(len(entries) / ncol)
    cols = [entries[c * rows:(c + 1) * rows] for c in range(ncol)]
    cols = [c for c in cols if c]
    col_w = [2 * em + 0.8 * em + max(text_width(k, fs) for k, _ in c) for c in cols]
    width = sum(col_w) + 2 * em * (len(cols) - 1) + 0.8 * em
    if box is None:
        return '', width
    x0, y0, w, h = box
    row_h = 1.5 * fs
    height = rows * row_h
    lx = {'upper left': x0 + 0.5 * em, 'outside right': x0 + w + 8.0}.get(loc,
                                                                           x0 + w - width)
    ly = y0 + (h - height) / 2 if loc == 'outside right' else y0 + 0.5 * em + 0.4 * em
    out = []
    cx = lx + 0.4 * em
    for c, cw in zip(cols, col_w, strict=True):
        for r, (label, (kind, color, lw, alpha)) in enumerate(c):
            yc = ly + (r + 0.5) * row_h
            if kind == 'line':
                out.append(f'<path d="M{_num(cx)} {_num(yc)}h{_num(2 * em)}" stroke="{color}" '
                           f'stroke-width="{_num(lw)}"{_opacity("stroke", alpha)}/>')
            elif kind == 'dot':
                out.append(f'<circle cx="{_num(cx + em)}" cy="{_num(yc)}" r="1.5" '
                           f'fill="{color}"/>')
            else:
                out.append(f'<rect x="{_num(cx + 0.5 * em)}" y="{_num(yc - 0.35 * em)}" '
                           f'width="{_num(em)}" height="{_num(0.7 * em)}" fill="{color}"/>')
            out.append(f'<text x="{_num(cx + 2.8 * em)}" y="{_num(yc)}" dy="0.35em" '
                       f'font-size="{fs:g}">{escape(label)}</text>')
        cx += cw + 2 * em
    return ''.join(out), width


def _path(x: np.ndarray, y: np.ndarray) -> str:
    """SVG path data through the finite points: 'M x y l dx dy ...' per run in integer
    1/RES pt, repeated points dropped."""
    ok = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
    if not len(ok):
        return ''
    q = np.column_stack([np.round(np.clip(x[ok], -1e5, 1e5) * RES),
                         np.round(np.clip(y[ok], -1e5, 1e5) * RES)]).astype(np.int64)
    parts = []
    for run in np.split(np.arange(len(ok)), np.flatnonzero(np.diff(ok) > 1) + 1):
        p = q[run]
        d = np.diff(p, axis=0)
        d = d[(d != 0).any(axis=1)]
        moves = ' '.join(map(str, d.ravel().tolist())).replace(' -', '-')
        parts.append(f'M{p[0, 0]} {p[0, 1]}' + (f'l{moves}' if len(d) else 'h0'))
    return ''.join(parts)


def _num(v: float) -> str:
    """A coordinate or size in at most 2 decimals, trailing zeros dropped."""
    return f'{v:.2f}'.rstrip('0').rstrip('.')


def _opacity(what: str, alpha: float) -> str:
    return '' if alpha >= 1.0 else f' {what}-opacity="{_num(alpha)}"'


def _rgb(color: str) -> tuple[int, int, int]:
    c = color.lstrip('#')
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)
