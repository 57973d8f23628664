"""The DataFlash message walk: where each `A3 95 <type>` message starts, as pymavlink finds them.

pymavlink's DFReader_binary walks the file header by header: at a known header (`A3 95`, a type
some FMT record before it defined) it takes the message and jumps its length; anywhere else it
skips a byte and resyncs at the next 0xA3; an FMT whose format it cannot read is dropped (3
bytes skipped), and a message cut short ends the walk. This module gives the same messages
without a per-byte loop: every `A3 95` pair is a candidate, each candidate's successor is the
first candidate at or after its end (which also covers a resync over garbage), the walk from
the file start is followed by pointer doubling, and the byte accounting (skipped bytes,
regions) is read off the walk's steps. The FMT table a candidate sees is the FMT records before
it; they are taken from every readable FMT candidate first, and an FMT candidate the walk
passes over (inside another message) is dropped and the walk redone from before it, which
is rare. Shared by the ArduPilot .bin and PX4 sdlog2 .px4log readers.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Final

import numpy as np

from logtool.errors import CorruptLogError, ImportIssue
from logtool.io.ardupilot import FMT_TYPE, FORMAT_DTYPES

FMT_LENGTH: Final = 89  # bytes of an FMT message, header included
_MSG, _SKIP, _CUT, _CUT_UNREADABLE = 0, 1, 2, 3  # what the walk does at a known header
_UNREADABLE_TAIL: Final = 528  # pymavlink needs this many bytes to step over a bad length
_CHUNK: Final = 1 << 20  # bytes searched for header pairs at a time
_PRUNE_ROUNDS: Final = 16  # rounds of dropping unreached headers before pointer doubling
_WINDOW: Final = 1 << 18  # header pairs walked at a time
_RETRY_WINDOW: Final = 1 << 12  # ... after an FMT candidate the walk passed over


@cache
def _char_sizes() -> np.ndarray:
    sizes = np.zeros(256, dtype=np.int64)
    for code, (base, count) in FORMAT_DTYPES.items():
        sizes[ord(code)] = np.dtype(base).itemsize * max(count, 1)
    return sizes


def scan(buf: np.ndarray, path: Path) -> tuple[np.ndarray, np.ndarray, list[ImportIssue]]:
    """Find message starts and types; report skipped bytes and a cut-off tail as issues.

    Raises:
        CorruptLogError: no message starts where a DataFlash log must (garbage from byte 0).
    """
    pos, types, m, end, status, skipped, regions, first_skip = walk(buf)
    if m == 0 or not np.any(types == FMT_TYPE):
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


def walk(buf: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, int, int, int, int, int]:
    """Run the header walk.

    Returns (message positions int64, types uint8, count, end byte, status (1: cut inside a
    message, 2: cut where a bad length cannot be stepped over), skipped bytes, skipped regions,
    first skipped byte or -1).
    """
    n = len(buf)
    heads = _header_pairs(buf)
    kinds = buf[heads + 2] if len(heads) else np.empty(0, dtype=np.uint8)
    fmts = _FmtCandidates(buf, heads[kinds == FMT_TYPE], n)
    alive = fmts.valid.copy()
    moved = fmts.ftype != FMT_TYPE  # the FMT records that change the table
    nodes: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    start, settled, window = 0, -1, _WINDOW  # settled: the last header known to be exact
    while True:
        first = int(np.searchsorted(heads, start))
        stop = min(first + window, len(heads))
        at, what, step = _follow(heads[first:stop], kinds[first:stop], fmts, alive, n)
        last = int(at[-1]) if len(at) else -1
        check = alive & moved & (fmts.pos > settled) & (fmts.pos < max(last, start))
        passed = _not_in(fmts.pos[check], at[what == _MSG])
        if len(passed):  # exact before the first FMT it passes over: redo from there without
            keep = at < passed[0]  # it (and the others inside the same message)
            if keep.any():
                settled = int(at[keep][-1])
                start = settled + int(step[keep][-1])
            inside = np.flatnonzero(alive & moved & (fmts.pos > settled) & (fmts.pos < start))
            alive[inside if len(inside) else np.searchsorted(fmts.pos, passed[0])] = False
            nodes.append((at[keep], what[keep], step[keep]))
            window = _RETRY_WINDOW
            continue
        nodes.append((at, what, step))
        if stop == len(heads) or (len(at) and what[-1] >= _CUT):
            break
        if len(at):  # on from the end of the window's last message
            settled, start = last, last + int(step[-1])
        else:
            start = int(heads[stop])
        window = min(2 * window, _WINDOW)
    at, what, step = (np.concatenate(p) for p in zip(*nodes, strict=True))
    return _account(buf, at, what, step, n)


def _not_in(values: np.ndarray, sorted_: np.ndarray) -> np.ndarray:
    """The `values` not in the ascending array `sorted_`."""
    if not len(sorted_) or not len(values):
        return values
    i = np.minimum(np.searchsorted(sorted_, values), len(sorted_) - 1)
    return values[sorted_[i] != values]


def _index_dtype(n: int) -> type[np.integer]:
    """int32 positions where the file allows (half the index memory), else int64."""
    return np.int32 if n < 2**31 - 1024 else np.int64


def _header_pairs(buf: np.ndarray) -> np.ndarray:
    """Positions p <= n - 3 of every `A3 95` byte pair, ascending."""
    n = len(buf)
    dtype = _index_dtype(n)
    found = [np.empty(0, dtype=dtype)]
    for a in range(0, max(n - 2, 0), _CHUNK):
        b = min(a + _CHUNK, n - 2)
        seg = buf[a:b + 1]
        hit = np.flatnonzero(seg[:-1] == 0xA3)
        hit = hit[seg[hit + 1] == 0x95]
        found.append((hit + a).astype(dtype))
    return np.concatenate(found)


class _FmtCandidates:
    """Every `A3 95 80` candidate that fits in the file, with what it would define.

    Attributes: pos (ascending), valid (pymavlink can read its format characters), ftype,
    length (of the defined type's messages [bytes]; 0: undefined, flen < 3), good (the
    format's body size equals the length less the header).
    """

    def __init__(self, buf: np.ndarray, pos: np.ndarray, n: int) -> None:
        self.pos = pos[pos <= n - FMT_LENGTH]
        k = len(self.pos)
        if k:
            chars = np.lib.stride_tricks.sliding_window_view(buf, 16)[self.pos + 9]
            sizes = _char_sizes()[chars]
            before = np.cumsum(chars == 0, axis=1) == 0  # the characters before the first NUL
            self.valid = ~np.any(before & (sizes == 0), axis=1)
            body = np.sum(np.where(before, sizes, 0), axis=1)
            self.ftype = buf[self.pos + 3].astype(np.int64)
            flen = buf[self.pos + 4].astype(np.int64)
        else:
            self.valid = np.zeros(0, dtype=np.bool_)
            body = self.ftype = flen = np.zeros(0, dtype=np.int64)
        self.length = np.where(flen >= 3, flen, 0)
        self.good = body == flen - 3


def _follow(heads: np.ndarray, kinds: np.ndarray, fmts: _FmtCandidates, alive: np.ndarray,
            n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The walk over `heads` (a run of the header pairs, the walk entering at the first known
    one) with the FMT table of the `alive` candidates: (position, what (_MSG, _SKIP, _CUT,
    _CUT_UNREADABLE), step [bytes]) of each known header it meets, until it leaves the run."""
    length, good = _table(heads, kinds, fmts, alive)
    known = length > 0
    at, length, good, kinds = heads[known], length[known], good[known], kinds[known]
    del known
    what = np.zeros(len(at), dtype=np.int8)  # _MSG
    cut = n - at < length
    bad = ~cut & ~good
    what[bad] = np.where(at[bad] > n - 3 - _UNREADABLE_TAIL, _CUT_UNREADABLE, _SKIP)
    fmt = np.flatnonzero(~cut & good & (kinds == FMT_TYPE))
    if len(fmt):  # an FMT whose format pymavlink cannot read is dropped
        readable = fmts.valid[np.searchsorted(fmts.pos, at[fmt])]
        what[fmt[~readable]] = _SKIP
    what[cut] = _CUT
    del cut, bad, fmt, good, kinds
    step = np.where(what == _MSG, length, np.where(what == _SKIP, 3, 0)).astype(np.int16)
    del length
    count = len(at)
    succ = np.arange(1, count + 1, dtype=at.dtype)  # mostly the next header: it ends there
    target = at + step
    far = np.flatnonzero(at[1:] != target[:-1])  # else the first known header after its end
    succ[far] = np.searchsorted(at, target[far])
    if count:
        succ[-1] = count
    succ[what >= _CUT] = count
    del target, far
    chain = _chain(succ, count)
    del succ
    return at[chain], what[chain], step[chain]


def _table(heads: np.ndarray, kinds: np.ndarray, fmts: _FmtCandidates, alive: np.ndarray,
           ) -> tuple[np.ndarray, np.ndarray]:
    """(length, good) of each header's type from the last alive FMT before it (FMT: 89)."""
    use = np.flatnonzero(alive & (fmts.ftype != FMT_TYPE))
    ftype = fmts.ftype[use]
    counts = np.bincount(ftype, minlength=256)
    once = counts == 1  # most types: one definition, looked up from 256-entry tables
    since = np.full(256, np.iinfo(heads.dtype).max, dtype=heads.dtype)
    size = np.zeros(256, dtype=np.int16)
    ok = np.zeros(256, dtype=np.bool_)
    single = use[once[ftype]]
    since[fmts.ftype[single]] = fmts.pos[single]
    size[fmts.ftype[single]] = fmts.length[single]
    ok[fmts.ftype[single]] = fmts.good[single]
    since[FMT_TYPE], size[FMT_TYPE], ok[FMT_TYPE] = -1, FMT_LENGTH, True
    after = heads > since[kinds]
    length = np.where(after, size[kinds], 0).astype(np.int16)
    good = after & ok[kinds]
    again = counts > 1
    if again.any() and len(heads):  # redefined types: the last definition before, by (type, pos)
        defs = use[again[ftype]]
        span = max(int(heads[-1]), int(fmts.pos[-1])) + 1  # keys of one type stay apart
        key = fmts.ftype[defs] * span + fmts.pos[defs]
        order = np.argsort(key, kind='stable')
        key, defs = key[order], defs[order]
        sel = np.flatnonzero(again[kinds])
        i = np.searchsorted(key, kinds[sel].astype(np.int64) * span + heads[sel]) - 1
        hit = i >= 0
        hit[hit] = fmts.ftype[defs[i[hit]]] == kinds[sel][hit]
        length[sel] = np.where(hit, fmts.length[defs[i]], 0)
        good[sel] = hit & fmts.good[defs[i]]
    return length, good


def _chain(succ: np.ndarray, count: int) -> np.ndarray:
    """Indices of the walk from node 0 along `succ` (count = the end; succ[i] > i).

    Nodes no kept node leads to are dropped until none is left (what remains is reached from
    node 0); the few headers off the walk (A3 95 inside a message) rejoin it within a step or
    two. Where they do not, pointer doubling: after k rounds `nodes` holds the first 2**k steps
    and `jump` is succ applied 2**k times.
    """
    if not count:
        return np.empty(0, dtype=succ.dtype)
    kept = np.ones(count, dtype=np.bool_)
    for _ in range(_PRUNE_ROUNDS):
        fed = np.bincount(succ[kept], minlength=count + 1)[:count] > 0
        fed[0] = True
        drop = kept & ~fed
        if not drop.any():
            return np.flatnonzero(kept).astype(succ.dtype)
        kept &= fed
    del kept
    jump = np.append(succ, succ.dtype.type(count))
    nodes = np.zeros(1, dtype=succ.dtype)
    while True:
        nxt = jump[nodes]
        done = nxt[-1] == count
        nodes = np.concatenate([nodes, nxt[nxt < count]])
        if done:
            return nodes
        jump = jump[jump]


def _account(buf: np.ndarray, at: np.ndarray, what: np.ndarray, step: np.ndarray, n: int,
             ) -> tuple[np.ndarray, np.ndarray, int, int, int, int, int, int]:
    """The walk's result from the headers it met: messages, end, status and skipped bytes."""
    msg = what == _MSG
    pos = at[msg].astype(np.int64)
    types = buf[pos + 2] if len(pos) else np.empty(0, dtype=np.uint8)
    if not len(at):
        end = n - 2 if n >= 3 else 0
        return pos, types, 0, end, 0, end, int(end > 0), 0 if end else -1
    ends = at + step
    status = 0
    if what[-1] >= _CUT:
        status, end, tail = int(what[-1]) - 1, int(at[-1]), 0
    else:
        last = int(ends[-1])
        end = n - 2 if last <= n - 3 else last
        tail = end - last
    # gap k lies before header k (gap 0 from byte 0); the last one after the last header
    gaps = np.concatenate([[at[0]], at[1:] - ends[:-1], [tail]])
    hit = np.flatnonzero(gaps > 0)
    if len(hit):
        seen = np.concatenate([[0], np.cumsum(msg, dtype=np.int32)])[hit]  # taken before gap k
        regions = 1 + int(np.count_nonzero(seen[1:] > seen[:-1]))
        first_skip = 0 if hit[0] == 0 else int(ends[hit[0] - 1])
    else:
        regions, first_skip = 0, -1
    skipped = int(gaps.sum(dtype=np.int64)) + 3 * int(np.count_nonzero(what == _SKIP))
    return pos, types, len(pos), end, status, skipped, regions, first_skip
