"""The DataFlash message walk: where each `A3 95 <type>` message starts, as pymavlink finds them.

One numba pass replays pymavlink's DFReader_binary header walk (skip a byte where no known
header starts, drop an FMT whose format is unknown, stop at a message cut short) and records each
message's byte position and type; shared by the ArduPilot .bin and PX4 sdlog2 .px4log readers.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Final

import numpy as np

from logtool.errors import CorruptLogError, ImportIssue
from logtool.io.ardupilot import FMT_TYPE, FORMAT_DTYPES


def _char_sizes() -> np.ndarray:
    sizes = np.zeros(256, dtype=np.int64)
    for code, (base, count) in FORMAT_DTYPES.items():
        sizes[ord(code)] = np.dtype(base).itemsize * max(count, 1)
    return sizes


def scan(buf: np.ndarray, path: Path) -> tuple[np.ndarray, np.ndarray, list[ImportIssue]]:
    """Find message starts and types; report skipped bytes and a cut-off tail as issues.

    The index (9 bytes per message) grows with the messages found, so a file padded with
    zeros or garbage costs no index memory.

    Raises:
        CorruptLogError: no message starts where a DataFlash log must (garbage from byte 0).
    """
    pos, types, m, end, status, skipped, regions, first_skip = _walk(buf)
    if m == 0 or not np.any(types[:m] == FMT_TYPE):
        raise CorruptLogError(path, 'no DataFlash message (A3 95 header with a known FMT type) '
                              'found', offset=0)
    issues = []  # t: index of the message before the damage, made a time by assemble()
    if skipped:
        before = int(np.searchsorted(pos, first_skip)) - 1
        issues.append(ImportIssue('corrupt', f'{skipped} bytes in {regions} region(s) did not '
                                  f'form DataFlash messages and were skipped (first at byte '
                                  f'{first_skip})', t=float(max(before, 0))))
    if status or end < len(buf):
        issues.append(ImportIssue('truncated', f'the log ends inside a message at byte {end}; '
                                  f'{len(buf) - end} bytes left undecoded', t=float(m - 1)))
    return pos, types, issues


_INDEX_START: Final = 1 << 16  # messages; the index then grows by half each time it fills


def _walk(buf: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, int, int, int, int, int]:
    """Run the header walk, growing the index (numpy buffers) while messages keep coming.

    Returns (positions, types, count, end, status, skipped bytes, skipped regions, first skip).
    """
    length = np.zeros(256, dtype=np.int64)
    good = np.zeros(256, dtype=np.bool_)
    length[FMT_TYPE], good[FMT_TYPE] = 89, True
    state = np.array([0, 0, 0, 0, -1, 0, 0, 0], dtype=np.int64)  # see the kernel
    pos = np.empty(min(_INDEX_START, len(buf) // 3 + 1), dtype=np.int64)
    types = np.empty(len(pos), dtype=np.uint8)
    kernel, sizes = _scan_kernel(), _char_sizes()
    while True:
        kernel(buf, sizes, length, good, pos, types, state)
        if not state[7]:
            break
        grown = len(pos) + len(pos) // 2 + 16
        pos = np.concatenate([pos, np.empty(grown - len(pos), dtype=np.int64)])
        types = np.concatenate([types, np.empty(grown - len(types), dtype=np.uint8)])
    m = int(state[1])
    return (pos[:m].copy(), types[:m].copy(), m, int(state[0]), int(state[6]), int(state[2]),
            int(state[3]), int(state[4]))


@cache
def _scan_kernel():
    """Compile (once, cached on disk) the sequential header walk of pymavlink's DFReader.

    Resumable: `state` holds [byte position, messages found, bytes skipped, regions skipped,
    first skipped byte, inside a skipped region, status (1/2: cut inside a message), index
    full]; `length`/`good` are the FMT table. When the index is full the walk stops before the
    message it cannot record, and continues from there once called with a larger index.
    """
    from numba import njit

    @njit(cache=True, nogil=True)
    def walk(buf: np.ndarray, sizes: np.ndarray, length: np.ndarray, good: np.ndarray,
             out_pos: np.ndarray, out_type: np.ndarray, state: np.ndarray) -> None:
        n = buf.shape[0]
        cap = out_pos.shape[0]
        pos, m, skipped, regions, first_skip = state[0], state[1], state[2], state[3], state[4]
        in_gap = state[5] != 0
        status = full = 0
        while n - pos >= 3:
            t = buf[pos + 2]
            if buf[pos] == 0xA3 and buf[pos + 1] == 0x95 and length[t] > 0:
                if m == cap:
                    full = 1
                    break
                size = length[t]
                if n - pos < size:
                    status = 1  # cut inside the last message
                    break
                if not good[t]:  # FMT length disagrees with its format: body unreadable
                    if n - pos - 3 < 528:
                        status = 2
                        break
                    pos += 3
                    skipped += 3
                    continue
                if t == 0x80:
                    body_size = 0
                    valid = True
                    for k in range(16):
                        c = buf[pos + 9 + k]
                        if c == 0:
                            break
                        if sizes[c] == 0:
                            valid = False
                            break
                        body_size += sizes[c]
                    if not valid:  # pymavlink drops this FMT and resyncs after its header
                        pos += 3
                        skipped += 3
                        continue
                    ftype, flen = buf[pos + 3], buf[pos + 4]
                    if ftype != 0x80:
                        length[ftype] = flen if flen >= 3 else 0
                        good[ftype] = body_size == flen - 3
                out_pos[m] = pos
                out_type[m] = t
                m += 1
                pos += size
                in_gap = False
            else:
                if not in_gap:
                    regions += 1
                    in_gap = True
                    if first_skip < 0:
                        first_skip = pos
                start = pos
                pos += 1
                while pos < n - 2 and buf[pos] != 0xA3:  # fast over zero padding and garbage
                    pos += 1
                skipped += pos - start
        state[0], state[1], state[2], state[3], state[4] = pos, m, skipped, regions, first_skip
        state[5], state[6], state[7] = 1 if in_gap else 0, status, full

    return walk
