"""Registry of canonical channels: fixed names, columns, SI units and frames.

A canonical channel is a DataFrame indexed by 't' [s from log start] whose columns are fixed by
its spec. Channels with one column per motor or RC input ('motor', 'rotor_speed', 'rc') name their
columns m1..mN / ch1..chN in the autopilot's motor and channel order.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Final

import numpy as np

from logtool.errors import LogtoolError

if TYPE_CHECKING:
    import pandas as pd


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    """What one canonical channel holds.

    Attributes:
        columns: Fixed column names, or () when columns are numbered with `prefix`.
        unit: SI unit of every column.
        frame: Reference frame, e.g. 'body FRD' or 'world NED'.
        description: One line for people.
        prefix: Column prefix of numbered channels ('m' for m1..mN).
    """

    columns: tuple[str, ...]
    unit: str
    frame: str
    description: str
    prefix: str = ''


XYZ: Final = ('x', 'y', 'z')
WXYZ: Final = ('w', 'x', 'y', 'z')
RPY: Final = ('roll', 'pitch', 'yaw')

CHANNELS: Final[dict[str, ChannelSpec]] = {
    'gyro': ChannelSpec(XYZ, 'rad/s', 'body FRD',
                        'angular rate from the gyroscope, as the rate controller sees it'),
    'gyro_raw': ChannelSpec(XYZ, 'rad/s', 'body FRD',
                            'raw gyroscope at the IMU log rate, before the controller filters'),
    'accel': ChannelSpec(XYZ, 'm/s^2', 'body FRD', 'specific force from the accelerometer'),
    'attitude': ChannelSpec(WXYZ, '1', 'body FRD -> world NED', 'attitude quaternion'),
    'euler': ChannelSpec(RPY, 'rad', 'ZYX Euler angles, NED', 'attitude as roll, pitch, yaw'),
    'rate_setpoint': ChannelSpec(XYZ, 'rad/s', 'body FRD', 'angular-rate setpoint'),
    'attitude_setpoint': ChannelSpec(WXYZ, '1', 'body FRD -> world NED',
                                     'attitude setpoint quaternion'),
    'euler_setpoint': ChannelSpec(RPY, 'rad', 'ZYX Euler angles, NED', 'attitude setpoint angles'),
    'thrust_setpoint': ChannelSpec(XYZ, '1', 'body FRD',
                                   'normalised collective thrust setpoint (z < 0 lifts)'),
    'torque_setpoint': ChannelSpec(XYZ, '1', 'body FRD',
                                   'normalised torque setpoint = rate-controller output'),
    'position': ChannelSpec(XYZ, 'm', 'world NED', 'local position'),
    'velocity': ChannelSpec(XYZ, 'm/s', 'world NED', 'local velocity'),
    'geodetic': ChannelSpec(('lat', 'lon', 'alt'), 'rad, rad, m', 'WGS84, altitude AMSL',
                            'global position: latitude, longitude, altitude above sea level'),
    'position_setpoint': ChannelSpec(XYZ, 'm', 'world NED', 'local position setpoint'),
    'velocity_setpoint': ChannelSpec(XYZ, 'm/s', 'world NED', 'local velocity setpoint'),
    'motor': ChannelSpec((), '1', 'motor order', 'normalised motor command in [0, 1]', 'm'),
    'rotor_speed': ChannelSpec((), 'rad/s', 'motor order', 'measured rotor speed (ESC)', 'm'),
    'battery': ChannelSpec(('voltage', 'current'), 'V, A', '-', 'battery voltage and current'),
    'rc': ChannelSpec((), '1', 'RC channel order', 'RC inputs normalised to [-1, 1]', 'ch'),
    'mode': ChannelSpec(('mode',), '-', '-', 'flight-mode changes (one row per change)'),
    'messages': ChannelSpec(('severity', 'source', 'text'), '-', '-',
                            "the autopilot's text messages and events (FlightLog.messages)"),
}


# columns whose values all exactly 0 mark a row as no data in every source of the channel: a
# fix at 0 deg N, 0 deg E is the receivers' and estimators' "no fix"
NO_DATA_WHEN_ZERO: Final[dict[str, tuple[str, ...]]] = {'geodetic': ('lat', 'lon')}


def numbered(prefix: str, n: int) -> list[str]:
    """Return the column names of a numbered channel: m1..mN or ch1..chN."""
    return [f'{prefix}{i + 1}' for i in range(n)]


@dataclass(frozen=True, slots=True)
class RawChannel:
    """A canonical channel as numpy arrays, before any DataFrame is built.

    Attributes:
        t: Time [s] from log start, finite, ascending (stable), shape (n,).
        values: The columns side by side, shape (n, k): float64, or object for 'mode'.
        labels: The k column names.
    """

    t: np.ndarray
    values: np.ndarray
    labels: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.t)

    def column(self, label: str) -> np.ndarray:
        """One column's values, shape (n,)."""
        return self.values[:, self.labels.index(label)]

    def select(self, rows: np.ndarray | None = None,
               labels: tuple[str, ...] | None = None) -> RawChannel:
        """The channel with only `rows` (a boolean mask) and/or the columns `labels`."""
        t, values = self.t, self.values
        if rows is not None:
            t, values = t[rows], values[rows]
        if labels is not None and labels != self.labels:
            values = values[:, [self.labels.index(c) for c in labels]]
        return RawChannel(t, values, self.labels if labels is None else labels)

    def frame(self) -> pd.DataFrame:
        """The channel as a DataFrame indexed by 't' (what make_channel returns)."""
        import pandas as pd

        index = pd.Index(self.t, name='t')
        if self.values.dtype == object:  # 'mode': one object column per label
            return pd.DataFrame({c: self.values[:, i] for i, c in enumerate(self.labels)},
                                index=index)
        # one float64 block: much cheaper to build than one block per column
        return pd.DataFrame(self.values, index=index, columns=_labels(self.labels), copy=False)


def channel_arrays(name: str, t: np.ndarray, columns: Mapping[str, np.ndarray]) -> RawChannel:
    """Check a canonical channel's columns against the registry and hold it as numpy arrays.

    Args:
        name: Channel name, a key of CHANNELS.
        t: Time [s] from log start, shape (n,).
        columns: Column name -> values in the channel's SI unit, shape (n,) each.

    Returns:
        The channel sorted in time (stable), rows with a NaN time dropped.
    """
    _check_labels(name, tuple(columns))
    dtype = object if name == 'mode' else np.float64
    values = (np.column_stack([np.asarray(v, dtype=dtype) for v in columns.values()])
              if columns or name != 'mode' else np.empty((len(t), 0), dtype=dtype))
    return _in_time_order(t, values, tuple(columns))


def channel_block(name: str, t: np.ndarray, values: np.ndarray,
                  labels: tuple[str, ...]) -> RawChannel:
    """`channel_arrays` of columns already side by side: values shape (n, k) (float64, or
    object for 'mode'), labels the k column names; `values` is kept, not copied, where the
    times are finite and in order."""
    _check_labels(name, labels)
    return _in_time_order(t, values, labels)


def _check_labels(name: str, labels: tuple[str, ...]) -> None:
    spec = CHANNELS.get(name)
    if spec is None:
        msg = f'unknown canonical channel {name!r}; known: {", ".join(CHANNELS)}'
        raise LogtoolError(msg)
    if spec.columns and labels != spec.columns:
        msg = f'channel {name!r} needs columns {spec.columns}, got {labels}'
        raise LogtoolError(msg)
    if not spec.columns and list(labels) != numbered(spec.prefix, len(labels)):
        msg = f'channel {name!r} needs columns {spec.prefix}1..{spec.prefix}N, got {labels}'
        raise LogtoolError(msg)


def _in_time_order(t: np.ndarray, values: np.ndarray, labels: tuple[str, ...]) -> RawChannel:
    """The rows with a finite time, sorted in time (stable)."""
    t = np.asarray(t, dtype=np.float64)
    if not len(t) or (math.isfinite(t[0]) and math.isfinite(t[-1])
                      and bool((t[1:] >= t[:-1]).all())):  # in order: no NaN inside
        return RawChannel(t, values, labels)
    keep = np.isfinite(t)
    every = bool(keep.all())
    tk = t if every else t[keep]
    if not every:
        values = values[keep]
    if not np.all(tk[1:] >= tk[:-1]):
        order = np.argsort(tk, kind='stable')
        tk, values = tk[order], values[order]
    return RawChannel(tk, values, labels)


def make_channel(name: str, t: np.ndarray, columns: dict[str, np.ndarray]) -> pd.DataFrame:
    """Build a canonical channel frame, checking its columns against the registry.

    Args:
        name: Channel name, a key of CHANNELS.
        t: Time [s] from log start, shape (n,).
        columns: Column name -> values in the channel's SI unit, shape (n,) each.

    Returns:
        A DataFrame indexed by 't', sorted in time, rows with a NaN time dropped.
    """
    return channel_arrays(name, t, columns).frame()


class Channels(Mapping[str, 'pd.DataFrame']):
    """Canonical channel name -> DataFrame, each built on first access from its RawChannel.

    Read-only. `times`, `array`, `labels` and `size` read a channel without building its
    frame (and without importing pandas when it was given as a RawChannel); `values()` is the
    Mapping's (the DataFrames).
    """

    __slots__ = ('_cache', '_held')

    def __init__(self, channels: Mapping[str, RawChannel | pd.DataFrame] | None = None) -> None:
        """Hold channels given as RawChannel (built lazily) or as ready DataFrames."""
        if isinstance(channels, Channels):
            self._held: dict[str, RawChannel | pd.DataFrame] = dict(channels._held)
            self._cache: dict[str, pd.DataFrame] = dict(channels._cache)
        else:
            self._held, self._cache = dict(channels or {}), {}

    def __getitem__(self, name: str) -> pd.DataFrame:
        held = self._held[name]
        if not isinstance(held, RawChannel):
            return held
        frame = self._cache.get(name)
        if frame is None:
            frame = self._cache[name] = held.frame()
        return frame

    def __iter__(self) -> Iterator[str]:
        return iter(self._held)

    def __len__(self) -> int:
        return len(self._held)

    def __contains__(self, name: object) -> bool:
        return name in self._held

    def __repr__(self) -> str:
        return f'Channels({", ".join(self)})'

    def raw(self, name: str) -> RawChannel | pd.DataFrame:
        """What a channel is held as: a RawChannel, or the DataFrame it was given as."""
        return self._held[name]

    def times(self, name: str) -> np.ndarray:
        """A channel's sample times [s] without building its frame."""
        held = self._held[name]
        return held.t if isinstance(held, RawChannel) else held.index.to_numpy()

    def size(self, name: str) -> int:
        """A channel's number of samples (0 when absent)."""
        held = self._held.get(name)
        return 0 if held is None else len(held)

    def labels(self, name: str) -> tuple[str, ...]:
        """A channel's column names."""
        held = self._held[name]
        return held.labels if isinstance(held, RawChannel) else tuple(held.columns)

    def array(self, name: str) -> np.ndarray:
        """A channel's columns side by side, shape (n, k), without building its frame."""
        held = self._held[name]
        return held.values if isinstance(held, RawChannel) else held.to_numpy()

    def merged(self, other: Mapping[str, RawChannel | pd.DataFrame]) -> Channels:
        """A new Channels with `other`'s channels added or replacing these."""
        extra = other._held if isinstance(other, Channels) else other
        out = Channels(self)
        for name, held in extra.items():
            out._held[name] = held
            out._cache.pop(name, None)
        if isinstance(other, Channels):
            out._cache.update(other._cache)
        return out

    def without(self, drop: Mapping[str, np.ndarray]) -> Channels:
        """A new Channels with the samples where `drop[name]` is True removed."""
        out = Channels(self)
        for name, mask in drop.items():
            held = out._held[name]
            out._held[name] = held.select(~mask) if isinstance(held, RawChannel) else held[~mask]
            out._cache.pop(name, None)
        return out


@cache
def _labels(names: tuple[str, ...]) -> pd.Index:
    """One column Index per channel layout, shared by its frames (an Index is immutable;
    building the labels is most of the cost of a small frame)."""
    import pandas as pd

    return pd.Index(names)
