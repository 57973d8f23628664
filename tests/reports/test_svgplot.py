"""The report's SVG plotter (reports.svgplot, svgticks, svgraster): well-formed self-contained
SVG with the figure's information (series, axis labels, legends, ticks, log axes, markers),
exact path coordinates, valid PNG images, and no matplotlib."""

from __future__ import annotations

import re
import struct
import subprocess
import sys
import warnings
import xml.etree.ElementTree as ET
import zlib

import numpy as np
import pytest

from reports.figures import figure, time_markers, to_svg
from reports.svgplot import RES, _path
from reports.svgraster import image_png, png, scatter_png
from reports.svgticks import log_ticks, nice_ticks, tick_labels

SVG = '{http://www.w3.org/2000/svg}'


def _texts(root: ET.Element) -> list[str]:
    return [t.text or '' for t in root.iter(f'{SVG}text')]


def _two_row_figure() -> str:
    t = np.linspace(0.0, 600.0, 3001)
    with figure(2) as (fig, ax):
        ax[0].axvspan(10.0, 590.0, color='#2ca02c', alpha=0.15)
        ax[0].plot(t, np.sin(t), color='#d62728', label='setpoint')
        ax[0].plot(t, np.cos(t), color='#1f77b4', label='response', alpha=0.8)
        ax[0].set_ylabel('roll [deg/s]')
        ax[0].legend(loc='upper right', ncol=2)
        ax[1].semilogy(t, 1e-3 + t ** 2, color='#2ca02c', label='power')
        ax[1].set_ylabel('PSD [(rad/s)²/Hz]')
        ax[1].set_xlabel('time [s]')
        return to_svg(fig)


def test_figure_is_wellformed_svg_with_its_information() -> None:
    svg = _two_row_figure()
    root = ET.fromstring(svg)
    assert root.tag == f'{SVG}svg'
    assert root.get('width') == '648pt' and root.get('viewBox') == '0 0 648 388.8'
    texts = _texts(root)
    for label in ('roll [deg/s]', 'PSD [(rad/s)²/Hz]', 'time [s]', 'setpoint', 'response'):
        assert label in texts
    # shared x: tick labels under the bottom axes only; 0..600 in steps of 100
    assert [s for s in texts if s in {'0', '100', '200', '300', '400', '500', '600'}] == \
        ['0', '100', '200', '300', '400', '500', '600']
    assert '10⁰' in texts and '10⁴' in texts          # log axis: decade labels
    assert '\u22120.75' in texts                      # Unicode minus, one format per axis
    strokes = [p.get('stroke') for p in root.iter(f'{SVG}path') if p.get('transform')]
    assert strokes == ['#d62728', '#1f77b4', '#2ca02c']  # one path per series, in order
    assert 'http' not in svg.replace('http://www.w3.org/2000/svg', '')  # nothing external


def test_figure_output_is_deterministic_and_ids_differ_between_figures() -> None:
    a, b = _two_row_figure(), _two_row_figure()
    assert a == b
    with figure() as (fig, ax):
        ax[0].plot([0, 1], [0, 1])
        c = to_svg(fig)
    ids = set(re.findall(r'id="([^"]+)"', a))
    assert ids and not ids & set(re.findall(r'id="([^"]+)"', c))


def test_path_round_trips_coordinates_and_breaks_at_nan() -> None:
    x = np.array([1.0, 2.5, 4.0, np.nan, 10.0, 12.25])
    y = np.array([5.0, 3.0, 3.0, 1.0, 0.0, -2.0])
    d = _path(x, y)
    assert d.count('M') == 2
    pts = []
    for seg in d.split('M')[1:]:
        head, _, moves = seg.partition('l')
        p = np.array([int(v) for v in head.split()])
        pts.append(p.copy())
        nums = [int(v) for v in re.findall(r'-?\d+', moves)]
        for dx, dy in zip(nums[::2], nums[1::2], strict=True):
            p = p + np.array([dx, dy])
            pts.append(p.copy())
    want = np.column_stack([x, y])[np.isfinite(x)]
    np.testing.assert_allclose(np.array(pts) / RES, want, atol=0.5 / RES)


def test_nice_ticks_and_labels() -> None:
    ticks, step = nice_ticks(-30.0, 630.0, 9)
    assert step == 100 and ticks.tolist() == [0, 100, 200, 300, 400, 500, 600]
    ticks, step = nice_ticks(-104.0, 96.0, 8)
    assert step == 25
    labels, offset = tick_labels(ticks, step)
    assert labels[:2] == ['\u2212100', '\u221275'] and '0' in labels and offset == ''
    labels, _ = tick_labels(np.array([0.5, 0.6, 0.7]), 0.1)
    assert labels == ['0.5', '0.6', '0.7']
    labels, offset = tick_labels(np.array([0.0, 0.0025, 0.005]), 0.0025)
    assert offset == '×10⁻³' and labels == ['0.0', '2.5', '5.0']


def test_log_ticks_decades_and_minor() -> None:
    major, minor = log_ticks(-7.3, -1.4, 8)
    assert major.tolist() == [-7, -6, -5, -4, -3, -2]
    assert len(minor) > 0 and np.all((minor > -7.3) & (minor < -1.4))
    major, minor = log_ticks(-20.0, 0.0, 8)
    assert len(major) <= 8 and len(minor) == 0
    with figure() as (fig, ax):    # a range inside one decade still shows two decade labels
        ax[0].semilogy([0.0, 1.0], [2e-3, 5e-3])
        texts = _texts(ET.fromstring(to_svg(fig)))
    assert '10⁻³' in texts and '10⁻²' in texts


def test_time_markers_only_on_time_axes() -> None:
    with time_markers([(100.0, 150.0, 'motor_failure m1', 'critical')]):
        svg = _two_row_figure()
        with figure() as (fig, ax):
            ax[0].plot([0.0, 100.0], [1.0, 2.0])
            ax[0].set_xlabel('frequency [Hz]')
            spectrum = to_svg(fig)
    root = ET.fromstring(svg)
    assert _texts(root).count('motor_failure m1') == 1
    dashed = [p for p in root.iter(f'{SVG}path') if p.get('stroke-dasharray')]
    assert len(dashed) == 2 and {p.get('stroke') for p in dashed} == {'#b00020'}
    assert 'motor_failure' not in spectrum


def _decode_png(data: bytes) -> tuple[int, int, int, bytes | None, np.ndarray]:
    """(width, height, colour type, palette, pixel rows) of an 8-bit 'Up'-filtered PNG."""
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    pos, chunks = 8, {}
    while pos < len(data):
        (n,) = struct.unpack('>I', data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        (crc,) = struct.unpack('>I', data[pos + 8 + n:pos + 12 + n])
        assert crc == zlib.crc32(kind + body) & 0xFFFFFFFF
        chunks[kind] = chunks.get(kind, b'') + body
        pos += 12 + n
    w, h, depth, ctype = struct.unpack('>IIBB', chunks[b'IHDR'][:10])
    assert depth == 8
    raw = np.frombuffer(zlib.decompress(chunks[b'IDAT']), np.uint8).reshape(h, -1)
    assert np.all(raw[:, 0] == 2)
    rows = np.cumsum(raw[:, 1:].astype(np.int64), axis=0) % 256
    return w, h, ctype, chunks.get(b'PLTE'), rows.astype(np.uint8)


def test_png_round_trip() -> None:
    rgba = np.random.default_rng(1).integers(0, 256, (5, 7, 4), dtype=np.uint8)
    w, h, ctype, _, rows = _decode_png(png(rgba))
    assert (w, h, ctype) == (7, 5, 6)
    np.testing.assert_array_equal(rows.reshape(5, 7, 4), rgba)


def test_image_png_maps_range_to_viridis_with_y_up() -> None:
    z = np.array([[0.0, 1.0], [2.0, 3.0]])        # row 0 = lowest y
    w, h, ctype, palette, rows = _decode_png(image_png(z, 10, 10))
    assert (w, h, ctype) == (2, 2, 3) and len(palette) == 256 * 3
    assert rows.tolist() == [[170, 255], [0, 85]]  # top row of the image = highest y
    assert palette[:3] == bytes.fromhex('440154') and palette[-3:] == bytes.fromhex('fde725')
    w, _, _, _, _ = _decode_png(image_png(np.ones((3, 1000)), 100, 10))  # averaged to <= 100
    assert w <= 100


def test_scatter_png_alpha_accumulates() -> None:
    one = (np.array([10.0]), np.array([10.0]), (255, 0, 0), 0.4)
    two = (np.array([10.0, 10.0]), np.array([10.0, 10.0]), (255, 0, 0), 0.4)
    *_, a = _decode_png(scatter_png([one], 20, 20, 2.0))
    *_, b = _decode_png(scatter_png([two], 20, 20, 2.0))
    a, b = a.reshape(20, 20, 4), b.reshape(20, 20, 4)
    assert a[10, 10].tolist() == [255, 0, 0, 102]          # 0.4 coverage at the centre
    assert b[10, 10, 3] == round(255 * (1 - 0.6 ** 2))     # two dots: 1 - (1 - a)^2
    assert a[0, 0, 3] == 0


DEGENERATE = {
    'empty': lambda a: None,
    'all NaN': lambda a: a.plot([np.nan, np.nan], [np.nan, np.nan], label='x'),
    'one point': lambda a: a.plot([1.0], [2.0], label='x'),
    'log of zeros': lambda a: a.semilogy([0, 1, 2], [0.0, 0.0, 0.0]),
    'constant': lambda a: a.plot([0, 1, 2], [5.0, 5.0, 5.0]),
    'infinite': lambda a: a.plot([0, 1, 2], [1.0, np.inf, 2.0]),
    'no dots': lambda a: a.plot([], [], '.', ms=2),
    'NaN image': lambda a: a.imshow(np.full((3, 4), np.nan), extent=(0, 1, 0, 1)),
}


@pytest.mark.parametrize('case', DEGENERATE)
def test_degenerate_data_still_renders(case: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        with figure() as (fig, ax):
            DEGENERATE[case](ax[0])
            ax[0].set_xlabel('time [s]')
            ax[0].legend()
            root = ET.fromstring(to_svg(fig))
    assert 'time [s]' in _texts(root)


def test_large_values_get_a_power_of_ten() -> None:
    with figure() as (fig, ax):
        ax[0].plot([0, 1], [1e7, 3e7])
        texts = _texts(ET.fromstring(to_svg(fig)))
    assert '×10⁷' in texts and '2.00' in texts


@pytest.mark.parametrize('module', ['reports.figures', 'reports.sections.noise'])
def test_no_matplotlib_in_the_report_path(module: str) -> None:
    code = f'import sys, {module}; print("matplotlib" in sys.modules)'
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == 'False'
