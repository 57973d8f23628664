"""Axis scaling for reports.svgplot: autoscaled limits, nice linear and log ticks, tick
labels in Unicode text, and estimated text widths for the layout."""

from __future__ import annotations

import math

import numpy as np

MARGIN = 0.05            # autoscale margin: 5 % of the data range on each side
_SUPERSCRIPT = str.maketrans('-0123456789', '\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075'
                             '\u2076\u2077\u2078\u2079')


def text_width(s: str, size: float) -> float:
    """Estimated width [pt] of s in a DejaVu-like sans-serif at size [pt] (errs wide)."""
    narrow, wide = ".,:;il|!'()[] ", 'mwMW\u2212%@'
    return size * sum(0.34 if c in narrow else 0.92 if c in wide else
                      0.72 if c.isupper() else 0.62 for c in s)


def autoscale(arrays: list[np.ndarray], margin: bool) -> tuple[float, float]:
    """(lo, hi) over the finite values of arrays, widened by MARGIN of the range on each
    side when margin; a constant range is widened to +-5 % (at least +-0.5)."""
    vals = [a[np.isfinite(a)] for a in arrays]
    vals = [v for v in vals if len(v)]
    if not vals:
        return 0.0, 1.0
    lo, hi = min(float(v.min()) for v in vals), max(float(v.max()) for v in vals)
    if hi - lo <= 1e-12 * max(abs(lo), abs(hi), 1.0):
        pad = max(abs(lo) * 0.05, 0.5)
        return lo - pad, hi + pad
    pad = MARGIN * (hi - lo) if margin else 0.0
    return lo - pad, hi + pad


def nice_ticks(lo: float, hi: float, nbins: int) -> tuple[np.ndarray, float]:
    """Ticks at multiples of 1, 2, 2.5 or 5 x 10^k inside [lo, hi], at most nbins intervals
    (matplotlib's MaxNLocator); (ticks, step)."""
    raw = (hi - lo) / max(nbins, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(s * mag for s in (1, 2, 2.5, 5, 10) if s * mag >= raw * (1 - 1e-9))
    k = np.arange(math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9) + 1)
    return k * step, step


def tick_labels(ticks: np.ndarray, step: float) -> tuple[list[str], str]:
    """Tick labels with as many decimals as the step needs, Unicode minus; values of 1e5 and
    above or below 1e-2 as multiples of a power of ten, returned as '×10ⁿ' (else '')."""
    big = float(np.max(np.abs(ticks))) if len(ticks) else 0.0
    exp = math.floor(math.log10(big)) if big >= 1e5 or 0 < big < 1e-2 else 0
    scaled, s = ticks / 10.0 ** exp, step / 10.0 ** exp
    dec = next(d for d in range(12) if abs(s * 10 ** d - round(s * 10 ** d)) < 1e-6 * 10 ** d)
    labels = [f'{0.0 if abs(v) < s * 1e-6 else v:.{dec}f}'.replace('-', '\u2212') for v in scaled]
    return labels, f'\u00d710{str(exp).translate(_SUPERSCRIPT)}' if exp else ''


def log_ticks(lo: float, hi: float, nbins: int) -> tuple[np.ndarray, np.ndarray]:
    """Decade ticks (log10) inside [lo, hi], every k-th decade for at most nbins labels, and
    the 2..9 minor ticks when every decade is labelled."""
    d = np.arange(math.ceil(lo - 1e-9), math.floor(hi + 1e-9) + 1)
    stride = max(1, math.ceil(len(d) / max(nbins, 1)))
    major = d[d % stride == 0]
    if stride > 1:
        return major, np.array([])
    m = np.log10(np.arange(2, 10))
    minor = (np.arange(math.floor(lo), math.ceil(hi) + 1)[:, None] + m).ravel()
    return major, minor[(minor >= lo) & (minor <= hi)]


def decade(k: float) -> str:
    """'10⁻³' for the decade k (log10)."""
    return '10' + str(round(k)).translate(_SUPERSCRIPT)
