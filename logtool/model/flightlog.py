"""The canonical, format-blind flight log."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import datetime
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from logtool.errors import ImportIssue, LogtoolError, MissingChannelError
from logtool.model.channels import CHANNELS, Channels, RawChannel
from logtool.model.messages import RawMessages, message_arrays
from logtool.model.timebase import log_duration, sample_rate
from logtool.model.topics import Topics, drop_time_outliers

if TYPE_CHECKING:
    import pandas as pd

    from logtool.model.phases import FlightPhases

ParamValue = float | int | str


@dataclass(frozen=True, slots=True)
class SourceInfo:
    """Where a log came from.

    Attributes:
        format: Reader format name ('ulog', 'dataflash', 'dataflash_text', 'tlog', 'rosbag1',
            'rosbag2', 'mcap', 'tabular').
        path: Path of the file or bag folder.
        autopilot: 'px4', 'ardupilot', 'ros' or None when unknown.
        vehicle: Vehicle type, e.g. 'quadrotor', 'hexarotor', 'octorotor', 'vtol', or None.
        sitl: True for a simulation (SITL), False for hardware, None when unknown.
        start_time: UTC wall-clock time of t = 0, where the log records it.
        software: Autopilot software version string, where known.
        hardware: Flight-controller hardware name, where known.
    """

    format: str
    path: str
    autopilot: str | None = None
    vehicle: str | None = None
    sitl: bool | None = None
    start_time: datetime | None = None
    software: str | None = None
    hardware: str | None = None


@dataclass(frozen=True, slots=True)
class FlightLog:
    """One flight, format-blind.

    Every frame is indexed by 't' [s, float64] from log start. `topics` keeps the source's own
    field names and units (keys: topic name for instance 0, 'NAME.N' for instance N; ROS topics
    keep their full name). `channels` is the canonical layer: fixed names, SI units, body FRD,
    world NED, quaternions w-x-y-z (see logtool.model.channels.CHANNELS).
    """

    source: SourceInfo
    topics: Topics | Mapping[str, pd.DataFrame]
    parameters: Mapping[str, ParamValue] = field(default_factory=dict)
    channels: Mapping[str, pd.DataFrame] = field(default_factory=dict)
    messages: pd.DataFrame = field(default_factory=lambda: message_arrays([], [], [], []))
    issues: tuple[ImportIssue, ...] = ()
    metadata: Mapping[str, Any] = field(default_factory=dict)
    _phases: Any = field(default=None, init=False, repr=False, compare=False)
    _duration: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.topics, Topics):
            for name, frame in self.topics.items():
                _check_frame(name, frame)
            object.__setattr__(self, 'topics', Topics(frames=self.topics))
        if not isinstance(self.channels, Channels):
            for name, frame in self.channels.items():
                if not isinstance(frame, RawChannel):
                    _check_frame(name, frame)
            object.__setattr__(self, 'channels', Channels(self.channels))
        topics, channels, messages, found, dropped = drop_time_outliers(
            self.topics, self.channels, _MESSAGES.__get__(self))
        if found:  # damaged time stamps (see logtool.model.topics.drop_time_outliers)
            if dropped:  # samples excluded per topic, beside the reader's own metadata
                before = dict(self.metadata.get('time_outliers', {}))
                object.__setattr__(self, 'metadata', {**self.metadata, 'time_outliers': {
                    k: before.get(k, 0) + dropped.get(k, 0) for k in before.keys() | dropped}})
            object.__setattr__(self, 'topics', topics)
            object.__setattr__(self, 'channels', channels)
            object.__setattr__(self, 'messages', messages)
            object.__setattr__(self, 'issues', tuple(self.issues) + tuple(
                i for i in found if i not in self.issues))
        unknown = set(self.channels) - set(CHANNELS)
        if unknown:
            msg = f'unknown canonical channels: {sorted(unknown)}'
            raise LogtoolError(msg)
        object.__setattr__(self, 'parameters', MappingProxyType(dict(self.parameters)))

    @property
    def truncated(self) -> bool:
        """True if the file ended mid-record or was cut short."""
        return any(issue.kind == 'truncated' for issue in self.issues)

    @property
    def duration(self) -> float:
        """Time [s] from log start to the last sample of any topic (from the first sample
        where the start stamp is far from the samples: see timebase.log_duration)."""
        if self._duration is None:  # computed once (the phases ask several times)
            object.__setattr__(self, '_duration', log_duration(
                [t for t in map(self.topics.times, self.topics) if len(t)]))
        return self._duration

    @property
    def final_parameters(self) -> dict[str, ParamValue]:
        """Each parameter's last value in the log (what the vehicle holds at the end, e.g.
        ArduPilot's learned MOT_THST_HOVER saved at disarm): `parameters` (the first value
        logged) updated in time order by metadata['parameter_changes'] (t [s], name, value)."""
        changes = sorted(self.metadata.get('parameter_changes', ()), key=lambda c: c[0])
        return {**self.parameters, **{name: value for _, name, value in changes}}

    @property
    def phases(self) -> FlightPhases:
        """Armed, in-air and steady-hover intervals [s] (logtool.model.phases), computed once."""
        if self._phases is None:
            from logtool.model.phases import flight_phases

            object.__setattr__(self, '_phases', flight_phases(self))
        return self._phases

    def has(self, name: str) -> bool:
        """Return True if the canonical channel `name` is present with at least one sample."""
        if name == 'messages':
            return len(_MESSAGES.__get__(self)) > 0
        return self.channels.size(name) > 0

    def channel(self, name: str) -> pd.DataFrame:
        """Return the canonical channel `name`; raise MissingChannelError if the log lacks it."""
        if name not in CHANNELS:
            msg = f'unknown canonical channel {name!r}; known: {", ".join(CHANNELS)}'
            raise LogtoolError(msg)
        if not self.has(name):
            msg = (f'{self.source.path}: the log has no {name!r} channel '
                   f'({CHANNELS[name].description})')
            raise MissingChannelError(msg)
        return self.messages if name == 'messages' else self.channels[name]

    def topic_stats(self) -> dict[str, dict[str, float | int]]:
        """Return {topic: {'count': n, 'rate_hz': r}} for every topic."""
        out: dict[str, dict[str, float | int]] = {}
        for name in self.topics:
            t = self.topics.times(name)
            rate = sample_rate(t)
            out[name] = {'count': len(t), 'rate_hz': None if np.isnan(rate) else round(rate, 3)}
        return out

    def with_topics(self, **topics: pd.DataFrame) -> FlightLog:
        """Return a copy with topics added or replaced."""
        return dataclasses.replace(self, topics=self.topics.merged(topics))

    def with_channels(self, **channels: pd.DataFrame) -> FlightLog:
        """Return a copy with canonical channels added or replaced."""
        return dataclasses.replace(self, channels=self.channels.merged(channels))

    def summary(self) -> dict[str, Any]:
        """Return the stable `logtool info --json` dictionary."""
        return {
            'format': self.source.format,
            'duration_s': round(self.duration, 6),
            'truncated': self.truncated,
            'topics': self.topic_stats(),
            'parameters': len(self.parameters),
            'channels': [name for name in CHANNELS if self.has(name)],
            'autopilot': self.source.autopilot,
            'vehicle': self.source.vehicle,
            'sitl': self.source.sitl,
            'issues': [str(issue) for issue in self.issues],
            'flight': self.phases.summary(),
            'messages': len(_MESSAGES.__get__(self)),
        }


# `messages` may be held as RawMessages: the field's attribute returns it as a DataFrame,
# built on first read (the slot keeps what was given; see the class docstring).
_MESSAGES: Any = FlightLog.__dict__['messages']  # the dataclass slot


def _messages_frame(log: FlightLog) -> pd.DataFrame:
    held = _MESSAGES.__get__(log)
    if isinstance(held, RawMessages):
        held = held.frame()
        _MESSAGES.__set__(log, held)
    return held


FlightLog.messages = property(  # type: ignore[assignment,method-assign]
    _messages_frame, _MESSAGES.__set__, doc='The canonical `messages` channel (DataFrame).')


def _check_frame(name: str, frame: pd.DataFrame) -> None:
    import pandas as pd  # only what a caller gave as a frame is checked

    if not isinstance(frame, pd.DataFrame):
        msg = f'{name}: expected a DataFrame, got {type(frame).__name__}'
        raise LogtoolError(msg)
    if frame.index.name != 't' or frame.index.dtype != np.float64:
        msg = f"{name}: index must be float64 't' [s], got {frame.index.name!r} {frame.index.dtype}"
        raise LogtoolError(msg)
