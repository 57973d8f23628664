"""ROS1 bags read record by record, without their index (for bags rosbags refuses).

A cut, unindexed or damaged bag: damaged records are skipped by resynchronising on the next
record header (inside chunks too), and a chunk the file ends in is read as far as its records
are whole.
"""

from __future__ import annotations

import bz2
from collections.abc import Callable
from typing import Final

import lz4.frame
from rosbags.typesys.msg import normalize_msgtype

from logtool.errors import ImportIssue
from logtool.io.ros_log import RawTopic, parse_definitions
from logtool.io.ros_msgs import Typesdict

MAGIC: Final = b'#ROSBAG V2.0\n'
MAX_CHUNK_BYTES: Final = 1 << 30  # an uncompressed size read from garbage must not allocate more
_OP_MSG, _OP_BAG_HEADER, _OP_CHUNK, _OP_CONN = 0x02, 0x03, 0x05, 0x07
_OPS: Final = frozenset({0x02, 0x03, 0x04, 0x05, 0x06, 0x07})  # every ROS1 record op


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


def _decompress(fields: dict[str, bytes], payload: bytes, *, partial: bool = False) -> bytes:
    """A chunk's records; `partial`: the payload is cut short, return what it decodes to."""
    kind = fields.get('compression', b'none')
    size = _u32(fields.get('size', b'\0\0\0\0'), 0)
    if size > MAX_CHUNK_BYTES:
        msg = f'chunk claims {size} bytes uncompressed'
        raise _Damaged(msg)
    if kind == b'none':
        out = payload[:size]
    elif kind == b'bz2':
        out = bz2.BZ2Decompressor().decompress(payload, max_length=size)
    elif kind == b'lz4':
        out = lz4.frame.LZ4FrameDecompressor().decompress(payload, max_length=size)
    else:
        msg = f'unknown chunk compression {kind!r}'
        raise _Damaged(msg)
    if len(out) != size and not partial:
        msg = f'chunk holds {len(out)} bytes, its header says {size}'
        raise _Damaged(msg)
    return out


def _resync(data: bytes, pos: int) -> int | None:
    """The start of the next plausible record at or after `pos` (None if there is none).

    A record header holds an 'op=X' field: each one found is tried as a field of a header
    starting up to 512 bytes before it, whose fields parse exactly and whose data fits.
    """
    q = data.find(b'op=', pos + 8)
    while q != -1:
        if _u32(data, q - 4) == 4 and data[q + 3] in _OPS:
            for start in range(q - 8, max(pos, q - 520) - 1, -1):
                size = _u32(data, start)
                end = start + 4 + size
                if not (q + 4 <= end <= len(data) - 4 and size < 4096):
                    continue
                try:
                    fields = _fields(data, start + 4, end)
                except _Damaged:
                    continue
                if fields.get('op') == data[q + 3:q + 4]:
                    return start
        q = data.find(b'op=', q + 1)
    return None


def _walk(buf: bytes, pos: int, take: Callable[[dict[str, bytes], bytes, int, int], None],
          ) -> tuple[int, int, int]:
    """Take every whole record of `buf` from `pos`, resynchronising after damage.

    Returns:
        (records taken, damaged regions skipped, bytes of a cut record left at the end).
    """
    taken = damaged = 0
    while pos < len(buf):
        try:
            rec = _record(buf, pos)
        except _Damaged:
            rec = False
        if rec is None:
            return taken, damaged, len(buf) - pos
        if rec is False:
            damaged += 1
            nxt = _resync(buf, pos + 1)
            if nxt is None:
                return taken, damaged, 0
            pos = nxt
            continue
        fields, start, end = rec
        try:
            take(fields, buf, start, end)
            taken += 1
        except _Damaged:
            damaged += 1
        pos = end
    return taken, damaged, 0


def scan_rosbag1(data: bytes, *, reason: str
                 ) -> tuple[list[RawTopic], Typesdict, list[ImportIssue]]:
    """Read a ROS1 bag record by record, without its index.

    Damaged records are skipped by resynchronising on the next record header (inside chunks
    too), and the records of a chunk the file ends in are read as far as they are whole.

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

    def chunk(fields: dict[str, bytes], payload: bytes, at: int, *, cut: bool) -> None:
        try:
            inner = _decompress(fields, payload, partial=cut)
        except (_Damaged, OSError, EOFError, RuntimeError, ValueError, MemoryError) as err:
            issues.append(ImportIssue('corrupt', f'chunk at byte {at} is damaged ({err}); '
                                      'its messages are lost'))
            return
        taken, damaged, left = _walk(inner, 0, take)
        if cut:
            issues.append(ImportIssue('truncated', f'the bag ends inside the chunk at byte {at}: '
                                      f'{taken} whole records of it were read'))
        elif damaged or left:
            issues.append(ImportIssue('corrupt', f'chunk at byte {at} is damaged: {damaged} '
                                      f'unreadable stretches skipped, {left} bytes cut off; '
                                      f'{taken} records read'))

    pos, index_pos = len(MAGIC), 0
    while pos < len(data):
        if data[pos:pos + 4] == b'\0\0\0\0' and pos < index_pos:
            pos = index_pos  # writers may pad the gap before the index (no header is empty)
            continue
        try:
            rec = _record(data, pos)
        except _Damaged as err:
            nxt = _resync(data, pos + 1)
            issues.append(ImportIssue('corrupt', f'unreadable record at byte {pos} ({err}); ' + (
                'the rest of the bag is lost' if nxt is None else
                f'{nxt - pos} bytes skipped to the next record')))
            if nxt is None:
                break
            pos = nxt
            continue
        if rec is None:
            head = _cut_chunk(data, pos)
            if head is not None:
                chunk(head[0], data[head[1]:], pos, cut=True)
            else:
                issues.append(ImportIssue('truncated', 'the bag ends inside a record at byte '
                                          f'{pos} ({len(data) - pos} bytes left unread)'))
            break
        fields, start, end = rec
        if fields['op'][0] == _OP_BAG_HEADER and len(fields.get('index_pos', b'')) == 8:
            index_pos = int.from_bytes(fields['index_pos'], 'little')
        if fields['op'][0] == _OP_CHUNK:
            chunk(fields, data[start:end], pos, cut=False)
        else:
            try:
                take(fields, data, start, end)
            except _Damaged as err:
                issues.append(ImportIssue('corrupt', f'record at byte {pos} is damaged ({err})'))
        pos = end
    if orphans:
        issues.append(ImportIssue('corrupt', f'{orphans} messages without a readable '
                                  'connection record were dropped'))
    n = sum(len(c.times) for c in conns.values())
    cut = index_pos == 0 or index_pos >= len(data)  # unindexed (never closed) or cut before it
    kind = 'truncated' if cut or any(i.kind == 'truncated' for i in issues) else 'corrupt'
    issues.insert(0, ImportIssue(kind, f'rosbags cannot read the bag ({reason}); '
                                 f'{n} messages recovered by scanning its records'))
    return list(conns.values()), parse_definitions(defs), issues


def _cut_chunk(data: bytes, pos: int) -> tuple[dict[str, bytes], int] | None:
    """(header fields, data start) of a chunk record whose data the file cuts short."""
    if pos + 4 > len(data):
        return None
    header_end = pos + 4 + _u32(data, pos)
    if header_end + 4 > len(data):
        return None
    try:
        fields = _fields(data, pos + 4, header_end)
    except _Damaged:
        return None
    if fields.get('op') != bytes([_OP_CHUNK]):
        return None
    return fields, header_end + 4
