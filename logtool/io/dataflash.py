"""ArduPilot DataFlash binary (.bin) -> FlightLog with a numpy decoder of our own.

A .bin file is a stream of messages `A3 95 <type> <body>`, each body of the fixed length its FMT
record gives. logtool/io/dataflash_scan.py finds the message boundaries exactly as pymavlink's
DFReader_binary walks them; then every message type is decoded with one structured
`np.frombuffer` over all its bodies. Values equal pymavlink's (same format codes and
multipliers).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, replace
from datetime import UTC, datetime, timedelta
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Final

import numpy as np

from logtool.errors import CorruptLogError, ImportIssue
from logtool.io.ardupilot import (
    FMT_TYPE,
    MODES,
    MULTIPLIERS,
    STRING_CODES,
    DfFormat,
    apply_multiplier,
    dataflash_channels,
    decode_df_strings,
    family_from_text,
    null_term,
    quiet_nans,
)
from logtool.io.ardupilot_events import dataflash_messages, decode_errors, decode_events
from logtool.io.dataflash_scan import scan
from logtool.io.filemap import map_file
from logtool.io.protocol import LogFormat
from logtool.model.flightlog import FlightLog
from logtool.model.topics import Topics

if TYPE_CHECKING:
    import pandas as pd

MAGIC: Final = b'\xa3\x95'
_FMT_DTYPE: Final = np.dtype([('Type', 'u1'), ('Length', 'u1'), ('Name', 'S4'),
                              ('Format', 'S16'), ('Columns', 'S64')])
_FMT_BUILTIN: Final = DfFormat(FMT_TYPE, 'FMT', 89, 'BBnNZ',
                               ('Type', 'Length', 'Name', 'Format', 'Columns'))
_GPS_EPOCH: Final = datetime(1980, 1, 6, tzinfo=UTC)


class DataflashReader:
    """Read ArduPilot DataFlash binary logs (.bin/.BIN), Copter 3.x to 4.x formats."""

    format: ClassVar[LogFormat] = LogFormat.DATAFLASH

    @staticmethod
    def sniff(path: Path, head: bytes) -> bool:
        """Recognise the DataFlash message header bytes 0xA3 0x95 at the start."""
        del path
        return head.startswith(MAGIC)

    def read(self, path: Path, *, mapping: Path | None = None) -> FlightLog:
        """Decode a .bin file; damage after a valid start becomes ImportIssues.

        Raises:
            CorruptLogError: no DataFlash message could be decoded, or none carries the log
                clock (TimeUS/TimeMS): the file is not an ArduPilot log (a PX4 sdlog2 file
                shares the header bytes; logtool.io.px4log reads those).
        """
        buf = map_file(path)  # memory-mapped: no copy of the file in process memory
        pos, types, issues = scan(buf, path)
        decoded, n = decode_types(buf, pos, types), len(pos)
        issues += _misnamed(decoded)
        del buf, pos, types
        return assemble(path, self.format, decoded, n, issues, mapping=mapping)


def decode_types(buf: np.ndarray, pos: np.ndarray, types: np.ndarray) -> list[DecodedType]:
    """Decode every message type with one structured read over all its bodies."""
    fmt_index = np.flatnonzero(types == FMT_TYPE)
    defs = _definitions(buf, pos[fmt_index], fmt_index)
    order = np.argsort(types, kind='stable')
    bounds = np.searchsorted(types[order], np.arange(257))
    out = []
    for t in np.flatnonzero(np.diff(bounds)):
        idx = order[bounds[t]:bounds[t + 1]]
        versions = [(0, _FMT_BUILTIN)] if t == FMT_TYPE else defs.get(int(t), [])
        if len(versions) > 1:
            starts = np.array([first for first, _ in versions], dtype=np.int64)
            epoch = np.searchsorted(starts, idx, side='right') - 1
            groups = [(fmt, idx[epoch == e]) for e, (_, fmt) in enumerate(versions)]
        else:
            groups = [(fmt, idx) for _, fmt in versions]
        out.extend(DecodedType(fmt, sel, _decode_bodies(buf, pos[sel], fmt))
                   for fmt, sel in groups if len(sel))
    return out


def _misnamed(decoded: list[DecodedType]) -> list[ImportIssue]:
    """One issue per definition whose column names do not match its field count (a damaged
    FMT record: its columns are decoded by position and may carry the wrong names)."""
    out, seen = [], set()
    for d in decoded:
        fmt = d.fmt
        if fmt.columns and len(fmt.columns) != len(fmt.format) and fmt not in seen:
            seen.add(fmt)
            out.append(ImportIssue('corrupt', f'the format of {fmt.name or "?"} (type '
                                   f'{fmt.type}) names {len(fmt.columns)} columns for '
                                   f'{len(fmt.format)} fields: its FMT record is damaged, so '
                                   'its columns may carry the wrong names', topic=fmt.name,
                                   t=float(d.index[0]) if len(d.index) else None))
    return out


def _definitions(buf: np.ndarray, fmt_pos: np.ndarray,
                 fmt_index: np.ndarray) -> dict[int, list[tuple[int, DfFormat]]]:
    """Return type -> [(stream index where it starts, definition)]; repeats of one are merged."""
    rows = np.frombuffer(_pack(buf, fmt_pos + 3, _FMT_DTYPE.itemsize), _FMT_DTYPE)
    defs: dict[int, list[tuple[int, DfFormat]]] = {}
    for k, (ftype, flen, name, fmt, cols) in enumerate(rows.tolist()):
        if ftype == FMT_TYPE:
            continue
        columns = null_term(cols)
        new = DfFormat(ftype, null_term(name), flen, null_term(fmt),
                       tuple(columns.split(',')) if columns else ())
        prev = defs.setdefault(ftype, [])
        if not prev or prev[-1][1] != new:
            prev.append((int(fmt_index[k]), new))
    return defs


def _pack(buf: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """Return the `width` bytes at each of `starts`, packed back to back (n * width bytes)."""
    if not len(starts) or not width:
        return np.empty(0, dtype=np.uint8)
    rows = np.lib.stride_tricks.sliding_window_view(buf, width)[starts]  # one copy
    return np.asarray(rows).reshape(-1)


def _decode_bodies(buf: np.ndarray, starts: np.ndarray, fmt: DfFormat) -> dict[str, np.ndarray]:
    """Decode the bodies of one message type into pymavlink's values, column by column."""
    dtype = fmt.dtype()
    raw = np.frombuffer(_pack(buf, starts + 3, dtype.itemsize), dtype)
    columns: dict[str, np.ndarray] = {}
    for name, i in fmt.fields():
        code, values = fmt.format[i], raw[f'f{i}']
        if code in MULTIPLIERS:
            columns[name] = apply_multiplier(values, MULTIPLIERS[code])
        elif code in STRING_CODES:
            if code == 'Z' and fmt.name == 'FILE':  # pymavlink keeps FILE data as raw bytes
                full = _pack(buf, starts + 3 + dtype.fields[f'f{i}'][1], 64).reshape(-1, 64)
                columns[name] = np.array([r.tobytes() for r in full], dtype=object)
            else:
                columns[name] = decode_df_strings(values)
        elif code == 'a':
            for j in range(values.shape[1]):
                columns[f'{name}[{j}]'] = np.ascontiguousarray(values[:, j])
        else:  # own contiguous copies: the packed bodies are freed when this type is done
            columns[name] = np.ascontiguousarray(quiet_nans(values))
    return columns


@dataclass(frozen=True, slots=True)
class DecodedType:
    """All messages of one FMT definition, decoded column-wise.

    Attributes:
        fmt: The FMT definition.
        index: Position of each message in the log's message stream, shape (n,).
        columns: Column -> values as pymavlink gives them (multipliers applied, text decoded).
    """

    fmt: DfFormat
    index: np.ndarray
    columns: dict[str, np.ndarray]


def assemble(path: Path, fmt: LogFormat, decoded: list[DecodedType], n_messages: int,
             issues: list[ImportIssue], *, mapping: Path | None) -> FlightLog:
    """Build the FlightLog from decoded DataFlash messages (shared by the .bin and .log readers).

    Topics: one per message type and instance ('XKF1', 'XKF1.1', ...), indexed by t [s] from the
    first log timestamp; messages without a clock field take the time of the message before.
    Parameters: the first value logged for each PARM name (later changes are in
    metadata['parameter_changes'] as (t, name, value)). Messages: MSG, ERR and EV records
    (logtool.io.ardupilot_events); the decoded EV and ERR rows are also in metadata['events']
    and metadata['errors']. An issue's `t` comes in as the index of the last good message
    before the damage and leaves as that message's time [s].

    Raises:
        CorruptLogError: no message carries the log clock (nothing here is an ArduPilot log).
    """
    t_msg = _clock(decoded, n_messages)
    if t_msg is None:
        raise CorruptLogError(path, 'no DataFlash message carries the log clock (TimeUS or '
                              'TimeMS); not an ArduPilot log')
    issues = issue_times(issues, t_msg)
    fmts = formats(decoded)
    topics, instances = build_topics(decoded, t_msg)
    del t_msg
    params, changes, defaults = parameters(topics)
    lines = (topics.column('MSG', 'Message').tolist()
             if 'MSG' in topics and 'Message' in topics.columns('MSG') else [])
    channels, source = dataflash_channels(topics, params, lines, fmt=fmt.value, path=path,
                                          mapping=mapping)
    source = replace(source, start_time=_start_time(topics))
    modes = MODES.get(family_from_text(([source.software] if source.software else [])
                                       + lines[:200]) or '', {})
    messages = dataflash_messages(topics, modes)
    metadata = LazyMetadata({'parameter_changes': changes, 'parameter_defaults': defaults,
                             'formats': fmts, 'instance_fields': instances},
                            {'events': partial(_topic_frame, decode_events, topics, 'EV'),
                             'errors': partial(_topic_frame, decode_errors, topics, 'ERR',
                                               modes)})
    return FlightLog(source=source, topics=topics, parameters=params, channels=channels,
                     messages=messages, issues=tuple(issues), metadata=metadata)


def _topic_frame(decode: Callable[..., pd.DataFrame], topics: Topics, key: str,
                 *args: Any) -> pd.DataFrame:
    """`decode` of topic `key`'s frame, built aside (the log's Topics caches no frame, which
    would move the topic to the front of its iteration order)."""
    if key not in topics:
        return decode(None, *args)
    return decode(Topics({key: (topics.times(key), topics.arrays(key))})[key], *args)


class LazyMetadata(Mapping[str, Any]):
    """FlightLog metadata whose deferred entries (pandas frames: the decoded EV and ERR rows)
    are computed on first access, so that `info` builds none of them."""

    __slots__ = ('_deferred', '_keys', '_values')

    def __init__(self, values: dict[str, Any], deferred: dict[str, Callable[[], Any]]) -> None:
        self._values, self._deferred = dict(values), dict(deferred)
        self._keys = [*values, *deferred]

    def __getitem__(self, key: str) -> Any:
        if key in self._deferred:
            self._values[key] = self._deferred.pop(key)()
        return self._values[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)

    def __contains__(self, key: object) -> bool:
        return key in self._values or key in self._deferred


def formats(decoded: list[DecodedType]) -> dict[str, tuple[str, tuple[str, ...]]]:
    """Return message name -> (format characters, column names) of the decoded FMT records."""
    return {d.fmt.name: (d.fmt.format, d.fmt.columns) for d in decoded}


def issue_times(issues: list[ImportIssue], t_msg: np.ndarray) -> list[ImportIssue]:
    """Turn issue times given as message indices into the time [s] of those messages."""
    return [replace(i, t=None if i.t is None or not len(t_msg) else float(t_msg[int(i.t)]))
            for i in issues]


def build_topics(decoded: list[DecodedType], t_msg: np.ndarray) -> tuple[Topics, dict[str, str]]:
    """Return (topics by 'NAME' / 'NAME.N', name -> instance column) with t [s] per message.

    The topics hold numpy columns (a DataFrame is built on first access). The decoded data moves
    into them: `decoded` is emptied (call `formats` first), so instances split off a type do
    not keep a second copy of it alive.

    Args:
        decoded: The decoded message types.
        t_msg: Time [s] of every message in stream order, shape (n_messages,).
    """
    instances = _instance_fields(decoded)
    parts: dict[str, list[tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]]] = {}
    decoded.reverse()
    while decoded:
        d = decoded.pop()
        t = t_msg[d.index]
        _sample_seconds(d, t)
        split = _instances(d, instances.get(d.fmt.name))
        cols: list[dict[str, np.ndarray]] = [{} for _ in split]
        for name in list(d.columns):  # column by column: one column is copied at a time
            values = d.columns.pop(name)
            for part, (_, rows) in zip(cols, split, strict=True):
                part[name] = values if rows is None else values[rows]
            del values
        for part, (key, rows) in zip(cols, split, strict=True):
            parts.setdefault(key, []).append((d.index if rows is None else d.index[rows],
                                              t if rows is None else t[rows], part))
        del d, t, cols
    return Topics({key: _join(p) for key, p in parts.items()}), instances


MAX_SAMPLE_LAG_S = 1.0   # a sensor sample is written within this of its sampling


def _sample_seconds(d: DecodedType, t: np.ndarray) -> None:
    """A sensor sample stamp (SampleUS [us]: the raw IMU's GYR / ACC) becomes seconds on the
    log clock, t + (SampleUS - TimeUS) 1e-6, in place, as ULog's timestamp_sample does: those
    messages are written in bursts, so TimeUS is the write time and SampleUS the sample's."""
    if 'SampleUS' not in d.columns or 'TimeUS' not in d.columns or \
            d.fmt.time_field() != ('TimeUS', 1e-6):
        return
    with np.errstate(invalid='ignore', over='ignore'):
        lag = (d.columns['SampleUS'].astype(np.float64)
               - d.columns['TimeUS'].astype(np.float64)) * 1e-6
    # a damaged stamp (more than MAX_SAMPLE_LAG_S from its write time) keeps the write time
    d.columns['SampleUS'] = t + np.where(np.abs(lag) <= MAX_SAMPLE_LAG_S, lag, 0.0)


def _clock(decoded: list[DecodedType], n: int) -> np.ndarray | None:
    """Return each message's log time [s] from the first stamp; messages without a clock field
    take the time of the message before. None when no message carries a usable clock value."""
    fields = {d.fmt.name: d.fmt.time_field() for d in decoded}
    scale = 1e-6 if any(f and f[1] == 1e-6 for f in fields.values()) else 1e-3
    stamp = np.full(n, -1, dtype=np.int64)
    for d in decoded:
        f = fields[d.fmt.name]
        if f and f[1] == scale and f[0] in d.columns:
            raw = d.columns[f[0]]
            with np.errstate(invalid='ignore'):
                ok = (raw >= 0) & (raw < 2**62)  # a damaged or unparsable stamp is not a time
            stamp[d.index[ok]] = raw[ok].astype(np.int64)
    return fill_seconds(stamp, scale)


def fill_seconds(stamp: np.ndarray, scale: float, *, monotone: bool = False,
                 ) -> np.ndarray | None:
    """Turn per-message stamps (int64, -1 = none) into seconds from the first one, in place.

    A message without a stamp takes the one before it (the first stamp before any);
    `monotone` also holds the clock where it steps back. Returns a float64 view of `stamp`'s
    memory, or None if there is no stamp.
    """
    valid = stamp >= 0
    first = int(np.argmax(valid))
    if not valid[first]:
        return None
    t0 = int(stamp[first])
    if monotone:  # the largest stamp so far
        held = np.maximum.accumulate(np.where(valid, stamp, t0))
    else:  # the latest stamp so far
        at = np.where(valid, np.arange(len(stamp)), first)
        held = stamp[np.maximum.accumulate(at, out=at)]
        del at
    del valid
    held -= t0
    out = stamp.view(np.float64)
    np.multiply(held, scale, out=out)
    return out


def _instance_fields(decoded: list[DecodedType]) -> dict[str, str]:
    """Return message name -> instance column: the FMTU '#' unit, else an integer I/Instance/C."""
    by_type = {d.fmt.type: d.fmt for d in decoded}
    marked: dict[str, str | None] = {}
    for d in decoded:
        if d.fmt.name != 'FMTU' or 'FmtType' not in d.columns or 'UnitIds' not in d.columns:
            continue
        for ftype, units in zip(d.columns['FmtType'].tolist(), d.columns['UnitIds'].tolist(),
                                strict=True):
            try:   # a damaged FMT can redefine FMTU with text columns: skip what is not a type
                target = by_type.get(int(ftype))
            except (TypeError, ValueError):
                continue
            if target is not None and isinstance(units, str):
                k = units.find('#')
                marked[target.name] = (target.columns[k] if 0 <= k < len(target.columns)
                                       else None)
    out = {}
    for d in decoded:
        name = marked[d.fmt.name] if d.fmt.name in marked else d.fmt.fallback_instance()
        if name is not None and name in d.columns:
            out[d.fmt.name] = name
    return out


def _instances(d: DecodedType, field: str | None) -> list[tuple[str, np.ndarray | None]]:
    """Split one type by instance: value 0 -> NAME, k -> NAME.k (text instances in order seen)."""
    if field is None:
        return [(d.fmt.name, None)]
    values = d.columns[field]
    uniq, first, inverse = np.unique(values, return_index=True, return_inverse=True)
    if len(uniq) == 1 and (values.dtype == object or uniq[0] == 0):
        return [(d.fmt.name, None)]
    out = []
    for rank, u in enumerate(np.argsort(first, kind='stable')):
        number = rank if values.dtype == object else int(uniq[u])
        key = d.fmt.name if number == 0 else f'{d.fmt.name}.{number}'
        out.append((key, np.flatnonzero(inverse.ravel() == u)))
    return out


def _join(parts: list[tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]],
          ) -> tuple[np.ndarray, dict[str, np.ndarray] | Callable[[], dict[str, np.ndarray]]]:
    """(t, columns) of one topic from its parts (several FMT definitions), in stream order.

    Parts with the same columns and dtypes are joined here; others as pandas.concat joins them
    (the union of the columns, missing values NaN), on first access of the columns.
    """
    if len(parts) == 1:
        return parts[0][1], parts[0][2]
    order = np.argsort(np.concatenate([idx for idx, _, _ in parts]), kind='stable')
    t = np.concatenate([times for _, times, _ in parts])[order]
    layout = [(c, v.dtype) for c, v in parts[0][2].items()]
    if all([(c, v.dtype) for c, v in p[2].items()] == layout for p in parts[1:]):
        return t, {c: np.concatenate([p[2][c] for p in parts])[order] for c, _ in layout}
    return t, partial(_concat_columns, parts, order)


def _concat_columns(parts: list[tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]],
                    order: np.ndarray) -> dict[str, np.ndarray]:
    import pandas as pd

    frame = pd.concat([pd.DataFrame(cols, index=pd.Index(t, name='t'), copy=False)
                       for _, t, cols in parts]).iloc[order]
    return {c: frame[c].to_numpy() for c in frame.columns}


def parameters(topics: Topics,
               ) -> tuple[dict[str, float], list[tuple[float, str, float]], dict[str, float]]:
    """Return (first value per PARM name, later changes as (t, name, value), defaults)."""
    present = topics.columns('PARM') if 'PARM' in topics else ()
    if 'Name' not in present or 'Value' not in present:
        return {}, [], {}
    names = np.asarray(topics.column('PARM', 'Name'), dtype=object)
    values = np.asarray(topics.column('PARM', 'Value'), dtype=np.float64)
    _, first, code = np.unique(names, return_index=True, return_inverse=True)
    params = {names[i]: float(values[i]) for i in np.sort(first)}
    order = np.lexsort((np.arange(len(names)), code.ravel()))
    same = code.ravel()[order][1:] == code.ravel()[order][:-1]
    moved = same & (values[order][1:] != values[order][:-1]) & ~(
        np.isnan(values[order][1:]) & np.isnan(values[order][:-1]))
    t = topics.times('PARM')
    changes = sorted((float(t[i]), str(names[i]), float(values[i])) for i in order[1:][moved])
    defaults = {}
    if 'Default' in present:
        dflt = np.asarray(topics.column('PARM', 'Default'), dtype=np.float64)
        defaults = {names[i]: float(dflt[i]) for i in np.sort(first)}
    return params, changes, defaults


def _start_time(topics: Topics) -> datetime | None:
    """Return the UTC time of t = 0 from the first GPS fix with a week number (GWk, GMS)."""
    if 'GPS' not in topics or not {'GWk', 'GMS'} <= set(topics.columns('GPS')):
        return None
    week = topics.column('GPS', 'GWk')
    ok = np.flatnonzero((week > 0) & (week < 10000))
    if not len(ok):
        return None
    i = ok[0]
    gps_s = float(week[i]) * 604800.0 + float(topics.column('GPS', 'GMS')[i]) * 1e-3
    utc = _GPS_EPOCH + timedelta(seconds=gps_s)
    leap = 18 if utc.year >= 2017 else 17 if utc >= datetime(2015, 7, 1, tzinfo=UTC) else 16
    return utc - timedelta(seconds=leap + float(topics.times('GPS')[i]))
