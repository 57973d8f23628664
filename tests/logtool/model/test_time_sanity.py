"""Time-base sanity: damaged stamps are excluded with an issue, grids are bounded."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest

from logtool import LogImportWarning, open_log
from logtool.model import FlightLog, SourceInfo
from logtool.model.timebase import (
    MAX_GRID_SAMPLES,
    GridTooLargeError,
    time_fence,
    time_outliers,
    to_seconds,
    uniform_grid,
)
from tests.conftest import BUNDLED
from tests.logtool.io.fuzzlib import ulog_shift_last_stamps


def _frame(t, **cols) -> pd.DataFrame:
    return pd.DataFrame(cols, index=pd.Index(np.asarray(t, dtype=np.float64), name='t'))


def test_grid_beyond_the_maximum_is_one_clear_error() -> None:
    with pytest.raises(GridTooLargeError, match='more than the maximum'):
        uniform_grid(0.0, 1.2e9, 250.0)
    with pytest.raises(GridTooLargeError, match='finite'):
        uniform_grid(0.0, float('inf'), 250.0)
    assert len(uniform_grid(0.0, MAX_GRID_SAMPLES / 1000 - 1, 1000.0)) <= MAX_GRID_SAMPLES


def test_start_stamp_beyond_int64_does_not_overflow() -> None:
    t = to_seconds(np.array([1, 2], dtype=np.uint64), scale=1e-6, t0=2**63 + 5)
    assert t.shape == (2,) and np.all(t < 0)


def test_isolated_far_stamp_is_an_outlier_but_a_long_running_topic_is_not() -> None:
    fast = np.arange(0.0, 60.0, 0.01)
    slow = np.arange(0.0, 600.0, 1.0)  # keeps publishing 10x longer: one run, kept
    bad = np.r_[fast, 1.1e9]
    fence = time_fence([fast, slow, bad])
    assert fence is not None and 600.0 < fence.hi < 2000.0
    assert time_outliers(fast, fence) is None
    assert time_outliers(slow, fence) is None
    mask = time_outliers(bad, fence)
    assert mask is not None and mask.sum() == 1 and mask[-1]
    shuffled = np.r_[fast[:100], -5e8, fast[100:], np.nan]
    assert time_outliers(shuffled, fence).sum() == 2


def test_flightlog_excludes_outliers_from_topics_channels_and_messages() -> None:
    t = np.r_[np.arange(0.0, 10.0, 0.01), 1e7]
    log = FlightLog(SourceInfo('tabular', 'x.csv'), topics={'a': _frame(t, y=np.ones(len(t)))},
                    channels={'gyro': _frame(t, x=t, y=t, z=t)})
    assert log.duration == pytest.approx(9.99)
    assert len(log.channel('gyro')) == len(t) - 1
    assert [i.kind for i in log.issues] == ['time_jump']
    assert 'far outside' in log.issues[0].detail
    again = log.with_channels(gyro=log.channel('gyro'))  # no duplicate issue on a copy
    assert len(again.issues) == 1


def test_late_start_is_an_issue_and_duration_follows_the_bulk() -> None:
    t = 5e5 + np.arange(0.0, 10.0, 0.01)
    log = FlightLog(SourceInfo('tabular', 'x.csv'), topics={'a': _frame(t, y=t)})
    assert log.duration == pytest.approx(9.99)
    assert any('far from the log' in i.detail for i in log.issues)


def test_sample_with_last_stamps_shifted_by_2_pow_50_us(tmp_path) -> None:
    """The issue's reproducer: every topic's last data message 2^50 us later."""
    path = tmp_path / 'shifted.ulg'
    path.write_bytes(ulog_shift_last_stamps((BUNDLED / 'sample.ulg').read_bytes()))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path)
        base = open_log(BUNDLED / 'sample.ulg')
    assert log.duration <= base.duration + 1e-9
    assert any(i.kind == 'time_jump' for i in log.issues)
    for name in log.channels:
        assert log.channel(name).index[-1] <= base.duration
