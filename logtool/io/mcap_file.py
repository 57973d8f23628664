"""Standalone MCAP files (ROS2 CDR or ROS1 messages) -> FlightLog.

Records are read in one forward pass, like mcap's non-seeking StreamReader, and parsed with
mcap's record classes, so a file without its summary or footer (a cut recording) still yields
every complete chunk, and a damaged record or chunk is skipped with an ImportIssue (chunks
whose CRC is set and does not match included). Message decoding and canonical channels are shared
with the bag readers (logtool/io/ros_msgs.py, ros_channels.py); mcap-ros2-support's decoder is
the reference the tests compare values with.
"""

from __future__ import annotations

import io
import struct
import zlib
from pathlib import Path
from typing import ClassVar, Final

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Schema, Statistics
from rosbags.typesys.msg import normalize_msgtype

from logtool.errors import CorruptLogError, ImportIssue
from logtool.io.protocol import LogFormat
from logtool.io.ros_log import RawTopic, build_log, merge_connections
from logtool.io.ros_msgs import LayoutError, Typesdict, parse_definition
from logtool.model import FlightLog

MAGIC: Final = b'\x89MCAP0\r\n'
MAX_CHUNK_BYTES: Final = 1 << 30  # an uncompressed size read from garbage must not allocate more
_MESSAGE_HEADER: Final = 22  # channel id, sequence, log time, publish time [bytes]
_MAX_TIME_NS: Final = 2**63  # log times at or above this are garbage (int64 ns overflow)
_SCHEMA_ENCODINGS: Final = {'ros2msg': 'msg', 'ros1msg': 'msg', 'ros2idl': 'idl'}
_MESSAGE_ENCODINGS: Final = {'cdr': True, 'ros1': False}  # -> CDR serialisation?
_OPCODES: Final = np.zeros(256, dtype=bool)
_OPCODES[1:16] = True  # header .. data end: what a record may start with
_RESYNC_WINDOW: Final = 1 << 23  # bytes searched at a time for the next record after damage
_RECORD_ERRORS: Final = (McapError, struct.error, ValueError, UnicodeDecodeError, KeyError,
                         IndexError, MemoryError, OverflowError, zstandard.ZstdError,
                         RuntimeError)


class McapReader:
    """Read MCAP files holding ROS1 or ROS2 messages."""

    format: ClassVar[LogFormat] = LogFormat.MCAP

    @staticmethod
    def sniff(path: Path, head: bytes) -> bool:
        """Recognise the MCAP magic bytes."""
        del path
        return head.startswith(MAGIC)

    def read(self, path: Path, *, mapping: Path | None = None) -> FlightLog:
        """Decode every ROS topic of an MCAP file."""
        del mapping
        topics, types, issues = read_mcap_topics(path.read_bytes(), path)
        return build_log(path, self.format.value, merge_connections(topics), types, issues)


def _frames(data: bytes, pos: int) -> tuple[list[tuple[int, int, int]], int, bool]:
    """Split records (opcode u8, length u64, body) from `pos`.

    Returns:
        ([(opcode, body start, body end)], where reading stopped, whether a footer ended it).
        Reading stops at a footer or at a record that runs past the end of `data`.
    """
    out = []
    while pos + 9 <= len(data):
        opcode = data[pos]
        end = pos + 9 + int.from_bytes(data[pos + 1:pos + 9], 'little')
        if end > len(data):
            break
        out.append((opcode, pos + 9, end))
        pos = end
        if opcode == Opcode.FOOTER:
            return out, pos, True
    return out, pos, False


def _parse(opcode: int, body: bytes) -> object | None:
    """Parse one record body with mcap's record classes (None for records not needed)."""
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.MESSAGE:
        if len(body) < _MESSAGE_HEADER:
            msg = f'message record of {len(body)} bytes'
            raise ValueError(msg)
        return Message.read(stream, len(body))
    if opcode == Opcode.CHANNEL:
        return Channel.read(stream)
    if opcode == Opcode.SCHEMA:
        return Schema.read(stream)
    if opcode == Opcode.CHUNK:
        return Chunk.read(stream)
    if opcode == Opcode.STATISTICS:
        return Statistics.read(stream)
    return None


def _resync(data: bytes, pos: int) -> int | None:
    """The next position from `pos` where two records in a row frame within the file."""
    n = len(data)
    for lo in range(pos, max(n - 9, pos), _RESYNC_WINDOW):
        hi = min(lo + _RESYNC_WINDOW, n - 9)
        ops = np.frombuffer(data, np.uint8, hi - lo, lo)
        size = np.ndarray((hi - lo,), '<u8', data, lo + 1, (1,))
        with np.errstate(over='ignore'):
            end = np.arange(lo, hi, dtype=np.uint64) + 9 + size
        ok = _OPCODES[ops] & (size < n) & (end + 9 <= n)
        for i in np.flatnonzero(ok):
            j = int(end[i])
            second = j + 9 + int.from_bytes(data[j + 1:j + 9], 'little')
            if _OPCODES[data[j]] and second <= n:
                return lo + int(i)
    return None


def _cut_chunk(body: bytes) -> bytes:
    """The records of a chunk the file cuts short, as far as they decompress."""
    if len(body) < 32:
        return b''
    size = int.from_bytes(body[16:24], 'little')
    clen = int.from_bytes(body[28:32], 'little')
    compression = body[32:32 + clen]
    payload = body[32 + clen + 8:]
    limit = min(size, MAX_CHUNK_BYTES)
    if compression == b'':
        return payload[:limit]
    if compression == b'zstd':
        return zstandard.ZstdDecompressor().decompressobj().decompress(payload)[:limit]
    if compression == b'lz4':
        return lz4.frame.LZ4FrameDecompressor().decompress(payload, max_length=limit)
    return b''


def _decompress(chunk: Chunk) -> bytes:
    """Decompress a chunk's records (bounded by its declared size, CRC-checked when set)."""
    size = chunk.uncompressed_size
    if size > MAX_CHUNK_BYTES:
        msg = f'chunk claims {size} bytes uncompressed'
        raise ValueError(msg)
    if chunk.compression == 'zstd':
        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=size)
    elif chunk.compression == 'lz4':
        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size)
    elif chunk.compression == '':
        data = chunk.data
    else:
        msg = f'unsupported chunk compression {chunk.compression!r}'
        raise ValueError(msg)
    if len(data) != size:
        msg = f'chunk holds {len(data)} bytes, its header says {size}'
        raise ValueError(msg)
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        msg = 'chunk CRC does not match its data'
        raise ValueError(msg)
    return data


def read_mcap_topics(data: bytes, path: Path) -> tuple[list[RawTopic], Typesdict,
                                                      list[ImportIssue]]:
    """Read every message of an MCAP file, grouped by channel.

    Records are framed here (so a damaged length stops reading cleanly) and parsed with
    mcap's record classes; a record or chunk that does not parse is skipped with an issue.
    Channels may be defined after their messages (in the summary), so messages are
    collected by channel id and matched at the end.

    Args:
        data: The whole file.
        path: Its path (for errors).

    Returns:
        (topics, message definitions from the schemas, issues).

    Raises:
        CorruptLogError: the data does not start with the MCAP magic.
    """
    if not data.startswith(MAGIC):
        raise CorruptLogError(path, 'no MCAP magic', offset=0)
    records, end, has_footer, skipped = _frame_all(data, len(MAGIC))
    issues: list[ImportIssue] = [
        ImportIssue('corrupt', f'record at byte {at} has a damaged length: {n} bytes skipped to '
                    'the next record') for at, n in skipped]
    cut_chunk = b''
    if not has_footer:
        if end + 9 <= len(data) and data[end] == Opcode.CHUNK:
            try:
                cut_chunk = _cut_chunk(data[end + 9:])
            except _RECORD_ERRORS:
                cut_chunk = b''
        issues.append(ImportIssue('truncated', f'the file ends without its footer; reading '
                                  f'stopped at byte {end} ({len(data) - end} bytes unread' + (
                                      ', the records of its cut chunk read as far as whole)'
                                      if cut_chunk else ')')))
    elif data[end:end + len(MAGIC)] != MAGIC:
        issues.append(ImportIssue('truncated', 'the file ends without its closing magic'))
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    bins: dict[int, tuple[list[int], list[bytes]]] = {}
    stats: list[Statistics] = []
    bad_times = 0

    def take(opcode: int, body: bytes) -> None:
        nonlocal bad_times
        record = _parse(opcode, body)
        if isinstance(record, Message):
            if record.log_time >= _MAX_TIME_NS:
                bad_times += 1
                return
            times, raws = bins.setdefault(record.channel_id, ([], []))
            times.append(record.log_time)
            raws.append(record.data)
        elif isinstance(record, Channel):
            channels.setdefault(record.id, record)
        elif isinstance(record, Schema):
            schemas.setdefault(record.id, record)
        elif isinstance(record, Statistics):
            stats.append(record)
        elif isinstance(record, Chunk):
            inner_records(_decompress(record), cut=False)

    def inner_records(inner: bytes, *, cut: bool) -> None:
        frames, stop, _, skipped = _frame_all(inner, 0)
        damaged = 0
        for sub, start, stop_ in frames:
            try:
                take(sub, inner[start:stop_])
            except _RECORD_ERRORS:
                damaged += 1
        if damaged or skipped or (stop != len(inner) and not cut):
            msg = (f'{damaged} records in it do not parse, {len(skipped)} damaged stretches '
                   f'were skipped and {len(inner) - stop} bytes after its last whole record '
                   'are lost')
            raise ValueError(msg)

    for opcode, start, stop in records:
        try:
            take(opcode, data[start:stop])
        except _RECORD_ERRORS as err:
            what = 'chunk' if opcode == Opcode.CHUNK else 'record'
            issues.append(ImportIssue('corrupt', f'{what} at byte {start - 9} is damaged '
                                      f'({err})'))
    if cut_chunk:
        try:
            inner_records(cut_chunk, cut=True)
        except _RECORD_ERRORS as err:
            issues.append(ImportIssue('corrupt', f'the cut chunk at byte {end} is damaged '
                                      f'({err})'))
    issues.extend(_short_of_statistics(stats, channels, bins, bad_times))
    if bad_times:
        issues.append(ImportIssue('corrupt', f'{bad_times} messages with impossible log times '
                                  'were dropped'))
    orphans = sum(len(t) for cid, (t, _) in bins.items() if cid not in channels)
    if orphans:
        issues.append(ImportIssue('corrupt', f'{orphans} messages on channels without a '
                                  'readable channel record were dropped'))
    return _topics(channels, schemas, bins, issues)


def _frame_all(data: bytes, pos: int
               ) -> tuple[list[tuple[int, int, int]], int, bool, list[tuple[int, int]]]:
    """Frame records from `pos`, resynchronising past a record whose length is damaged.

    Returns:
        (records, where reading stopped, whether a footer ended it, [(byte, bytes skipped)]).
        Reading stops at a footer, or at a record running past the end with no framed record
        after it (a cut).
    """
    out, skipped = [], []
    while True:
        records, stop, footer = _frames(data, pos)
        out.extend(records)
        if footer or stop + 9 > len(data) or _cut_short(data, stop):
            return out, stop, footer, skipped
        nxt = _resync(data, stop + 1)
        if nxt is None:
            return out, stop, False, skipped
        skipped.append((stop, nxt - stop))
        pos = nxt


def _cut_short(data: bytes, pos: int) -> bool:
    """True if the chunk at `pos` is whole but for the file ending: its length agrees with
    its own records length (a damaged length does not)."""
    if data[pos] != Opcode.CHUNK or pos + 9 + 32 > len(data):
        return False
    body = pos + 9
    clen = int.from_bytes(data[body + 28:body + 32], 'little')
    if clen > 16 or body + 40 + clen > len(data):
        return False
    records = int.from_bytes(data[body + 32 + clen:body + 40 + clen], 'little')
    return int.from_bytes(data[pos + 1:pos + 9], 'little') == 40 + clen + records


def _short_of_statistics(stats: list[Statistics], channels: dict[int, Channel],
                         bins: dict[int, tuple[list[int], list[bytes]]],
                         bad_times: int) -> list[ImportIssue]:
    """Issues for channels with fewer messages read than the file's Statistics record states."""
    if not stats:
        return []
    issues = []
    for cid, want in stats[0].channel_message_counts.items():
        got = len(bins.get(cid, ((), ()))[0])
        if got < want:
            channel = channels.get(cid)
            issues.append(ImportIssue('corrupt', f'{got} of the {want} messages the file\'s '
                                      f'statistics state were read ({want - got} lost)',
                                      topic=channel.topic if channel else f'channel {cid}'))
    total = sum(len(t) for t, _ in bins.values()) + bad_times
    if not issues and total < stats[0].message_count:
        issues.append(ImportIssue('corrupt', f'{total} of the {stats[0].message_count} messages '
                                  'the file\'s statistics state were read'))
    return issues


def _topics(channels: dict[int, Channel], schemas: dict[int, Schema],
            bins: dict[int, tuple[list[int], list[bytes]]], issues: list[ImportIssue]
            ) -> tuple[list[RawTopic], Typesdict, list[ImportIssue]]:
    topics, types = [], {}
    for cid, channel in channels.items():
        times, raws = bins.get(cid, ([], []))
        schema = schemas.get(channel.schema_id)
        cdr = _MESSAGE_ENCODINGS.get(channel.message_encoding)
        if cdr is None or schema is None or schema.encoding not in _SCHEMA_ENCODINGS:
            what = (f'message encoding {channel.message_encoding!r}' if cdr is None else
                    'no schema' if schema is None else f'schema encoding {schema.encoding!r}')
            if times:
                issues.append(ImportIssue('skipped_topic', f'{len(times)} messages skipped: '
                                          f'{what} is not a ROS encoding', topic=channel.topic))
            continue
        msgtype = normalize_msgtype(schema.name)
        if msgtype not in types:
            try:
                text = schema.data.decode('utf-8')
                types.update(parse_definition(text, msgtype, _SCHEMA_ENCODINGS[schema.encoding]))
            except (LayoutError, UnicodeDecodeError):
                pass  # skipped with an issue unless logtool ships the definition
        topics.append(RawTopic(channel.topic, msgtype, cdr, times, raws))
    return topics, types, issues
