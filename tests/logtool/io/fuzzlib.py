"""Seeded mutations of log files for the fuzz tests and bench/fuzz_corpus.py, and a runner that
opens each mutated log in a forked child under a time and memory limit.

Mutations: generic ones for every format (truncation, byte flips, zeroed, duplicated, shuffled
and inserted blocks) and format-specific huge-field ones that walk the file's own framing
(ULog message sizes and stamps, DataFlash FMT records, tlog stamps, ROS1 record lengths, MCAP
record lengths, sqlite page headers, CSV cells, ROS2 metadata counts).
"""

from __future__ import annotations

import os
import random
import re
import resource
import select
import signal
import struct
import time
import traceback
from collections.abc import Callable, Iterator

ULOG_MAGIC = b'ULog\x01\x12\x35'
_ULOG_SIZES = {'int8_t': 1, 'uint8_t': 1, 'char': 1, 'bool': 1, 'int16_t': 2, 'uint16_t': 2,
               'int32_t': 4, 'uint32_t': 4, 'float': 4, 'int64_t': 8, 'uint64_t': 8,
               'double': 8}


# -- ULog ---------------------------------------------------------------------------------

def ulog_messages(data: bytes) -> Iterator[tuple[int, int, int]]:
    """(offset, body size, type char) of every whole ULog message after the 16-byte header."""
    pos = 16
    while pos + 3 <= len(data):
        size, kind = struct.unpack_from('<HB', data, pos)
        if pos + 3 + size > len(data):
            return
        yield pos, size, kind
        pos += 3 + size


def _ulog_stamp_offsets(data: bytes) -> dict[int, int]:
    """msg_id -> byte offset of 'timestamp' in its data messages (after the 2-byte msg id)."""
    formats: dict[str, list[tuple[str, str]]] = {}
    names: dict[int, str] = {}
    for pos, size, kind in ulog_messages(data):
        body = data[pos + 3:pos + 3 + size]
        if kind == ord('F'):
            text = body.decode('utf-8', 'replace')
            name, _, fields = text.partition(':')
            formats[name] = [tuple(f.split(' ', 1)) for f in fields.split(';') if ' ' in f]
        elif kind == ord('A') and size > 3:
            names[struct.unpack_from('<H', body, 1)[0]] = body[3:].decode('utf-8', 'replace')

    def sizeof(ftype: str, depth: int = 0) -> int:
        m = re.fullmatch(r'(\w+)(?:\[(\d+)\])?', ftype)
        if m is None or depth > 8:
            return 0
        base, count = m.group(1), int(m.group(2) or 1)
        if base in _ULOG_SIZES:
            return _ULOG_SIZES[base] * count
        return count * sum(sizeof(t, depth + 1) for t, _ in formats.get(base, []))

    out = {}
    for msg_id, name in names.items():
        offset = 0
        for ftype, fname in formats.get(name, []):
            if fname == 'timestamp':
                out[msg_id] = offset
                break
            offset += sizeof(ftype)
    return out


def ulog_shift_last_stamps(data: bytes, shift_us: int = 2**50) -> bytes:
    """Add `shift_us` to the timestamp of the last data message of every topic (msg id)."""
    offsets = _ulog_stamp_offsets(data)
    last: dict[int, int] = {}
    for pos, size, kind in ulog_messages(data):
        if kind == ord('D') and size >= 2:
            last[struct.unpack_from('<H', data, pos + 3)[0]] = pos
    out = bytearray(data)
    for msg_id, pos in last.items():
        if msg_id in offsets:
            at = pos + 5 + offsets[msg_id]
            (stamp,) = struct.unpack_from('<Q', out, at)
            struct.pack_into('<Q', out, at, (stamp + shift_us) % 2**64)
    return bytes(out)


def _ulog_huge(data: bytes, rng: random.Random) -> bytes:
    out = bytearray(data)
    msgs = list(ulog_messages(data))
    choice = rng.randrange(4)
    if choice == 0 or not msgs:  # header timestamp >= 2**63
        struct.pack_into('<Q', out, 8, 2**63 + rng.randrange(2**62))
    elif choice == 1:  # one message size 0 or 0xffff
        pos = rng.choice(msgs)[0]
        struct.pack_into('<H', out, pos, rng.choice([0, 0xFFFF]))
    else:  # one data message's timestamp huge or shifted by 2**k us
        offsets = _ulog_stamp_offsets(data)
        data_msgs = [(p, s) for p, s, k in msgs if k == ord('D') and s >= 10]
        if not data_msgs:
            return bytes(out)
        pos, _ = rng.choice(data_msgs)
        msg_id = struct.unpack_from('<H', data, pos + 3)[0]
        at = pos + 5 + offsets.get(msg_id, 0)
        if at + 8 <= len(out):
            (stamp,) = struct.unpack_from('<Q', out, at)
            struct.pack_into('<Q', out, at, (stamp + 2 ** rng.randrange(20, 64)) % 2**64)
    return bytes(out)


# -- other formats ---------------------------------------------------------------------------

def _dataflash_huge(data: bytes, rng: random.Random) -> bytes:
    out = bytearray(data)
    fmts = [m.start() for m in re.finditer(b'\xa3\x95\x80', data[:1_000_000])]
    if not fmts:
        return bytes(out)
    pos = rng.choice(fmts)
    choice = rng.randrange(3)
    if choice == 0:
        out[pos + 4] = rng.choice([0, 1, 3, 255])  # record length
    elif choice == 1:
        out[pos + 9:pos + 25] = bytes(rng.choice(b'QqZ') for _ in range(16))  # format chars
    else:
        out[pos + 25:pos + 89] = b'TimeUS,TimeUS,TimeUS'.ljust(64, b'\0')  # repeated columns
    return bytes(out)


def _tlog_huge(data: bytes, rng: random.Random) -> bytes:
    out = bytearray(data)
    starts = [m.start() - 8 for m in re.finditer(b'[\xfd\xfe]', data[8:200_000])]
    starts = [s + 8 for s in starts if s >= 0]
    if starts:
        pos = rng.choice(starts)
        struct.pack_into('>Q', out, pos - 8, rng.choice([2**64 - 1, 2**63, 0]))
    return bytes(out)


def _rosbag1_records(data: bytes) -> list[int]:
    pos, out = 13, []
    while pos + 8 <= len(data) and len(out) < 10_000:
        hlen = int.from_bytes(data[pos:pos + 4], 'little')
        if pos + 8 + hlen > len(data):
            break
        dlen = int.from_bytes(data[pos + 4 + hlen:pos + 8 + hlen], 'little')
        out.append(pos)
        pos += 8 + hlen + dlen
    return out


def _rosbag1_huge(data: bytes, rng: random.Random) -> bytes:
    out = bytearray(data)
    recs = _rosbag1_records(data)
    if not recs:
        return bytes(out)
    pos = rng.choice(recs)
    hlen = int.from_bytes(data[pos:pos + 4], 'little')
    if rng.random() < 0.5:
        struct.pack_into('<I', out, pos, rng.choice([0xFFFFFFFF, 0x7FFFFFFF, hlen + 1000]))
    else:
        struct.pack_into('<I', out, pos + 4 + hlen, rng.choice([0xFFFFFFFF, 0x7FFFFFFF]))
    return bytes(out)


def _mcap_huge(data: bytes, rng: random.Random) -> bytes:
    out = bytearray(data)
    pos, recs = 8, []
    while pos + 9 <= len(data) and len(recs) < 10_000:
        recs.append(pos)
        pos += 9 + int.from_bytes(data[pos + 1:pos + 9], 'little')
    choice = rng.randrange(3)
    if choice == 0 and recs:  # a record length
        struct.pack_into('<Q', out, rng.choice(recs) + 1, rng.choice([2**63, 2**64 - 1, 2**40]))
    elif choice == 1 and len(out) > 8 + 29:  # footer summary start / summary crc
        struct.pack_into('<Q', out, len(out) - 8 - 20, rng.choice([2**63, 2**64 - 1, 1]))
    else:  # only the magic
        return bytes(out[:rng.choice([8, 9, 17])])
    return bytes(out)


def _sqlite_huge(data: bytes, rng: random.Random) -> bytes:
    out = bytearray(data)
    if len(out) < 100:
        return bytes(out)
    page = int.from_bytes(data[16:18], 'big') or 65536
    choice = rng.randrange(3)
    if choice == 0:
        out[16:18] = rng.choice([b'\x00\x03', b'\xff\xff', b'\x00\x00'])  # page size
    else:  # a page's header: garbage cell counts and pointers
        n = max(len(out) // page, 1)
        at = rng.randrange(1, n) * page if n > 1 else 100
        out[at:at + 12] = bytes(rng.randrange(256) for _ in range(12))
    return bytes(out)


def _csv_huge(data: bytes, rng: random.Random) -> bytes:
    lines = data.split(b'\n')
    if len(lines) < 3:
        return data
    i = rng.randrange(1, len(lines) - 1)
    cells = lines[i].split(b',')
    cells[0 if rng.random() < 0.7 else rng.randrange(len(cells))] = rng.choice(
        [b'abc', b'1e308', b'-1e308', b'nan', b'inf', b'9' * 400, b'"', b''])
    lines[i] = b','.join(cells)
    return b'\n'.join(lines)


def _yaml_huge(data: bytes, rng: random.Random) -> bytes:
    text = data.decode('utf-8', 'replace')
    counts = [m.start(1) for m in re.finditer(r'message_count: (\d+)', text)]
    if not counts:
        return data
    at = rng.choice(counts)
    end = at + len(re.match(r'\d+', text[at:]).group(0))
    value = rng.choice(['99999999999999999999', '-1', 'abc', '1e9', '[]'])
    return (text[:at] + value + text[end:]).encode()


HUGE: dict[str, Callable[[bytes, random.Random], bytes]] = {
    'ulog': _ulog_huge, 'dataflash': _dataflash_huge, 'tlog': _tlog_huge,
    'rosbag1': _rosbag1_huge, 'mcap': _mcap_huge, 'sqlite': _sqlite_huge, 'csv': _csv_huge,
    'px4log': _dataflash_huge, 'yaml': _yaml_huge,
}


# -- generic mutations -------------------------------------------------------------------

def _block(rng: random.Random, n: int) -> tuple[int, int]:
    size = min(n, int(2 ** rng.uniform(0, 12)))
    return rng.randrange(max(n - size, 1)), size


OPS = ('truncate', 'flip', 'zero', 'duplicate', 'shuffle', 'insert', 'huge')


def mutate(data: bytes, kind: str, rng: random.Random, op: str | None = None
           ) -> tuple[str, bytes]:
    """One seeded mutation of `data` (a file of format family `kind`): (name, mutated bytes).

    `op` forces one of OPS; by default the generator picks one.
    """
    n = len(data)
    op = op or rng.choice(OPS)
    out = bytearray(data)
    if op == 'truncate':
        return op, bytes(out[:int(n * rng.random())])
    if op == 'flip':
        for _ in range(rng.randint(1, 32)):
            out[rng.randrange(n)] ^= 1 << rng.randrange(8)
    elif op == 'zero':
        at, size = _block(rng, n)
        out[at:at + size] = bytes(size)
    elif op == 'duplicate':
        at, size = _block(rng, n)
        dest = rng.randrange(n)
        out[dest:dest] = data[at:at + size]
    elif op == 'shuffle':
        at, size = _block(rng, n)
        size = max(size, 64)
        parts = [bytes(out[at + i:at + i + size // 4]) for i in range(0, size, size // 4)]
        rng.shuffle(parts)
        out[at:at + size] = b''.join(parts)[:size]
    elif op == 'insert':
        at, size = _block(rng, n)
        out[at:at] = bytes(rng.randrange(256) for _ in range(size))
    else:
        return op, HUGE[kind](data, rng)
    return op, bytes(out)


# -- limited child runs ----------------------------------------------------------------------

def run_limited(fn: Callable[[], str], *, timeout_s: float, mem_bytes: int) -> tuple[str, str]:
    """Run `fn` in a forked child with RLIMIT_AS = mem_bytes and a wall-clock timeout.

    Returns:
        (outcome, text): ('ok', fn's result), ('traceback', last frame + exception),
        ('timeout', ''), ('memory', detail) for MemoryError or a kill under the cap,
        ('crash', signal or exit status).
    """
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:  # child
        os.close(read_fd)
        code = 0
        try:
            resource.setrlimit(resource.RLIMIT_AS, (mem_bytes, mem_bytes))
            try:
                text = 'ok\n' + fn()
            except MemoryError as err:
                text = f'memory\n{_where(err)}'
            except BaseException as err:
                text = f'traceback\n{_where(err)}'
            with os.fdopen(write_fd, 'wb') as fh:
                fh.write(text.encode('utf-8', 'replace'))
        except BaseException:
            code = 3
        finally:
            os._exit(code)
    os.close(write_fd)
    chunks, deadline = [], time.monotonic() + timeout_s
    with os.fdopen(read_fd, 'rb') as fh:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return 'timeout', f'over {timeout_s:g} s'
            ready, _, _ = select.select([fh], [], [], left)
            if ready:
                chunk = os.read(fh.fileno(), 1 << 16)
                if not chunk:
                    break
                chunks.append(chunk)
    _, status = os.waitpid(pid, 0)
    text = b''.join(chunks).decode('utf-8', 'replace')
    if not text:
        sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
        kind = 'memory' if sig in (signal.SIGKILL, signal.SIGSEGV, signal.SIGABRT) else 'crash'
        return kind, f'signal {sig}' if sig else f'status {status}'
    outcome, _, rest = text.partition('\n')
    return outcome, rest


def _where(err: BaseException) -> str:
    frames = traceback.extract_tb(err.__traceback__)
    last = frames[-1] if frames else None
    at = f'{last.filename}:{last.lineno} in {last.name}' if last else '?'
    return f'{at}: {type(err).__name__}: {str(err)[:300]}'
