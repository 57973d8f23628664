"""Vectorised helpers of the ULog decoder: the data-message index of the data section, row
gathers from the file buffer, and chunked byte searches.

The walk over the data section is sequential by nature (each message's size says where the
next begins), but nearly every message there is a data message ('D') whose size is a topic's
record size plus 2. `data_runs` finds every such header at once with numpy (byte 'D' at +2,
a plausible size at +0, the whole message inside the range) and groups the candidates into
chains of back-to-back messages, so that the decoder's walk steps over a whole chain in one
Python iteration and handles only the rare other messages one by one. A candidate inside a
payload (a false positive) never breaks the result: a chain only ever follows a message's own
size from a true message start.
"""

from __future__ import annotations

import contextlib
import mmap
from typing import Final

import numpy as np

_CHUNK: Final = 1 << 20  # bytes scanned at a time (bounds the temporaries)
_D: Final = 68  # 'D'


class DataRuns:
    """Plausible data-message headers of one range of the buffer, as chains.

    Attributes:
        starts: Header offsets of the candidates, increasing (int64).
        sizes: Their message sizes (int32): a message ends at start + 3 + size.
        breaks: Candidate indices where a chain ends (the next message is not the next
            candidate), increasing; the last candidate always ends one.
        heads: Offset where a chain begins -> (first, last candidate index, offset after it).
    """

    def __init__(self, starts: np.ndarray, sizes: np.ndarray) -> None:
        self.starts = starts
        self.sizes = sizes
        apart = np.diff(starts)
        apart -= sizes[:-1]
        self.breaks = np.flatnonzero(np.append(apart != 3, True))[:len(starts)]
        del apart
        first = np.append(0, self.breaks[:-1] + 1)[:len(starts)]
        ends = starts[self.breaks] + 3 + sizes[self.breaks]
        self.heads: dict[int, tuple[int, int, int]] = dict(zip(
            starts[first].tolist(), zip(first.tolist(), self.breaks.tolist(), ends.tolist(),
                                        strict=True), strict=True))

    def chain_at(self, pos: int) -> tuple[int, int, int] | None:
        """(first, last candidate index, offset after the last) of the chain of back-to-back
        candidates from offset `pos`, or None when no candidate starts there."""
        head = self.heads.get(pos)
        if head is not None:
            return head
        j = int(self.starts.searchsorted(pos))  # a chain entered in its middle (rare)
        if j >= len(self.starts) or self.starts[j] != pos:
            return None
        last = int(self.breaks[self.breaks.searchsorted(j)])
        return j, last, int(self.starts[last]) + 3 + int(self.sizes[last])

    def selected(self, chains: list[tuple[int, int, int]]) -> np.ndarray:
        """Header offsets of the candidates in `chains` (as `chain_at` returns them: disjoint,
        increasing index ranges)."""
        if not chains:
            return np.zeros(0, dtype=np.int64)
        if len(chains) == 1:
            first, last, _ = chains[0]
            return self.starts[first:last + 1]
        bounds = np.array(chains, dtype=np.int64)
        delta = np.zeros(len(self.starts) + 1, dtype=np.int8)
        delta[bounds[:, 0]] += 1
        delta[bounds[:, 1] + 1] -= 1
        return self.starts[np.cumsum(delta[:-1], dtype=np.int8) > 0]


def data_runs(arr: np.ndarray, start: int, stop: int, sizes_ok: np.ndarray,
              obj: object = None) -> DataRuns:
    """Index the plausible data messages with a header in [start, stop) that end by `stop`.

    Args:
        arr: The file as uint8.
        start, stop: Range [bytes]; a message must lie wholly inside it.
        sizes_ok: bool[65536]: message sizes a data message may have (record sizes + 2).
        obj: The buffer's owner; a mapped file's scanned pages are released.
    """
    parts_s, parts_n = [], []
    last = stop - 5  # a data message has at least its 5 header bytes
    for lo in range(start, last + 1, _CHUNK):
        hi = min(lo + _CHUNK, last + 1)
        hits = np.flatnonzero(arr[lo + 2:hi + 2] == _D)
        if len(hits):
            hits += lo
            size = arr[hits].astype(np.int32) | arr[hits + 1].astype(np.int32) << 8
            keep = sizes_ok[size] & (hits + 3 + size <= stop)
            parts_s.append(hits[keep])
            parts_n.append(size[keep])
        release(obj, lo, _CHUNK)
    if not parts_s:
        return DataRuns(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int32))
    starts, sizes = np.concatenate(parts_s), np.concatenate(parts_n)
    del parts_s[:], parts_n[:]
    return DataRuns(starts, sizes)


def gather(buf: memoryview, starts: np.ndarray, width: int) -> np.ndarray:
    """The `width` bytes at each offset in `starts`, as a (n,) array of `width`-byte voids (a
    copy; `.view(dtype)` reads it as records of that size).

    The buffer is viewed as overlapping `width`-byte items one byte apart, whose fancy
    indexing copies each item whole: 2-3x faster than rows of a strided uint8 view, and no
    index array `width` times the data's size.
    """
    n = len(buf)
    if width == 0 or n < width:
        return np.zeros((len(starts), width), dtype=np.uint8)
    items = np.ndarray((n - width + 1,), dtype=np.dtype((np.void, width)), buffer=buf,
                       strides=(1,))
    return items[starts]


def find(obj: object, buf: memoryview, needle: bytes | None, pos: int) -> tuple[int, int]:
    """Return (offset of the first `needle` at or after `pos` or -1, first nonzero byte there).

    One pass, chunk by chunk: zero chunks (padding) are skipped by numpy and, for a mapped
    file, released from memory after the scan. Without a needle it stops at the first nonzero
    byte. The first nonzero offset is the length where there is none.
    """
    arr = np.frombuffer(buf, dtype=np.uint8)
    first_nonzero = -1
    start = pos
    while start < len(arr):
        part = arr[start:start + _CHUNK + (len(needle) - 1 if needle else 0)]
        if part.any():
            if first_nonzero < 0:
                first_nonzero = start + int(np.argmax(part != 0))
                if needle is None:
                    return -1, first_nonzero
            found = part.tobytes().find(needle)
            if found >= 0:
                return start + found, first_nonzero
        release(obj, start, _CHUNK)
        start += _CHUNK
    return -1, len(arr) if first_nonzero < 0 else first_nonzero


def release(obj: object, start: int, length: int) -> None:
    """Drop the scanned pages of a mapped file from this process (they stay in the page cache)."""
    if isinstance(obj, mmap.mmap) and hasattr(mmap, 'MADV_DONTNEED'):
        page = mmap.PAGESIZE
        lo = -(-start // page) * page
        hi = (start + length) // page * page
        if hi > lo:
            with contextlib.suppress(OSError, ValueError):
                obj.madvise(mmap.MADV_DONTNEED, lo, min(hi, len(obj)) - lo)
