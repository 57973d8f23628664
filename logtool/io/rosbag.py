"""ROS1 bags (.bag) and ROS2 bag folders (sqlite3 or mcap storage) -> FlightLog.

rosbags' readers iterate the raw messages; decoding is per topic with numpy
(logtool/io/ros_msgs.py), canonical channels come from logtool/io/ros_channels.py. A ROS1 bag
that rosbags refuses (cut, unindexed, damaged index or chunk) is read by scanning its records
directly; a ROS2 bag with mcap storage that rosbags refuses is read with the MCAP salvage
reader. Either way the damage is recorded as an ImportIssue.
"""

from __future__ import annotations

import bz2
import sqlite3
import struct
from collections.abc import Iterable
from pathlib import Path
from typing import ClassVar, Final

import lz4.frame
from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag1 import ReaderError as ReaderError1
from rosbags.rosbag2 import Reader as Reader2
from rosbags.rosbag2 import ReaderError as ReaderError2
from rosbags.typesys.msg import normalize_msgtype

from logtool.errors import CorruptLogError, ImportIssue
from logtool.io.mcap_file import read_mcap_topics
from logtool.io.protocol import LogFormat
from logtool.io.ros_log import RawTopic, build_log, merge_connections
from logtool.io.ros_msgs import LayoutError, Typesdict, parse_definition
from logtool.model import FlightLog

MAGIC: Final = b'#ROSBAG V2.0\n'
MAX_CHUNK_BYTES: Final = 1 << 30  # an uncompressed size read from garbage must not allocate more
_OP_MSG, _OP_BAG_HEADER, _OP_CHUNK, _OP_CONN = 0x02, 0x03, 0x05, 0x07
# What rosbags raises on a damaged bag, besides its ReaderError (it also asserts on structure).
_ROSBAGS_ERRORS: Final = (ReaderError1, ReaderError2, AssertionError, KeyError, IndexError,
                          ValueError, struct.error, EOFError, OSError, RuntimeError,
                          UnicodeDecodeError, MemoryError, sqlite3.Error)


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
        """Decode every topic of a ROS2 bag."""
        del mapping
        try:
            parts, types, issues = _read_rosbag2(path)
        except _ROSBAGS_ERRORS as err:
            if isinstance(err, FileNotFoundError | PermissionError):
                raise
            files = sorted(path.glob('*.mcap'))
            if not files:
                raise CorruptLogError(path, f'rosbags cannot read the bag ({err})') from err
            parts, types, issues = [], {}, []
            for file in files:
                topics, found, damage = read_mcap_topics(file.read_bytes(), file)
                parts.extend(topics)
                types.update(found)
                issues.extend(damage)
            kind = 'truncated' if any(i.kind == 'truncated' for i in issues) else 'corrupt'
            issues.insert(0, ImportIssue(kind, f'rosbags cannot read the bag ({err}); its '
                                         'mcap files were read record by record'))
        return build_log(path, self.format.value, merge_connections(parts), types, issues)


def _read_rosbag1(path: Path) -> tuple[list[RawTopic], Typesdict]:
    with Reader1(path) as reader:
        parts = {c.id: RawTopic(c.topic, c.msgtype, cdr=False) for c in reader.connections}
        bins = {cid: (p.times, p.raws) for cid, p in parts.items()}
        for conn, stamp, raw in reader.messages():
            times, raws = bins[conn.id]
            times.append(stamp)
            raws.append(raw)
        types = _definitions((c.msgtype, c.msgdef.data, 'msg') for c in reader.connections)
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
        types = _definitions(
            (c.msgtype, c.msgdef.data, 'idl' if c.msgdef.format == MessageDefinitionFormat.IDL
             else 'msg') for c in reader.connections
            if c.msgdef.format != MessageDefinitionFormat.NONE)
    return list(parts.values()), types, issues


def _definitions(defs: Iterable[tuple[str, str, str]]) -> Typesdict:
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


# -- ROS1 record scanner (for bags rosbags refuses) -------------------------------------------

class _Damaged(Exception):
    """A record's structure is not a ROS1 bag record."""


def _u32(data: bytes, pos: int) -> int:
    return int.from_bytes(data[pos:pos + 4], 'little')


def _fields(data: bytes, start: int, end: int) -> dict[str, bytes]:
    """Parse a ROS1 field list: (uint32 length, 'name=value') repeated."""
    fields = {}
    pos = start
    while pos < end:
        size = _u32(data, pos)
        if pos + 4 + size > end:
            msg = f'field at byte {pos} runs past its header'
            raise _Damaged(msg)
        item = data[pos + 4:pos + 4 + size]
        name, sep, value = item.partition(b'=')
        if not sep:
            msg = f'field at byte {pos} has no "="'
            raise _Damaged(msg)
        fields[name.decode('ascii', 'replace')] = value
        pos += 4 + size
    return fields


def _record(data: bytes, pos: int) -> tuple[dict[str, bytes], int, int] | None:
    """Return (header fields, data start, data end), or None if the record is cut off."""
    if pos + 4 > len(data):
        return None
    header_end = pos + 4 + _u32(data, pos)
    if header_end + 4 > len(data):
        return None
    fields = _fields(data, pos + 4, header_end)
    end = header_end + 4 + _u32(data, header_end)
    if end > len(data):
        return None
    if 'op' not in fields or len(fields['op']) != 1:
        msg = f'record at byte {pos} has no op code'
        raise _Damaged(msg)
    return fields, header_end + 4, end


def _decompress(fields: dict[str, bytes], payload: bytes) -> bytes:
    kind = fields.get('compression', b'none')
    size = _u32(fields.get('size', b'\0\0\0\0'), 0)
    if size > MAX_CHUNK_BYTES:
        msg = f'chunk claims {size} bytes uncompressed'
        raise _Damaged(msg)
    if kind == b'none':
        out = payload
    elif kind == b'bz2':
        out = bz2.BZ2Decompressor().decompress(payload, max_length=size)
    elif kind == b'lz4':
        out = lz4.frame.LZ4FrameDecompressor().decompress(payload, max_length=size)
    else:
        msg = f'unknown chunk compression {kind!r}'
        raise _Damaged(msg)
    if len(out) != size:
        msg = f'chunk holds {len(out)} bytes, its header says {size}'
        raise _Damaged(msg)
    return out


def scan_rosbag1(data: bytes, *, reason: str
                 ) -> tuple[list[RawTopic], Typesdict, list[ImportIssue]]:
    """Read a ROS1 bag record by record, without its index.

    Args:
        data: The whole file.
        reason: Why rosbags refused it (for the issue text).

    Returns:
        (topics, message definitions, issues).
    """
    conns: dict[int, RawTopic] = {}
    defs: list[tuple[str, str, str]] = []
    orphans = 0
    issues: list[ImportIssue] = []

    def take(fields: dict[str, bytes], body: bytes, start: int, end: int) -> None:
        nonlocal orphans
        op = fields['op'][0]
        conn_id = fields.get('conn', b'')
        if op == _OP_CONN and len(conn_id) == 4:
            conn = _fields(body, start, end)
            msgtype = normalize_msgtype(conn.get('type', b'').decode('utf-8', 'replace'))
            topic = fields.get('topic', b'').decode('utf-8', 'replace')
            conns.setdefault(_u32(conn_id, 0), RawTopic(topic, msgtype, cdr=False))
            defs.append((msgtype, conn.get('message_definition', b'').decode('utf-8', 'replace'),
                         'msg'))
        elif op == _OP_MSG:
            part = conns.get(_u32(conn_id, 0)) if len(conn_id) == 4 else None
            stamp = fields.get('time', b'')
            if part is None or len(stamp) != 8:
                orphans += 1
                return
            part.times.append(_u32(stamp, 0) * 1_000_000_000 + _u32(stamp, 4))
            part.raws.append(body[start:end])

    pos, index_pos = len(MAGIC), 0
    while pos < len(data):
        if data[pos:pos + 4] == b'\0\0\0\0' and pos < index_pos:
            pos = index_pos  # writers may pad the gap before the index (no header is empty)
            continue
        try:
            rec = _record(data, pos)
        except _Damaged as err:
            issues.append(ImportIssue('corrupt', f'unreadable record at byte {pos} ({err}); '
                                      'the rest of the bag is lost'))
            break
        if rec is None:
            issues.append(ImportIssue('truncated', f'the bag ends inside a record at byte {pos} '
                                      f'({len(data) - pos} bytes left unread)'))
            break
        fields, start, end = rec
        if fields['op'][0] == _OP_BAG_HEADER and len(fields.get('index_pos', b'')) == 8:
            index_pos = int.from_bytes(fields['index_pos'], 'little')
        try:
            if fields['op'][0] == _OP_CHUNK:
                chunk = _decompress(fields, data[start:end])
                inner = 0
                while inner < len(chunk):
                    sub = _record(chunk, inner)
                    if sub is None:
                        msg = f'chunk record at offset {inner} is cut off'
                        raise _Damaged(msg)
                    take(sub[0], chunk, sub[1], sub[2])
                    inner = sub[2]
            else:
                take(fields, data, start, end)
        except (_Damaged, OSError, EOFError, RuntimeError, ValueError) as err:
            issues.append(ImportIssue('corrupt', f'chunk at byte {pos} is damaged ({err}); '
                                      'its messages after the damage are lost'))
        pos = end
    if orphans:
        issues.append(ImportIssue('corrupt', f'{orphans} messages without a readable '
                                  'connection record were dropped'))
    n = sum(len(c.times) for c in conns.values())
    cut = index_pos == 0 or index_pos >= len(data)  # unindexed (never closed) or cut before it
    kind = 'truncated' if cut or any(i.kind == 'truncated' for i in issues) else 'corrupt'
    issues.insert(0, ImportIssue(kind, f'rosbags cannot read the bag ({reason}); '
                                 f'{n} messages recovered by scanning its records'))
    return list(conns.values()), _definitions(defs), issues
