"""Write log streams as a PX4 ULog file (format per PX4 docs: header, flag bits, format, info,
parameter, add-logged and data messages), with PX4's topic and field names.

Input streams use the schema of logtool/sim/streams.py (SI units, 't' [s from start]); see
`PX4_TOPICS` for which stream feeds which topic. Messages of all topics are merged by timestamp
with whole-array numpy operations (no per-message Python loop). Deviations from PX4: esc_status
carries one esc_report per motor instead of 8, with the fields a bidirectional-DShot ESC fills
(esc_rpm, esc_address); ground-truth topics (PX4 SITL's *_groundtruth) at 10 Hz.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from logtool.airframe import Airframe

MAGIC: Final = b'ULog\x01\x12\x35'
T0_US: Final = 20_000_000  # boot time of the first sample [us], as in a real log
_NP_TYPES: Final = {'uint64_t': '<u8', 'int64_t': '<i8', 'uint32_t': '<u4', 'int32_t': '<i4',
                    'uint16_t': '<u2', 'int16_t': '<i2', 'uint8_t': 'u1', 'int8_t': 'i1',
                    'float': '<f4', 'double': '<f8', 'bool': 'u1', 'char': 'S1'}
RPM_PER_RAD_S: Final = 60.0 / (2.0 * np.pi)
Streams = Mapping[str, Mapping[str, np.ndarray]]


@dataclass(frozen=True, slots=True)
class Topic:
    """One logged topic: ULog field list [(type, name, count)] and per-field values (n rows)."""

    name: str
    fields: tuple[tuple[str, str, int], ...]
    values: Mapping[str, np.ndarray]
    nested: Mapping[str, tuple[tuple[str, str, int], ...]] | None = None


def _dtype(fields: tuple[tuple[str, str, int], ...],
           nested: Mapping[str, tuple[tuple[str, str, int], ...]]) -> np.dtype:
    parts = []
    for typ, name, count in fields:
        base = _dtype(nested[typ], nested) if typ in nested else np.dtype(_NP_TYPES[typ])
        parts.append((name, base, (count,)) if count else (name, base))
    return np.dtype(parts)


def _format_text(name: str, fields: tuple[tuple[str, str, int], ...]) -> bytes:
    return (name + ':' + ''.join(f'{t}[{c}] {n};' if c else f'{t} {n};'
                                 for t, n, c in fields)).encode()


def _msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack('<HB', len(payload), kind[0]) + payload


def _key_value(typ: str, key: str, value: bytes) -> bytes:
    k = f'{typ} {key}'.encode()
    return struct.pack('<B', len(k)) + k + value


def _records(topic: Topic, msg_id: int) -> tuple[np.ndarray, np.ndarray]:
    """Return (timestamps [us], byte matrix of complete 'D' messages) for one topic."""
    nested = dict(topic.nested or {})
    payload = _dtype(topic.fields, nested)
    full = np.dtype([('size', '<u2'), ('kind', 'u1'), ('msg_id', '<u2'), ('p', payload)])
    n = len(topic.values['timestamp'])
    rec = np.zeros(n, dtype=full)
    rec['size'] = payload.itemsize + 2
    rec['kind'] = ord('D')
    rec['msg_id'] = msg_id
    for key, value in topic.values.items():
        target = rec['p']
        for part in key.split('.'):
            target = target[part]
        target[...] = value
    return rec['p']['timestamp'].astype(np.int64), rec.view(np.uint8).reshape(n, full.itemsize)


def encode_ulog(topics: list[Topic], *, parameters: Mapping[str, float | int],
                info: Mapping[str, str], messages: list[tuple[float, int, str]] = ()) -> bytes:
    """Encode topics, parameters, info strings and logged messages as ULog bytes.

    Args:
        topics: Topics to log; their 'timestamp' values are [us] since boot.
        parameters: int values are written as int32_t, float values as float.
        info: Info messages as char[] strings (e.g. sys_name, ver_hw).
        messages: Logged strings (t [s from start], PX4 log level 48..55, text).
    """
    head = [MAGIC + b'\x01' + struct.pack('<Q', T0_US), _msg(b'B', bytes(40))]
    done: set[str] = set()
    for topic in topics:
        for typ, fields in (topic.nested or {}).items():
            if typ not in done:
                head.append(_msg(b'F', _format_text(typ, fields)))
                done.add(typ)
        if topic.name not in done:
            head.append(_msg(b'F', _format_text(topic.name, topic.fields)))
            done.add(topic.name)
    for key, text in info.items():
        raw = text.encode()
        head.append(_msg(b'I', _key_value(f'char[{len(raw)}]', key, raw)))
    for key, value in parameters.items():
        if isinstance(value, bool | int | np.integer):
            head.append(_msg(b'P', _key_value('int32_t', key, struct.pack('<i', int(value)))))
        else:
            head.append(_msg(b'P', _key_value('float', key, struct.pack('<f', float(value)))))
    body = [_msg(b'A', struct.pack('<BH', 0, i) + t.name.encode()) for i, t in enumerate(topics)]
    stamps, blocks = [], []
    for i, topic in enumerate(topics):
        ts, block = _records(topic, i)
        stamps.append(ts)
        blocks.append(block)
    for t, level, text in messages:
        ts = T0_US + round(t * 1e6)
        raw = _msg(b'L', struct.pack('<BQ', level, ts) + text.encode())
        stamps.append(np.array([ts]))
        blocks.append(np.frombuffer(raw, dtype=np.uint8)[None, :])
    return b''.join(head) + b''.join(body) + _merge(stamps, blocks)


def _merge(stamps: list[np.ndarray], blocks: list[np.ndarray]) -> bytes:
    """Interleave fixed-size records of several topics in timestamp order (stable)."""
    ts = np.concatenate(stamps)
    which = np.concatenate([np.full(len(s), i) for i, s in enumerate(stamps)])
    sizes = np.concatenate([np.full(len(s), b.shape[1]) for s, b in zip(stamps, blocks,
                                                                        strict=True)])
    order = np.lexsort((which, ts))
    offsets = np.empty(len(order), dtype=np.int64)
    offsets[order] = np.concatenate([[0], np.cumsum(sizes[order])[:-1]])
    out = np.empty(int(sizes.sum()), dtype=np.uint8)
    for i, block in enumerate(blocks):
        sel = which == i
        idx = offsets[sel][:, None] + np.arange(block.shape[1])  # rows of a topic stay in order
        out[idx] = block
    return out.tobytes()


def _us(t: np.ndarray) -> np.ndarray:
    return T0_US + np.round(np.asarray(t) * 1e6).astype(np.int64)


def _xyz(s: Mapping[str, np.ndarray], names: str = 'xyz') -> np.ndarray:
    return np.column_stack([s[c] for c in names])


FIFO_SAMPLES: Final = 8        # samples per sensor_gyro_fifo message (of its 32)
FIFO_SCALE: Final = math.radians(2000.0) / 32768.0   # rad/s per count: a +-2000 deg/s gyro


def _gyro_fifo_topic(streams: dict[str, Mapping[str, np.ndarray]], add: Callable) -> None:
    """sensor_gyro_fifo (SDLOG_PROFILE bit 8): every raw gyro sample, FIFO_SAMPLES per message,
    int16 counts of FIFO_SCALE, dt apart, the last at timestamp_sample (the message's time)."""
    s = streams['gyro_raw']
    t = np.asarray(s['t'], dtype=np.float64)
    n = len(t) // FIFO_SAMPLES
    if n < 1:
        return
    t = t[:n * FIFO_SAMPLES].reshape(n, FIFO_SAMPLES)
    streams['gyro_fifo'] = {'t': t[:, -1]}
    counts = {}
    for ax in 'xyz':
        c = np.zeros((n, 32), dtype=np.int16)
        v = np.asarray(s[f'gyro_{ax}'], dtype=np.float64)[:n * FIFO_SAMPLES]
        c[:, :FIFO_SAMPLES] = np.clip(np.round(v / FIFO_SCALE), -32768, 32767).reshape(
            n, FIFO_SAMPLES)
        counts[ax] = c
    add('sensor_gyro_fifo', 'gyro_fifo',
        [('uint64_t', 'timestamp_sample', 0), ('uint32_t', 'device_id', 0), ('float', 'dt', 0),
         ('float', 'scale', 0), ('uint8_t', 'samples', 0), ('int16_t', 'x', 32),
         ('int16_t', 'y', 32), ('int16_t', 'z', 32)],
        {'timestamp_sample': _us(t[:, -1]), 'device_id': np.ones(n, dtype=np.uint32),
         'dt': np.full(n, 1e6 * float(np.median(np.diff(t, axis=1)))),
         'scale': np.full(n, FIFO_SCALE), 'samples': np.full(n, FIFO_SAMPLES, dtype=np.uint8),
         **counts})


def px4_topics(streams: Streams, *, n_motors: int, pwm_min: float = 1000.0,
               pwm_max: float = 2000.0) -> list[Topic]:
    """Map log streams (SI) to PX4 uORB topics with PX4's field names and units."""
    out: list[Topic] = []
    streams = {**streams, **_truth_streams(streams)}

    def add(name: str, stream: str, fields: list[tuple[str, str, int]],
            values: dict[str, np.ndarray], nested: dict | None = None) -> None:
        ts = _us(streams[stream]['t'])
        out.append(Topic(name, (('uint64_t', 'timestamp', 0), *fields), {'timestamp': ts, **values},
                         nested))

    if 'imu' in streams:
        s = streams['imu']
        add('sensor_combined', 'imu',
            [('float', 'gyro_rad', 3), ('uint32_t', 'gyro_integral_dt', 0),
             ('int32_t', 'accelerometer_timestamp_relative', 0),
             ('float', 'accelerometer_m_s2', 3), ('uint32_t', 'accelerometer_integral_dt', 0)],
            {'gyro_rad': _xyz(s, ['gyro_x', 'gyro_y', 'gyro_z']),
             'accelerometer_m_s2': _xyz(s, ['accel_x', 'accel_y', 'accel_z']),
             'gyro_integral_dt': np.full(len(s['t']), round(1e6 * np.median(np.diff(s['t'])))),
             'accelerometer_integral_dt': np.full(len(s['t']),
                                                  round(1e6 * np.median(np.diff(s['t']))))})
    if 'gyro_raw' in streams:
        _gyro_fifo_topic(streams, add)
    if 'vibration' in streams:
        _vibration_topics(streams, add)
    stamped = [('uint64_t', 'timestamp_sample', 0)]
    for name, stream in (('vehicle_angular_velocity', 'angular_velocity'),
                         ('vehicle_angular_velocity_groundtruth', 'truth_rates')):
        if stream in streams:
            s = streams[stream]
            # no xyz_derivative: the simulated controller's D input is not logged (written as
            # zeros it read as a logged D input of 0, and a PX4 replay left the D term out)
            add(name, stream, [*stamped, ('float', 'xyz', 3)],
                {'timestamp_sample': _us(s['t']), 'xyz': _xyz(s)})
    for name, stream in (('vehicle_attitude', 'attitude'),
                         ('vehicle_attitude_groundtruth', 'truth_attitude')):
        if stream in streams:
            s = streams[stream]
            add(name, stream, [*stamped, ('float', 'q', 4), ('float', 'delta_q_reset', 4),
                               ('uint8_t', 'quat_reset_counter', 0)],
                {'timestamp_sample': _us(s['t']), 'q': _xyz(s, 'wxyz')})
    lp_fields = [*stamped, ('bool', 'xy_valid', 0), ('bool', 'z_valid', 0),
                 ('bool', 'v_xy_valid', 0), ('bool', 'v_z_valid', 0),
                 *[('float', c, 0) for c in ('x', 'y', 'z', 'vx', 'vy', 'vz', 'heading')]]
    for name, stream in (('vehicle_local_position', 'local_position'),
                         ('vehicle_local_position_groundtruth', 'truth_position')):
        if stream in streams:
            s = streams[stream]
            ones = np.ones(len(s['t']))
            add(name, stream, lp_fields, {
                'timestamp_sample': _us(s['t']), 'xy_valid': ones, 'z_valid': ones,
                'v_xy_valid': ones, 'v_z_valid': ones, 'heading': s.get('heading', 0 * ones),
                **{c: s[c] for c in ('x', 'y', 'z', 'vx', 'vy', 'vz')}})
    if 'global_position' in streams:  # deg, m above sea level
        s = streams['global_position']
        add('vehicle_global_position', 'global_position',
            [*stamped, ('double', 'lat', 0), ('double', 'lon', 0), ('float', 'alt', 0)],
            {'timestamp_sample': _us(s['t']), 'lat': np.degrees(s['lat']),
             'lon': np.degrees(s['lon']), 'alt': s['alt']})
    if 'trajectory_setpoint' in streams:
        s = streams['trajectory_setpoint']
        nan3 = np.full((len(s['t']), 3), np.nan)
        add('trajectory_setpoint', 'trajectory_setpoint',
            [('float', 'position', 3), ('float', 'velocity', 3), ('float', 'acceleration', 3),
             ('float', 'jerk', 3), ('float', 'yaw', 0), ('float', 'yawspeed', 0)],
            {'position': _xyz(s), 'velocity': _xyz(s, ['vx', 'vy', 'vz']),
             'acceleration': _xyz(s, ['ax', 'ay', 'az']) if 'ax' in s else nan3,
             'jerk': nan3, 'yaw': s['yaw'], 'yawspeed': np.full(len(s['t']), np.nan)})
    if 'attitude_setpoint' in streams:
        s = streams['attitude_setpoint']
        zero = np.zeros(len(s['t']))
        add('vehicle_attitude_setpoint', 'attitude_setpoint',
            [('float', 'roll_body', 0), ('float', 'pitch_body', 0), ('float', 'yaw_body', 0),
             ('float', 'yaw_sp_move_rate', 0), ('float', 'q_d', 4), ('float', 'thrust_body', 3),
             ('bool', 'reset_integral', 0)],
            {'roll_body': s['roll'], 'pitch_body': s['pitch'], 'yaw_body': s['yaw'],
             'q_d': _xyz(s, 'wxyz'), 'thrust_body': np.column_stack([zero, zero, -s['thrust']])})
    if 'rates_setpoint' in streams:
        s = streams['rates_setpoint']
        zero = np.zeros(len(s['t']))
        add('vehicle_rates_setpoint', 'rates_setpoint',
            [('float', 'roll', 0), ('float', 'pitch', 0), ('float', 'yaw', 0),
             ('float', 'thrust_body', 3), ('bool', 'reset_integral', 0)],
            {'roll': s['x'], 'pitch': s['y'], 'yaw': s['z'],
             'thrust_body': np.column_stack([zero, zero, -s['thrust']])})
        add('vehicle_thrust_setpoint', 'rates_setpoint', [*stamped, ('float', 'xyz', 3)],
            {'timestamp_sample': _us(s['t']), 'xyz': np.column_stack([zero, zero, -s['thrust']])})
    if 'torque_setpoint' in streams:
        s = streams['torque_setpoint']
        add('vehicle_torque_setpoint', 'torque_setpoint', [*stamped, ('float', 'xyz', 3)],
            {'timestamp_sample': _us(s['t']), 'xyz': _xyz(s)})
    motor_cols = [f'm{i + 1}' for i in range(n_motors)]
    if 'motors' in streams:
        s = streams['motors']
        control = np.full((len(s['t']), 12), np.nan)
        control[:, :n_motors] = _xyz(s, motor_cols)
        add('actuator_motors', 'motors', [*stamped, ('uint16_t', 'reversible_flags', 0),
                                          ('float', 'control', 12)],
            {'timestamp_sample': _us(s['t']), 'control': control})
    pwm_src = 'motors_slow' if 'motors_slow' in streams else 'motors'
    if pwm_src in streams:
        s = streams[pwm_src]
        pwm = np.zeros((len(s['t']), 16))
        pwm[:, :n_motors] = pwm_min + (pwm_max - pwm_min) * _xyz(s, motor_cols)
        add('actuator_outputs', pwm_src, [('uint32_t', 'noutputs', 0), ('float', 'output', 16)],
            {'noutputs': np.full(len(s['t']), n_motors), 'output': pwm})
    if 'rotor_speed' in streams:
        s = streams['rotor_speed']
        n = len(s['t'])
        # the fields a bidirectional-DShot ESC fills (no voltage/current telemetry)
        report = (('int32_t', 'esc_rpm', 0), ('uint8_t', 'esc_address', 0))
        rpm = np.round(_xyz(s, motor_cols) * RPM_PER_RAD_S).astype(np.int64)
        add('esc_status', 'rotor_speed',
            [('uint16_t', 'counter', 0), ('uint8_t', 'esc_count', 0),
             ('uint8_t', 'esc_connectiontype', 0), ('uint8_t', 'esc_online_flags', 0),
             ('uint8_t', 'esc_armed_flags', 0), ('esc_report', 'esc', n_motors)],
            {'counter': np.arange(n) % 65536, 'esc_count': np.full(n, n_motors),
             'esc_connectiontype': np.full(n, 6),  # ESC_CONNECTION_TYPE_DSHOT
             'esc_online_flags': np.full(n, (1 << n_motors) - 1),
             'esc_armed_flags': np.full(n, (1 << n_motors) - 1),
             'esc.esc_rpm': rpm, 'esc.esc_address': np.tile(np.arange(n_motors), (n, 1))},
            nested={'esc_report': report})
    if 'battery' in streams:
        s = streams['battery']
        add('battery_status', 'battery',
            [('float', 'voltage_v', 0), ('float', 'voltage_filtered_v', 0),
             ('float', 'current_a', 0), ('float', 'current_filtered_a', 0),
             ('float', 'discharged_mah', 0), ('float', 'remaining', 0), ('bool', 'connected', 0)],
            {'voltage_v': s['voltage'], 'voltage_filtered_v': s['voltage'],
             'current_a': s['current'], 'current_filtered_a': s['current'],
             'discharged_mah': s['discharged_mah'], 'remaining': s['remaining'],
             'connected': np.ones(len(s['t']))})
    if 'landed' in streams:  # PX4 land detector, republished every second like vehicle_status
        s = streams['landed']
        per = {c: _periodic({'t': s['t'], 'nav_state': s[c]}, streams)
               for c in ('landed', 'ground_contact')}
        streams = {**streams, 'landed': {'t': per['landed']['t'],
                                         **{c: per[c]['nav_state'] for c in per}}}
        s = streams['landed']
        zero = np.zeros(len(s['t']))
        add('vehicle_land_detected', 'landed',
            [('bool', 'freefall', 0), ('bool', 'ground_contact', 0), ('bool', 'maybe_landed', 0),
             ('bool', 'landed', 0)],
            {'freefall': zero, 'ground_contact': s['ground_contact'], 'maybe_landed': s['landed'],
             'landed': s['landed']})
    if 'mode' in streams:
        extra = streams['armed']['t'] if 'armed' in streams else ()
        streams = {**streams, 'mode': _periodic(streams['mode'], streams, extra=extra)}
        s = streams['mode']
        n = len(s['t'])
        add('vehicle_status', 'mode', [('uint8_t', 'nav_state', 0), ('uint8_t', 'arming_state', 0),
                                       ('uint8_t', 'vehicle_type', 0)],
            {'nav_state': s['nav_state'], 'arming_state': _arming_state(s['t'], streams),
             'vehicle_type': np.ones(n)})
    return out


def _vibration_topics(streams: Streams, add: Callable[..., None]) -> None:
    """PX4 vehicle_imu_status (cumulative accel_clipping, vibration metrics) and sensor_accel
    (clip_counter: clipped samples since the previous message) from the 'vibration' stream."""
    s = streams['vibration']
    n = len(s['t'])
    clip = np.column_stack([s['clip_x'], s['clip_y'], s['clip_z']])
    per_msg = np.minimum(np.diff(clip, axis=0, prepend=0.0), 255)
    ones = np.ones(n)
    add('vehicle_imu_status', 'vibration',
        [('uint32_t', 'accel_device_id', 0), ('uint32_t', 'gyro_device_id', 0),
         ('uint32_t', 'accel_clipping', 3), ('float', 'accel_vibration_metric', 0),
         ('float', 'gyro_vibration_metric', 0)],
        {'accel_device_id': ones, 'gyro_device_id': ones, 'accel_clipping': clip,
         'accel_vibration_metric': np.linalg.norm(np.column_stack(
             [s['vibe_x'], s['vibe_y'], s['vibe_z']]), axis=1),
         'gyro_vibration_metric': s['gyro_vibe']})
    imu = streams.get('imu')
    acc = (np.column_stack([np.interp(s['t'], imu['t'], imu[f'accel_{a}']) for a in 'xyz'])
           if imu is not None else np.zeros((n, 3)))
    add('sensor_accel', 'vibration',
        [('uint64_t', 'timestamp_sample', 0), ('uint32_t', 'device_id', 0),
         ('float', 'x', 0), ('float', 'y', 0), ('float', 'z', 0),
         ('uint8_t', 'clip_counter', 3)],
        {'timestamp_sample': _us(s['t']), 'device_id': ones, 'x': acc[:, 0], 'y': acc[:, 1],
         'z': acc[:, 2], 'clip_counter': per_msg})


def _arming_state(t: np.ndarray, streams: Streams) -> np.ndarray:
    """PX4 arming_state at t: 2 (ARMED) throughout, or from the 'armed' stream (1 = STANDBY)."""
    if 'armed' not in streams:
        return np.full(len(t), 2)
    a = streams['armed']
    idx = np.clip(np.searchsorted(a['t'], t, side='right') - 1, 0, len(a['t']) - 1)
    return np.where(np.asarray(a['armed'])[idx] > 0, 2, 1)


def _periodic(mode: Mapping[str, np.ndarray], streams: Streams,
              period: float = 1.0, extra: np.ndarray | tuple = ()) -> dict[str, np.ndarray]:
    """Repeat the mode changes every `period` s to the end of the log, as PX4 publishes it
    (also at the `extra` times [s], e.g. an arming change)."""
    t_end = max(float(s['t'][-1]) for s in streams.values() if len(s['t']))
    t = np.union1d(np.asarray(mode['t']), np.arange(0.0, t_end + 1e-9, period))
    t = np.union1d(t, np.asarray(extra, dtype=np.float64))
    idx = np.clip(np.searchsorted(mode['t'], t, side='right') - 1, 0, len(mode['t']) - 1)
    return {'t': t, 'nav_state': np.asarray(mode['nav_state'])[idx]}


def _truth_streams(streams: Streams, rate_hz: float = 10.0) -> dict[str, dict[str, np.ndarray]]:
    """Split the 'truth' stream into PX4 SITL ground-truth streams at about rate_hz [Hz]."""
    if 'truth' not in streams:
        return {}
    s = streams['truth']
    step = max(1, round(1.0 / (rate_hz * float(np.median(np.diff(s['t']))))))
    k = slice(None, None, step)
    t = s['t'][k]
    return {'truth_rates': {'t': t, 'x': s['p'][k], 'y': s['q'][k], 'z': s['r'][k]},
            'truth_attitude': {'t': t, **{c: s[f'q{c}'][k] for c in 'wxyz'}},
            'truth_position': {'t': t, **{c: s[c][k] for c in ('x', 'y', 'z', 'vx', 'vy', 'vz')}}}


def px4_parameters(frame: Airframe, *, hover_throttle: float | None = None,
                   pwm_min: int = 1000, pwm_max: int = 2000) -> dict[str, float | int]:
    """Return PX4 parameters describing the airframe: CA_ROTOR* geometry, MAV_TYPE, PWM range."""
    params: dict[str, float | int] = {'MAV_TYPE': 2 if frame.n_rotors == 4 else 13,
                                      'CA_AIRFRAME': 0, 'CA_ROTOR_COUNT': frame.n_rotors,
                                      'PWM_MAIN_MIN': pwm_min, 'PWM_MAIN_MAX': pwm_max}
    km = (frame.c_M / frame.c_T) if frame.c_M and frame.c_T else 0.05
    for i, r in enumerate(frame.rotors):
        params[f'CA_ROTOR{i}_PX'] = r.x
        params[f'CA_ROTOR{i}_PY'] = r.y
        params[f'CA_ROTOR{i}_PZ'] = r.z
        params[f'CA_ROTOR{i}_KM'] = km * r.spin
        params[f'PWM_MAIN_FUNC{i + 1}'] = 101 + i
        params[f'PWM_MAIN_MIN{i + 1}'] = pwm_min
        params[f'PWM_MAIN_MAX{i + 1}'] = pwm_max
    if hover_throttle is not None:
        params['MPC_THR_HOVER'] = float(hover_throttle)
    return params


def write_ulog(path: Path | str, streams: Streams, *, n_motors: int,
               parameters: Mapping[str, float | int], info: Mapping[str, str] | None = None,
               messages: list[tuple[float, int, str]] = ()) -> Path:
    """Write the streams as a PX4 ULog file and return its path."""
    path = Path(path)
    base_info = {'sys_name': 'PX4', 'ver_hw': 'PX4_SITL', 'ver_sw': 'logtool-sim',
                 **(info or {})}
    data = encode_ulog(px4_topics(streams, n_motors=n_motors,
                                  pwm_min=float(parameters.get('PWM_MAIN_MIN', 1000)),
                                  pwm_max=float(parameters.get('PWM_MAIN_MAX', 2000))),
                       parameters=parameters, info=base_info, messages=list(messages))
    path.write_bytes(data)
    return path
