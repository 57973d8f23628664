"""MAVLink telemetry logs (.tlog) -> FlightLog, with a frame scanner of our own.

A .tlog is a sequence of [8-byte big-endian receive time (us since 1970)][MAVLink v1 or v2
frame]. logtool/io/mavlink_frames.py finds the frames exactly as pymavlink's recv_msg() loop
does (as in a fresh process: pymavlink keeps its dialect choice in process state). Each
message id is then decoded with one structured read over all its payloads (MAVLink 2 truncated
payloads are zero-padded back) using the field layout of pymavlink's generated 'all' dialect.

Instances: a message sent by several (system, component) pairs is split; instance 0 is the
autopilot's (the sender of a HEARTBEAT whose autopilot is not MAV_AUTOPILOT_INVALID), or the
first sender when the autopilot does not send it; the others are 'NAME.1', 'NAME.2', ... in
order of first appearance. Each topic has the columns srcSystem, srcComponent and, where the
message has time_boot_ms or time_usec, time_msg_s [s] (the sender's own clock).
"""

from __future__ import annotations

from dataclasses import replace
from datetime import UTC, datetime
from functools import cache
from pathlib import Path
from typing import ClassVar, Final

import numpy as np
import pandas as pd

from logtool.errors import CorruptLogError, ImportIssue
from logtool.io.ardupilot import (
    MODES,
    RPM_TO_RAD_S,
    board_name,
    family_from_mav_type,
    frame_from,
    is_sitl,
    mapping_table,
    quiet_nans,
    set_motors,
    vehicle_of,
    version_line,
    wrap_yaw,
)
from logtool.io.filemap import map_file
from logtool.io.mapping import build_channels
from logtool.io.mavlink_frames import (
    BAD,
    CRC_FAILED,
    OK,
    UNKNOWN,
    Frames,
    dialect,
    first_record,
    scan,
)
from logtool.io.protocol import LogFormat
from logtool.io.tlog_clock import frame_times
from logtool.model import (
    FlightLog,
    SourceInfo,
    empty_messages,
    make_channel,
    make_messages,
    syslog_severity,
)
from logtool.model.pwm import ardupilot_pwm_range

_AUTOPILOT_INVALID: Final = 8
SNIFF_BYTES: Final = 1 << 20  # where the first record is looked for in any file [bytes]
SNIFF_TLOG_BYTES: Final = 1 << 26  # ... and in a file named .tlog
_BYTES_MIN: Final = 32  # uint8 arrays this long are kept as one bytes column, not N columns
_NUMPY_TYPES: Final = {'float': '<f4', 'double': '<f8', 'uint8_t': 'u1', 'int8_t': 'i1',
                       'uint16_t': '<u2', 'int16_t': '<i2', 'uint32_t': '<u4', 'int32_t': '<i4',
                       'uint64_t': '<u8', 'int64_t': '<i8', 'uint8_t_mavlink_version': 'u1'}


class TlogReader:
    """Read MAVLink telemetry logs written by MAVProxy, Mission Planner or QGroundControl."""

    format: ClassVar[LogFormat] = LogFormat.TLOG

    @staticmethod
    def sniff(path: Path, head: bytes) -> bool:
        """Recognise [8-byte time][0xFE or 0xFD frame] records: three must line up.

        They may start anywhere in the first SNIFF_BYTES (a ground station's leading bytes):
        pymavlink reads from the first frame it finds, and so does the reader. Past byte 0 the
        receive times must also be plausible UNIX times.
        """
        if len(head) < 16:
            return False
        if path.is_file():
            limit = SNIFF_TLOG_BYTES if path.suffix.lower() == '.tlog' else SNIFF_BYTES
            with path.open('rb') as fh:  # (read(n) allocates n bytes first: ask for what is there)
                head = fh.read(min(limit, path.stat().st_size))
        return first_record(head) is not None

    def read(self, path: Path, *, mapping: Path | None = None) -> FlightLog:
        """Decode a .tlog; bad-CRC frames are dropped (as pymavlink drops them) and reported.

        Time: the autopilot's time_boot_ms / time_usec where a message has it, other messages
        placed on that clock by receive time (logtool/io/tlog_clock.py); t = 0 is the first
        message.

        Raises:
            CorruptLogError: no MAVLink message could be decoded.
        """
        data = map_file(path)
        frames = scan(data)
        if not np.any(frames.kind == OK):
            raise CorruptLogError(path, 'no MAVLink frame with a valid checksum found', offset=0)
        topics, counts, t, reboots = decode(frames)
        ok = np.flatnonzero(frames.kind == OK)
        end = float(np.max(t[ok]))
        issues = [replace(i, t=end) if i.kind == 'truncated' else i
                  for i in _issues(frames, len(data))]
        lead = first_record(data[:SNIFF_TLOG_BYTES].tobytes())
        if lead:
            issues.insert(0, ImportIssue('corrupt', f'the first MAVLink record starts at byte '
                                         f'{lead}; the {lead} bytes before it are not MAVLink '
                                         'and were skipped', t=0.0))
        if reboots:
            issues.append(ImportIssue('time_jump', f'the vehicle clock (time_boot_ms) went back '
                                      f'{reboots} time(s) (reboot or wrap); the log time '
                                      'continues by receive time there'))
        first = ok[np.argmin(t[ok])]
        t0_us = float(frames.stamp[first]) - t[first] * 1e6
        return _flight_log(path, topics, counts, issues, t0_us, mapping)


def decode(frames: Frames) -> tuple[dict[str, pd.DataFrame], dict[str, int], np.ndarray, int]:
    """Decode each (dialect, message id) with one structured read; split by sender.

    Returns:
        Topics keyed 'NAME' / 'NAME.N' indexed by t [s] from the first message (each sorted
        by its time), the number of messages per pymavlink type name (UNKNOWN_<id> and
        BAD_DATA included), every frame's t [s] (NaN for frames that are not messages), and
        the number of vehicle-clock reboots/wraps.
    """
    key = frames.msgid.astype(np.int64) * 2 + frames.v2
    key[frames.kind != OK] = -1
    order = np.argsort(key, kind='stable')
    uniq, first = np.unique(key[order], return_index=True)
    bounds = [*first.tolist(), len(order)]
    groups: dict[str, list[tuple[np.ndarray, dict[str, np.ndarray]]]] = {}
    for j, k in enumerate(uniq.tolist()):
        if k >= 0:
            idx = order[bounds[j]:bounds[j + 1]]
            cls = dialect(2 if k & 1 else 1).module.mavlink_map[k >> 1]
            groups.setdefault(cls.msgname, []).append((idx, _payload_columns(frames, idx, cls)))
    counts = {name: sum(len(i) for i, _ in g) for name, g in groups.items()}
    if np.any(frames.kind == BAD):
        counts['BAD_DATA'] = int(np.count_nonzero(frames.kind == BAD))
    unknown = frames.msgid[frames.kind == UNKNOWN]
    for msgid, n in zip(*np.unique(unknown, return_counts=True), strict=True):
        counts[f'UNKNOWN_{int(msgid)}'] = int(n)
    sender = frames.system.astype(np.int64) * 256 + frames.component
    autopilot = _autopilot_source(groups.get('HEARTBEAT'), sender)
    t, reboots = frame_times(frames, groups, sender, autopilot)
    topics: dict[str, pd.DataFrame] = {}
    for name, g in groups.items():
        for key_name, (idx, cols) in _by_sender(name, g, sender, autopilot):
            cols['srcSystem'] = frames.system[idx]
            cols['srcComponent'] = frames.component[idx]
            ti = t[idx]
            frame = pd.DataFrame(cols, index=pd.Index(ti, name='t'), copy=False)
            if np.any(ti[1:] < ti[:-1]):  # the vehicle sampled them in another order
                frame = frame.iloc[np.argsort(ti, kind='stable')]
            topics[key_name] = frame
    return topics, counts, t, reboots


def _payload_columns(frames: Frames, idx: np.ndarray, cls: type) -> dict[str, np.ndarray]:
    """Decode the payloads of one message class (zero-padded to full length) into columns."""
    types = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))
    spec = []
    for name, alen in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True):
        ftype = types[name]
        if ftype == 'char':
            spec.append((name, f'S{max(alen, 1)}'))
        else:
            base = _NUMPY_TYPES[ftype]
            spec.append((name, base, (alen,)) if alen else (name, base))
    dtype = np.dtype(spec)
    raw = np.frombuffer(_pack_padded(frames, idx, dtype.itemsize), dtype=dtype)
    out: dict[str, np.ndarray] = {}
    for name in cls.fieldnames:
        values = raw[name]
        if values.dtype.kind == 'S':
            out[name] = _mavlink_strings(values)
        elif values.ndim == 2 and values.dtype == np.uint8 and values.shape[1] >= _BYTES_MIN:
            out[name] = np.ascontiguousarray(values).view(f'V{values.shape[1]}').ravel().astype(
                object)  # bulk data (FTP, RTCM, LOG_DATA): one bytes value per message
        elif values.ndim == 2:
            for j in range(values.shape[1]):
                out[f'{name}[{j}]'] = quiet_nans(values[:, j])
        else:
            out[name] = quiet_nans(values)
    if 'time_boot_ms' in out:
        out['time_msg_s'] = out['time_boot_ms'].astype(np.float64) * 1e-3
    elif 'time_usec' in out:
        out['time_msg_s'] = out['time_usec'].astype(np.float64) * 1e-6
    return out


def _pack_padded(frames: Frames, idx: np.ndarray, width: int) -> np.ndarray:
    """Return the payloads of `idx`, each cut or zero-padded to `width` bytes, back to back."""
    out = np.zeros(len(idx) * width, dtype=np.uint8)
    _pad_kernel()(frames.arena, frames.offset[idx], frames.length[idx], width, out)
    return out


@cache
def _pad_kernel():
    from numba import njit

    @njit(cache=True, nogil=True)
    def pad(arena: np.ndarray, offset: np.ndarray, length: np.ndarray, width: int,
            out: np.ndarray) -> None:
        for k in range(offset.shape[0]):
            o, n = offset[k], min(length[k], width)
            for j in range(n):
                out[k * width + j] = arena[o + j]

    return pad


def _mavlink_strings(raw: np.ndarray) -> np.ndarray:
    """Decode char[] fields as pymavlink does: cut at the first NUL, ASCII with replacement."""
    uniq, inverse = np.unique(raw, return_inverse=True)
    table = np.array([b.split(b'\0', 1)[0].decode('ascii', errors='replace')
                      for b in uniq.tolist()], dtype=object)
    return table[inverse.ravel()]


def _autopilot_source(heartbeat: list[tuple[np.ndarray, dict[str, np.ndarray]]] | None,
                      sender: np.ndarray) -> int | None:
    """Return system*256+component of the first HEARTBEAT with a valid autopilot field."""
    if not heartbeat:
        return None
    idx = np.concatenate([i for i, _ in heartbeat])
    valid = np.concatenate([c['autopilot'] for _, c in heartbeat]) != _AUTOPILOT_INVALID
    return int(sender[np.min(idx[valid])]) if np.any(valid) else None


def _by_sender(name: str, groups: list[tuple[np.ndarray, dict[str, np.ndarray]]],
               sender: np.ndarray, autopilot: int | None,
               ) -> list[tuple[str, tuple[np.ndarray, dict[str, np.ndarray]]]]:
    """Split one message by (system, component): the autopilot first, then in order seen."""
    if len(groups) == 1:
        idx, cols = groups[0]
    else:  # v1 and v2 dialect versions of one message: union of columns in stream order
        idx = np.concatenate([i for i, _ in groups])
        order = np.argsort(idx, kind='stable')
        names = list(dict.fromkeys(c for _, g in groups for c in g))
        cols = {c: np.concatenate([g[c].astype(np.float64) if c in g and g[c].dtype != object
                                   else g.get(c, np.full(len(i), np.nan))
                                   for i, g in groups])[order] for c in names}
        idx = idx[order]
    src = sender[idx]
    uniq, first = np.unique(src, return_index=True)
    if len(uniq) == 1:
        return [(name, (idx, cols))]
    ranked = [int(u) for u in uniq[np.argsort(first, kind='stable')]]
    if autopilot in ranked:
        ranked.remove(autopilot)
        ranked.insert(0, autopilot)
    out = []
    for k, s in enumerate(ranked):
        rows = np.flatnonzero(src == s)
        out.append((name if k == 0 else f'{name}.{k}',
                    (idx[rows], {c: v[rows] for c, v in cols.items()})))
    return out


def _issues(frames: Frames, size: int) -> list[ImportIssue]:
    """Report dropped (bad CRC / bad prefix) bytes and a cut-off last record."""
    issues = []
    crc = (frames.kind == BAD) & (frames.msgid == CRC_FAILED)
    if np.any(crc):
        issues.append(ImportIssue('corrupt', f'{int(np.count_nonzero(crc))} MAVLink frames '
                                  f'({int(frames.length[crc].sum())} bytes) failed their checksum '
                                  '(CRC) and were dropped, as pymavlink drops them'))
    bad = (frames.kind == BAD) & ~crc
    if np.any(bad):
        issues.append(ImportIssue('corrupt', f'{int(np.count_nonzero(bad))} pieces of bad data '
                                  f'({int(frames.length[bad].sum())} bytes: no MAVLink start '
                                  'byte or a malformed header) were skipped, as pymavlink skips '
                                  'them'))
    if frames.leftover:
        issues.append(ImportIssue('truncated', f'the log ends inside a record; the last '
                                  f'{frames.leftover} of {size} bytes formed no message'))
    return issues


_PX4_MODES: Final = {1: 'MANUAL', 2: 'ALTCTL', 3: 'POSCTL', 5: 'ACRO', 6: 'OFFBOARD',
                     7: 'STABILIZED', 8: 'RATTITUDE'}
_PX4_AUTO: Final = {2: 'TAKEOFF', 3: 'LOITER', 4: 'MISSION', 5: 'RTL', 6: 'LAND', 7: 'RTGS',
                    8: 'FOLLOWME'}
_PX4_INT_TYPES: Final = {1: (0xFF, False), 2: (0xFF, True), 3: (0xFFFF, False),
                          4: (0xFFFF, True), 5: (0xFFFFFFFF, False), 6: (0xFFFFFFFF, True)}


def _flight_log(path: Path, topics: dict[str, pd.DataFrame], counts: dict[str, int],
                issues: list[ImportIssue], t0_us: float, mapping: Path | None) -> FlightLog:
    """Parameters (last PARAM_VALUE per id), messages, mode, channels and source of a tlog."""
    hb = topics.get('HEARTBEAT')
    autopilot = int(hb['autopilot'].iloc[0]) if hb is not None and len(hb) else None
    mav_type = int(hb['type'].iloc[0]) if hb is not None and len(hb) else None
    params = _parameters(topics.get('PARAM_VALUE'), px4=autopilot == 12)
    messages = _messages(topics)
    lines = list(messages['text'])
    family = family_from_mav_type(mav_type) if autopilot == 3 else None
    vehicle, n_motors = frame_from(params, lines, family) if family else (None, None)
    vehicle = vehicle or vehicle_of(mav_type)
    pwm = ardupilot_pwm_range(params, quadplane=vehicle == 'vtol')
    with np.errstate(over='ignore', invalid='ignore', divide='ignore'):  # damaged values: inf/NaN
        channels = build_channels(topics, mapping_table('tlog', mapping), n_motors=n_motors,
                                  pwm=pwm)
        if autopilot == 3:
            set_motors(channels, topics, 'SERVO_OUTPUT_RAW', 'servo{n}_raw', params,
                       n_motors, pwm)
        _battery_unknowns(channels, topics.get('SYS_STATUS'))
        speed = _esc_rpm(topics)
        if speed is not None:
            channels['rotor_speed'] = speed
        wrap_yaw(channels)
    if hb is not None and len(hb):
        channels['mode'] = _mode_changes(hb, autopilot, family)
    sitl = is_sitl(params, topics)
    plausible = 946_684_800e6 < t0_us < 4_102_444_800e6  # receive time 2000..2100
    start = datetime.fromtimestamp(t0_us * 1e-6, UTC) if plausible else None
    source = SourceInfo(format=LogFormat.TLOG.value, path=str(path),
                        autopilot={3: 'ardupilot', 12: 'px4'}.get(autopilot or -1),
                        vehicle=vehicle, sitl=sitl, start_time=start,
                        software=version_line(lines) or _autopilot_version(topics),
                        hardware=board_name(lines) or ('SITL' if sitl else None))
    return FlightLog(source=source, topics=topics, parameters=params, channels=channels,
                     messages=messages, issues=tuple(issues),
                     metadata={'message_counts': counts, 'mav_type': mav_type})


def _parameters(pv: pd.DataFrame | None, *, px4: bool) -> dict[str, float | int]:
    """Return the last PARAM_VALUE of each param_id (PX4 sends integers bit-cast to float)."""
    if pv is None or not len(pv):
        return {}
    names = pv['param_id'].to_numpy(dtype=object)
    _, last = np.unique(names[::-1], return_index=True)
    sel = np.sort(len(names) - 1 - last)
    value = pv['param_value'].to_numpy(dtype=np.float32)[sel]
    out: list[float | int] = value.astype(np.float64).tolist()
    if px4:  # MAV_PARAM_TYPE 1..6: integer bytes in the float's place
        bits = value.view(np.uint32).astype(np.int64)
        ptype = pv['param_type'].to_numpy()[sel]
        for code, (mask, signed) in _PX4_INT_TYPES.items():
            hit = np.flatnonzero(ptype == code)
            v = bits[hit] & mask
            v = np.where(signed & (v > mask >> 1), v - mask - 1, v)
            for i, x in zip(hit.tolist(), v.tolist(), strict=True):
                out[i] = int(x)
    return dict(zip(names[sel].tolist(), out, strict=True))


def _messages(topics: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """Return STATUSTEXT lines of every sender in time order; chunked texts are joined."""
    frames = [f for k, f in topics.items() if k.split('.')[0] == 'STATUSTEXT']
    if not frames:
        return empty_messages()
    st = pd.concat(frames).sort_index(kind='stable') if len(frames) > 1 else frames[0]
    text = st['text'].to_numpy(dtype=object)
    severity = st['severity'].to_numpy()
    t = st.index.to_numpy()
    if 'id' in st and np.any(st['id'].to_numpy() != 0):
        ids = st['id'].to_numpy()
        key = np.where(ids == 0, -np.arange(1, len(ids) + 1), ids)
        grouped = pd.DataFrame({'key': key, 't': t, 's': severity, 'text': text}).groupby(
            'key', sort=False).agg(t=('t', 'first'), s=('s', 'first'), text=('text', ''.join))
        t, severity, text = (grouped['t'].to_numpy(), grouped['s'].to_numpy(),
                             grouped['text'].to_numpy(dtype=object))
    return make_messages(t, syslog_severity(severity), 'STATUSTEXT', text)


def _mode_changes(hb: pd.DataFrame, autopilot: int | None, family: str | None) -> pd.DataFrame:
    """Return the autopilot's flight mode from HEARTBEAT custom_mode, one row per change."""
    mode = hb['custom_mode'].to_numpy().astype(np.int64)
    change = np.r_[True, mode[1:] != mode[:-1]]
    if autopilot == 12:
        main, sub = (mode[change] >> 16) & 0xFF, (mode[change] >> 24) & 0xFF
        names = [(_PX4_AUTO.get(int(s), 'AUTO') if m == 4 else _PX4_MODES.get(int(m), 'UNKNOWN'))
                 for m, s in zip(main, sub, strict=True)]
    else:
        table = MODES.get(family or 'copter', {})
        names = [table.get(int(v), f'MODE_{int(v)}') for v in mode[change]]
    return make_channel('mode', hb.index.to_numpy()[change],
                        {'mode': np.array(names, dtype=object)})


def _battery_unknowns(channels: dict[str, pd.DataFrame], status: pd.DataFrame | None) -> None:
    """SYS_STATUS marks an unknown voltage with UINT16_MAX and an unknown current with -1;
    a voltage that is always 0 means no battery monitor (the channel is dropped)."""
    bat = channels.get('battery')
    if bat is None or status is None or len(status) != len(bat):
        return
    volt = np.where(status['voltage_battery'].to_numpy() == 0xFFFF, np.nan, bat['voltage'])
    curr = np.where(status['current_battery'].to_numpy() == -1, np.nan, bat['current'])
    if not np.any(np.nan_to_num(volt) != 0):
        del channels['battery']
        return
    channels['battery'] = make_channel('battery', bat.index.to_numpy(),
                                       {'voltage': volt, 'current': curr})


def _esc_rpm(topics: dict[str, pd.DataFrame]) -> pd.DataFrame | None:
    """Rotor speed [rad/s] from ESC_TELEMETRY_1_TO_4 (m1..m4) and 5_TO_8 (m5..m8) rpm."""
    first = topics.get('ESC_TELEMETRY_1_TO_4')
    if first is None or not len(first):
        return None
    base = first.index.to_numpy()
    values = {f'm{j + 1}': first[f'rpm[{j}]'].to_numpy(np.float64) for j in range(4)}
    for block, group in enumerate(('5_TO_8', '9_TO_12'), start=1):
        more = topics.get(f'ESC_TELEMETRY_{group}')
        if more is None or len(more) < 2:
            break
        for j in range(4):
            values[f'm{4 * block + j + 1}'] = np.interp(base, more.index.to_numpy(),
                                                         more[f'rpm[{j}]'].to_numpy(np.float64))
    if not any(np.any(v != 0) for v in values.values()):
        return None
    return make_channel('rotor_speed', base, {k: v * RPM_TO_RAD_S for k, v in values.items()})


def _autopilot_version(topics: dict[str, pd.DataFrame]) -> str | None:
    """Return 'major.minor.patch' from AUTOPILOT_VERSION.flight_sw_version."""
    av = topics.get('AUTOPILOT_VERSION')
    if av is None or not len(av):
        return None
    v = int(av['flight_sw_version'].iloc[0])
    return f'{(v >> 24) & 0xFF}.{(v >> 16) & 0xFF}.{(v >> 8) & 0xFF}' if v else None
