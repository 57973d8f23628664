"""Source topics as a read-only mapping that builds each DataFrame on first access.

Readers decode whole topics into numpy columns; building a pandas frame per topic costs more
than decoding for logs with many topics, and most consumers touch only a few, so frames are
materialised lazily and cached.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator, Mapping
from typing import TYPE_CHECKING, Final

import numpy as np

from logtool.errors import ImportIssue
from logtool.model.channels import Channels
from logtool.model.messages import RawMessages
from logtool.model.timebase import (
    TimeFence,
    late_start,
    time_fence,
    time_outliers,
    time_outliers_each,
)

if TYPE_CHECKING:
    import pandas as pd

Columns = Mapping[str, np.ndarray]
RawTopic = (tuple[np.ndarray, Columns | Callable[[], Columns]]
            | Callable[[], tuple[np.ndarray, Columns]])
_LISTED: Final = 5  # topics named one by one in a time-outlier issue


class Topics(Mapping[str, 'pd.DataFrame']):
    """Topic key -> DataFrame indexed by 't' [s from log start], built on first access."""

    __slots__ = ('_cache', '_fence', '_raw')

    def __init__(self, raw: Mapping[str, RawTopic] | None = None,
                 frames: Mapping[str, pd.DataFrame] | None = None, *,
                 fence: TimeFence | None = None) -> None:
        """Hold decoded topics.

        Args:
            raw: Key -> (time [s] shape (n,), column name -> values shape (n,)); the columns
                may be a callable returning them, and the whole pair a callable returning the
                pair: each is called once, on first access (lazy decoding; the times of a
                (times, callable) pair are read without decoding the columns).
            frames: Key -> ready DataFrames (indexed by 't').
            fence: The samples' time fence where the reader has computed it already (from
                the times as decoded), else computed from these times on first use.
        """
        self._raw: dict[str, RawTopic] = dict(raw or {})
        self._cache: dict[str, pd.DataFrame] = dict(frames or {})
        self._fence: TimeFence | bool | None = fence if fence is not None else False

    def time_fence(self) -> TimeFence | None:
        """The bulk and outlier fence of the topics' times (timebase.time_fence), once."""
        if self._fence is False:
            self._fence = time_fence(self.times(k) for k in self)
        return self._fence

    def _load(self, key: str) -> tuple[np.ndarray, Columns]:
        """Return a raw topic's (time, columns), decoding it first if a reader left a loader."""
        value = self._raw[key]
        if callable(value):  # a reader's per-topic decoder (e.g. ULog), run on first use
            value = value()
        if callable(value[1]):  # times known, columns decoded on first use
            value = (value[0], value[1]())
        self._raw[key] = value
        return value

    def _times(self, key: str) -> np.ndarray:
        value = self._raw[key]
        return value[0] if not callable(value) else self._load(key)[0]

    def __getitem__(self, key: str) -> pd.DataFrame:
        frame = self._cache.get(key)
        if frame is None:
            import pandas as pd

            t, columns = self._load(key)
            frame = pd.DataFrame(dict(columns), index=pd.Index(t, name='t'))
            self._cache[key] = frame
        return frame

    def __iter__(self) -> Iterator[str]:
        if not self._cache:
            return iter(self._raw)
        return itertools.chain(self._cache, (k for k in self._raw if k not in self._cache))

    def __len__(self) -> int:
        return len(self._cache.keys() | self._raw.keys())

    def __contains__(self, key: object) -> bool:
        return key in self._cache or key in self._raw

    def times(self, key: str) -> np.ndarray:
        """Return the sample times [s] of a topic without building its frame."""
        if key in self._raw:
            return self._times(key)
        return self._cache[key].index.to_numpy()

    def columns(self, key: str) -> list[str]:
        """Return a topic's column names without building its frame."""
        if key in self._raw:
            return list(self._load(key)[1])
        return list(self._cache[key].columns)

    def arrays(self, key: str) -> Columns:
        """Return a topic's columns (name -> values, read-only) without building its frame."""
        if key in self._raw:
            return self._load(key)[1]
        frame = self._cache[key]
        return {c: frame[c].to_numpy() for c in frame.columns}

    def column(self, key: str, name: str) -> np.ndarray:
        """Return one column's values without building the topic's frame."""
        if key in self._raw:
            return np.asarray(self._load(key)[1][name])
        return self._cache[key][name].to_numpy()

    def merged(self, other: Mapping[str, pd.DataFrame]) -> Topics:
        """Return a new Topics with `other`'s frames added or replacing these."""
        raw = {k: v for k, v in self._raw.items() if k not in other}
        frames = {k: v for k, v in self._cache.items() if k not in other}
        return Topics(raw, {**frames, **other})

    def without(self, drop: Mapping[str, np.ndarray]) -> Topics:
        """Return a new Topics with the samples where `drop[key]` is True removed."""
        raw = {k: v for k, v in self._raw.items() if k not in self._cache}
        frames = dict(self._cache)
        for key, mask in drop.items():
            keep = ~mask
            if key in frames:
                frames[key] = frames[key][keep]
            else:
                t, columns = self._load(key)
                raw[key] = (t[keep], {c: np.asarray(v)[keep] for c, v in columns.items()})
        return Topics(raw, frames)


def drop_time_outliers(topics: Topics, channels: Channels,
                       messages: pd.DataFrame | RawMessages
                       ) -> tuple[Topics, Channels, pd.DataFrame | RawMessages,
                                  list[ImportIssue], dict[str, int]]:
    """Exclude samples whose time lies far outside the log's bulk (damaged stamps).

    The fence comes from the topics (logtool.model.timebase.time_fence); topics, canonical
    channels and messages lose their outlying samples, and each loss is an ImportIssue
    ('time_jump'). A log whose samples begin far from t = 0 gets an issue too (its duration
    is then counted from the first sample).

    Returns:
        (topics, channels, messages, issues, samples excluded per topic); the inputs themselves
        when nothing is found.
    """
    fence = topics.time_fence()
    if fence is None:
        return topics, channels, messages, [], {}
    keys = list(topics)
    times = [topics.times(k) for k in keys]
    drop = {key: mask for key, mask in zip(keys, time_outliers_each(times, fence), strict=True)
            if mask is not None}
    issues = _outlier_issues(drop, topics, fence)
    if drop:
        topics = topics.without(drop)
        masks = {name: time_outliers(channels.times(name), fence) for name in channels}
        channels = channels.without({k: m for k, m in masks.items() if m is not None})
        raw = isinstance(messages, RawMessages)
        mask = time_outliers(messages.t if raw else messages.index.to_numpy(), fence)
        if mask is not None:
            messages = messages.select(~mask) if raw else messages[~mask]
        times = [topics.times(k) for k in topics]
    ends = [float(t[-1]) for t in times if len(t)]
    if ends and late_start(fence.start, max(ends)):
        issues.append(ImportIssue('time_jump', f'the bulk of the samples begins at t = '
                                  f'{fence.start:.6g} s, far from the log\'s start (a damaged '
                                  'start stamp or early sample?); its duration is counted from '
                                  'the first sample inside the fence'))
    return topics, channels, messages, issues, {k: int(m.sum()) for k, m in drop.items()}


def _outlier_issues(drop: Mapping[str, np.ndarray], topics: Topics,
                    fence: TimeFence) -> list[ImportIssue]:
    if not drop:
        return []
    counts = {k: int(m.sum()) for k, m in drop.items()}
    worst = max(drop, key=lambda k: counts[k])
    t = topics.times(worst)[drop[worst]]
    finite = t[np.isfinite(t)]
    example = f'{finite[np.argmax(np.abs(finite))]:.6g} s' if len(finite) else 'not finite'
    why = (f'far outside the log\'s span {fence.start:.6g}..{fence.end:.6g} s '
           f'(fence {fence.lo:.6g}..{fence.hi:.6g} s; e.g. t = {example}) were excluded')
    if len(drop) <= _LISTED:
        return [ImportIssue('time_jump', f'{n} samples with time stamps {why}', topic=k)
                for k, n in counts.items()]
    listed = ', '.join(f'{k} {n}' for k, n in list(counts.items())[:_LISTED])
    return [ImportIssue('time_jump', f'{sum(counts.values())} samples in {len(drop)} topics '
                        f'({listed}, ...) with time stamps {why}')]
