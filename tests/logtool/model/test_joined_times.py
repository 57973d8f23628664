"""Topics' times handled end to end (timebase.joined): the same fence and outliers as one topic
at a time, exactly; channel blocks; Channels as a Mapping."""

from __future__ import annotations

import numpy as np
import pytest

from logtool.io.ulog_decoder import UlogFile
from logtool.model.channels import Channels, channel_arrays, channel_block
from logtool.model.timebase import (
    BULK_QUANTILES,
    FENCE_MARGIN_S,
    FENCE_SPANS,
    STALE_MAX_S,
    TimeFence,
    count_in,
    in_order,
    joined,
    time_fence,
    time_outliers,
    time_outliers_each,
    to_seconds,
)
from tests.conftest import fixture_log, fixture_logs


def _fence_one_by_one(times: list[np.ndarray], points: int = 200) -> TimeFence | None:
    """The fence computed one topic at a time (the definition time_fence vectorises)."""
    pts, wts = [], []
    for t in times:
        if len(t) > 1 and not bool((t[1:] >= t[:-1]).all()):
            t = np.sort(t[np.isfinite(t)])
        elif len(t) and not (np.isfinite(t[0]) and np.isfinite(t[-1])):
            t = t[np.isfinite(t)]
        n = len(t)
        if n == 0:
            continue
        m = min(n, points)
        pts.append(t[((np.arange(m) + 0.5) * (n / m)).astype(np.int64)])
        wts.append(np.full(m, n / m))
    if not pts:
        return None
    p, w = np.concatenate(pts), np.concatenate(wts)
    order = np.argsort(p, kind='stable')
    cum = np.cumsum(w[order])
    idx = np.searchsorted(cum, np.asarray(BULK_QUANTILES) * cum[-1])
    start, end = (float(v) for v in p[order][np.minimum(idx, len(p) - 1)])
    width = FENCE_SPANS * (end - start) + FENCE_MARGIN_S
    return TimeFence(start, end, start - width, end + width,
                     start - max(10 * width, STALE_MAX_S))


def _damaged_topics() -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    base = np.linspace(0.0, 100.0, 5001)
    shuffled = base[rng.permutation(len(base))[:700]]
    return [
        base, np.array([]), np.array([np.nan]), np.array([3.0]), np.r_[-np.inf, base[:50]],
        np.r_[base[:80], np.nan], shuffled, np.r_[base[:300], 1e9, base[300:400]],
        np.r_[-50.0, base[10:90]], np.array([np.nan, np.nan]), np.linspace(-4.0, -3.0, 3),
        np.r_[base[:40], np.inf],
    ]


def test_fence_and_outliers_equal_one_topic_at_a_time_on_damaged_times() -> None:
    times = _damaged_topics()
    fence = time_fence(times)
    assert fence == _fence_one_by_one(times)  # exact floats
    for each, t in zip(time_outliers_each(times, fence), times, strict=True):
        one = time_outliers(t, fence)
        assert (each is None) == (one is None)
        if one is not None:
            np.testing.assert_array_equal(each, one)
    assert time_fence([]) is None
    assert time_fence([np.array([]), np.array([np.nan])]) is None
    assert time_outliers_each([], fence) == []


def test_in_order_and_count_in_per_topic() -> None:
    times = _damaged_topics()
    t, bounds = joined(times)
    assert bounds.tolist() == np.cumsum([0, *map(len, times)]).tolist()
    expect = [len(x) < 2 or bool((x[1:] >= x[:-1]).all()) for x in times]
    assert in_order(t, bounds).tolist() == expect
    assert count_in(t < 0, bounds).tolist() == [int((x < 0).sum()) for x in times]


@pytest.mark.parametrize('name', fixture_logs('.ulg'))
def test_fence_equal_one_topic_at_a_time_on_shared_logs(name: str) -> None:
    ulog = UlogFile(fixture_log(name).read_bytes())  # the times as decoded (before import)
    t0 = int(ulog.start_timestamp)
    times = [to_seconds(ulog.timestamps(t), scale=1e-6, t0=t0) for t in ulog.topics
             if t.layout.timestamp_offset >= 0]
    fence = time_fence(times)
    assert fence == _fence_one_by_one(times)
    for each, t in zip(time_outliers_each(times, fence), times, strict=True):
        one = time_outliers(t, fence)
        assert (each is None) == (one is None)
        if one is not None:
            np.testing.assert_array_equal(each, one)


def test_channel_block_equals_channel_arrays() -> None:
    t = np.array([0.2, 0.1, np.nan, 0.3])
    cols = {'x': np.array([1.0, 2.0, 3.0, 4.0]), 'y': np.array([5.0, 6.0, 7.0, 8.0]),
            'z': np.array([9.0, np.nan, 1.0, 2.0])}
    a = channel_arrays('gyro', t, cols)
    b = channel_block('gyro', t, np.column_stack(list(cols.values())), ('x', 'y', 'z'))
    assert a.labels == b.labels == ('x', 'y', 'z')
    np.testing.assert_array_equal(a.t, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.values, b.values)
    ordered = np.column_stack(list(cols.values()))
    assert channel_block('gyro', np.arange(4.0), ordered, ('x', 'y', 'z')).values is ordered


def test_channels_mapping_values_are_frames_and_array_reads_one() -> None:
    t = np.arange(3.0)
    channels = Channels({'gyro': channel_arrays('gyro', t, {c: t * i for i, c in
                                                            enumerate('xyz')})})
    frames = list(channels.values())  # Mapping.values(): the DataFrames
    assert len(frames) == 1
    assert list(frames[0].columns) == ['x', 'y', 'z']
    np.testing.assert_array_equal(channels.array('gyro'), frames[0].to_numpy())
    assert dict(channels.items())['gyro'] is frames[0]
