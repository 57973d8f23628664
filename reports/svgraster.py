"""Raster parts of the report's SVG figures, as inline PNG data: colour-mapped images (the
spectrogram) and dense scatter plots (thousands of dots as one image, not thousands of marks).

Stdlib zlib + numpy only (no imaging library): palette PNGs for images, RGBA for scatter.
"""

from __future__ import annotations

import base64
import struct
import warnings
import zlib

import numpy as np

# matplotlib's viridis at 33 evenly spaced levels, interpolated linearly to 256 entries
_VIRIDIS = ('440154 470d60 48186a 482374 472d7b 453781 424086 3e4989 3b528b 375b8d 33638d '
            '2f6b8e 2c728e 297a8e 26828e 23898e 21918c 1f988b 1fa088 22a785 28ae80 32b67a '
            '3fbc73 4ec36b 5ec962 70cf57 84d44b 98d83e addc30 c2df23 d8e219 ece51b fde725')


def viridis(levels: int = 256) -> np.ndarray:
    """The viridis colour map as (levels, 3) uint8 RGB."""
    anchors = np.array([[int(h[i:i + 2], 16) for i in (0, 2, 4)] for h in _VIRIDIS.split()],
                       dtype=np.float64)
    x = np.linspace(0.0, 1.0, len(anchors))
    u = np.linspace(0.0, 1.0, levels)
    return np.round(np.column_stack([np.interp(u, x, anchors[:, k]) for k in range(3)])
                    ).astype(np.uint8)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (struct.pack('>I', len(data)) + kind + data
            + struct.pack('>I', zlib.crc32(kind + data) & 0xFFFFFFFF))


def png(pixels: np.ndarray, palette: np.ndarray | None = None) -> bytes:
    """PNG bytes of (h, w) uint8 palette indices (with a (n, 3) uint8 palette) or of (h, w, 4)
    uint8 RGBA; rows top to bottom, each row 'Up'-filtered (difference to the row above)."""
    pixels = np.ascontiguousarray(pixels, dtype=np.uint8)
    h, w = pixels.shape[:2]
    rows = pixels.reshape(h, -1)
    up = np.diff(rows, axis=0, prepend=np.zeros((1, rows.shape[1]), np.uint8))
    raw = np.column_stack([np.full(h, 2, np.uint8), up]).tobytes()
    color_type = 3 if palette is not None else 6
    out = [b'\x89PNG\r\n\x1a\n', _chunk(b'IHDR', struct.pack('>IIBBBBB', w, h, 8, color_type,
                                                             0, 0, 0))]
    if palette is not None:
        out.append(_chunk(b'PLTE', np.ascontiguousarray(palette, np.uint8).tobytes()))
    out += [_chunk(b'IDAT', zlib.compress(raw, 6)), _chunk(b'IEND', b'')]
    return b''.join(out)


def data_uri(png_bytes: bytes) -> str:
    """'data:image/png;base64,...' for an SVG <image href>."""
    return 'data:image/png;base64,' + base64.b64encode(png_bytes).decode('ascii')


def image_png(z: np.ndarray, max_cols: int, max_rows: int) -> bytes:
    """Colour-map z (rows = y upwards, columns = x; NaN as the lowest level) to a viridis
    palette PNG, its range mapped to the whole map; columns and rows beyond max_cols/max_rows
    are averaged in blocks first (the antialiasing a resampled image needs)."""
    z = np.asarray(z, dtype=np.float64)
    z = _block_mean(_block_mean(z, max_cols, axis=1), max_rows, axis=0)
    finite = np.isfinite(z)
    lo, hi = (float(z[finite].min()), float(z[finite].max())) if finite.any() else (0.0, 1.0)
    level = np.where(finite, (z - lo) / (hi - lo if hi > lo else 1.0), 0.0)
    idx = np.clip(np.round(level * 255), 0, 255).astype(np.uint8)
    return png(idx[::-1], viridis())


def _block_mean(z: np.ndarray, most: int, axis: int) -> np.ndarray:
    n = z.shape[axis]
    k = -(-n // max(most, 1))
    if k <= 1:
        return z
    m = -(-n // k) * k
    pad = [(0, 0), (0, 0)]
    pad[axis] = (0, m - n)
    z = np.pad(z, pad, constant_values=np.nan)
    shape = (z.shape[0] // k, k, z.shape[1]) if axis == 0 else (z.shape[0], z.shape[1] // k, k)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)   # an all-NaN block stays NaN
        return np.nanmean(z.reshape(shape), axis=axis + 1)


def scatter_png(series: list[tuple[np.ndarray, np.ndarray, tuple[int, int, int], float]],
                width: int, height: int, radius: float) -> bytes:
    """RGBA PNG (width x height px, transparent background) of dots: series of (x, y, RGB,
    alpha) with positions in px (y = 0 at the top); each dot an antialiased disc of `radius`
    px. Dots of one series overlap as matplotlib's do (1 - prod(1 - alpha w) coverage, w the
    disc's share of the pixel), the series painted in order."""
    r = int(np.ceil(radius)) + 1
    oy, ox = (g.ravel() for g in np.mgrid[-r:r + 1, -r:r + 1])
    stamps = []   # (pixel index, log of the uncovered share) of each series' dots
    for x, y, _rgb, alpha in series:
        ok = np.isfinite(x) & np.isfinite(y)
        x, y = x[ok][:, None], y[ok][:, None]
        cx, cy = np.floor(x).astype(np.int64) + ox, np.floor(y).astype(np.int64) + oy
        w = np.clip(radius + 0.5 - np.hypot(cx + 0.5 - x, cy + 0.5 - y), 0.0, 1.0)
        keep = (w > 0) & (cx >= 0) & (cx < width) & (cy >= 0) & (cy < height)
        stamps.append(((cy * width + cx)[keep],
                       np.log1p(-np.minimum(alpha * w[keep], 1 - 1e-9))))
    touched = np.unique(np.concatenate([i for i, _ in stamps])) if stamps else np.array([], int)
    premul = np.zeros((len(touched), 3))
    cover = np.zeros(len(touched))
    for (idx, log_clear), (_x, _y, rgb, _a) in zip(stamps, series, strict=True):
        a = -np.expm1(np.bincount(np.searchsorted(touched, idx), log_clear,
                                  minlength=len(touched)))
        premul = premul * (1.0 - a[:, None]) + np.asarray(rgb, np.float64) * a[:, None]
        cover = cover * (1.0 - a) + a
    rgba = np.zeros((height * width, 4), np.uint8)
    rgba[touched, :3] = np.clip(np.round(premul / np.maximum(cover, 1e-12)[:, None]), 0, 255)
    rgba[touched, 3] = np.clip(np.round(255.0 * cover), 0, 255)
    return png(rgba.reshape(height, width, 4))
