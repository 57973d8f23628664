"""MAVLink framing as pymavlink reads a .tlog: one numba pass over the whole file.

The pass replays what pymavlink's `mavlink_connection(path).recv_msg()` loop does (timestamp
reads, the parser's buffer, prefix resync, CRC check with CRC_EXTRA, the switch to the v2
dialect), so that the messages kept, those dropped for a bad CRC, and their counts are
pymavlink's. logtool/io/tlog.py decodes the payloads it finds.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from types import ModuleType
from typing import Final

import numpy as np

MAX_ID: Final = 1 << 16  # ids the 'all' dialect defines are < 60054
OK, BAD, UNKNOWN = 0, 1, 2
CRC_FAILED: Final = -2  # Frames.msgid of a BAD frame whose checksum failed
_FRAMES_START, _ARENA_START = 1 << 16, 1 << 20  # first buffer sizes [frames, payload bytes]
_UNIX_MIN_US, _UNIX_MAX_US = 946_684_800_000_000, 4_102_444_800_000_000  # 2000 .. 2100

@dataclass(frozen=True, slots=True)
class Dialect:
    """Lookup tables of one generated pymavlink dialect module, by message id."""

    module: ModuleType
    known: np.ndarray      # bool, shape (MAX_ID,)
    crc_extra: np.ndarray  # uint8, shape (MAX_ID,)
    instanced: np.ndarray  # bool: the class names an instance field (pymavlink indexes it)


@cache
def dialect(version: int) -> Dialect:
    """Return pymavlink's 'all' dialect tables for wire protocol 1 or 2 (imported on first use)."""
    if version == 2:
        from pymavlink.dialects.v20 import all as module
    else:
        from pymavlink.dialects.v10 import all as module
    known = np.zeros(MAX_ID, dtype=np.bool_)
    crc = np.zeros(MAX_ID, dtype=np.uint8)
    instanced = np.zeros(MAX_ID, dtype=np.bool_)
    for msgid, cls in module.mavlink_map.items():
        if 0 <= msgid < MAX_ID:
            known[msgid] = True
            crc[msgid] = cls.crc_extra
            instanced[msgid] = getattr(cls, 'instance_field', None) is not None
    return Dialect(module, known, crc, instanced)


def frame_len(head: bytes, at: int) -> int:
    """Length [bytes] of the frame starting at `at` (v1: 8 + payload; v2: 12 + payload [+13])."""
    if len(head) < at + 3:
        return 0
    if head[at] == 0xFE:
        return head[at + 1] + 8
    return head[at + 1] + 12 + (13 if head[at + 2] & 1 else 0)


def first_record(head: bytes) -> int | None:
    """Return the offset of the first [time][frame] record that three records confirm."""
    if _records_line_up(head, 0, plausible=False):
        return 0
    arr = np.frombuffer(head, dtype=np.uint8)
    for at in np.flatnonzero((arr[8:] == 0xFE) | (arr[8:] == 0xFD)).tolist():
        if at and _records_line_up(head, at, plausible=True):
            return at
    return None


def _records_line_up(head: bytes, start: int, *, plausible: bool) -> bool:
    """True if three records from `start` line up (or the file ends after a whole one)."""
    if start + 16 > len(head):
        return False
    at, first = start, int.from_bytes(head[start:start + 8], 'big')
    if plausible and not _UNIX_MIN_US < first < _UNIX_MAX_US:
        return False
    for _ in range(3):
        if at + 11 > len(head):
            return at > start  # a whole record, then the end of a (maybe cut) file
        if head[at + 8] not in (0xFE, 0xFD):
            return False
        if head[at + 8] == 0xFD and head[at + 10] & 0xFE:
            return False  # MAVLink 2 incompat_flags other than 'signed'
        if abs(int.from_bytes(head[at:at + 8], 'big') - first) > 86_400_000_000:
            return False  # receive times more than a day apart [us]
        at += 8 + frame_len(head, at + 8)
    return True



@dataclass(frozen=True, slots=True)
class Frames:
    """Every message pymavlink's recv_msg() returns, in order (BAD_DATA included)."""

    kind: np.ndarray     # OK, BAD or UNKNOWN
    msgid: np.ndarray
    v2: np.ndarray       # decoded with the v2 dialect
    system: np.ndarray
    component: np.ndarray
    stamp: np.ndarray    # receive time [us since 1970]
    offset: np.ndarray   # payload offset in `arena`
    length: np.ndarray   # payload length [bytes] (BAD: bytes dropped)
    arena: np.ndarray    # the payloads, back to back
    leftover: int        # bytes at the end that formed no message
    end: int             # file offset where reading stopped


def scan(data: np.ndarray) -> Frames:
    """Run the recv_msg() replay over the whole file."""
    v1, v2 = dialect(1), dialect(2)
    # Buffers sized by what is found: start small, replay again with twice the room when full
    # (every byte could be one BAD_DATA; the payloads are at most the file).
    size, room = min(len(data) // 8 + 1024, _FRAMES_START), min(len(data), _ARENA_START)
    while True:
        out = (np.empty(size, np.uint8), np.empty(size, np.int32), np.empty(size, np.bool_),
               np.empty(size, np.uint8), np.empty(size, np.uint8), np.empty(size, np.uint64),
               np.empty(size, np.int64), np.empty(size, np.int32))
        arena = np.empty(room, dtype=np.uint8)
        m, leftover, end = _replay_kernel()(data, v1.known, v1.crc_extra, v1.instanced,
                                            v2.known, v2.crc_extra, v2.instanced, *out, arena)
        if m >= 0:
            break
        size, room = min(2 * size, len(data) + 16), min(2 * room, len(data))
    # trimmed copies: the doubled buffers are freed
    kind, msgid, is_v2, system, comp, stamp, offset, length = (a[:m].copy() for a in out)
    del out
    ok = kind == OK
    used = int(np.max(offset[ok] + length[ok])) if np.any(ok) else 0
    return Frames(kind, msgid, is_v2, system, comp, stamp, offset, length, arena[:used].copy(),
                  int(leftover), int(end))


@cache
def _replay_kernel():
    """Compile the byte-level replay of mavmmaplog: its index pass, then recv_msg() to the end.

    The index pass matters: its recv_msg() calls fix the dialect and leave the parser's buffer
    and last-message state that the reading loop starts from. One function (no closures), so
    that numba can cache it on disk.
    """
    from numba import njit

    @njit(cache=True, nogil=True)
    def replay(data, known1, crc1, inst1, known2, crc2, inst2, out_kind, out_id, out_v2,
               out_sys, out_comp, out_stamp, out_off, out_len, arena):
        n = data.shape[0]
        cap = out_kind.shape[0]
        buf = np.empty(1024, dtype=np.uint8)  # the parser's buffer, [bs, be)
        bs = be = fp = ao = m = 0
        expected, first_byte, v2 = 8, True, False
        have_last = last_bad = False
        last_t = 0.0
        stamp = np.uint64(0)
        indexing = True  # mavmmaplog.init_arrays() runs first, seeking to each new type
        seen = np.zeros(known1.shape[0], dtype=np.bool_)
        indexed = np.zeros(known1.shape[0], dtype=np.bool_)
        ofs = pending = payload_end = size = 0
        tail_fp = tail_buf = 0
        while True:
            if indexing:  # find the next record of a type not seen yet
                found = False
                while ofs + 14 < n:
                    marker, size = data[ofs + 8], np.int64(data[ofs + 9]) + 8
                    if marker == 0xFE:
                        mtype, size = np.int64(data[ofs + 13]), size + 8
                        payload_end = ofs + 14 + data[ofs + 9]
                    elif marker == 0xFD:
                        if ofs + 18 > n:
                            break
                        mtype = (np.int64(data[ofs + 15]) | (np.int64(data[ofs + 16]) << 8)
                                 | (np.int64(data[ofs + 17]) << 16))
                        size += 12 + (13 if data[ofs + 10] & 1 else 0)
                        payload_end = ofs + 18 + data[ofs + 9]
                    else:
                        ofs += 1
                        continue
                    if mtype >= seen.shape[0] or (not seen[mtype] and not (
                            known2[mtype] if v2 else known1[mtype])):
                        ofs += size
                        continue
                    if not seen[mtype]:
                        seen[mtype] = True
                        pending, found = mtype, True
                        break
                    if indexed[mtype] and payload_end > n:
                        break
                    ofs += size
                if not found:
                    indexing = False
                    fp = ao = 0  # _rewind(): back to the start, parser state kept
                    continue
                fp = ofs
            # ---- one recv_msg(): pre_message() reads the record's receive time
            if n - fp >= 8:
                tus = np.uint64(0)
                for i in range(8):
                    tus = (tus << np.uint64(8)) | np.uint64(data[fp + i])
                fp += 8
                t = float(tus) * 1e-6
                if have_last and last_bad and abs(t - last_t) > 259200.0:
                    s = fp - 8  # scan_timestamp(): slide byte by byte to a plausible time
                    while True:
                        tus = np.uint64(0)
                        for i in range(8):
                            tus = (tus << np.uint64(8)) | np.uint64(data[s + i])
                        t = float(tus) * 1e-6
                        if abs(t - last_t) <= 259200.0 or fp >= n:
                            break
                        fp += 1
                        s += 1
                stamp = tus
            else:
                fp = n
            kind, msgid, sysid, compid, plo, plen = -1, -1, 0, 0, 0, 0
            while True:  # read what the parser asks for until a message or end of file
                need = expected - (be - bs)
                need = 1 if need <= 0 else need
                k = min(need, n - fp)
                if k > 0:
                    if first_byte and (data[fp] == 0xFE or data[fp] == 0xFD):
                        first_byte = False
                        if data[fp] == 0xFD and not v2:  # auto_mavlink_version(): new parser
                            v2 = True
                            bs = be = 0
                            expected = 8
                    if bs > 0:
                        buf[:be - bs] = buf[bs:be].copy()
                        be -= bs
                        bs = 0
                    buf[be:be + k] = data[fp:fp + k]
                    be += k
                    fp += k
                blen = be - bs
                if blen >= 1 and buf[bs] != 0xFE and buf[bs] != 0xFD:  # bad prefix
                    i = bs + 1
                    while i < be and buf[i] != 0xFE and buf[i] != 0xFD:
                        i += 1
                    kind, plen = 1, i - bs
                    bs = i
                    expected = 8
                    break
                header = 10 if blen >= 1 and buf[bs] == 0xFD else 6
                magic = incompat = 0
                if blen >= 3:
                    magic, incompat = buf[bs], buf[bs + 2]
                    expected = buf[bs + 1] + header + 2 + (
                        13 if magic == 0xFD and incompat & 1 else 0)
                if expected >= header + 2 and blen >= expected:
                    fs, flen = bs, expected
                    bs += flen
                    expected = header + 2
                    kind, plen = 1, flen
                    if magic == 0xFD and (incompat & 0xFE) != 0:
                        break
                    if buf[fs] != 0xFE:
                        hl, mlen = 10, buf[fs + 1]
                        sysid, compid = buf[fs + 5], buf[fs + 6]
                        msgid = (np.int64(buf[fs + 7]) | (np.int64(buf[fs + 8]) << 8)
                                 | (np.int64(buf[fs + 9]) << 16))
                        sig = 13 if buf[fs + 2] & 1 else 0
                    else:
                        hl, mlen, sig = 6, buf[fs + 1], 0
                        sysid, compid, msgid = buf[fs + 3], buf[fs + 4], np.int64(buf[fs + 5])
                    if mlen != flen - (hl + 2 + sig):
                        msgid = -1
                        break
                    if msgid >= known1.shape[0] or not (known2[msgid] if v2 else known1[msgid]):
                        kind, plen = 2, 0  # UNKNOWN_<id>: no checksum test
                        break
                    crc = 0xFFFF  # x25 over header and payload, then CRC_EXTRA
                    for i in range(fs + 1, fs + flen - sig - 1):
                        b = buf[i] if i < fs + flen - sig - 2 else (
                            crc2[msgid] if v2 else crc1[msgid])
                        tmp = (b ^ (crc & 0xFF)) & 0xFF
                        tmp = (tmp ^ (tmp << 4)) & 0xFF
                        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
                    got = (np.int64(buf[fs + flen - sig - 2])
                           | (np.int64(buf[fs + flen - sig - 1]) << 8))
                    if got == crc:
                        if ao + mlen > arena.shape[0]:
                            return -1, 0, 0  # payload arena full: the caller gives more room
                        kind, plo, plen = 0, ao, mlen
                        arena[ao:ao + mlen] = buf[fs + hl:fs + hl + mlen]
                        ao += mlen
                    else:
                        msgid = -2  # CRC_FAILED
                    break
                if k == 0:
                    break
            if kind >= 0:  # post_message()
                if kind != 1:
                    have_last = True
                    last_t = float(stamp) * 1e-6
                last_bad = kind == 1
            # ---- what the caller does with it
            if indexing:
                if kind < 0:  # pymavlink itself fails here (recv_msg() gave None)
                    indexing = False
                    fp = ao = 0
                    continue
                if kind == 0 and (inst2[msgid] if v2 else inst1[msgid]):
                    indexed[pending] = True
                if indexed[pending] and payload_end > n:
                    indexing = False
                    fp = ao = 0
                    continue
                ofs += size
                continue
            if kind < 0:
                break
            if m >= cap:
                return -1, 0, 0
            out_kind[m], out_id[m], out_v2[m] = kind, msgid, v2
            out_sys[m], out_comp[m], out_stamp[m] = sysid, compid, stamp
            out_off[m], out_len[m] = plo, plen
            m += 1
            tail_fp, tail_buf = fp, be - bs
        return m, n - tail_fp + tail_buf, fp

    return replay
