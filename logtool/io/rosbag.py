"""ROS1 bags (.bag) and ROS2 bag folders (sqlite3 or mcap storage) -> FlightLog.

rosbags' readers iterate the raw messages; decoding is per topic with numpy
(logtool/io/ros_msgs.py), canonical channels come from logtool/io/ros_channels.py. A ROS1 bag
that rosbags refuses (cut, unindexed, damaged index or chunk) is read by scanning its records
directly (logtool/io/ros1_scan.py); ROS2 storage is read as logtool/io/ros2_storage.py says.
Either way the damage is recorded as an ImportIssue.
"""

from __future__ import annotations

import sqlite3
import struct
from pathlib import Path
from typing import ClassVar, Final

from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag1 import ReaderError as ReaderError1
from rosbags.rosbag2 import Reader as Reader2
from rosbags.rosbag2 import ReaderError as ReaderError2

from logtool.errors import CorruptLogError, ImportIssue
from logtool.io.mcap_file import read_mcap_topics
from logtool.io.protocol import LogFormat
from logtool.io.ros1_scan import MAGIC, scan_rosbag1
from logtool.io.ros2_storage import (
    dangling_rows,
    read_metadata,
    read_sqlite,
    shortfall,
    stated_counts,
    storage_files,
)
from logtool.io.ros_log import RawTopic, build_log, merge_connections, parse_definitions
from logtool.io.ros_msgs import Typesdict
from logtool.model import FlightLog


def _apsw_errors() -> tuple[type[Exception], ...]:
    """apsw's base error, where rosbags reads sqlite through apsw (a corrupt page raises
    apsw.CorruptError, not sqlite3.Error)."""
    try:
        import apsw
    except ImportError:
        return ()
    return (apsw.Error,)


# What rosbags raises on a damaged bag, besides its ReaderError (it also asserts on structure).
_ROSBAGS_ERRORS: Final = (ReaderError1, ReaderError2, AssertionError, KeyError, IndexError,
                          ValueError, struct.error, EOFError, OSError, RuntimeError,
                          UnicodeDecodeError, MemoryError, OverflowError, TypeError,
                          AttributeError, RecursionError, sqlite3.Error, *_apsw_errors())


class Rosbag1Reader:
    """Read ROS1 bags (format 2.0); damaged bags are salvaged chunk by chunk."""

    format: ClassVar[LogFormat] = LogFormat.ROSBAG1

    @staticmethod
    def sniff(path: Path, head: bytes) -> bool:
        """Recognise the ROS1 bag magic line."""
        del path
        return head.startswith(MAGIC)

    def read(self, path: Path, *, mapping: Path | None = None) -> FlightLog:
        """Decode every topic of a ROS1 bag."""
        del mapping
        try:
            parts, types = _read_rosbag1(path)
            issues: list[ImportIssue] = []
        except _ROSBAGS_ERRORS as err:
            if isinstance(err, FileNotFoundError | PermissionError):
                raise
            parts, types, issues = scan_rosbag1(path.read_bytes(), reason=str(err) or
                                                type(err).__name__)
        return build_log(path, self.format.value, merge_connections(parts), types, issues)


class Rosbag2Reader:
    """Read ROS2 bag folders (metadata.yaml + sqlite3 or mcap storage files)."""

    format: ClassVar[LogFormat] = LogFormat.ROSBAG2

    @staticmethod
    def sniff(path: Path, head: bytes) -> bool:
        """Recognise a folder holding metadata.yaml."""
        del head
        return path.is_dir() and (path / 'metadata.yaml').is_file()

    def read(self, path: Path, *, mapping: Path | None = None) -> FlightLog:
        """Decode every topic of a ROS2 bag.

        mcap storage is read record by record (logtool/io/mcap_file.py, which salvages damaged
        chunks); sqlite3 storage through rosbags, or directly where rosbags refuses it
        (logtool/io/ros2_storage.py). Counts metadata.yaml states are checked either way.
        """
        del mapping
        meta, issues = read_metadata(path)
        files = storage_files(path, meta)
        if not files:
            raise CorruptLogError(path, 'the bag folder holds no .db3 or .mcap storage file')
        stated, more = stated_counts(meta)
        issues.extend(more)
        parts: list[RawTopic] = []
        types: Typesdict = {}
        sqlite = [f for f in files if f.suffix != '.mcap']
        for file in (f for f in files if f.suffix == '.mcap'):
            try:
                topics, found, damage = read_mcap_topics(file.read_bytes(), file)
            except CorruptLogError as err:
                issues.append(ImportIssue('corrupt', str(err)))
                continue
            parts.extend(topics)
            types.update(found)
            issues.extend(damage)
        if sqlite:
            try:
                if meta is None:
                    msg = 'metadata.yaml is unreadable'
                    raise ReaderError2(msg)
                got, found, damage = _read_rosbag2(path)
            except _ROSBAGS_ERRORS as err:
                if isinstance(err, FileNotFoundError | PermissionError):
                    raise
                got, found, damage = _salvage_sqlite(path, sqlite, err)
            parts.extend(got)
            types.update(found)
            issues.extend(damage)
            dangling = sum(dangling_rows(f) for f in sqlite)
            if dangling and not any('topic id' in i.detail for i in issues):
                issues.append(ImportIssue('corrupt', f'{dangling} messages whose topic id is '
                                          'not in the topics table were dropped'))
        issues.extend(shortfall(stated, parts))
        if not any(rt.times for rt in parts) and issues:
            raise CorruptLogError(path, f'no messages could be read ({issues[0]})')
        return build_log(path, self.format.value, merge_connections(parts), types, issues)


def _salvage_sqlite(path: Path, files: list[Path], err: BaseException
                    ) -> tuple[list[RawTopic], Typesdict, list[ImportIssue]]:
    """Read sqlite3 storage directly after rosbags refused the bag (with why, as an issue)."""
    parts: list[RawTopic] = []
    defs: list[tuple[str, str, str]] = []
    issues: list[ImportIssue] = []
    for file in files:
        try:
            got, found, damage = read_sqlite(file)
        except CorruptLogError as bad:
            issues.append(ImportIssue('corrupt', str(bad)))
            continue
        parts.extend(got)
        defs.extend(found)
        issues.extend(damage)
    why = (str(err).splitlines() or [type(err).__name__])[0]
    n = sum(len(p.times) for p in parts)
    issues.insert(0, ImportIssue('corrupt', f'rosbags cannot read the bag ({why}); {n} messages '
                                 'recovered by reading its sqlite3 files directly'))
    del path
    return parts, parse_definitions(defs), issues


def _read_rosbag1(path: Path) -> tuple[list[RawTopic], Typesdict]:
    with Reader1(path) as reader:
        parts = {c.id: RawTopic(c.topic, c.msgtype, cdr=False) for c in reader.connections}
        bins = {cid: (p.times, p.raws) for cid, p in parts.items()}
        for conn, stamp, raw in reader.messages():
            times, raws = bins[conn.id]
            times.append(stamp)
            raws.append(raw)
        types = parse_definitions((c.msgtype, c.msgdef.data, 'msg') for c in reader.connections)
    return list(parts.values()), types


def _read_rosbag2(path: Path) -> tuple[list[RawTopic], Typesdict, list[ImportIssue]]:
    with Reader2(path) as reader:
        parts = {c.id: RawTopic(c.topic, c.msgtype, cdr=True) for c in reader.connections
                 if getattr(c.ext, 'serialization_format', 'cdr') == 'cdr'}
        issues = [ImportIssue('skipped_topic', f'{c.msgcount} messages in '
                              f'{c.ext.serialization_format!r} serialisation skipped (not CDR)',
                              topic=c.topic) for c in reader.connections if c.id not in parts]
        bins = {cid: (p.times, p.raws) for cid, p in parts.items()}
        wanted = [c for c in reader.connections if c.id in parts]
        for conn, stamp, raw in reader.messages(wanted) if wanted else ():
            times, raws = bins[conn.id]
            times.append(stamp)
            raws.append(raw)
        types = parse_definitions(
            (c.msgtype, c.msgdef.data, 'idl' if c.msgdef.format == MessageDefinitionFormat.IDL
             else 'msg') for c in reader.connections
            if c.msgdef.format != MessageDefinitionFormat.NONE)
    return list(parts.values()), types, issues


