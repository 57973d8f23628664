"""logtool's own PX4 ULog decoder: one walk over the message headers, numpy records per topic.

The walk handles the few definition, info, parameter, logging, dropout and subscription
messages one by one as it meets them and steps over each chain of back-to-back data messages
at once: numpy finds every plausible data-message header of the data section in one pass
(`ulog_scan.data_runs`; no numba, whose import alone costs more than decoding a log). Which
data messages are valid, and for which topic, is sorted out after the walk, vectorised. Each
topic is decoded on demand: its payloads are gathered into one buffer and viewed through a
packed structured dtype built from the format messages (`np.frombuffer`), so columns are
numpy views until a DataFrame is asked for.

Values, counts, multi-instance handling, appended data, tagged messages, dropouts and the
corruption flag are those of pyulog (the reference, tested field by field) on undamaged logs
and on the damage pyulog survives. Where pyulog silently stops reading (a message of size 0
or too short for its type, a format without a timestamp), this decoder records the damage in
`corruption` and resynchronises; a format nesting itself is corrupt, not a RecursionError.
"""

from __future__ import annotations

import mmap
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final, NamedTuple

import numpy as np

from logtool.io.ulog_definitions import (
    HEADER,
    MAX_PLAUSIBLE,
    Definitions,
    UnknownIncompatibleFlagError,
)
from logtool.io.ulog_format import FormatError, Layout, layout, record_shapes, text
from logtool.io.ulog_scan import DataRuns, data_runs, find, gather

MAGIC: Final = b'ULog\x01\x12\x35'
SYNC: Final = b'\x2f\x73\x13\x20\x25\x0c\xbb\x12'
HEADER_SIZE: Final = 16
_U16: Final = struct.Struct('<H')
_U64: Final = struct.Struct('<Q')
_KNOWN: Final = frozenset(b'ALCOSIMPQ')  # handled in the data section (R, F, B are not)
# formats signature (the FORMAT payloads in file order) -> the layouts laid out so far and the
# plausible data-message sizes: logs of one firmware share them (a few entries kept)
_SHARED: dict[tuple[bytes, ...], tuple[dict[str, Layout], list[np.ndarray]]] = {}
_SHARED_MAX: Final = 16
__all__ = ['MAGIC', 'Dropout', 'LoggedMessage', 'TopicIndex', 'UlogFile',
           'UnknownIncompatibleFlagError']


class LoggedMessage(NamedTuple):
    """A logged string (ULog 'L', or 'C' with a tag)."""

    log_level: int  # ASCII '0' (emergency) .. '7' (debug)
    timestamp: int  # [us]
    message: str
    tag: int | None = None


class Dropout(NamedTuple):
    """Data the logger lost: `duration` [ms] after the last data `timestamp` [us]."""

    timestamp: int
    duration: int


@dataclass
class TopicIndex:
    """One logged topic instance: its layout and the file offsets of its records."""

    name: str
    multi_id: int
    msg_id: int
    layout: Layout
    start: int = 0  # file offset of its subscription message
    offsets: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # record starts

    @property
    def key(self) -> str:
        """Topic key in logtool: 'name' for instance 0, else 'name.<multi_id>'."""
        return self.name if self.multi_id == 0 else f'{self.name}.{self.multi_id}'


class UlogFile(Definitions):
    """A decoded ULog file (the attributes mirror pyulog's ULog where they exist)."""

    def __init__(self, data: bytes | bytearray | memoryview) -> None:
        """Decode the definitions and index the data section.

        Raises:
            ValueError: not a ULog file (short or wrong magic).
        """
        self._obj = data  # bytes or mmap: their find() needs no copy
        self._buf = memoryview(data).cast('B')
        # sliced to bytes for the few messages parsed one by one (a memoryview is copied once)
        self._raw = data if isinstance(data, bytes | bytearray | mmap.mmap) else self._buf.tobytes()
        if len(self._buf) < HEADER_SIZE or bytes(self._buf[:7]) != MAGIC:
            msg = 'not a ULog file (header too short or wrong magic)'
            raise ValueError(msg)
        self.file_version = self._buf[7]
        self.start_timestamp: int = _U64.unpack_from(self._buf, 8)[0]
        self.last_timestamp: int = self.start_timestamp
        self.compat_flags = [0] * 8
        self.incompat_flags = [0] * 8
        self.appended_offsets: list[int] = []
        self.info: dict[str, object] = {}
        self.info_types: dict[str, str] = {}
        self.info_multiple: dict[str, list[list[object]]] = {}
        self.initial_parameters: dict[str, int | float] = {}
        self.default_parameters: dict[int, dict[str, int | float]] = {}
        self.changed_parameters: list[tuple[int, str, int | float]] = []
        self.formats: dict[str, list] = {}
        self._format_payloads: list[bytes] = []
        self.logged_messages: list[LoggedMessage] = []
        self.logged_messages_tagged: dict[int, list[LoggedMessage]] = {}
        self.dropouts: list[Dropout] = []
        # payload offset of the last valid data message before each dropout / parameter change
        # (-1: none), so that a reader can date them without damaged stamps (beyond pyulog)
        self.dropout_after: list[int] = []
        self.changed_parameter_after: list[int] = []
        self.sync_count = 0
        self.file_corruption = False
        self.corruption: list[tuple[int, str]] = []  # (offset, what), beyond pyulog's flag
        self.stream_end = HEADER_SIZE  # where the walk stopped (the file's length if complete)
        self._subs: dict[int, TopicIndex] = {}
        self._chained: list[np.ndarray] = []  # header offsets of the data messages walked over
        self._single: list[int] = []  # ... and of those the walk met one by one
        self._sizes_ok: np.ndarray | None = None  # bool[65536]: plausible data message sizes
        self._shapes: dict[str, tuple[int, int]] = {}  # format -> layout's size, stamp offset
        self._sizes_slot: list = []  # where both are kept for files of these formats
        self._retired: list[TopicIndex] = []
        self._events: list[tuple[int, str, object]] = []  # (file offset, key, value)
        self._missing_ids: set[int] = set()
        self._late: list[tuple[int, str]] = []  # corruption found after the walk
        self._layouts: dict[str, Layout] = {}
        self._has_sync = True
        self._cache: dict[str, dict[str, np.ndarray]] = {}
        self._stamps: dict[int, np.ndarray] = {}  # id(topic) -> its uint64 timestamps
        pos = self._read_definitions(HEADER_SIZE)
        self._share_layouts()
        if self.incompat_flags[0] & 1 and self.appended_offsets:
            for offset in self.appended_offsets:  # as pyulog: read up to each, then jump there
                self._read_data(pos, read_until=offset)
                if offset > len(self._buf):
                    self._corrupt(offset, 'appended-data offset beyond the end of the file')
                pos = offset
        self.stream_end = min(self._read_data(pos, read_until=1 << 62), len(self._buf))
        self._assign()
        self.topics: list[TopicIndex] = sorted(
            (s for s in self._subs.values() if len(s.offsets) and s.layout.max_size),
            key=lambda s: (s.name, s.multi_id))

    @classmethod
    def from_path(cls, path: Path | str) -> UlogFile:
        """Read and decode a ULog file."""
        return cls(Path(path).read_bytes())

    # -- data access -------------------------------------------------------------------------

    def records(self, topic: TopicIndex) -> np.ndarray:
        """Return the topic's records as a structured array (one row per message)."""
        dtype = topic.layout.dtype
        rows = gather(self._buf, topic.offsets, dtype.itemsize)
        if rows.ndim == 1 and dtype.itemsize:  # (frombuffer: ~5 us less per topic than .view)
            return np.frombuffer(rows, dtype=dtype)
        return rows.view(dtype).ravel()

    def columns(self, topic: TopicIndex) -> dict[str, np.ndarray]:
        """Return field name -> values (views of one structured array; cached per topic)."""
        cols = self._cache.get(topic.key)
        if cols is None:
            rec = self.records(topic)
            cols = {name: rec[name] for name in topic.layout.names}
            self._cache[topic.key] = cols
        return cols

    def timestamps(self, topic: TopicIndex) -> np.ndarray | None:
        """Return the uint64 'timestamp' field [us] of every record, or None without one.

        Gathered for every topic at once when the file is indexed (8 bytes per record).
        """
        off = topic.layout.timestamp_offset
        if off < 0:
            return None
        stamps = self._stamps.get(id(topic))  # gathered for all topics at once
        if stamps is not None:
            return stamps
        return gather(self._buf, topic.offsets + off, 8).view('<u8').ravel()

    # -- walk ----------------------------------------------------------------------------------

    def _share_layouts(self) -> None:
        """Use the layouts and data sizes of earlier files with the same FORMAT messages (the
        layouts depend on nothing else): laid out once per firmware in a process."""
        key = tuple(self._format_payloads)
        self._format_payloads = []
        shared = _SHARED.get(key)
        if shared is None:
            if len(_SHARED) >= _SHARED_MAX:
                _SHARED.pop(next(iter(_SHARED)))
            shared = _SHARED[key] = ({}, [])
        self._layouts, self._sizes_slot = shared

    def _assign(self) -> None:
        """Split the walk's data messages into topics; stamp last_timestamp, dropouts, params.

        A data message is valid when its size is that of the topic its msg_id was last
        subscribed to before it (the others are corrupt, in file order as a walk meets them).
        A msg_id subscribed again replaces its topic (pyulog drops the older data), but the
        older messages' timestamps still count toward the running last timestamp that pyulog
        stamps dropouts and parameter changes with (the header's stamp at first).
        """
        pos = self._data_positions()
        ids = gather(self._buf, pos + 3, 2).view('<u2').ravel()
        sizes = gather(self._buf, pos, 2).view('<u2').ravel()
        topics = [*self._retired, *self._subs.values()]
        by_id: dict[int, list[int]] = {}  # msg_id -> indices in `topics`, in file order
        for k in sorted(range(len(topics)), key=lambda k: topics[k].start):
            by_id.setdefault(topics[k].msg_id, []).append(k)
        table = np.full(1 << 16, -1, dtype=np.int32)  # msg_id -> its only subscription
        for msg_id, ks in by_id.items():
            table[msg_id] = ks[0] if len(ks) == 1 else -1
        owner = table[ids]
        for msg_id, ks in by_id.items():  # subscribed again: the subscription before each one
            if len(ks) > 1:
                members = np.flatnonzero(ids == msg_id)
                which = np.searchsorted([topics[k].start for k in ks], pos[members],
                                        side='right') - 1
                owner[members] = np.where(which >= 0, np.array(ks)[which], -1)
        del ids
        # per topic, and a last entry for owner -1 (no subscription): nothing is valid there
        start = np.array([t.start for t in topics] + [0], dtype=np.int64)
        width = np.array([t.layout.max_size + 2 for t in topics] + [-1], dtype=np.int32)
        stamp_at = np.array([t.layout.timestamp_offset for t in topics] + [-1], dtype=np.int32)
        valid = sizes == width[owner]
        valid &= pos > start[owner]
        if not valid.all():
            self._invalid(pos[~valid], sizes[~valid],
                          {i: [topics[k] for k in ks] for i, ks in by_id.items()})
            pos, owner = pos[valid], owner[valid]
        del sizes, valid
        sort_key = owner.astype(np.uint16) if len(topics) < 1 << 16 else owner  # radix-sorted
        order = np.argsort(sort_key, kind='stable')
        bounds = np.searchsorted(sort_key[order], np.arange(len(topics) + 1)).tolist()
        grouped = pos[order]
        grouped += 5
        del order, sort_key
        # every topic's timestamps in one gather (its 8 bytes at the offset in its layout)
        per_topic = np.diff(bounds)
        stamp_of = np.repeat(stamp_at[:-1], per_topic)
        has = stamp_of >= 0
        at = grouped[has]
        at += stamp_of[has]
        del stamp_of, has
        stamps = gather(self._buf, at, 8).view('<u8').ravel()
        del at
        ends = np.cumsum(np.where(stamp_at[:-1] >= 0, per_topic, 0)).tolist()
        for k, topic in enumerate(topics):
            topic.offsets = grouped[bounds[k]:bounds[k + 1]]
            if stamp_at[k] >= 0:
                self._stamps[id(topic)] = stamps[ends[k] - per_topic[k]:ends[k]]
        if len(stamps):
            self.last_timestamp = max(self.last_timestamp, int(stamps.max()))
        if not self._events:
            return
        ts_off = stamp_at[owner]
        del owner
        stamped = np.flatnonzero(ts_off >= 0)  # data messages with a uint64 timestamp, in order
        at = pos[stamped]
        at += ts_off[stamped]
        at += 5
        running = np.maximum.accumulate(gather(self._buf, at, 8).view('<u8').ravel())
        del at, ts_off
        counts = np.searchsorted(pos, [offset for offset, _, _ in self._events]).tolist()
        seen = np.searchsorted(stamped, counts).tolist()  # stamped messages among them
        for count, n_stamped, (_, key, value) in zip(counts, seen, self._events, strict=True):
            stamp = max(self.start_timestamp, int(running[n_stamped - 1]) if n_stamped else 0)
            after = int(pos[count - 1]) + 5 if count else -1
            if key == 'dropout':
                self.dropouts.append(Dropout(stamp, int(value)))
                self.dropout_after.append(after)
            else:
                self.changed_parameters.append((stamp, key, value))
                self.changed_parameter_after.append(after)
        self._events.clear()

    def _data_positions(self) -> np.ndarray:
        """Header offsets of every data message the walk went over, increasing."""
        pos = np.concatenate(self._chained) if self._chained else np.zeros(0, dtype=np.int64)
        if self._single:
            single = np.asarray(self._single, dtype=np.int64)
            pos = np.insert(pos, np.searchsorted(pos, single), single)
        self._chained, self._single = [], []
        if len(pos) > 1 and (pos[1:] <= pos[:-1]).any():
            pos = np.unique(pos)
        return pos

    def _invalid(self, pos: np.ndarray, sizes: np.ndarray,
                 by_id: dict[int, list[TopicIndex]]) -> None:
        """Record the corrupt data messages at `pos`, merged in file order with the walk's."""
        walked, self.corruption = self.corruption, []
        for offset, size in zip(pos.tolist(), sizes.tolist(), strict=True):
            msg_id = self._buf[offset + 3] | self._buf[offset + 4] << 8
            subs = [t for t in by_id.get(msg_id, ()) if t.start < offset]
            self._bad_data(offset, size, max(subs, key=lambda t: t.start) if subs else None)
        self.corruption = sorted(walked + self.corruption, key=lambda c: c[0])[:1000]

    def _corrupt(self, offset: int, what: str) -> None:
        self.file_corruption = True
        if len(self.corruption) < 1000:
            self.corruption.append((offset, what))

    def _read_data(self, pos: int, *, read_until: int) -> int:
        """Walk the data section from `pos` to the end or `read_until`; return where it stopped.

        Each chain of back-to-back data messages of plausible sizes (`ulog_scan.data_runs`) is
        stepped over in one iteration; every other message goes to `_step`. Which data
        messages are valid and for which topic is sorted out after the walk (`_assign`).
        """
        n = len(self._buf)
        stop = min(n, read_until)
        if self._sizes_ok is None:
            if not self._sizes_slot:
                sizes_ok = np.zeros(1 << 16, dtype=bool)
                sizes, shapes = record_shapes(self.formats)
                sizes_ok[[s + 2 for s in sizes if s + 2 < 1 << 16]] = True
                self._sizes_slot += [sizes_ok, shapes]
            self._sizes_ok, self._shapes = self._sizes_slot
        runs: DataRuns = data_runs(np.frombuffer(self._buf, dtype=np.uint8), pos, stop,
                                   self._sizes_ok, self._obj)
        chains: list[tuple[int, int, int]] = []
        heads, buf = runs.heads, self._buf
        while pos + 3 <= n:
            chain = heads.get(pos)
            if chain is None and buf[pos + 2] == 68:  # 'D'
                chain = runs.chain_at(pos)
            if chain is not None:
                chains.append(chain)
                pos = chain[2]
                continue
            nxt = self._step(pos, stop, read_until)
            if nxt < 0:
                break
            pos = nxt
        self._chained.append(runs.selected(chains))
        return pos

    def _step(self, pos: int, stop: int, read_until: int) -> int:
        """Handle the message at `pos` the slow way; return the next offset, or -1 to stop."""
        size, typ = HEADER.unpack_from(self._raw, pos)
        end = pos + 3 + size
        if end > stop:
            return -1
        if typ == 68 and size >= 2:  # 'D' of a size no topic has: sorted out after the walk
            self._single.append(pos)
            return end
        try:
            return self._other(pos, size, typ, end, read_until)
        except (IndexError, ValueError, KeyError, OverflowError, struct.error, FormatError):
            self._corrupt(pos, f'undecodable {chr(typ)!r} message')
            return end

    def _bad_data(self, pos: int, size: int, sub: TopicIndex | None) -> None:
        msg_id = self._buf[pos + 3] | self._buf[pos + 4] << 8
        if sub is not None:
            self._corrupt(pos, f'data message of {sub.name} has {size - 2} bytes, expected '
                          f'{sub.layout.max_size}..{sub.layout.max_size}')
        elif msg_id not in self._missing_ids:
            self._missing_ids.add(msg_id)
            self._corrupt(pos, f'data message for unsubscribed id {msg_id}')
        else:
            self.file_corruption = True

    def _other(self, pos: int, size: int, typ: int, end: int, read_until: int) -> int:
        """Handle one non-data message; return the offset to continue at."""
        buf = self._buf
        if typ == 68 or (size == 0 and typ != 83):  # 'D' 'S'
            # pyulog stops reading here (struct.error) and loses the rest silently: resync
            self._corrupt(pos, f'message of type {typ} with size {size}')
            return self._resync(pos + 1, read_until)
        if typ not in _KNOWN:
            if typ == 0 or size > MAX_PLAUSIBLE:  # garbage: advance one byte (as pyulog)
                self._corrupt(pos, f'corrupt message header (type {typ}, size {size})')
                return self._resync(pos + 1, read_until)
            # an unknown but plausible message: skip it, unless a sync sequence is inside
            found = bytes(buf[pos + 3:end]).find(SYNC) if self._has_sync else -1
            if found >= 0:
                self._corrupt(pos, 'sync sequence inside an unknown message')
                return pos + 3 + found + len(SYNC)
            return end
        payload = self._raw[pos + 3:end]
        if typ == 65:  # 'A'
            multi_id, msg_id = payload[0], _U16.unpack_from(payload, 1)[0]
            name = text(payload[3:])
            lay = self._layouts.get(name)
            if lay is None:  # instances of one topic share their layout (fields built on use)
                lay = self._layouts[name] = layout(name, self.formats, self._shapes.get(name))
            topic = TopicIndex(name, multi_id, msg_id, lay, start=pos)
            old = self._subs.get(msg_id)
            if old is not None:
                self._retired.append(old)  # pyulog drops its data but its stamps still count
            self._subs[msg_id] = topic
        elif typ == 76:  # 'L'
            level, stamp = payload[0], _U64.unpack_from(payload, 1)[0]
            self.logged_messages.append(LoggedMessage(level, stamp, text(payload[9:])))
        elif typ == 67:  # 'C'
            level, tag = payload[0], _U16.unpack_from(payload, 1)[0]
            stamp = _U64.unpack_from(payload, 3)[0]
            self.logged_messages_tagged.setdefault(tag, []).append(
                LoggedMessage(level, stamp, text(payload[11:]), tag))
        elif typ == 79:  # 'O'
            (duration,) = struct.unpack('<H', payload)
            self._events.append((pos, 'dropout', duration))
        elif typ == 83:  # 'S'
            self.sync_count += 1
        else:  # I, M, P, Q
            self._info(typ, payload, pos, in_data=True)
        return end

    def _resync(self, pos: int, read_until: int) -> int:
        """Continue after damage at `pos`: the next sync sequence, else the next nonzero header."""
        buf = self._buf
        first_nonzero = -1
        if self._has_sync:
            found, first_nonzero = find(self._obj, buf, SYNC, pos)
            if found >= 0:
                return found + len(SYNC)
            self._has_sync = False
        # pyulog then tries every byte; all-zero headers are all corrupt: skip zero runs at once
        if pos + 3 <= len(buf) and not (buf[pos] or buf[pos + 1] or buf[pos + 2]):
            if first_nonzero < 0:
                first_nonzero = find(self._obj, buf, None, pos)[1]
            nxt = max(pos, min(first_nonzero - 2, read_until - 2))
            if nxt - pos > 64:
                self._corrupt(pos, f'{nxt - pos} zero bytes skipped')
            return nxt
        return pos
