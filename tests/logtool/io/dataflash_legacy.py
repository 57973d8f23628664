"""The DataFlash reader as it was before its decode went numpy-only (test reference only).

The pandas/numba implementation that logtool.io.dataflash replaced (commit 2a4070a), kept so
that test_dataflash_equal can compare the new reader with it field by field: topics built as
DataFrames per message type, channels from those frames (set_motors, esc_rotor_speed,
position_from_geodetic, wrap_yaw as they were), messages merged as frames. The numba kernels
became plain numpy/Python (an index gather for the bodies, a loop for the clock fill). The
header walk is logtool's (test_dataflash_walk compares it with the sequential walk), and the
pieces that did not change (FMT parsing, instances, mapping tables, event tables) are imported.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pandas as pd

from logtool.errors import CorruptLogError, ImportIssue
from logtool.io.ardupilot import (
    FMT_TYPE,
    MODES,
    MULTIPLIERS,
    RPM_TO_RAD_S,
    STRING_CODES,
    DfFormat,
    apply_multiplier,
    board_name,
    decode_df_strings,
    family_from_text,
    frame_from,
    is_sitl,
    mapping_table,
    mode_names,
    motor_outputs,
    null_term,
    quiet_nans,
    version_line,
)
from logtool.io.ardupilot_events import _EVENT_SEVERITY, decode_errors, decode_events
from logtool.io.dataflash import (
    _FMT_BUILTIN,
    _FMT_DTYPE,
    _GPS_EPOCH,
    DecodedType,
    _instance_fields,
    _instances,
    formats,
    issue_times,
)
from logtool.io.dataflash_scan import scan
from logtool.io.filemap import map_file
from logtool.io.mapping import build_channels
from logtool.io.protocol import LogFormat
from logtool.model import FlightLog, SourceInfo, make_channel, make_messages, merge_messages
from logtool.model.pwm import PwmRange, ardupilot_pwm_range
from logtool.model.timebase import resample

_EARTH_RADIUS = 6378137.0  # m, WGS-84 equatorial


def read(path: Path, *, mapping: Path | None = None) -> FlightLog:
    """Decode a .bin file as DataflashReader.read did."""
    buf = map_file(path)
    pos, types, issues = scan(buf, path)
    decoded, n = decode_types(buf, pos, types), len(pos)
    del buf, pos, types
    return assemble(path, LogFormat.DATAFLASH, decoded, n, issues, mapping=mapping)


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
    """The `width` bytes at each of `starts`, back to back (a plain index gather)."""
    index = (np.asarray(starts, dtype=np.int64)[:, None] + np.arange(width)).ravel()
    return np.asarray(buf[index], dtype=np.uint8)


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
    params, changes, defaults = parameters(topics.get('PARM'))
    msg = topics.get('MSG')
    lines = list(msg['Message']) if msg is not None and 'Message' in msg else []
    channels, source = dataflash_channels(topics, params, lines, fmt=fmt.value, path=path,
                                          mapping=mapping)
    source = replace(source, start_time=_start_time(topics.get('GPS')))
    messages, events, errors = dataflash_messages(topics, MODES.get(
        family_from_text(([source.software] if source.software else []) + lines[:200]) or '',
        {}))
    return FlightLog(source=source, topics=topics, parameters=params, channels=channels,
                     messages=messages, issues=tuple(issues),
                     metadata={'parameter_changes': changes, 'parameter_defaults': defaults,
                               'formats': fmts, 'instance_fields': instances,
                               'events': events, 'errors': errors})


def build_topics(decoded: list[DecodedType], t_msg: np.ndarray,
                 ) -> tuple[dict[str, pd.DataFrame], dict[str, str]]:
    """Return (topics by 'NAME' / 'NAME.N', name -> instance column) with t [s] per message.

    The decoded data moves into the topics: `decoded` is emptied (call `formats` first), so
    instances split off a type do not keep a second copy of it alive.

    Args:
        decoded: The decoded message types.
        t_msg: Time [s] of every message in stream order, shape (n_messages,).
    """
    instances = _instance_fields(decoded)
    parts: dict[str, list[tuple[np.ndarray, pd.DataFrame]]] = {}
    decoded.reverse()
    while decoded:
        d = decoded.pop()
        t = t_msg[d.index]
        split = _instances(d, instances.get(d.fmt.name))
        cols: list[dict[str, np.ndarray]] = [{} for _ in split]
        for name in list(d.columns):  # column by column: one column is copied at a time
            values = d.columns.pop(name)
            for part, (_, rows) in zip(cols, split, strict=True):
                part[name] = values if rows is None else values[rows]
            del values
        for part, (key, rows) in zip(cols, split, strict=True):
            frame = pd.DataFrame(part, index=pd.Index(t if rows is None else t[rows], name='t'),
                                 copy=False)
            parts.setdefault(key, []).append((d.index if rows is None else d.index[rows], frame))
        del d, t, cols
    return {key: _join(p) for key, p in parts.items()}, instances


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


def fill_seconds(stamp: np.ndarray, scale: float) -> np.ndarray | None:
    """The old kernel's clock fill as a plain loop: a message without a stamp takes the one
    before it (the first stamp before any); seconds from the first stamp."""
    valid = np.flatnonzero(stamp >= 0)
    if not len(valid):
        return None
    t0 = last = int(stamp[valid[0]])
    out = np.empty(len(stamp))
    for i, s in enumerate(stamp.tolist()):
        if s >= 0:
            last = s
        out[i] = (last - t0) * scale
    return out


def _join(parts: list[tuple[np.ndarray, pd.DataFrame]]) -> pd.DataFrame:
    """Concatenate the parts of one topic (several FMT definitions) in stream order."""
    if len(parts) == 1:
        return parts[0][1]
    order = np.argsort(np.concatenate([idx for idx, _ in parts]), kind='stable')
    return pd.concat([frame for _, frame in parts]).iloc[order]


def parameters(parm: pd.DataFrame | None,
                ) -> tuple[dict[str, float], list[tuple[float, str, float]], dict[str, float]]:
    """Return (first value per PARM name, later changes as (t, name, value), defaults)."""
    if parm is None or 'Name' not in parm or 'Value' not in parm:
        return {}, [], {}
    names = parm['Name'].to_numpy(dtype=object)
    values = parm['Value'].to_numpy(dtype=np.float64)
    _, first, code = np.unique(names, return_index=True, return_inverse=True)
    params = {names[i]: float(values[i]) for i in np.sort(first)}
    order = np.lexsort((np.arange(len(names)), code.ravel()))
    same = code.ravel()[order][1:] == code.ravel()[order][:-1]
    moved = same & (values[order][1:] != values[order][:-1]) & ~(
        np.isnan(values[order][1:]) & np.isnan(values[order][:-1]))
    t = parm.index.to_numpy()
    changes = sorted((float(t[i]), str(names[i]), float(values[i])) for i in order[1:][moved])
    defaults = {}
    if 'Default' in parm:
        dflt = parm['Default'].to_numpy(dtype=np.float64)
        defaults = {names[i]: float(dflt[i]) for i in np.sort(first)}
    return params, changes, defaults


def _start_time(gps: pd.DataFrame | None) -> datetime | None:
    """Return the UTC time of t = 0 from the first GPS fix with a week number (GWk, GMS)."""
    if gps is None or 'GWk' not in gps or 'GMS' not in gps:
        return None
    week = gps['GWk'].to_numpy()
    ok = np.flatnonzero((week > 0) & (week < 10000))
    if not len(ok):
        return None
    i = ok[0]
    gps_s = float(week[i]) * 604800.0 + float(gps['GMS'].to_numpy()[i]) * 1e-3
    utc = _GPS_EPOCH + timedelta(seconds=gps_s)
    leap = 18 if utc.year >= 2017 else 17 if utc >= datetime(2015, 7, 1, tzinfo=UTC) else 16
    return utc - timedelta(seconds=leap + float(gps.index[i]))


def dataflash_channels(topics: Mapping[str, pd.DataFrame], params: Mapping[str, float],
                       lines: list[str], *, fmt: str, path: Path, mapping: Path | None,
                       ) -> tuple[dict[str, pd.DataFrame], SourceInfo]:
    """Build the canonical channels and SourceInfo of a DataFlash log (binary or text).

    Args:
        topics: DataFlash topics ('IMU', 'ATT', 'RCOU', 'ESC', 'ESC.1', ...), index t [s].
        params: Parameters from PARM.
        lines: MSG text lines in log order.
        fmt: Format name for SourceInfo.
        path: The log file.
        mapping: Optional user mapping TOML overriding the packaged dataflash.toml.
    """
    ver = topics.get('VER')
    fws = ver['FWS'].iloc[0] if ver is not None and 'FWS' in ver and len(ver) else None
    head = ([fws] if isinstance(fws, str) and fws.strip() else []) + lines[:200]
    family = family_from_text(head)
    vehicle, n_motors = frame_from(params, head, family)
    pwm = ardupilot_pwm_range(params, quadplane=vehicle == 'vtol')
    with np.errstate(over='ignore', invalid='ignore', divide='ignore'):  # damaged values: inf/NaN
        channels = build_channels(topics, mapping_table('dataflash', mapping), n_motors=n_motors,
                                  pwm=pwm)
        set_motors(channels, topics.get('RCOU'), 'C{n}', params, n_motors, pwm)
        speed = esc_rotor_speed(topics, n_motors)
        if speed is not None:
            channels['rotor_speed'] = speed
        if 'position' not in channels and 'POS' in topics:
            pos = position_from_geodetic(topics['POS'], 'Lat', 'Lng', 'Alt')
            if pos is not None:
                channels['position'] = pos
        wrap_yaw(channels)
    mode = topics.get('MODE')
    if mode is not None and len(mode):
        col = 'ModeNum' if 'ModeNum' in mode else 'Mode' if 'Mode' in mode else None
        if col is not None:
            channels['mode'] = make_channel('mode', mode.index.to_numpy(), {
                'mode': mode_names(mode[col].to_numpy(), family)})
    sitl = is_sitl(params, topics)
    source = SourceInfo(format=fmt, path=str(path), autopilot='ardupilot', vehicle=vehicle,
                        sitl=sitl, software=fws.strip() if isinstance(fws, str) and fws.strip()
                        else version_line(head), hardware=board_name(head) or (
                            'SITL' if sitl else None))
    return channels, source


def set_motors(channels: dict[str, pd.DataFrame], outputs: pd.DataFrame | None, pattern: str,
               params: Mapping[str, float | int | str], n_motors: int | None,
               pwm: PwmRange) -> None:
    """Set the 'motor' channel from the outputs SERVOn_FUNCTION assigns to Motor1..N [0, 1].

    Without a known motor count the channel is dropped (RCOU also carries servos and RC
    pass-through). With outputs 1..N in order, the mapping table's channel is kept.
    """
    if not n_motors or outputs is None or not len(outputs):
        channels.pop('motor', None)
        return
    outs = motor_outputs(params, n_motors)
    if outs == list(range(1, n_motors + 1)) and 'motor' in channels:
        return
    cols = [pattern.format(n=o) for o in outs]
    if not cols or any(c not in outputs for c in cols):
        channels.pop('motor', None)
        return
    values = {f'm{k + 1}': pwm.normalize(outputs[c].to_numpy(np.float64), k)
              for k, c in enumerate(cols)}
    channels['motor'] = make_channel('motor', outputs.index.to_numpy(), values)


def esc_rotor_speed(topics: Mapping[str, pd.DataFrame], n_motors: int | None,
                    ) -> pd.DataFrame | None:
    """Rotor speed [rad/s] from ESC RPM, one column per ESC instance (mN = instance N-1).

    Instances are put on the time base of the first one (linear interpolation); None when
    there is no ESC telemetry or every RPM is zero (SITL without an ESC model).
    """
    keys = [k for k in ('ESC', *(f'ESC.{i}' for i in range(1, 16))) if k in topics]
    if not keys:  # Copter 3.x wrote ESC1..ESC8 as separate messages
        keys = [f'ESC{i}' for i in range(1, 9) if f'ESC{i}' in topics]
        numbers = [int(k[3:]) for k in keys]
    else:
        numbers = [1 if k == 'ESC' else int(k.split('.')[1]) + 1 for k in keys]
    frames = [topics[k] for k in keys if 'RPM' in topics[k] and len(topics[k])]
    if not frames or len(frames) != len(keys):
        return None
    if n_motors:
        keep = [i for i, n in enumerate(numbers) if n <= n_motors]
        frames, numbers = [frames[i] for i in keep], [numbers[i] for i in keep]
    if not frames:
        return None
    base = frames[0].index.to_numpy()
    rpm = {n: (f['RPM'].to_numpy(np.float64) if f is frames[0] else
               resample(f[['RPM']].astype(np.float64), base)['RPM'].to_numpy())
           for n, f in zip(numbers, frames, strict=True)}
    top = max(numbers)
    values = {f'm{n}': rpm.get(n, np.full(len(base), np.nan)) * RPM_TO_RAD_S
              for n in range(1, top + 1)}
    stacked = np.column_stack(list(values.values()))
    if not np.any(np.nan_to_num(stacked) != 0):
        return None
    return make_channel('rotor_speed', base, values)


def position_from_geodetic(frame: pd.DataFrame, lat: str, lon: str, alt: str,
                           ) -> pd.DataFrame | None:
    """Local NED position [m] from latitude/longitude [deg] and altitude [m], flat earth at the
    first fix."""
    if any(c not in frame for c in (lat, lon, alt)):
        return None
    la, lo, al = (frame[c].to_numpy(np.float64) for c in (lat, lon, alt))
    fix = np.flatnonzero((la != 0) | (lo != 0))
    if not len(fix):
        return None
    la0, lo0, al0 = la[fix[0]], lo[fix[0]], al[fix[0]]
    k = math.pi / 180.0 * _EARTH_RADIUS
    x = (la - la0) * k
    y = (lo - lo0) * k * math.cos(math.radians(la0))
    z = -(al - al0)
    t = frame.index.to_numpy()
    return make_channel('position', t[fix], {'x': x[fix], 'y': y[fix], 'z': z[fix]})


def wrap_yaw(channels: dict[str, pd.DataFrame]) -> None:
    """Wrap Euler yaw (ArduPilot logs 0..360 deg) to [-pi, pi) [rad]."""
    for name in ('euler', 'euler_setpoint'):
        frame = channels.get(name)
        if frame is not None:
            yaw = np.mod(frame['yaw'].to_numpy() + math.pi, 2.0 * math.pi) - math.pi
            channels[name] = make_channel(name, frame.index.to_numpy(), {
                'roll': frame['roll'].to_numpy(), 'pitch': frame['pitch'].to_numpy(),
                'yaw': yaw})


def dataflash_messages(topics: Mapping[str, pd.DataFrame],
                       modes: Mapping[int, str] | None = None,
                       ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Return (messages, events, errors) of a DataFlash log.

    messages merges MSG text (severity 'info': DataFlash MSG records none), ERR (decoded, see
    decode_errors) and EV (text = the LogEvent name) with sources 'MSG', 'ERR', 'EV'; one row per
    record, so the counts equal pymavlink's counts of those records.
    """
    events, errors = decode_events(topics.get('EV')), decode_errors(topics.get('ERR'), modes)
    parts = []
    msg = topics.get('MSG')
    if msg is not None and 'Message' in msg:
        parts.append(make_messages(msg.index.to_numpy(), 'info', 'MSG',
                                   msg['Message'].to_numpy(dtype=object)))
    if len(errors):
        parts.append(make_messages(errors.index.to_numpy(), errors['severity'].to_numpy(),
                                   'ERR', errors['text'].to_numpy()))
    if len(events):
        severity = [_EVENT_SEVERITY.get(n, 'info') for n in events['name'].tolist()]
        parts.append(make_messages(events.index.to_numpy(), severity, 'EV',
                                   events['name'].to_numpy()))
    return merge_messages(*parts), events, errors
