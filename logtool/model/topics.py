"""Source topics as a read-only mapping that builds each DataFrame on first access.

Readers decode whole topics into numpy columns; building a pandas frame per topic costs more
than decoding for logs with many topics, and most consumers touch only a few, so frames are
materialised lazily and cached.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import numpy as np
import pandas as pd

Columns = Mapping[str, np.ndarray]


class Topics(Mapping[str, pd.DataFrame]):
    """Topic key -> DataFrame indexed by 't' [s from log start], built on first access."""

    __slots__ = ('_cache', '_raw')

    def __init__(self, raw: Mapping[str, tuple[np.ndarray, Columns]] | None = None,
                 frames: Mapping[str, pd.DataFrame] | None = None) -> None:
        """Hold decoded topics.

        Args:
            raw: Key -> (time [s] shape (n,), column name -> values shape (n,)), or a
                callable returning that pair, called once on first access (lazy decoding).
            frames: Key -> ready DataFrames (indexed by 't').
        """
        self._raw: dict[str, tuple[np.ndarray, Columns]] = dict(raw or {})
        self._cache: dict[str, pd.DataFrame] = dict(frames or {})

    def _load(self, key: str) -> tuple[np.ndarray, Columns]:
        """Return a raw topic's (time, columns), decoding it first if a reader left a loader."""
        value = self._raw[key]
        if callable(value):  # a reader's per-topic decoder (e.g. ULog), run on first use
            value = value()
            self._raw[key] = value
        return value

    def __getitem__(self, key: str) -> pd.DataFrame:
        frame = self._cache.get(key)
        if frame is None:
            t, columns = self._load(key)
            frame = pd.DataFrame(dict(columns), index=pd.Index(t, name='t'))
            self._cache[key] = frame
        return frame

    def __iter__(self) -> Iterator[str]:
        yield from self._cache
        yield from (k for k in self._raw if k not in self._cache)

    def __len__(self) -> int:
        return len(self._cache.keys() | self._raw.keys())

    def __contains__(self, key: object) -> bool:
        return key in self._cache or key in self._raw

    def times(self, key: str) -> np.ndarray:
        """Return the sample times [s] of a topic without building its frame."""
        if key in self._raw:
            return self._load(key)[0]
        return self._cache[key].index.to_numpy()

    def columns(self, key: str) -> list[str]:
        """Return a topic's column names without building its frame."""
        if key in self._raw:
            return list(self._load(key)[1])
        return list(self._cache[key].columns)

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
