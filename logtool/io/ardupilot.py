"""Shared ArduPilot facts: DataFlash format codes, flight-mode names, frames, versions, PWM ranges.

Used by the DataFlash binary (.bin) and text (.log) readers and by the MAVLink .tlog reader.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np

from logtool._params import param_int
from logtool.io.mapping import (
    Mapping_,
    build_channels,
    builtin_mapping,
    load_mapping_file,
    parse_mapping,
)
from logtool.io.vehicle import ARDUPILOT_FRAME_CLASSES, vehicle_from_mav_type
from logtool.model.channels import RawChannel, channel_arrays
from logtool.model.flightlog import SourceInfo
from logtool.model.pwm import PwmRange, ardupilot_pwm_range
from logtool.model.timebase import interp_linear
from logtool.model.topics import Topics

if TYPE_CHECKING:
    import pandas as pd

    Channel = RawChannel | pd.DataFrame

# DataFlash format character -> (numpy dtype, sub-array length); pymavlink FORMAT_TO_STRUCT.
FORMAT_DTYPES: Final[dict[str, tuple[str, int]]] = {
    'a': ('<i2', 32), 'b': ('i1', 0), 'B': ('u1', 0), 'g': ('<f2', 0), 'h': ('<i2', 0),
    'H': ('<u2', 0), 'i': ('<i4', 0), 'I': ('<u4', 0), 'f': ('<f4', 0), 'n': ('S4', 0),
    'N': ('S16', 0), 'Z': ('S64', 0), 'c': ('<i2', 0), 'C': ('<u2', 0), 'e': ('<i4', 0),
    'E': ('<u4', 0), 'L': ('<i4', 0), 'd': ('<f8', 0), 'M': ('i1', 0), 'q': ('<i8', 0),
    'Q': ('<u8', 0),
}
# Format characters whose stored integer is scaled (centi-units, 1e-7 degrees).
MULTIPLIERS: Final[dict[str, float]] = {'c': 0.01, 'C': 0.01, 'e': 0.01, 'E': 0.01, 'L': 1e-7}
STRING_CODES: Final = frozenset('nNZ')
INTEGER_CODES: Final = frozenset('bBhHiIMqQ')
FLOAT_CODES: Final = frozenset('fdgcCeEL')
# Fallback instance fields for logs without FMTU (integer fields only: PIDR.I is a float term).
INSTANCE_NAMES: Final = ('I', 'Instance', 'C')
FMT_TYPE: Final = 0x80

COPTER_MODES: Final = {
    0: 'STABILIZE', 1: 'ACRO', 2: 'ALT_HOLD', 3: 'AUTO', 4: 'GUIDED', 5: 'LOITER', 6: 'RTL',
    7: 'CIRCLE', 8: 'POSITION', 9: 'LAND', 10: 'OF_LOITER', 11: 'DRIFT', 13: 'SPORT', 14: 'FLIP',
    15: 'AUTOTUNE', 16: 'POSHOLD', 17: 'BRAKE', 18: 'THROW', 19: 'AVOID_ADSB', 20: 'GUIDED_NOGPS',
    21: 'SMART_RTL', 22: 'FLOWHOLD', 23: 'FOLLOW', 24: 'ZIGZAG', 25: 'SYSTEMID', 26: 'AUTOROTATE',
    27: 'AUTO_RTL', 28: 'TURTLE', 29: 'RATE_ACRO'}
PLANE_MODES: Final = {
    0: 'MANUAL', 1: 'CIRCLE', 2: 'STABILIZE', 3: 'TRAINING', 4: 'ACRO', 5: 'FBWA', 6: 'FBWB',
    7: 'CRUISE', 8: 'AUTOTUNE', 10: 'AUTO', 11: 'RTL', 12: 'LOITER', 13: 'TAKEOFF',
    14: 'AVOID_ADSB', 15: 'GUIDED', 16: 'INITIALISING', 17: 'QSTABILIZE', 18: 'QHOVER',
    19: 'QLOITER', 20: 'QLAND', 21: 'QRTL', 22: 'QAUTOTUNE', 23: 'QACRO', 24: 'THERMAL',
    25: 'LOITERALTQLAND', 26: 'AUTOLAND'}
ROVER_MODES: Final = {
    0: 'MANUAL', 1: 'ACRO', 2: 'LEARNING', 3: 'STEERING', 4: 'HOLD', 5: 'LOITER', 6: 'FOLLOW',
    7: 'SIMPLE', 8: 'DOCK', 9: 'CIRCLE', 10: 'AUTO', 11: 'RTL', 12: 'SMART_RTL', 15: 'GUIDED',
    16: 'INITIALISING'}
SUB_MODES: Final = {0: 'STABILIZE', 1: 'ACRO', 2: 'ALT_HOLD', 3: 'AUTO', 4: 'GUIDED', 7: 'CIRCLE',
                    9: 'SURFACE', 16: 'POSHOLD', 19: 'MANUAL'}
MODES: Final = {'copter': COPTER_MODES, 'plane': PLANE_MODES, 'rover': ROVER_MODES,
                'sub': SUB_MODES}
# MAV_TYPE -> ArduPilot firmware family (for HEARTBEAT custom_mode names).
MAV_TYPE_FAMILY: Final = {1: 'plane', 2: 'copter', 3: 'copter', 4: 'copter', 10: 'rover',
                          11: 'rover', 12: 'sub', 13: 'copter', 14: 'copter', 15: 'copter',
                          16: 'rover', 19: 'plane', 20: 'plane', 21: 'plane', 22: 'plane',
                          23: 'plane', 24: 'plane', 25: 'plane', 29: 'copter', 35: 'copter'}

# 'Frame: NAME/TYPE' text (AP_Motors::get_frame_string) -> FRAME_CLASS.
_FRAME_NAMES: Final = {'QUAD': 1, 'HEXA': 2, 'OCTA': 3, 'OCTAQUAD': 4, 'OCTA_QUAD': 4, 'Y6': 5,
                       'HELI': 6, 'TRI': 7, 'SINGLE': 8, 'COAX': 9, 'TAILSITTER': 10,
                       'HELI_DUAL': 11, 'DODECA_HEXA': 12, 'DODECAHEXA': 12, 'HELI_QUAD': 13,
                       'DECA': 14}
_VERSION_RE: Final = re.compile(
    r'^(?:Ardu|APM:)(Copter|Plane|Rover|Sub|Heli|Tracker)\b.*?V?\d+\.\d+', re.IGNORECASE)
_BLIMP_RE: Final = re.compile(r'^Blimp\b.*?\d+\.\d+')
_BOARD_RE: Final = re.compile(r'^(\S+) [0-9A-F]{8} [0-9A-F]{8} [0-9A-F]{8}\b')
_FRAME_RE: Final = re.compile(r'^Frame: ?([A-Za-z0-9_]+)')
MOTOR_FUNCTIONS: Final = (*range(33, 41), *range(82, 86))  # SERVOn_FUNCTION Motor1..Motor12


def apply_multiplier(raw: np.ndarray, mult: float) -> np.ndarray:
    """Scale a stored integer the way pymavlink does (divide by 1/mult for mult < 1) [float64]."""
    values = raw.astype(np.float64)
    if 0.0 < mult < 1.0:
        return values / (1.0 / mult)
    return values * mult


_QUIET: Final = {2: (np.uint16, 0x7C00, 0x03FF, 0x0200), 4: (np.uint32, 0x7F800000, 0x007FFFFF,
                                                           0x00400000),
                 8: (np.uint64, 0x7FF0000000000000, 0x000FFFFFFFFFFFFF, 0x0008000000000000)}


def quiet_nans(values: np.ndarray) -> np.ndarray:
    """Return floats with signalling NaNs made quiet (as a C cast to double makes them).

    Damaged bytes can hold signalling NaNs; numpy warns when it converts one, so they are quieted
    once, at the importer boundary. Other values and dtypes pass through unchanged.
    """
    if values.dtype.kind != 'f' or values.dtype.itemsize not in _QUIET:
        return values
    utype, exponent, mantissa, quiet = _QUIET[values.dtype.itemsize]
    bits = np.ascontiguousarray(values).view(utype)
    signalling = ((bits & exponent) == exponent) & ((bits & mantissa) != 0) & ((bits & quiet) == 0)
    if not np.any(signalling):
        return values
    fixed = bits.copy()
    fixed[signalling] |= utype(quiet)
    return fixed.view(values.dtype)


def _df_string(raw: bytes) -> str:
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError:
        text = raw.decode('ISO-8859-1')
    return text.split('\0', 1)[0]


def decode_df_strings(raw: np.ndarray) -> np.ndarray:
    """Decode fixed-width byte strings as pymavlink does: UTF-8 (else Latin-1), cut at NUL."""
    if raw.size == 0:
        return np.empty(0, dtype=object)
    uniq, inverse = np.unique(raw, return_inverse=True)
    table = np.array([_df_string(b) for b in uniq.tolist()], dtype=object)
    return table[inverse.ravel()]


def null_term(raw: bytes) -> str:
    """Decode a FMT name/format/columns field as pymavlink's null_term does."""
    return raw.decode(errors='backslashreplace').split('\0', 1)[0]


@dataclass(frozen=True, slots=True)
class DfFormat:
    """One FMT record.

    Attributes:
        type: Message type id (header byte 3).
        name: Message name, e.g. 'IMU'.
        length: Message length [bytes], 3-byte header included.
        format: Format characters, one per field.
        columns: Column names, one per field.
    """

    type: int
    name: str
    length: int
    format: str
    columns: tuple[str, ...]

    def fields(self) -> list[tuple[str, int]]:
        """Return (column, field index) per accessible column; a repeated name takes the last."""
        last = {col: i for i, col in enumerate(self.columns) if col and i < len(self.format)}
        return list(last.items())

    def dtype(self) -> np.dtype:
        """Return the structured little-endian dtype of one message body (fields f0..fN)."""
        spec = []
        for i, code in enumerate(self.format):
            base, count = FORMAT_DTYPES[code]
            spec.append((f'f{i}', base, (count,)) if count else (f'f{i}', base))
        return np.dtype(spec)

    def time_field(self) -> tuple[str, float] | None:
        """Return (column, seconds per unit) of the log clock in this message, if it has one."""
        fields = dict(self.fields())  # a repeated column name is its last field
        if 'TimeUS' in fields and self.format[fields['TimeUS']] in INTEGER_CODES | FLOAT_CODES:
            return 'TimeUS', 1e-6
        if (self.columns and self.columns[0] == 'TimeMS' and 'TimeMS' in fields
                and self.format[fields['TimeMS']] in INTEGER_CODES | FLOAT_CODES):
            return 'TimeMS', 1e-3
        return None

    def fallback_instance(self) -> str | None:
        """Return the instance column of a log without FMTU (an integer I, Instance or C)."""
        for name, i in self.fields():
            if name in INSTANCE_NAMES and self.format[i] in 'bBhH':
                return name
        return None


def family_from_text(lines: Iterable[str]) -> str | None:
    """Return 'copter', 'plane', 'rover', 'sub', 'blimp' or 'tracker' from a version line."""
    for line in lines:
        m = _VERSION_RE.match(line)
        if m:
            word = m.group(1).lower()
            return 'copter' if word == 'heli' else word
        if _BLIMP_RE.match(line):
            return 'blimp'
    return None


def version_line(lines: Iterable[str]) -> str | None:
    """Return the first firmware version line, e.g. 'ArduCopter V4.1.3 (2fb939a1)'."""
    return next((line.strip() for line in lines
                 if _VERSION_RE.match(line) or _BLIMP_RE.match(line)), None)


def board_name(lines: Iterable[str]) -> str | None:
    """Return the board name from a serial-number line: NAME and three 8-digit hex words."""
    for line in lines:
        m = _BOARD_RE.match(line)
        if m:
            return m.group(1)
    return None


def frame_from(params: Mapping[str, float | int | str], lines: Iterable[str],
               family: str | None) -> tuple[str | None, int | None]:
    """Return (vehicle name, motor count) from FRAME_CLASS (Q_FRAME_CLASS) or a 'Frame:' line.

    Copter 3.4 and older have no FRAME_CLASS (their FRAME parameter is the frame *type*); the
    firmware's 'Frame: QUAD' line gives the class.
    """
    quadplane = family == 'plane' and param_int(params, 'Q_ENABLE') == 1
    frame_class = param_int(params, 'Q_FRAME_CLASS' if quadplane else 'FRAME_CLASS')
    if not frame_class:
        for line in lines:
            m = _FRAME_RE.match(line)
            if m and m.group(1).upper() in _FRAME_NAMES:
                frame_class = _FRAME_NAMES[m.group(1).upper()]
                break
    vehicle, n_motors = ARDUPILOT_FRAME_CLASSES.get(frame_class or -1, (None, None))
    if family == 'plane':
        return ('vtol' if quadplane else 'fixed_wing'), n_motors if quadplane else None
    if family in {'rover', 'sub', 'blimp', 'tracker'}:
        names = {'rover': 'rover', 'sub': 'submarine', 'blimp': 'blimp', 'tracker': 'tracker'}
        return names[family], None
    return vehicle, n_motors


def family_from_mav_type(mav_type: object) -> str | None:
    """Return the ArduPilot firmware family for a HEARTBEAT MAV_TYPE."""
    try:
        return MAV_TYPE_FAMILY.get(int(mav_type))  # type: ignore[call-overload]
    except (TypeError, ValueError):
        return None


def vehicle_of(mav_type: object) -> str | None:
    """Return the vehicle name for a MAV_TYPE."""
    return vehicle_from_mav_type(mav_type)[0]


def motor_outputs(params: Mapping[str, float | int | str], n_motors: int | None) -> list[int]:
    """Return the 1-based output numbers of Motor1..MotorN from SERVOn_FUNCTION, else 1..N."""
    where: dict[int, int] = {}
    for out in range(1, 33):
        fn = param_int(params, f'SERVO{out}_FUNCTION')
        if fn in MOTOR_FUNCTIONS and fn is not None:
            where.setdefault(MOTOR_FUNCTIONS.index(fn), out)
    if where:
        outs = [where[k] for k in sorted(where)]
        return outs[:n_motors] if n_motors else outs
    return list(range(1, (n_motors or 0) + 1))


def mode_names(values: np.ndarray, family: str | None) -> np.ndarray:
    """Return mode names for mode numbers (object array); unknown numbers become 'MODE_<n>'."""
    table = MODES.get(family or 'copter', COPTER_MODES)
    out = []
    for v in values.tolist():  # one per mode change: a handful
        if isinstance(v, str):
            out.append(v.strip().upper())
        elif isinstance(v, float) and not math.isfinite(v):
            out.append('UNKNOWN')
        else:
            out.append(table.get(int(v), f'MODE_{int(v)}'))
    return np.array(out, dtype=object)


def is_sitl(params: Mapping[str, float | int | str], names: Iterable[str]) -> bool:
    """Return True for a simulation: SIM_* parameters or SIM/SIM2/SIMSTATE messages."""
    return (any(k.startswith('SIM_') for k in params)
            or any(n in {'SIM', 'SIM2', 'SIMSTATE', 'SIM_STATE'} for n in names))


RPM_TO_RAD_S: Final = 2.0 * math.pi / 60.0
_EARTH_RADIUS: Final = 6378137.0  # m, WGS-84 equatorial


def mapping_table(name: str, user: Path | None) -> Mapping_:
    """Return the packaged mapping table, with a user's mapping file overriding its channels."""
    table = dict(builtin_mapping(name))
    if user is not None:
        table.update(parse_mapping(load_mapping_file(user), origin=str(user)))
    return table


def dataflash_channels(topics: Topics, params: Mapping[str, float], lines: list[str], *,
                       fmt: str, path: Path, mapping: Path | None,
                       ) -> tuple[dict[str, RawChannel], SourceInfo]:
    """Build the canonical channels (numpy arrays) and SourceInfo of a DataFlash log.

    Args:
        topics: DataFlash topics ('IMU', 'ATT', 'RCOU', 'ESC', 'ESC.1', ...), times t [s].
        params: Parameters from PARM.
        lines: MSG text lines in log order.
        fmt: Format name for SourceInfo.
        path: The log file.
        mapping: Optional user mapping TOML overriding the packaged dataflash.toml.
    """
    fws = (topics.column('VER', 'FWS')[0] if 'VER' in topics and 'FWS' in topics.columns('VER')
           and len(topics.times('VER')) else None)
    head = ([fws] if isinstance(fws, str) and fws.strip() else []) + lines[:200]
    family = family_from_text(head)
    vehicle, n_motors = frame_from(params, head, family)
    pwm = ardupilot_pwm_range(params, quadplane=vehicle == 'vtol')
    with np.errstate(over='ignore', invalid='ignore', divide='ignore'):  # damaged values: inf/NaN
        channels = build_channels(topics, mapping_table('dataflash', mapping), n_motors=n_motors,
                                  pwm=pwm, raw=True)
        set_motors(channels, topics, 'RCOU', 'C{n}', params, n_motors, pwm)
        if raw_gyro_filtered(params):
            channels.pop('gyro_raw', None)
        if 'gyro_raw' not in channels:
            batches = batch_gyro(topics, params)
            if batches is not None:
                channels['gyro_raw'] = batches
        speed = esc_rotor_speed(topics, n_motors)
        if speed is not None:
            channels['rotor_speed'] = speed
        if 'position' not in channels and 'POS' in topics:
            pos = position_from_geodetic(topics, 'POS', 'Lat', 'Lng', 'Alt')
            if pos is not None:
                channels['position'] = pos
        wrap_yaw(channels)
    if 'MODE' in topics and len(topics.times('MODE')):
        names = topics.columns('MODE')
        col = 'ModeNum' if 'ModeNum' in names else 'Mode' if 'Mode' in names else None
        if col is not None:
            channels['mode'] = channel_arrays('mode', topics.times('MODE'), {
                'mode': mode_names(topics.column('MODE', col), family)})
    sitl = is_sitl(params, topics)
    source = SourceInfo(format=fmt, path=str(path), autopilot='ardupilot', vehicle=vehicle,
                        sitl=sitl, software=fws.strip() if isinstance(fws, str) and fws.strip()
                        else version_line(head), hardware=board_name(head) or (
                            'SITL' if sitl else None))
    return channels, source


def raw_gyro_filtered(params: Mapping[str, float]) -> bool:
    """True where GYR holds the filtered samples: INS_RAW_LOG_OPT bit 2 (post filter) without
    bit 3 (pre and post, the filtered copies then at instance + gyro count), as
    AP_InertialSensor_Backend::log_gyro_raw writes them."""
    opt = param_int(params, 'INS_RAW_LOG_OPT') or 0
    return bool(opt & 4) and not opt & 8


ISB_GYRO: Final = 1   # ISBH.type of a gyro batch (0: accelerometer)


def batch_gyro(topics: Topics, params: Mapping[str, float]) -> RawChannel | None:
    """The first IMU's pre-filter gyro [rad/s] from the batch sampler (INS_LOG_BAT_MASK):
    ISBH opens batch N (type, instance, mul, smp_cnt, SampleUS of its first sample, smp_rate),
    ISBD rows (N, seqno) carry 32 int16 samples per axis, x / mul. Batches are short bursts
    with gaps between them; the samples keep their own times. None without batches, or where
    INS_LOG_BAT_OPT samples after the filters only (bit 1 without bit 2 or bit 0, which add
    the filtered copies at instance + IMU count, AP_InertialSensor::BatchSampler)."""
    need_h = ('N', 'type', 'instance', 'mul', 'smp_cnt', 'SampleUS', 'smp_rate')
    if 'ISBH' not in topics or 'ISBD' not in topics or \
            not set(need_h) <= set(topics.columns('ISBH')):
        return None
    opt = param_int(params, 'INS_LOG_BAT_OPT') or 0
    if opt & 2 and not opt & 5:
        return None
    cols = [f'{a}[{k}]' for a in 'xyz' for k in range(32)]
    if not {'N', 'seqno', *cols} <= set(topics.columns('ISBD')):
        return None
    h = {c: np.asarray(topics.column('ISBH', c)) for c in need_h}
    n_h = h['N'].astype(np.int64)
    n_d = np.asarray(topics.column('ISBD', 'N')).astype(np.int64)
    seq = np.asarray(topics.column('ISBD', 'seqno')).astype(np.int64)
    data = np.column_stack([np.asarray(topics.column('ISBD', c), np.float64) for c in cols])
    # each piece belongs to the latest header of its N at or before it (N is a 16-bit counter
    # that wraps on a long log); pieces then sorted by their header, in seqno order
    key_h = (n_h << 40) | np.round(topics.times('ISBH') * 1e6).astype(np.int64)
    by_key = np.argsort(key_h, kind='stable')
    j = np.searchsorted(key_h[by_key], (n_d << 40) | np.round(topics.times('ISBD') * 1e6)
                        .astype(np.int64), 'right') - 1
    owner = by_key[np.maximum(j, 0)]
    owner[(j < 0) | (n_h[owner] != n_d)] = -1
    order = np.lexsort((seq, owner))
    starts = np.searchsorted(owner[order], np.arange(len(n_h) + 1))
    t_out, v_out = [], []
    for i in np.flatnonzero((h['type'] == ISB_GYRO) & (h['instance'] == 0)):
        rows = order[starts[i]:starts[i + 1]]
        rate, mul = float(h['smp_rate'][i]), float(h['mul'][i])
        if not len(rows) or not rate > 0 or not mul > 0 or \
                not np.array_equal(seq[rows], np.arange(len(rows))):   # a lost piece: skip
            continue
        v = data[rows].reshape(len(rows), 3, 32).transpose(0, 2, 1).reshape(-1, 3) / mul
        v = v[:int(h['smp_cnt'][i])]
        t_out.append(float(h['SampleUS'][i]) + np.arange(len(v)) / rate)
        v_out.append(v)
    if not t_out:
        return None
    t = np.concatenate(t_out)
    v = np.concatenate(v_out)
    order = np.argsort(t, kind='stable')
    return channel_arrays('gyro_raw', t[order], {a: v[order, j] for j, a in enumerate('xyz')})


def _as_topics(topics: Mapping[str, pd.DataFrame]) -> Topics:
    return topics if isinstance(topics, Topics) else Topics(frames=topics)


def set_motors(channels: dict[str, Channel], topics: Mapping[str, pd.DataFrame], key: str,
               pattern: str, params: Mapping[str, float | int | str], n_motors: int | None,
               pwm: PwmRange) -> None:
    """Set the 'motor' channel from the outputs SERVOn_FUNCTION assigns to Motor1..N [0, 1].

    `topics[key]` holds the outputs (columns `pattern` with {n} the 1-based output number).
    Without a known motor count the channel is dropped (RCOU also carries servos and RC
    pass-through). With outputs 1..N in order, the mapping table's channel is kept.
    """
    topics = _as_topics(topics)
    if not n_motors or key not in topics or not len(topics.times(key)):
        channels.pop('motor', None)
        return
    outs = motor_outputs(params, n_motors)
    if outs == list(range(1, n_motors + 1)) and 'motor' in channels:
        return
    cols = [pattern.format(n=o) for o in outs]
    present = topics.columns(key)
    if not cols or any(c not in present for c in cols):
        channels.pop('motor', None)
        return
    values = {f'm{k + 1}': pwm.normalize(np.asarray(topics.column(key, c), dtype=np.float64), k)
              for k, c in enumerate(cols)}
    channels['motor'] = channel_arrays('motor', topics.times(key), values)


def esc_rotor_speed(topics: Mapping[str, pd.DataFrame], n_motors: int | None,
                    ) -> RawChannel | None:
    """Rotor speed [rad/s] from ESC RPM, one column per ESC instance (mN = instance N-1).

    Instances are put on the time base of the first one (linear interpolation); None when
    there is no ESC telemetry or every RPM is zero (SITL without an ESC model).
    """
    topics = _as_topics(topics)
    keys = [k for k in ('ESC', *(f'ESC.{i}' for i in range(1, 16))) if k in topics]
    if not keys:  # Copter 3.x wrote ESC1..ESC8 as separate messages
        keys = [f'ESC{i}' for i in range(1, 9) if f'ESC{i}' in topics]
        numbers = [int(k[3:]) for k in keys]
    else:
        numbers = [1 if k == 'ESC' else int(k.split('.')[1]) + 1 for k in keys]
    found = [k for k in keys if 'RPM' in topics.columns(k) and len(topics.times(k))]
    if not found or len(found) != len(keys):
        return None
    if n_motors:
        keep = [i for i, n in enumerate(numbers) if n <= n_motors]
        found, numbers = [found[i] for i in keep], [numbers[i] for i in keep]
    if not found:
        return None
    base = topics.times(found[0])
    rpm = {n: (np.asarray(topics.column(k, 'RPM'), dtype=np.float64) if k == found[0] else
               interp_linear(np.asarray(topics.times(k), dtype=np.float64),
                             np.asarray(topics.column(k, 'RPM'), dtype=np.float64), base))
           for n, k in zip(numbers, found, strict=True)}
    top = max(numbers)
    values = {f'm{n}': rpm.get(n, np.full(len(base), np.nan)) * RPM_TO_RAD_S
              for n in range(1, top + 1)}
    stacked = np.column_stack(list(values.values()))
    if not np.any(np.nan_to_num(stacked) != 0):
        return None
    return channel_arrays('rotor_speed', base, values)


def position_from_geodetic(topics: Mapping[str, pd.DataFrame], key: str, lat: str, lon: str,
                           alt: str) -> RawChannel | None:
    """Local NED position [m] from latitude/longitude [deg] and altitude [m] of `topics[key]`,
    flat earth at the first fix."""
    topics = _as_topics(topics)
    present = topics.columns(key)
    if any(c not in present for c in (lat, lon, alt)):
        return None
    la, lo, al = (np.asarray(topics.column(key, c), dtype=np.float64) for c in (lat, lon, alt))
    fix = np.flatnonzero((la != 0) | (lo != 0))
    if not len(fix):
        return None
    la0, lo0, al0 = la[fix[0]], lo[fix[0]], al[fix[0]]
    k = math.pi / 180.0 * _EARTH_RADIUS
    x = (la - la0) * k
    y = (lo - lo0) * k * math.cos(math.radians(la0))
    z = -(al - al0)
    t = topics.times(key)
    return channel_arrays('position', t[fix], {'x': x[fix], 'y': y[fix], 'z': z[fix]})


def wrap_yaw(channels: dict[str, Channel]) -> None:
    """Wrap Euler yaw (ArduPilot logs 0..360 deg) to [-pi, pi) [rad] (a RawChannel stays one,
    a frame stays a frame)."""
    for name in ('euler', 'euler_setpoint'):
        held = channels.get(name)
        if held is None:
            continue
        if isinstance(held, RawChannel):
            t, column = held.t, held.column
        else:
            t, column = held.index.to_numpy(), lambda c, f=held: f[c].to_numpy()
        yaw = np.mod(column('yaw') + math.pi, 2.0 * math.pi) - math.pi
        built = channel_arrays(name, t, {'roll': column('roll'), 'pitch': column('pitch'),
                                         'yaw': yaw})
        channels[name] = built if isinstance(held, RawChannel) else built.frame()
