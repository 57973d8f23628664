"""Canonical channels from ROS topics, chosen by message type, not by topic name.

ROS uses an ENU world frame, an FLU body frame and x-y-z-w quaternions (REP 103); they are
converted here to NED / FRD / w-x-y-z. px4_msgs topics are already NED/FRD and go through the
ULog mapping table under their uORB names.

Choosing a topic when several have a usable type (documented rule):

1. Measured channels (gyro, accel, attitude, position, velocity, rotor_speed) never use a topic
   whose name says it is a command: 'setpoint', 'command', 'cmd', 'target', 'reference',
   'desired', 'goal', 'trajectory' or 'waypoint'. Body-frame twists ('body' in the name) are
   not used for the world-frame velocity.
2. A name that says what it is wins: 'ground_truth', then 'imu/data' (mavros' fused IMU, ahead
   of imu/data_raw), then 'odom', then 'local_position'; then the message type in the order
   listed for the channel; then the topic with more messages; then the name.
3. Setpoint channels from generic types need a name that says so: a PoseStamped is the
   attitude setpoint only on e.g. 'setpoint_attitude/attitude', a Float64 the thrust setpoint
   only on a 'thrust'/'throttle' topic (z = -value).
4. ROS-native channels win over px4_msgs ones where a bag carries both.

Units: rotor_speed is |omega| [rad/s] (RotorS signs MotorSpeed by spin direction; mavros ESC
rpm is converted); motor is mavros RCOut PWM mapped from 1000..2000 us to [0, 1] (ROS bags carry
no PWM parameters); battery current is |I| (drivers disagree on the sign convention).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from typing import Final

import numpy as np
import pandas as pd

from logtool.io.mapping import build_channels, builtin_mapping, complete_channels
from logtool.model import Topics, make_channel
from logtool.model.frames import enu_to_ned, flu_to_frd, quat_to_dcm, ros_quat_to_ned_frd
from logtool.model.pwm import PwmRange

RPM_TO_RAD_S: Final = 2.0 * np.pi / 60.0
_COMMAND: Final = re.compile(
    r'setpoint|command|cmd|target|reference|desired|goal|trajectory|waypoint', re.IGNORECASE)
_PREFERRED: Final = tuple(re.compile(p, re.IGNORECASE) for p in (
    r'ground_?truth', r'imu/data(/|$)', r'odom', r'local_position'))
_MEASURED: Final = {'gyro', 'accel', 'attitude', 'position', 'velocity', 'rotor_speed'}
PWM: Final = PwmRange(np.array([1000.0]), np.array([2000.0]))  # mavros RCOut [us]

Columns = dict[str, np.ndarray]
Extractor = Callable[['_Src'], Columns | None]


class _Src:
    """One topic's raw columns, read without building its DataFrame."""

    def __init__(self, topics: Topics, key: str) -> None:
        self.topics, self.key = topics, key
        self.names = set(topics.columns(key))
        self.t = topics.times(key)

    def get(self, name: str) -> np.ndarray:
        return np.asarray(self.topics.column(self.key, name), dtype=np.float64)

    def vec(self, prefix: str) -> np.ndarray | None:
        names = [f'{prefix}.{c}' for c in 'xyz']
        if not set(names) <= self.names:
            return None
        return np.column_stack([self.get(n) for n in names])

    def quat(self, prefix: str) -> np.ndarray | None:
        """ROS x-y-z-w quaternion (FLU body -> ENU world) as w-x-y-z FRD -> NED."""
        names = [f'{prefix}.{c}' for c in 'xyzw']
        if not set(names) <= self.names:
            return None
        q = np.column_stack([self.get(n) for n in names])
        with np.errstate(invalid='ignore'):
            bad = ~(np.abs(np.linalg.norm(q, axis=1) - 1.0) < 0.1)  # unset (0,0,0,0) rows
        out = ros_quat_to_ned_frd(q)
        out[bad] = np.nan
        return out

    def numbered(self, pattern: str) -> list[np.ndarray]:
        out = []
        while pattern.format(i=len(out)) in self.names:
            out.append(self.get(pattern.format(i=len(out))))
        return out


def _xyz(v: np.ndarray | None) -> Columns | None:
    return None if v is None else dict(zip('xyz', v.T, strict=True))


def _wxyz(q: np.ndarray | None) -> Columns | None:
    return None if q is None else dict(zip('wxyz', q.T, strict=True))


def _imu_attitude(s: _Src) -> Columns | None:
    q = s.quat('orientation')
    if q is not None and 'orientation_covariance[0]' in s.names:
        q[s.get('orientation_covariance[0]') == -1.0] = np.nan  # REP 145: no orientation
    return _wxyz(q)


def _odom_velocity(s: _Src) -> Columns | None:
    """nav_msgs/Odometry twist is in the child (body) frame: rotate it into the world."""
    q, v = s.quat('pose.pose.orientation'), s.vec('twist.twist.linear')
    if q is None or v is None:
        return None
    return _xyz(np.einsum('nij,nj->ni', quat_to_dcm(q), flu_to_frd(v)))


def _masked(values: np.ndarray, s: _Src, bit: int) -> np.ndarray:
    """NaN where mavros AttitudeTarget.type_mask says the field is ignored."""
    if 'type_mask' in s.names:
        values = values.copy()
        values[(s.get('type_mask').astype(np.int64) & bit) != 0] = np.nan
    return values


def _target_rates(s: _Src) -> Columns | None:
    v = s.vec('body_rate')
    if v is None:
        return None
    v = flu_to_frd(v)
    return {axis: _masked(v[:, i], s, 1 << i) for i, axis in enumerate('xyz')}


def _thrust(field: str, bit: int = 0) -> Extractor:
    def get(s: _Src) -> Columns | None:
        if field not in s.names:
            return None
        z = -s.get(field)  # a positive throttle lifts: -z in FRD
        z = _masked(z, s, bit) if bit else z
        return {'x': np.zeros_like(z), 'y': np.zeros_like(z), 'z': z}
    return get


def _motors(pattern: str, scale: float = 1.0, *, absolute: bool = False,
            pwm: bool = False) -> Extractor:
    def get(s: _Src) -> Columns | None:
        cols = s.numbered(pattern)
        if pwm:
            cols = [PWM.normalize(c, 0) for c in cols]
        else:
            cols = [np.abs(c) * scale if absolute else c * scale for c in cols]
        while cols and not np.isfinite(cols[-1]).any():
            cols.pop()  # unused trailing outputs
        return {f'm{i + 1}': c for i, c in enumerate(cols)} or None
    return get


def _rc(s: _Src) -> Columns | None:
    cols = s.numbered('channels[{i}]')
    with np.errstate(invalid='ignore'):
        out = [np.where(c > 0, np.clip((c - 1500.0) / 500.0, -1.0, 1.0), np.nan) for c in cols]
    return {f'ch{i + 1}': c for i, c in enumerate(out)} or None


def _battery(s: _Src) -> Columns | None:
    if not {'voltage', 'current'} <= s.names:
        return None
    # sensor_msgs/BatteryState says current < 0 while discharging, but drivers differ
    # (mavros has used both signs): a multirotor in flight only discharges, so take |I|.
    return {'voltage': s.get('voltage'), 'current': np.abs(s.get('current'))}


# channel -> [(message type, extractor)], in order of preference.
SOURCES: Final[dict[str, list[tuple[str, Extractor]]]] = {
    'gyro': [('sensor_msgs/msg/Imu', lambda s: _xyz(_flu(s.vec('angular_velocity'))))],
    'accel': [('sensor_msgs/msg/Imu', lambda s: _xyz(_flu(s.vec('linear_acceleration'))))],
    'attitude': [
        ('sensor_msgs/msg/Imu', _imu_attitude),
        ('nav_msgs/msg/Odometry', lambda s: _wxyz(s.quat('pose.pose.orientation'))),
        ('geometry_msgs/msg/PoseStamped', lambda s: _wxyz(s.quat('pose.orientation'))),
        ('geometry_msgs/msg/PoseWithCovarianceStamped',
         lambda s: _wxyz(s.quat('pose.pose.orientation')))],
    'position': [
        ('geometry_msgs/msg/PoseStamped', lambda s: _xyz(_enu(s.vec('pose.position')))),
        ('nav_msgs/msg/Odometry', lambda s: _xyz(_enu(s.vec('pose.pose.position')))),
        ('geometry_msgs/msg/PoseWithCovarianceStamped',
         lambda s: _xyz(_enu(s.vec('pose.pose.position')))),
        ('geometry_msgs/msg/PointStamped', lambda s: _xyz(_enu(s.vec('point'))))],
    'velocity': [
        ('geometry_msgs/msg/TwistStamped',
         lambda s: None if 'body' in s.key.lower() else _xyz(_enu(s.vec('twist.linear')))),
        ('nav_msgs/msg/Odometry', _odom_velocity)],
    'attitude_setpoint': [
        ('geometry_msgs/msg/PoseStamped',
         lambda s: _wxyz(s.quat('pose.orientation')) if _is_attitude_setpoint(s.key) else None),
        ('mavros_msgs/msg/AttitudeTarget', lambda s: _wxyz(
            _masked_rows(s.quat('orientation'), s, 128)))],
    'rate_setpoint': [('mavros_msgs/msg/AttitudeTarget', _target_rates)],
    'position_setpoint': [
        ('geometry_msgs/msg/PoseStamped',
         lambda s: _xyz(_enu(s.vec('pose.position'))) if _is_position_setpoint(s.key) else None),
        ('mav_msgs/msg/CommandTrajectoryPositionYaw', lambda s: _xyz(_enu(s.vec('position'))))],
    'thrust_setpoint': [
        ('mavros_msgs/msg/Thrust', _thrust('thrust')),
        ('std_msgs/msg/Float64', lambda s: _thrust('data')(s) if _is_thrust(s.key) else None),
        ('std_msgs/msg/Float32', lambda s: _thrust('data')(s) if _is_thrust(s.key) else None),
        ('mavros_msgs/msg/AttitudeTarget', _thrust('thrust', 64))],
    # RotorS signs rotor speeds by spin direction; the canonical channel is the magnitude.
    'rotor_speed': [
        ('mav_msgs/msg/MotorSpeed', _motors('motor_speed[{i}]', absolute=True)),
        ('mav_msgs/msg/Actuators', _motors('angular_velocities[{i}]', absolute=True)),
        ('mavros_msgs/msg/ESCStatus',
         _motors('esc_status[{i}].rpm', RPM_TO_RAD_S, absolute=True)),
        ('mavros_msgs/msg/ESCTelemetry',
         _motors('esc_telemetry[{i}].rpm', RPM_TO_RAD_S, absolute=True))],
    'motor': [('mavros_msgs/msg/RCOut', _motors('channels[{i}]', pwm=True))],
    'battery': [('sensor_msgs/msg/BatteryState', _battery)],
    'rc': [('mavros_msgs/msg/RCIn', _rc)],
}


def _flu(v: np.ndarray | None) -> np.ndarray | None:
    return None if v is None else flu_to_frd(v)


def _enu(v: np.ndarray | None) -> np.ndarray | None:
    return None if v is None else enu_to_ned(v)


def _masked_rows(q: np.ndarray | None, s: _Src, bit: int) -> np.ndarray | None:
    if q is None:
        return None
    return np.column_stack([_masked(q[:, i], s, bit) for i in range(4)])


def _is_attitude_setpoint(name: str) -> bool:
    return bool(re.search(r'setpoint.*attitude|attitude.*(setpoint|target|cmd|command)', name,
                          re.IGNORECASE))


def _is_position_setpoint(name: str) -> bool:
    return bool(re.search(r'setpoint_position|(position|pose).*(setpoint|target|goal|cmd|command)',
                          name, re.IGNORECASE))


def _is_thrust(name: str) -> bool:
    return bool(re.search(r'thrust|throttle', name, re.IGNORECASE))


def _rank(key: str, type_rank: int, count: int) -> tuple[int, int, int, str]:
    name = next((i for i, p in enumerate(_PREFERRED) if p.search(key)), len(_PREFERRED))
    return name, type_rank, -count, key


def ros_channels(topics: Topics, msgtypes: Mapping[str, str]) -> dict[str, pd.DataFrame]:
    """Build canonical channels from decoded ROS topics.

    Args:
        topics: Decoded topics (time [s] from bag start, flattened message columns).
        msgtypes: Topic key -> message type ('sensor_msgs/msg/Imu').

    Returns:
        Canonical channel name -> frame (NED / FRD / w-x-y-z, SI), Euler angles derived.
    """
    # Values from a damaged file can be huge or NaN; they stay NaN/inf here without warnings.
    with np.errstate(over='ignore', invalid='ignore'):
        return _channels(topics, msgtypes)


def _channels(topics: Topics, msgtypes: Mapping[str, str]) -> dict[str, pd.DataFrame]:
    channels: dict[str, pd.DataFrame] = {}
    for channel, sources in SOURCES.items():
        candidates = []
        for type_rank, (msgtype, extract) in enumerate(sources):
            for key, kind in msgtypes.items():
                if kind != msgtype or key not in topics:
                    continue
                if channel in _MEASURED and _COMMAND.search(key):
                    continue
                rank = _rank(key, type_rank, len(topics.times(key)))
                candidates.append((rank, key, extract))
        for _, key, extract in sorted(candidates, key=lambda c: c[0]):
            src = _Src(topics, key)
            columns = extract(src)
            if columns and any(np.isfinite(v).any() for v in columns.values()):
                channels[channel] = make_channel(channel, src.t, columns)
                break
    for name, frame in _px4_channels(topics, msgtypes).items():
        channels.setdefault(name, frame)
    if 'mode' not in channels:
        mode = _mode(topics, msgtypes)
        if mode is not None:
            channels['mode'] = mode
    return complete_channels(channels)


def _mode(topics: Topics, msgtypes: Mapping[str, str]) -> pd.DataFrame | None:
    """Flight-mode changes from mavros_msgs/State.mode."""
    keys = sorted((k for k, v in msgtypes.items() if v == 'mavros_msgs/msg/State'
                   and k in topics and 'mode' in topics.columns(k)),
                  key=lambda k: -len(topics.times(k)))
    if not keys:
        return None
    t, mode = topics.times(keys[0]), np.asarray(topics.column(keys[0], 'mode'), dtype=object)
    if not len(t):
        return None
    change = np.r_[True, mode[1:] != mode[:-1]]
    return make_channel('mode', t[change], {'mode': mode[change]})


def _snake(name: str) -> str:
    return re.sub(r'(?<!^)(?=[A-Z])', '_', name).lower()


def _px4_channels(topics: Topics, msgtypes: Mapping[str, str]) -> dict[str, pd.DataFrame]:
    """px4_msgs topics under their uORB names, through the ULog mapping table.

    PX4's `timestamp_sample` [us, PX4 boot clock] is moved onto the bag clock with the median
    offset between the bag time and `timestamp` of the same topic.
    """
    chosen: dict[str, tuple[tuple[int, int, str], str]] = {}
    for key, kind in msgtypes.items():
        if not kind.startswith('px4_msgs/msg/') or key not in topics:
            continue
        uorb = _snake(kind.rsplit('/', 1)[1])
        last = key.rsplit('/', 1)[-1]
        rank = (0 if last == uorb else 1, -len(topics.times(key)), key)
        if uorb not in chosen or rank < chosen[uorb][0]:
            chosen[uorb] = (rank, key)
    if not chosen:
        return {}
    raw = {}
    for uorb, (_, key) in chosen.items():
        t = topics.times(key)
        columns = {c: np.asarray(topics.column(key, c)) for c in topics.columns(key)}
        if 'timestamp' in columns and 'timestamp_sample' in columns and len(t):
            stamp = columns['timestamp'].astype(np.float64) * 1e-6
            offset = float(np.median(t - stamp))
            sample = columns['timestamp_sample'].astype(np.float64)
            columns['timestamp_sample'] = np.where(sample > 0, sample * 1e-6 + offset, np.nan)
        raw[uorb] = (t, columns)
    alias = Topics(raw)
    channels = build_channels(alias, builtin_mapping('ulog'), pwm=PWM)
    if 'motor' in channels:  # PX4 sets unused actuator_motors controls to NaN
        motor = channels['motor']
        used = [c for c in motor.columns if np.isfinite(motor[c].to_numpy()).any()]
        channels['motor'] = motor[motor.columns[:motor.columns.get_loc(used[-1]) + 1]]
    rotor = channels.get('rotor_speed')
    if rotor is not None and 'esc_count' in alias.columns('esc_status'):
        count = alias.column('esc_status', 'esc_count')
        rotor = rotor.iloc[count > 0]
        n = int(count.max()) if len(count) else 0
        rotor = rotor[[c for c in rotor.columns if int(c[1:]) <= n]]
        if len(rotor) and len(rotor.columns):
            channels['rotor_speed'] = rotor
        else:
            del channels['rotor_speed']
    return channels
