"""ULog record layouts: the quick shapes (size, timestamp offset) against full flattening."""

from __future__ import annotations

import pytest

from logtool.io.ulog_decoder import UlogFile
from logtool.io.ulog_format import FormatError, _flattened, layout, record_shapes
from tests.conftest import BUNDLED, fixture_log, fixture_logs

ULOGS = fixture_logs('.ulg')


def _check(formats: dict) -> dict:
    """Every sure shape equals the full flattening's; every format that flattens has its size
    among the plausible sizes. Returns the shapes."""
    sizes, shapes = record_shapes(formats)
    for name in formats:
        try:
            names, _, dtype, max_size, ts_offset = _flattened(name, formats)
        except (KeyError, FormatError, RecursionError):
            assert name not in shapes, name
            continue
        assert dtype.itemsize == max_size
        assert max_size in sizes, name
        if name in shapes:
            assert shapes[name] == (max_size, ts_offset), name
            lazy = layout(name, formats, shapes[name])
            assert (lazy.names, lazy.dtype) == (names, dtype)
    return shapes


@pytest.mark.parametrize('name', ULOGS)
def test_shapes_match_flattening_on_real_logs(name: str) -> None:
    ulog = UlogFile.from_path(fixture_log(name))
    assert len(_check(ulog.formats)) == len(ulog.formats)  # every real format is sure


def test_shapes_on_bundled_sample() -> None:
    ulog = UlogFile.from_path(BUNDLED / 'sample.ulg')
    _check(ulog.formats)


def test_odd_formats_are_flattened_when_subscribed() -> None:
    """Formats the quick measure cannot vouch for get no shape, so `layout` flattens them at
    once and fails (or succeeds) exactly as it did before shapes existed."""
    formats = {
        'ok': [('uint64_t', 0, 'timestamp'), ('float', 3, 'x'), ('uint8_t', 4, '_padding0')],
        'stamp32': [('uint32_t', 0, 'timestamp'), ('inner', 2, 'in')],
        'inner': [('int16_t', 0, 'a'), ('uint8_t', 2, '_padding0')],
        'pad_struct': [('uint64_t', 0, 'timestamp'), ('inner', 0, '_padding1')],
        'empty_tail': [('uint64_t', 0, 'timestamp'), ('none', 0, 'e')],
        'none': [],
        'dup': [('uint64_t', 0, 'timestamp'), ('float', 0, 'x'), ('int8_t', 0, 'x')],
        'dotted': [('uint64_t', 0, 'timestamp'), ('inner', 0, 'b'), ('int8_t', 0, 'b.a')],
        'uses_dotted': [('dotted', 0, 'd')],
        'loop': [('uint64_t', 0, 'timestamp'), ('loop', 0, 'self')],
        'missing': [('uint64_t', 0, 'timestamp'), ('nowhere', 0, 'n')],
        'bracket': [('float', 0, 'x[0]'), ('float', 2, 'y')],
    }
    shapes = _check(formats)
    assert shapes['ok'] == (20, 0)
    assert shapes['stamp32'] == (4 + 2 * 4, -1)
    assert shapes['pad_struct'] == (8, 0)
    assert shapes['empty_tail'] == (8, 0)
    for odd in ('dup', 'dotted', 'uses_dotted', 'loop', 'missing', 'bracket'):
        assert odd not in shapes, odd
    for name in ('dup', 'dotted', 'loop'):
        with pytest.raises(FormatError):
            layout(name, formats, shapes.get(name))
    with pytest.raises(KeyError):
        layout('missing', formats, shapes.get('missing'))
    lay = layout('bracket', formats, shapes.get('bracket'))  # odd but valid: flattened at once
    assert lay.names == ('x[0]', 'y[0]', 'y[1]')


def test_deep_nesting_is_not_vouched_for() -> None:
    formats = {f't{i}': [('int8_t', 0, 'v'), (f't{i + 1}', 0, 'n')] for i in range(40)}
    formats['t40'] = [('int8_t', 0, 'v')]
    shapes = _check(formats)
    assert 't0' not in shapes and 't39' in shapes
    assert layout('t0', formats).max_size == 41
