"""Legacy PX4 sdlog2 logs (.px4log, PX4 before ULog) -> FlightLog.

sdlog2 writes DataFlash-framed messages (`A3 95 <type> <body>`, FMT records first), so the framing
and the column decoding are logtool/io/dataflash.py's, and values equal pymavlink's DFReader.
What differs is the clock: sdlog2 messages carry no timestamp; a TIME record (StartTime, the
boot clock [us]) precedes each batch, and every message takes the latest TIME before it, as
pymavlink's DFReaderClock_px4 does. Units are the uORB topics' SI units (see
mappings/px4log.toml).
"""

from __future__ import annotations

import re
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import ClassVar, Final

import numpy as np

from logtool.errors import CorruptLogError, ImportIssue
from logtool.io.ardupilot import mapping_table, param_int, position_from_geodetic
from logtool.io.dataflash import (
    MAGIC,
    DecodedType,
    build_topics,
    decode_types,
    fill_seconds,
    formats,
    issue_times,
    parameters,
)
from logtool.io.dataflash_scan import scan
from logtool.io.filemap import map_file
from logtool.io.mapping import build_channels
from logtool.io.protocol import LogFormat
from logtool.io.ulog import NAV_STATES
from logtool.io.vehicle import vehicle_from_mav_type
from logtool.model.channels import RawChannel, channel_arrays
from logtool.model.flightlog import FlightLog, SourceInfo
from logtool.model.messages import message_arrays
from logtool.model.pwm import px4_pwm_range
from logtool.model.topics import Topics

SNIFF_BYTES: Final = 1 << 16  # the FMT records come first: 65 of them fill about 6 kB
_FMT_RE: Final = re.compile(rb'\xa3\x95\x80(.)(.)(.{4})(.{16})(.{64})', re.DOTALL)
# Message names only sdlog2 uses (ArduPilot's ATT/IMU/RC/STAT carry a TimeUS/TimeMS column).
SDLOG2_NAMES: Final = frozenset({'ATSP', 'ARSP', 'OUT0', 'LPOS', 'LPSP', 'GPOS', 'ATTC', 'EST0',
                                 'GVSP', 'CTS', 'TEL0'})
# vehicle_status.nav_state of the sdlog2 era (PX4 1.4 - 1.7) where later releases renamed it.
NAV_STATES_SDLOG2: Final = {**NAV_STATES, 6: 'AUTO_RCRECOVER', 7: 'AUTO_RTGS',
                            9: 'AUTO_LANDGPSFAIL', 11: 'UNUSED', 16: 'RATTITUDE'}
_DAY_US: Final = 86_400_000_000


def looks_like_sdlog2(head: bytes) -> bool:
    """Return True if the FMT records at the start of `head` are sdlog2's, not ArduPilot's.

    sdlog2 defines TIME(StartTime) and messages without a TimeUS/TimeMS column, and does not
    begin with the FMT record describing FMT itself, which every ArduPilot log writes first.
    """
    records = []
    for m in _FMT_RE.finditer(head):
        name = m.group(3).split(b'\0', 1)[0].decode('latin-1')
        columns = m.group(5).split(b'\0', 1)[0].decode('latin-1').split(',')
        records.append((m.group(1)[0], name, columns))
    if not records:
        return False
    if any('TimeUS' in cols or 'TimeMS' in cols for _, _, cols in records):
        return False
    if any(name == 'TIME' and cols[:1] == ['StartTime'] for _, name, cols in records):
        return True
    names = {name for _, name, _ in records}
    return records[0][0] != 0x80 and len(names & SDLOG2_NAMES) >= 2


class Px4logReader:
    """Read PX4 sdlog2 binary logs (.px4log, .bin from PX4 1.x before ULog)."""

    format: ClassVar[LogFormat] = LogFormat.PX4LOG

    @staticmethod
    def sniff(path: Path, head: bytes) -> bool:
        """Recognise the 0xA3 0x95 header with sdlog2's FMT records (TIME.StartTime)."""
        if not head.startswith(MAGIC):
            return False
        if path.is_file():
            with path.open('rb') as fh:
                head = fh.read(min(SNIFF_BYTES, path.stat().st_size))
        return looks_like_sdlog2(head)

    def read(self, path: Path, *, mapping: Path | None = None) -> FlightLog:
        """Decode a .px4log; damage after a valid start becomes ImportIssues.

        Raises:
            CorruptLogError: no DataFlash-framed message, or no TIME record to give them a time.
        """
        buf = map_file(path)
        pos, types, issues = scan(buf, path)
        decoded, n = decode_types(buf, pos, types), len(pos)
        del buf, pos, types
        t_msg, clock_issues = _clock(path, decoded, n)
        issues = issue_times(issues, t_msg) + clock_issues
        fmts = formats(decoded)
        topics, instances = build_topics(decoded, t_msg)
        del t_msg
        params, changes, _ = parameters(topics)
        vehicle, n_motors = vehicle_from_mav_type(param_int(params, 'MAV_TYPE'))
        with np.errstate(over='ignore', invalid='ignore', divide='ignore'):  # damaged values
            channels = build_channels(topics, mapping_table('px4log', mapping),
                                      n_motors=n_motors, pwm=px4_pwm_range(params), raw=True)
            if n_motors is None:  # OUT0 also drives servos: motors only for a known frame
                channels.pop('motor', None)
            if 'position' not in channels and 'GPOS' in topics:
                gpos = position_from_geodetic(topics, 'GPOS', 'Lat', 'Lon', 'Alt')
                if gpos is not None:
                    channels['position'] = gpos
        mode = _mode_changes(topics)
        if mode is not None:
            channels['mode'] = mode
        arch = _first_text(topics, 'VER', 'Arch')
        git = _first_text(topics, 'VER', 'FwGit')
        source = SourceInfo(format=self.format.value, path=str(path), autopilot='px4',
                            vehicle=vehicle, sitl=None if arch is None else 'SITL' in arch.upper(),
                            start_time=_start_time(topics),
                            software=f'PX4 {git}' if git else None, hardware=arch)
        return FlightLog(source=source, topics=topics, parameters=params, channels=channels,
                         messages=message_arrays([], [], [], []), issues=tuple(issues),
                         metadata={'parameter_changes': changes, 'formats': fmts,
                                   'instance_fields': instances})


def _clock(path: Path, decoded: list[DecodedType], n: int,
           ) -> tuple[np.ndarray, list[ImportIssue]]:
    """Return every message's time [s] from the first TIME record, and clock issues.

    A message takes the StartTime of the latest TIME record at or before it (the first TIME for
    the FMT/VER/PARM header before any). TIME values that are out of range, more than a day from
    the median, or out of order with both neighbours (damage) are skipped and reported.

    Raises:
        CorruptLogError: no usable TIME record.
    """
    parts = [d for d in decoded if d.fmt.name == 'TIME' and 'StartTime' in d.columns
             and d.columns['StartTime'].dtype.kind in 'iu']
    index = np.concatenate([d.index for d in parts]) if parts else np.empty(0, np.int64)
    raw = (np.concatenate([d.columns['StartTime'] for d in parts]).astype(np.uint64)
           if parts else np.empty(0, np.uint64))
    order = np.argsort(index, kind='stable')
    index, raw = index[order], raw[order]
    ok = raw < np.uint64(2**62)
    value = np.where(ok, raw, 0).astype(np.int64)
    if np.any(ok):
        ok &= np.abs(value - int(np.median(value[ok]))) < _DAY_US
    if np.count_nonzero(ok) >= 3:
        v = value[ok]
        prev, nxt = np.r_[v[0], v[:-1]], np.r_[v[1:], v[-1]]
        ok[np.flatnonzero(ok)] = (prev <= v) & (v <= nxt)
    if not np.any(ok):
        raise CorruptLogError(path, 'no sdlog2 TIME record (StartTime) gives the messages a '
                              'time')
    stamp = np.full(n, -1, dtype=np.int64)
    stamp[index[ok]] = value[ok]
    t = fill_seconds(stamp, 1e-6, monotone=True)
    issues = []
    bad = int(np.count_nonzero(~ok))
    if bad:
        first = int(index[np.flatnonzero(~ok)[0]])
        issues.append(ImportIssue('corrupt', f'{bad} of {len(ok)} TIME records held an '
                                  'implausible StartTime and were skipped (the messages after '
                                  'each keep the time before it)', topic='TIME',
                                  t=float(t[first])))
    return t, issues


def _has(topics: Topics, key: str, column: str) -> bool:
    return key in topics and column in topics.columns(key) and len(topics.times(key)) > 0


def _mode_changes(topics: Topics) -> RawChannel | None:
    """Return the flight mode from STAT.NavState (vehicle_status.nav_state), one row per change."""
    if not _has(topics, 'STAT', 'NavState'):
        return None
    nav = np.asarray(topics.column('STAT', 'NavState')).astype(np.int64)
    change = np.r_[True, nav[1:] != nav[:-1]]
    names = [NAV_STATES_SDLOG2.get(int(v), f'NAV_STATE_{int(v)}') for v in nav[change]]
    return channel_arrays('mode', topics.times('STAT')[change],
                          {'mode': np.array(names, dtype=object)})


def _first_text(topics: Topics, key: str, column: str) -> str | None:
    if not _has(topics, key, column):
        return None
    value = topics.column(key, column)[0]
    return value.strip() if isinstance(value, str) and value.strip() else None


def _start_time(topics: Topics) -> datetime | None:
    """Return the UTC time of t = 0 from the first GPS record with a GPSTime [us UTC]."""
    if 'GPS' not in topics or 'GPSTime' not in topics.columns('GPS'):
        return None
    stamp = topics.column('GPS', 'GPSTime')
    ok = np.flatnonzero((stamp > 946_684_800_000_000) & (stamp < 4_102_444_800_000_000))
    if not len(ok):
        return None
    i = ok[0]
    utc = datetime(1970, 1, 1, tzinfo=UTC) + timedelta(microseconds=int(stamp[i]))
    return utc - timedelta(seconds=float(topics.times('GPS')[i]))
