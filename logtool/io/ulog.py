"""PX4 ULog -> FlightLog, decoded by logtool's own decoder (logtool.io.ulog_decoder).

Topics are decoded lazily, one at a time, on first access; their columns stay numpy arrays
until a DataFrame is asked for. pyulog remains the reference the decoder is tested against.
"""

from __future__ import annotations

import mmap
from collections.abc import Callable
from pathlib import Path
from typing import ClassVar, Final

import numpy as np

from logtool.errors import CorruptLogError, ImportIssue
from logtool.io.mapping import build_channels, builtin_mapping
from logtool.io.protocol import LogFormat
from logtool.io.ulog_decoder import MAGIC, TopicIndex, UlogFile, UnknownIncompatibleFlagError
from logtool.io.ulog_events import event_messages
from logtool.io.vehicle import vehicle_from_mav_type
from logtool.model.channels import RawChannel, channel_arrays
from logtool.model.flightlog import FlightLog, SourceInfo
from logtool.model.messages import (
    SEVERITIES,
    RawMessages,
    merge_message_arrays,
    message_arrays,
)
from logtool.model.pwm import PwmRange, px4_pwm_range
from logtool.model.timebase import (
    count_in,
    late_start,
    sample_rate,
    time_fence,
    time_outliers_each,
    to_seconds,
)
from logtool.model.topics import Topics

_HEADER_SIZE: Final = 16
# Files above this size are memory-mapped (a mapped file rewritten in place while its FlightLog
# still decodes topics lazily would fault; smaller files are simply read).
_MAP_ABOVE: Final = 256 << 20
_DEFAULT_KINDS: Final = {0: 'system', 1: 'current_setup'}  # ULog default-parameter bits
_LEVELS: Final = {48 + i: name for i, name in enumerate(SEVERITIES)}  # ASCII '0'..'7'
# PX4 vehicle_status.nav_state values (uORB vehicle_status.msg).
NAV_STATES: Final = {
    0: 'MANUAL', 1: 'ALTCTL', 2: 'POSCTL', 3: 'AUTO_MISSION', 4: 'AUTO_LOITER', 5: 'AUTO_RTL',
    6: 'POSITION_SLOW', 7: 'FREE5', 8: 'AUTO_LANDENGFAIL', 9: 'FREE3', 10: 'ACRO',
    11: 'FREE2', 12: 'DESCEND', 13: 'TERMINATION', 14: 'OFFBOARD', 15: 'STAB', 16: 'FREE1',
    17: 'AUTO_TAKEOFF', 18: 'AUTO_LAND', 19: 'AUTO_FOLLOW_TARGET', 20: 'AUTO_PRECLAND',
    21: 'ORBIT', 22: 'AUTO_VTOL_TAKEOFF',
}
class UlogReader:
    """Read PX4 ULog files (multi-instance topics, appended data, dropouts, nested ESC reports)."""

    format: ClassVar[LogFormat] = LogFormat.ULOG

    @staticmethod
    def sniff(path: Path, head: bytes) -> bool:
        """Recognise the ULog magic bytes."""
        return head.startswith(MAGIC[:7])

    def read(self, path: Path, *, mapping: Path | None = None) -> FlightLog:
        """Decode a ULog file; a truncated or corrupt tail becomes an ImportIssue."""
        del mapping
        size = path.stat().st_size
        if size < _HEADER_SIZE:
            raise CorruptLogError(path, f'{size} bytes is shorter than the 16-byte header')
        if size <= _MAP_ABOVE:
            data: bytes | mmap.mmap = path.read_bytes()
        else:  # mapped, not read: only the records decoded are copied, scanned pages released
            with path.open('rb') as fh:
                data = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            ulog = UlogFile(data)
        except (ValueError, UnknownIncompatibleFlagError) as err:
            raise CorruptLogError(path, str(err)) from err
        if not ulog.topics:
            raise CorruptLogError(path, 'no data messages could be decoded')
        t0 = int(ulog.start_timestamp)
        kept = [topic for topic in ulog.topics if topic.layout.timestamp_offset >= 0]
        skipped = [ImportIssue('skipped_topic', 'its format has no uint64 timestamp field, so '
                               'its samples have no time', topic=topic.key)
                   for topic in ulog.topics if topic.layout.timestamp_offset < 0]
        if not kept:
            raise CorruptLogError(path, 'no topic has a uint64 timestamp field')
        every, bounds = _seconds([ulog.timestamps(topic) for topic in kept], t0)
        clock = _Clock(ulog, {topic.key: every[a:b] for topic, a, b in zip(
            kept, bounds[:-1].tolist(), bounds[1:].tolist(), strict=True)}, every, bounds)
        issues = [*_damage(ulog, size, clock), *skipped]
        raw = {topic.key: (clock.times[topic.key], _loader(ulog, topic, t0)) for topic in kept}
        if clock.clamped:
            issues.append(clock.clamped)
        topics = Topics(raw, fence=clock.fence)
        params: dict[str, float | int | str] = ulog.initial_parameters  # FlightLog copies
        vehicle, n_rotors = vehicle_from_mav_type(params.get('MAV_TYPE'))
        n_rotors = int(params['CA_ROTOR_COUNT']) if params.get('CA_ROTOR_COUNT') else n_rotors
        pwm = px4_pwm_range(params)
        channels = build_channels(topics, builtin_mapping('ulog'), n_motors=n_rotors, pwm=pwm,
                                  raw=True)
        if 'motor' not in channels:
            motor = _motor_from_outputs(topics, pwm, n_rotors)
            if motor is not None:
                channels['motor'] = motor
        fifo = _gyro_from_fifo(topics)
        if fifo is not None and (
                'gyro_raw' not in channels
                or sample_rate(fifo.t) > 1.5 * sample_rate(channels['gyro_raw'].t)):
            channels['gyro_raw'] = fifo
        if 'rotor_speed' in channels:
            count = (topics.column('esc_status', 'esc_count')
                     if 'esc_count' in topics.columns('esc_status') else None)
            channels['rotor_speed'] = _valid_esc(channels['rotor_speed'], count)
            if not len(channels['rotor_speed']):
                del channels['rotor_speed']
        if 'vehicle_status' in topics and 'nav_state' in topics.columns('vehicle_status'):
            channels['mode'] = _mode_changes(topics.times('vehicle_status'),
                                             topics.column('vehicle_status', 'nav_state'))
        info = ulog.info
        hw = str(info.get('ver_hw', '')) or None
        source = SourceInfo(
            format=self.format.value, path=str(path), autopilot='px4', vehicle=vehicle,
            sitl=None if hw is None else 'SITL' in hw.upper(), start_time=None,
            software=_px4_version(info), hardware=hw)
        event = ({c: topics.column('event', c) for c in topics.columns('event')}, topics.times(
            'event')) if 'event' in topics else (None, None)
        messages = _from_start(merge_message_arrays(_messages(ulog, t0), event_messages(
            *event, ulog.info_multiple, issues)), issues)
        return FlightLog(source=source, topics=topics, parameters=params, channels=channels,
                         messages=messages, issues=tuple(issues),
                         metadata={'info': dict(info), 'default_parameters': {
                             _DEFAULT_KINDS.get(k, str(k)): v
                             for k, v in ulog.default_parameters.items()}, 'parameter_changes': [
                             (t, k, v) for (_, k, v), t in zip(
                                 ulog.changed_parameters, clock.at(ulog.changed_parameter_after),
                                 strict=True)]})


def _seconds(stamps: list[np.ndarray], t0: int) -> tuple[np.ndarray, np.ndarray]:
    """The topics' uint64 stamps [us] as s from the log start (timebase.to_seconds), end to
    end, and where each topic begins and ends (timebase.joined's bounds): one conversion for
    all topics (one per topic costs more on small topics); the topics' times are views."""
    bounds = np.zeros(len(stamps) + 1, dtype=np.int64)
    np.cumsum([len(s) for s in stamps], out=bounds[1:])
    return to_seconds(np.concatenate(stamps), scale=1e-6, t0=t0), bounds


def _loader(ulog: UlogFile, topic: TopicIndex, t0: int) -> Callable[[], dict[str, np.ndarray]]:
    """A closure decoding one topic's columns (all but 'timestamp') on first access."""
    return lambda: _topic_columns(ulog.columns(topic), t0)


class _Clock:
    """Topic times [s from log start] with the log's samples before the start placed at t = 0,
    and the dating of dropouts and parameter changes on that time base.

    PX4's logger writes each topic's last message when it subscribes, stamped when it was
    published (up to minutes before the logger started, e.g. a ping at -3.47 s): that is the
    value the topic held at the log start, so it is placed at t = 0 (as messages queued
    before the start are), with one 'clamped' issue naming the count. Time outliers
    (timebase.time_outliers: damaged stamps) are left for FlightLog to exclude, and nothing is
    moved when the samples lie far from t = 0 (a damaged start stamp: timebase.late_start).
    pyulog stamps a dropout or parameter change with the largest data stamp read so far, which
    one damaged stamp can push far past the log's end; here only stamps the fence keeps count.
    """

    def __init__(self, ulog: UlogFile, times: dict[str, np.ndarray], every: np.ndarray,
                 bounds: np.ndarray) -> None:
        """Args: times: topic key -> times [s], views of `every`, the topics' times end to
        end (topic i is every[bounds[i]:bounds[i + 1]], as timebase.joined)."""
        self._ulog = ulog
        self.times = times
        self.clamped: ImportIssue | None = None
        self._max: dict[str, np.ndarray] = {}  # running maximum of the kept times, per topic
        fence = time_fence(times.values())
        ends = every[bounds[1:][np.diff(bounds) > 0] - 1].tolist()
        self.fence = fence  # of the times as decoded (FlightLog's outlier check reuses it)
        if fence is None or not ends or late_start(fence.start, max(ends)):
            return
        # the topics with early samples found at once; those less their time outliers clamped
        keys = list(times)
        counts, earliest = {}, 0.0
        hit = np.flatnonzero(count_in(every < 0.0, bounds)).tolist()
        for i, out in zip(hit, time_outliers_each([times[keys[i]] for i in hit], fence),
                          strict=True):
            t = times[keys[i]]
            early = t < 0.0
            if out is not None:
                early &= ~out
            n = int(early.sum())
            if n:
                counts[keys[i]] = n
                earliest = min(earliest, float(t[early].min()))
                times[keys[i]] = np.where(early, 0.0, t)
        if counts:
            listed = ', '.join(f'{k} {n}' for k, n in list(counts.items())[:5])
            more = ', ...' if len(counts) > 5 else ''
            self.clamped = ImportIssue(
                'clamped', f'{sum(counts.values())} sample(s) of {len(counts)} topic(s) '
                f'({listed}{more}) stamped before the log start (earliest {earliest:.3f} s: '
                'messages published before the logger started, which it writes when it '
                'subscribes, or stamps that never advance) placed at t = 0', t=0.0)

    def at(self, after: list[int]) -> list[float]:
        """Times [s] of the latest sample read at or before each file offset in `after` (the
        payload start of a data message; -1: none), damaged stamps excluded; 0 before any."""
        query = np.asarray(after, dtype=np.int64)
        best = np.zeros(len(query))
        if not len(query):
            return []
        last = int(query.max())
        for topic in self._ulog.topics:
            t = self.times.get(topic.key)
            if t is None or not len(t) or topic.offsets[0] > last:
                continue
            i = np.searchsorted(topic.offsets, query, side='right')
            seen = i > 0
            best[seen] = np.maximum(best[seen], self._running(topic.key)[i[seen] - 1])
        return best.tolist()

    def _running(self, key: str) -> np.ndarray:
        if not self._max:  # the topics' time outliers found at once (most topics have none)
            outliers = (time_outliers_each(list(self.times.values()), self.fence)
                        if self.fence is not None else [None] * len(self.times))
            for (k, t), out in zip(self.times.items(), outliers, strict=True):
                if out is None and (self.fence is not None or np.isfinite(t).all()):
                    self._max[k] = np.maximum.accumulate(t)  # no outlier: every time finite
                else:
                    ok = np.isfinite(t) if out is None else np.isfinite(t) & ~out
                    self._max[k] = np.maximum.accumulate(np.where(ok, t, 0.0))
        return self._max[key]


def _px4_version(info: dict[str, object]) -> str | None:
    """Decode ver_sw_release (0xMMmmpptt: major, minor, patch, type) as 'v1.9.0-beta'."""
    release = info.get('ver_sw_release')
    if not isinstance(release, int) or release <= 0:
        return str(info['ver_sw']) if info.get('ver_sw') else None
    kind = release & 0xFF
    suffix = ('' if kind == 255 else '-rc' if kind >= 192 else '-beta' if kind >= 128
              else '-alpha' if kind >= 64 else '-dev')
    return f'v{release >> 24 & 0xFF}.{release >> 16 & 0xFF}.{release >> 8 & 0xFF}{suffix}'


def _topic_columns(fields: dict[str, np.ndarray], t0: int) -> dict[str, np.ndarray]:
    columns = dict(fields)
    del columns['timestamp']  # the topic's times (see _Clock)
    ts = columns.get('timestamp_sample')  # the sensor sampling time; 0 where the driver sets none
    if ts is not None and ts.dtype.kind == 'u':  # 0 (unset) -> NaN, as np.where(ts > 0, ...)
        seconds = to_seconds(ts, scale=1e-6, t0=t0)
        seconds[ts == 0] = np.nan
        columns['timestamp_sample'] = seconds
    elif ts is not None:
        columns['timestamp_sample'] = np.where(ts > 0, to_seconds(ts, scale=1e-6, t0=t0), np.nan)
    return columns


def _damage(ulog: UlogFile, size: int, clock: _Clock) -> list[ImportIssue]:
    issues = [ImportIssue('dropout', f'{d.duration} ms of data lost by the logger', t=t)
              for d, t in zip(ulog.dropouts, clock.at(ulog.dropout_after), strict=True)]
    if ulog.file_corruption:
        where = ', '.join(f'byte {o}: {what}' for o, what in ulog.corruption[:3])
        more = f' (+{len(ulog.corruption) - 3} more)' if len(ulog.corruption) > 3 else ''
        issues.append(ImportIssue('corrupt', 'corrupt messages were skipped and the decoder '
                                  f'resynced ({where}{more})' if where else
                                  'corrupt messages were skipped (the decoder resynced)'))
    elif ulog.stream_end != size:
        issues.append(ImportIssue(
            'truncated', f'file ends inside a message ({size - ulog.stream_end} bytes left '
            'undecoded)', t=clock.at([size])[0]))
    return issues


UAVCAN_MAX: Final = 8191.0  # UAVCAN ESC raw command range 0..8191


def _motor_from_outputs(topics: Topics, pwm: PwmRange, n_rotors: int | None
                        ) -> RawChannel | None:
    """Normalised motor commands from the busiest actuator_outputs instance (legacy PX4).

    Instances are main PWM, aux PWM or UAVCAN; the motors are on the instance with at least n
    outputs (`noutputs`, where logged) whose first n outputs each move: the largest of their
    smallest spread over time. An instance driving fewer channels pads the rest with zeros,
    which a spread over all values took for motion (toopazo's octo-coax: the 4-output aux
    instance, held at 1500 us, over the 8 motors of the main one). PWM [us] uses the PWM range
    parameters; values above 2500 are UAVCAN raw commands (0..8191).
    """
    n = n_rotors or 4
    best, best_spread = None, 0.0
    cols = [f'output[{i}]' for i in range(n)]
    for key in topics:
        if key.split('.')[0] != 'actuator_outputs' or not set(cols) <= set(topics.columns(key)):
            continue
        if 'noutputs' in topics.columns(key) and len(topics.times(key)) and \
                np.nanmax(topics.column(key, 'noutputs')) < n:
            continue
        values = np.column_stack([topics.column(key, c) for c in cols]).astype(np.float64)
        spread = float(np.min(np.nanstd(values, axis=0))) if len(values) > 1 else 0.0
        if spread > best_spread:
            best, best_spread = (topics.times(key), values), spread
    if best is None:
        return None
    t, values = best
    if np.nanmax(values) > 2500.0:
        norm = np.clip(values / UAVCAN_MAX, 0.0, 1.0)
    else:
        norm = np.column_stack([pwm.normalize(values[:, i], i) for i in range(n)])
    return channel_arrays('motor', t, {f'm{i + 1}': norm[:, i] for i in range(n)})


def _gyro_from_fifo(topics: Topics) -> RawChannel | None:
    """The first gyro's every sample [rad/s] from sensor_gyro_fifo (PX4 v1.11+, the IMU FIFO
    logging profile): each message holds `samples` int16 counts per axis, `dt` [us] apart, the
    last at timestamp_sample; rad/s = count x scale, axes as the message gives them (FRD board
    frame). None without the topic or a usable message."""
    key = 'sensor_gyro_fifo'
    need = ('timestamp_sample', 'dt', 'scale', 'samples', 'x[0]', 'y[0]', 'z[0]')
    if key not in topics or not set(need) <= set(topics.columns(key)):
        return None
    cols = topics.columns(key)
    width = sum(1 for k in range(64) if f'x[{k}]' in cols)
    ts = np.asarray(topics.column(key, 'timestamp_sample'), np.float64)
    dt = np.asarray(topics.column(key, 'dt'), np.float64) * 1e-6
    scale = np.asarray(topics.column(key, 'scale'), np.float64)
    n = np.clip(np.asarray(topics.column(key, 'samples'), np.int64), 0, width)
    # a damaged stamp (not within a second of the message's own time) drops the message
    near = np.abs(ts - np.asarray(topics.times(key), np.float64)) <= 1.0
    ok = np.isfinite(ts) & near & (dt > 0) & (scale > 0) & (n > 0)
    if not ok.any():
        return None
    k = np.arange(width)
    use = ok[:, None] & (k[None, :] < n[:, None])
    t = (ts[:, None] + (k[None, :] - (n[:, None] - 1)) * dt[:, None])[use]
    axes = {a: (np.column_stack([np.asarray(topics.column(key, f'{a}[{j}]'), np.float64)
                                 for j in range(width)]) * scale[:, None])[use] for a in 'xyz'}
    order = np.argsort(t, kind='stable')
    return channel_arrays('gyro_raw', t[order], {a: v[order] for a, v in axes.items()})


def _valid_esc(rotor: RawChannel, esc_count: np.ndarray | None) -> RawChannel:
    """Keep only reports with ESCs online (esc_count > 0) and columns of reporting ESCs."""
    if esc_count is not None:
        online = esc_count > 0
        if not online.all():
            rotor = rotor.select(online)
        n = int(esc_count.max()) if len(esc_count) else 0
        cols = tuple(c for c in rotor.labels if int(c[1:]) <= n)
        if len(cols) < len(rotor.labels):
            rotor = rotor.select(labels=cols)
    return rotor


def _mode_changes(t: np.ndarray, nav: np.ndarray) -> RawChannel:
    """One row per change of PX4's vehicle_status.nav_state, named."""
    change = np.r_[True, nav[1:] != nav[:-1]]
    names = np.array([NAV_STATES.get(int(v), f'NAV_STATE_{int(v)}') for v in nav[change]],
                     dtype=object)
    return channel_arrays('mode', t[change], {'mode': names})


def _messages(ulog: UlogFile, t0: int) -> RawMessages:
    logged = list(ulog.logged_messages)
    for tagged in ulog.logged_messages_tagged.values():
        logged.extend(tagged)
    logged.sort(key=lambda m: m.timestamp)
    t = np.array([(int(m.timestamp) - t0) * 1e-6 for m in logged], dtype=np.float64)
    return message_arrays(t, [_LEVELS.get(m.log_level, 'info') for m in logged],  # PX4 texts
                          'logged_message', [m.message.strip() for m in logged])  # end in tabs


def _from_start(messages: RawMessages, issues: list[ImportIssue]) -> RawMessages:
    """Messages stamped before the log start placed at t = 0, with one issue.

    t0 stays the header time stamp (the logger's start, the time base of every topic and of
    pyulog), so topic times are unchanged; a text or event PX4 queued before the logger started
    (e.g. 'Kill-switch disengaged' at boot) cannot be before the start of the log.
    """
    t = messages.t
    early = t < 0
    if not early.any():
        return messages
    issues.append(ImportIssue('clamped', f'{int(early.sum())} message(s) stamped before the '
                              f'log start (earliest {t[early].min():.3f} s, queued before the '
                              'logger started) placed at t = 0', topic='messages', t=0.0))
    return RawMessages(np.maximum(t, 0.0), messages.severity, messages.source, messages.text)
