"""Raw ROS messages of a bag or MCAP file -> FlightLog (shared by the ROS readers).

Time base: t = 0 is the earliest record (receive) time of any message in the file; each
topic is indexed by its messages' record times [s], and Time fields such as header.stamp are
converted to seconds from the same start (NaN where the stamp is unset, i.e. 0).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Final

import numpy as np
import pandas as pd

from logtool.errors import CorruptLogError, ImportIssue
from logtool.io.ros_channels import ros_channels
from logtool.io.ros_msgs import (
    LayoutError,
    Typesdict,
    complete_types,
    decode,
    missing_types,
    parse_definition,
)
from logtool.model import FlightLog, SourceInfo, Topics, make_messages, merge_messages, to_seconds

_SIM: Final = re.compile(r'gazebo|ground_truth|rotors', re.IGNORECASE)
_WALL_CLOCK_MIN_NS: Final = 946_684_800 * 10**9  # 2000-01-01: earlier stamps are sim time
_VEHICLES: Final = {3: 'tricopter', 4: 'quadrotor', 6: 'hexarotor', 8: 'octorotor'}
_ROS1_LEVELS: Final = {1: 'debug', 2: 'info', 4: 'warning', 8: 'error', 16: 'critical'}
_ROS2_LEVELS: Final = {10: 'debug', 20: 'info', 30: 'warning', 40: 'error', 50: 'critical'}


@dataclass(slots=True)
class RawTopic:
    """The undecoded messages of one topic and message type.

    Attributes:
        topic: Full ROS topic name.
        msgtype: Normalised message type ('sensor_msgs/msg/Imu').
        cdr: True for CDR (ROS2) serialisation, False for ROS1.
        times: Record (receive) time of each message [ns].
        raws: Serialised messages.
    """

    topic: str
    msgtype: str
    cdr: bool
    times: list[int] = field(default_factory=list)
    raws: list[bytes] = field(default_factory=list)


def merge_connections(parts: Sequence[RawTopic]) -> list[RawTopic]:
    """Join connections that carry the same topic and type (ROS1 has one per publisher)."""
    out: dict[tuple[str, str, bool], RawTopic] = {}
    for part in parts:
        key = (part.topic, part.msgtype, part.cdr)
        if key not in out:
            out[key] = RawTopic(part.topic, part.msgtype, part.cdr, list(part.times),
                                list(part.raws))
        else:
            out[key].times.extend(part.times)
            out[key].raws.extend(part.raws)
    return list(out.values())


def build_log(path: Path, fmt: str, raw_topics: Sequence[RawTopic], types: Typesdict,
              issues: Sequence[ImportIssue] = ()) -> FlightLog:
    """Decode every topic and build the FlightLog.

    Args:
        path: The file or bag folder (for messages and SourceInfo).
        fmt: SourceInfo format: 'rosbag1', 'rosbag2' or 'mcap'.
        raw_topics: Undecoded messages per topic.
        types: Message definitions the file carries (completed from logtool/io/msgdefs/ and
            the ROS2 standard types where it lacks some).
        issues: Damage found while reading the container.

    Raises:
        CorruptLogError: no message of any topic could be decoded.
    """
    issues = list(issues)
    raw_topics = [rt for rt in raw_topics if rt.times]
    if not raw_topics:
        raise CorruptLogError(path, 'no messages could be read')
    t0 = min(min(rt.times) for rt in raw_topics)
    types = complete_types({rt.msgtype for rt in raw_topics}, types,
                           ros1=not any(rt.cdr for rt in raw_topics))
    decoded: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]] = {}
    msgtypes: dict[str, str] = {}
    for rt in raw_topics:
        key = rt.topic
        n = 1
        while key in decoded or key in msgtypes:
            key, n = f'{rt.topic}.{n}', n + 1
        missing = missing_types(rt.msgtype, types)
        if missing:
            issues.append(ImportIssue('skipped_topic', f'{len(rt.raws)} messages of '
                                      f'{rt.msgtype} skipped: no definition of '
                                      f'{", ".join(missing)}', topic=rt.topic))
            continue
        times = np.asarray(rt.times, dtype=np.int64)
        raws = rt.raws
        if len(times) > 1 and (np.diff(times) < 0).any():
            order = np.argsort(times, kind='stable')
            times, raws = times[order], [raws[i] for i in order]
        result = decode(raws, rt.msgtype, types, cdr=rt.cdr)
        bad = int(len(raws) - result.good.sum())
        if bad:
            issues.append(ImportIssue('decode', f'{bad} of {len(raws)} {rt.msgtype} messages '
                                      f'do not fit the definition ({result.error})',
                                      topic=rt.topic))
        if bad == len(raws):
            continue
        columns = result.columns
        for name in result.stamps:
            ns = columns[name]
            seconds = to_seconds(ns, scale=1e-9, t0=t0)
            columns[name] = np.where(ns > 0, seconds, np.nan)  # 0 (or NaN) = unset stamp
        decoded[key] = (to_seconds(times[result.good], scale=1e-9, t0=t0), columns)
        msgtypes[key] = rt.msgtype
    if not decoded:
        raise CorruptLogError(path, 'no message of any topic fits its definition')
    topics = Topics(decoded)
    channels = ros_channels(topics, msgtypes)
    rotors = channels.get('rotor_speed')
    source = SourceInfo(
        format=fmt, path=str(path), autopilot='ros',
        vehicle=_VEHICLES.get(len(rotors.columns)) if rotors is not None else None,
        sitl=True if any(_SIM.search(k) for k in msgtypes) else None,
        start_time=(datetime.fromtimestamp(t0 * 1e-9, tz=UTC)
                    if t0 >= _WALL_CLOCK_MIN_NS else None))
    return FlightLog(source=source, topics=topics, channels=channels,
                     messages=_rosout(topics, msgtypes), issues=tuple(issues),
                     metadata={'msgtypes': dict(msgtypes), 'start_ns': int(t0)})


def _rosout(topics: Topics, msgtypes: dict[str, str]) -> pd.DataFrame:
    """Text messages from rosgraph_msgs/Log (ROS1) and rcl_interfaces/Log (ROS2) topics."""
    parts = []
    for key, kind in msgtypes.items():
        levels = {'rosgraph_msgs/msg/Log': _ROS1_LEVELS,
                  'rcl_interfaces/msg/Log': _ROS2_LEVELS}.get(kind)
        if levels is None or not {'level', 'msg'} <= set(topics.columns(key)):
            continue
        level = [levels.get(int(v), 'info') for v in topics.column(key, 'level')]
        parts.append(make_messages(topics.times(key), level, 'rosout',
                                   np.asarray(topics.column(key, 'msg'), dtype=object)))
    return merge_messages(*parts)


def parse_definitions(defs: Iterable[tuple[str, str, str]]) -> Typesdict:
    """Parse the definitions a bag carries: (msgtype, text, 'msg' or 'idl') per connection.

    A definition that does not parse is left out (its topic is skipped with an issue unless
    logtool ships the type).
    """
    types: Typesdict = {}
    seen = set()
    for msgtype, text, encoding in defs:
        if msgtype in seen or not text:
            continue
        seen.add(msgtype)
        try:
            for name, value in parse_definition(text, msgtype, encoding).items():
                types.setdefault(name, value)
        except LayoutError:
            continue
    return types
