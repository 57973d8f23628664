"""Replay inputs: a log's channels as arrays on one time base (the only place that interpolates).

The time base is the log's own gyro sample times (the controller's input clock) over the span
where every needed channel exists. Setpoints and commands are held (zero-order hold, as the
controller sees the latest message); measured states are interpolated linearly. Interpolation goes
through logtool.model.timebase.resample only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import pandas as pd

from logtool._typing import Float1D
from logtool.errors import LogtoolError, MissingChannelError
from logtool.model.flightlog import FlightLog
from logtool.model.timebase import resample, uniform_grid

# Channels held with zero-order hold (commands, setpoints); the rest are interpolated.
HELD: Final = frozenset({'rate_setpoint', 'attitude_setpoint', 'euler_setpoint',
                         'thrust_setpoint', 'position_setpoint', 'velocity_setpoint'})


class ReplayInputError(LogtoolError):
    """The log lacks what a replay needs, or the needed channels do not overlap in time."""


@dataclass(frozen=True, slots=True)
class ReplayInputs:
    """Signals for one replay on a common time base.

    Attributes:
        t: Sample times [s from log start], shape (n,).
        signals: Name -> array (n, k) in SI units (channel columns in registry order).
        columns: Name -> column names of each signal.
        parameters: The log's parameters (autopilot gains, filters, limits).
        autopilot: 'px4', 'ardupilot', ... from the log's source info.
        notes: Sentences on what was missing or approximated.
    """

    t: Float1D
    signals: Mapping[str, np.ndarray]
    columns: Mapping[str, tuple[str, ...]]
    parameters: Mapping[str, float | int | str]
    autopilot: str
    notes: tuple[str, ...] = field(default=())

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            msg = f'replay input {name!r} not loaded; have {sorted(self.signals)}'
            raise ReplayInputError(msg) from None

    def has(self, name: str) -> bool:
        """True if the signal was loaded."""
        return name in self.signals

    @property
    def dt(self) -> float:
        """Median sample period [s]."""
        return float(np.median(np.diff(self.t))) if len(self.t) > 1 else float('nan')

    @classmethod
    def from_log(cls, log: FlightLog, needs: Sequence[str], optional: Sequence[str] = (), *,
                 clock: str = 'gyro') -> ReplayInputs:
        """Load the canonical channels `needs` (required) and `optional` on a channel's clock.

        Args:
            clock: Channel whose own sample times form the time base ('gyro', or e.g.
                'rate_setpoint' where the controller's inputs and outputs share one message).

        Raises:
            ReplayInputError: A required channel is missing or the channels do not overlap.
        """
        frames: dict[str, pd.DataFrame] = {}
        for name in dict.fromkeys(('gyro', clock, *needs)):
            try:
                frames[name] = log.channel(name)
            except MissingChannelError as err:
                msg = f'replay needs the {name!r} channel: {err}'
                raise ReplayInputError(msg) from None
        notes = []
        for name in optional:
            if log.has(name):
                frames[name] = log.channel(name)
            else:
                notes.append(f'optional channel {name!r} not in the log')
        required = tuple(dict.fromkeys(('gyro', clock, *needs)))
        start = max(float(frames[n].index[0]) for n in required)
        end = min(float(frames[n].index[-1]) for n in required)
        clock_t = frames[clock].index.to_numpy(dtype=np.float64)
        t = clock_t[(clock_t >= start) & (clock_t <= end)]
        if len(t) < 3:
            msg = (f'channels {list(required)} overlap in fewer than 3 {clock} samples '
                   f'({start:.3f}..{end:.3f} s)')
            raise ReplayInputError(msg)
        signals, columns = {}, {}
        for name, frame in frames.items():
            numeric = frame.select_dtypes('number')
            method = 'previous' if name in HELD else 'linear'
            res = resample(numeric, t, method=method)
            signals[name] = _fill(res.to_numpy(dtype=np.float64))
            columns[name] = tuple(numeric.columns)
        return cls(t, signals, columns, dict(log.parameters),
                   str(log.source.autopilot or '').lower(), tuple(notes))

    @classmethod
    def uniform(cls, log: FlightLog, needs: Sequence[str], rate_hz: float,
                max_duration: float | None = None) -> ReplayInputs:
        """Load the channels `needs` on a uniform grid at rate_hz [Hz] (closed-loop references).

        Raises:
            ReplayInputError: A channel is missing or the grid would have < 3 samples.
        """
        frames: dict[str, pd.DataFrame] = {}
        for name in needs:
            try:
                frames[name] = log.channel(name)
            except MissingChannelError as err:
                msg = f'replay needs the {name!r} channel: {err}'
                raise ReplayInputError(msg) from None
        start = max(float(f.index[0]) for f in frames.values())
        end = min(float(f.index[-1]) for f in frames.values())
        if max_duration is not None:
            end = min(end, start + max_duration)
        t = uniform_grid(start, end, rate_hz)
        if len(t) < 3:
            msg = f'channels {list(needs)} overlap in fewer than 3 samples at {rate_hz} Hz'
            raise ReplayInputError(msg)
        signals, columns = {}, {}
        for name, frame in frames.items():
            numeric = frame.select_dtypes('number')
            method = 'previous' if name in HELD else 'linear'
            signals[name] = _fill(resample(numeric, t, method=method).to_numpy(np.float64))
            columns[name] = tuple(numeric.columns)
        return cls(t, signals, columns, dict(log.parameters),
                   str(log.source.autopilot or '').lower())

    def with_signal(self, name: str, values: np.ndarray,
                    columns: tuple[str, ...]) -> ReplayInputs:
        """Return a copy with one more signal (already on this time base)."""
        if len(values) != len(self.t):
            msg = f'signal {name!r} has {len(values)} rows, time base has {len(self.t)}'
            raise ValueError(msg)
        return ReplayInputs(self.t, {**self.signals, name: values},
                            {**self.columns, name: columns}, self.parameters, self.autopilot,
                            self.notes)

    def with_note(self, note: str) -> ReplayInputs:
        """Return a copy with one more note."""
        return ReplayInputs(self.t, self.signals, self.columns, self.parameters,
                            self.autopilot, (*self.notes, note))


def from_topic(log: FlightLog, channel: str, topic: str) -> bool:
    """True if the canonical `channel` was built from `topic` (same sample times): which of
    its mapping candidates the importer chose."""
    if topic not in log.topics or not log.has(channel):
        return False
    a = log.channel(channel).index.to_numpy(dtype=np.float64)
    b = log.topics.times(topic)
    return len(a) == len(b) and len(a) > 0 and bool(np.allclose(a[[0, -1]], b[[0, -1]]))


def topic_on(log: FlightLog, topic: str, fields: Sequence[str], t: Float1D, *,
             time_field: str | None = None, method: str = 'linear') -> np.ndarray | None:
    """Resample source-topic fields onto t; None if the topic or a field is absent.

    Args:
        time_field: A field holding the sample time [s] to use instead of the index (PX4
            timestamp_sample).
    """
    if topic not in log.topics:
        return None
    frame = log.topics[topic]
    if any(f not in frame.columns for f in fields):
        return None
    part = frame[list(fields)].astype(np.float64)
    if time_field is not None and time_field in frame.columns:
        ts = frame[time_field].to_numpy(dtype=np.float64)
        order = np.argsort(ts, kind='stable')
        part = pd.DataFrame(part.to_numpy()[order], columns=list(fields),
                            index=pd.Index(ts[order], name='t'))
        part = part[~part.index.duplicated(keep='last')]
    if len(part) < 2:
        return None
    return _fill(resample(part, np.asarray(t), method=method).to_numpy(dtype=np.float64))


def topic_at_samples(log: FlightLog, topic: str, fields: Sequence[str], t: Float1D, *,
                     time_field: str | None = None) -> np.ndarray | None:
    """Source-topic fields placed on the samples of t they belong to, NaN elsewhere.

    For an output logged below the replay clock: each message goes to the t sample its
    `time_field` (the controller's input sample, e.g. PX4 timestamp_sample) names, within a
    quarter of t's median period; without one, to the last t sample at or before its time
    stamp within one period (it was computed from that input). Interpolating the output between
    its messages instead would invent values the controller never produced.
    """
    if topic not in log.topics or len(t) < 2:
        return None
    frame = log.topics[topic]
    if any(f not in frame.columns for f in fields):
        return None
    vals = frame[list(fields)].to_numpy(dtype=np.float64)
    t = np.asarray(t, np.float64)
    period = float(np.median(np.diff(t)))
    out = np.full((len(t), len(fields)), np.nan)
    if time_field is not None and time_field in frame.columns:
        ts = frame[time_field].to_numpy(dtype=np.float64)
        k = np.clip(np.searchsorted(t, ts), 1, len(t) - 1)
        k = np.where(np.abs(t[k] - ts) < np.abs(t[k - 1] - ts), k, k - 1)
        ok = np.abs(t[k] - ts) <= 0.25 * period
    else:
        ts = frame.index.to_numpy(dtype=np.float64)
        k = np.clip(np.searchsorted(t, ts, side='right') - 1, 0, len(t) - 1)
        ok = (ts >= t[k]) & (ts - t[k] <= period)
    out[k[ok]] = vals[ok]
    return out if ok.sum() >= 3 else None


def _fill(values: np.ndarray) -> np.ndarray:
    """Replace NaN at the edges (outside a channel's span) by the nearest valid sample."""
    out = np.array(values, dtype=np.float64, copy=True)
    for j in range(out.shape[1]):
        col = out[:, j]
        ok = np.isfinite(col)
        if not ok.any():
            col[:] = 0.0
            continue
        idx = np.where(ok, np.arange(len(col)), 0)
        np.maximum.accumulate(idx, out=idx)
        first = int(np.argmax(ok))
        idx[:first] = first
        out[:, j] = col[idx]
    return out
