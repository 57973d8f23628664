"""ROS1 bags and ROS2 bag folders against rosbags, the reference reader, on the shared logs."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from logtool import FlightLog, LogImportWarning, LogReadError, open_log
from logtool.io.ros_channels import ros_channels
from logtool.io.ros_msgs import _shipped_files, complete_types, missing_types
from logtool.model import Topics
from logtool.model.frames import ros_quat_to_ned_frd
from tests.conftest import FIXTURE_LOGS, fixture_log

JAY = 'ethz_mavsysid_jay_2017-04-10-10-09-32.bag'
ROTORS = 'rotors_waypoint_example.bag'
ROTORS_ROS2 = ['rotors_waypoint_example_ros2_sqlite3', 'rotors_waypoint_example_ros2_mcap']
DAMAGE = settings(max_examples=20, deadline=None, derandomize=True,
                  suppress_health_check=[HealthCheck.function_scoped_fixture])
TIME = 'builtin_interfaces/msg/Time'


def open_quiet(path: Path) -> FlightLog:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        return open_log(path)


def flatten(msg: object, prefix: str = '') -> dict[str, object]:
    """Flatten a rosbags or mcap-ros2 message like logtool names columns; Time -> int ns."""
    kind = getattr(msg, '__msgtype__', type(msg).__name__)  # rosbags, else mcap-ros2 class
    if kind in (TIME, 'Time') and hasattr(msg, 'nanosec'):
        return {prefix: msg.sec * 1_000_000_000 + msg.nanosec}
    if kind in ('builtin_interfaces/msg/Duration', 'Duration') and hasattr(msg, 'nanosec'):
        return {prefix: msg.sec + msg.nanosec * 1e-9}
    if dataclasses.is_dataclass(msg):  # rosbags lists constants (upper case) as fields too
        names = [f.name for f in dataclasses.fields(msg)
                 if not f.name.startswith('_') and not f.name.isupper()]
    elif isinstance(msg, SimpleNamespace):
        names = list(type(msg).__slots__)
    elif isinstance(msg, np.ndarray | list):
        out: dict[str, object] = {}
        for i, value in enumerate(msg):
            out.update(flatten(value, f'{prefix}[{i}]'))
        return out
    else:
        return {prefix: msg}
    out = {}
    for name in names:
        out.update(flatten(getattr(msg, name), f'{prefix}.{name}' if prefix else name))
    return out


def assert_topic_equals(frame: pd.DataFrame, times_ns: np.ndarray, messages: list[dict],
                        start_ns: int, where: str) -> None:
    """The frame holds exactly these messages: same time base, same value in every field."""
    np.testing.assert_allclose(frame.index.to_numpy(), (times_ns - start_ns) * 1e-9, rtol=0,
                               atol=1e-9, err_msg=where)
    assert frame.index.is_monotonic_increasing, where
    names = dict.fromkeys(k for m in messages for k in m)  # arrays may vary in length
    assert set(frame.columns) == set(names), where
    for name in names:
        ref = np.array([m.get(name, np.nan) for m in messages])
        got = frame[name].to_numpy()
        if name.endswith('stamp'):  # Time [ns] -> s from bag start (NaN: unset or absent)
            ns = ref if ref.dtype.kind in 'iu' else np.nan_to_num(ref).astype(np.int64)
            ref = np.where(ns > 0, (ns - start_ns) * 1e-9, np.nan)
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9, err_msg=f'{where} {name}')
        elif ref.dtype.kind in 'fiub':
            np.testing.assert_array_equal(got.astype(ref.dtype), ref, err_msg=f'{where} {name}')
        else:  # text; a string some messages lack is missing there
            assert [None if pd.isna(v) else v for v in got] == [m.get(name) for m in messages], (
                f'{where} {name}')


def rosbags_reference(path: Path) -> tuple[dict, int, dict[str, int]]:
    """topic -> (times ns, flattened messages) as rosbags reads them; start ns; msgcounts."""
    topics: dict[str, tuple[list, list]] = {}
    with AnyReader([path]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        for conn, stamp, raw in reader.messages():
            times, msgs = topics.setdefault(conn.topic, ([], []))
            times.append(stamp)
            msgs.append(flatten(reader.deserialize(raw, conn.msgtype)))
        start = reader.start_time
    return topics, start, counts


def manifest_counts(name: str) -> dict[str, int]:
    files = json.loads((FIXTURE_LOGS / 'manifest.json').read_text())['files']
    entry = next(f for f in files if f['file'].rstrip('/') == name)
    return {k: v['count'] for k, v in entry['characterization']['topics'].items()}


@pytest.fixture(scope='module', params=[JAY, ROTORS, *ROTORS_ROS2])
def pair(request):
    path = fixture_log(request.param)
    return request.param, rosbags_reference(path), open_quiet(path)


@pytest.mark.fixture_logs
def test_counts_equal_rosbags_and_manifest(pair) -> None:
    name, (ref, _, counts), log = pair
    got = {k: v['count'] for k, v in log.summary()['topics'].items()}
    assert got == counts == {k: len(v[0]) for k, v in ref.items()}
    assert got == manifest_counts(name)
    assert not log.issues


@pytest.mark.fixture_logs
def test_values_and_time_base_equal_rosbags(pair) -> None:
    name, (ref, start, _), log = pair
    assert log.metadata['start_ns'] == start
    for topic, (times, msgs) in ref.items():
        assert_topic_equals(log.topics[topic], np.array(times), msgs, start, f'{name} {topic}')


@pytest.mark.fixture_logs
def test_source_info(pair) -> None:
    name, _, log = pair
    assert log.source.format == ('rosbag1' if name.endswith('.bag') else 'rosbag2')
    assert log.source.autopilot == 'ros'
    if name == JAY:  # real flight: wall-clock start, no simulator topics
        assert log.source.sitl is None
        assert log.source.start_time is not None
        assert log.source.start_time.isoformat().startswith('2017-04-10T08:09:32')
    else:  # Gazebo RotorS: ground_truth topics, sim clock from 0.38 s
        assert log.source.sitl is True
        assert log.source.start_time is None
        assert log.source.vehicle == 'quadrotor'


@pytest.mark.fixture_logs
def test_jay_canonical_channels() -> None:
    log = open_quiet(fixture_log(JAY))
    imu = log.topics['/jay/mavros/imu/data']
    accel = log.channel('accel').to_numpy()
    # FLU -> FRD: at rest on the ground the specific force points up, i.e. z ~ -9.8 in FRD
    rest = np.linalg.norm(accel[:100], axis=1)
    assert 9.3 < np.median(rest) < 10.3
    assert np.median(accel[:100, 2]) < -9.0
    np.testing.assert_array_equal(accel[:, 1], -imu['linear_acceleration.y'].to_numpy())
    gyro = log.channel('gyro').to_numpy()
    assert np.median(np.abs(gyro)) < 1.0 < np.abs(gyro).max() < 10.0  # rad/s, not deg/s
    np.testing.assert_array_equal(gyro[:, 2], -imu['angular_velocity.z'].to_numpy())
    q = log.channel('attitude')[list('wxyz')].to_numpy()
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    ros = imu[[f'orientation.{c}' for c in 'xyzw']].to_numpy()
    np.testing.assert_allclose(q, ros_quat_to_ned_frd(ros) / np.linalg.norm(ros, axis=1)[:, None],
                               atol=1e-12)
    # the setpoint topics are chosen by type and name, never as measurements
    setpoint = log.topics['/jay/mavros/setpoint_attitude/attitude']
    assert len(log.channel('attitude')) == len(imu)
    assert len(log.channel('attitude_setpoint')) == len(setpoint)
    thrust = log.channel('thrust_setpoint')
    throttle = log.topics['/jay/mavros/setpoint_attitude/att_throttle']['data'].to_numpy()
    np.testing.assert_array_equal(thrust['z'].to_numpy(), -throttle)
    assert (thrust[['x', 'y']].to_numpy() == 0).all()


@pytest.mark.fixture_logs
def test_rotors_canonical_channels() -> None:
    log = open_quiet(fixture_log(ROTORS))
    pose = log.topics['/ground_truth/pose']
    pos = log.channel('position').to_numpy()
    np.testing.assert_array_equal(pos[:, 2], -pose['pose.position.z'].to_numpy())  # ENU -> NED
    np.testing.assert_array_equal(pos[:, 0], pose['pose.position.y'].to_numpy())
    assert pos[:, 2].min() < -0.9 and np.median(pos[:, 2]) < -0.5  # flies about 1 m up
    # world-frame velocity is the derivative of the world-frame position
    t = log.channel('position').index.to_numpy()
    vel = log.channel('velocity').reindex(log.channel('position').index).to_numpy()
    dpos = np.gradient(pos, t, axis=0)
    err = np.sqrt(np.nanmean((dpos - vel) ** 2, axis=0))
    assert (err < 0.02).all() and np.abs(vel[:, 1]).max() > 1.0
    rotor = log.channel('rotor_speed')
    motors = log.topics['/motors']
    assert list(rotor.columns) == ['m1', 'm2', 'm3', 'm4']
    for i in range(4):  # RotorS signs rotor speeds by spin direction; canonical is |omega|
        np.testing.assert_array_equal(rotor[f'm{i + 1}'].to_numpy(),
                                      np.abs(motors[f'motor_speed[{i}]'].to_numpy()))
    assert (rotor.median() > 300).all() and (rotor.median() < 1000).all()  # rad/s
    q = log.channel('attitude').to_numpy()
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
    command = log.topics['/asymmetric_quadrotor/command/trajectory_position_yaw']
    np.testing.assert_array_equal(log.channel('position_setpoint')['z'].to_numpy(),
                                  -command['position.z'].to_numpy())
    yaw = log.channel('euler')['yaw'].to_numpy()
    assert np.allclose(np.median(yaw), np.pi / 2, atol=0.2)  # ENU yaw 0 = facing east (NED)


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', ROTORS_ROS2)
def test_ros2_folders_give_the_ros1_channels(name: str) -> None:
    ros1 = open_quiet(fixture_log(ROTORS))
    ros2 = open_quiet(fixture_log(name))
    assert set(ros2.channels) == set(ros1.channels)
    for channel, frame in ros1.channels.items():
        pd.testing.assert_frame_equal(ros2.channels[channel], frame, check_exact=True)


# -- type-based choice and frames, on decoded topics built in memory -------------------------

def _imu_columns(n: int, gx: float, q_xyzw: tuple[float, ...], cov0: float) -> dict:
    cols = {f'angular_velocity.{a}': np.full(n, v) for a, v in zip('xyz', (gx, 0.0, 0.0),
                                                                    strict=True)}
    cols |= {f'linear_acceleration.{a}': np.full(n, v) for a, v in zip('xyz', (0, 0, 9.81),
                                                                       strict=True)}
    cols |= {f'orientation.{a}': np.full(n, v) for a, v in zip('xyzw', q_xyzw, strict=True)}
    cols['orientation_covariance[0]'] = np.full(n, cov0)
    return cols


def test_channels_chosen_by_type_then_name() -> None:
    t = np.arange(5) * 0.01
    half = np.sqrt(0.5)
    pose = {f'pose.position.{a}': np.full(5, v) for a, v in zip('xyz', (1.0, 2.0, 3.0),
                                                                strict=True)}
    pose |= {f'pose.orientation.{a}': np.full(5, v) for a, v in zip('xyzw', (0, 0, 0, 1.0),
                                                                     strict=True)}
    topics = Topics({
        '/uav/mavros/imu/data_raw': (t, _imu_columns(5, 1.0, (0, 0, 0, 0), -1.0)),
        '/uav/mavros/imu/data': (t, _imu_columns(5, 2.0, (0, 0, half, half), 0.0)),
        '/uav/mavros/setpoint_position/local': (t, pose),
        '/uav/mavros/local_position/pose': (t, {k: v * 2 for k, v in pose.items()}),
    })
    msgtypes = {'/uav/mavros/imu/data_raw': 'sensor_msgs/msg/Imu',
                '/uav/mavros/imu/data': 'sensor_msgs/msg/Imu',
                '/uav/mavros/setpoint_position/local': 'geometry_msgs/msg/PoseStamped',
                '/uav/mavros/local_position/pose': 'geometry_msgs/msg/PoseStamped'}
    channels = ros_channels(topics, msgtypes)
    assert (channels['gyro']['x'] == 2.0).all()  # imu/data over imu/data_raw
    assert (channels['accel']['z'] == -9.81).all()  # FLU -> FRD
    # ENU yaw +90 deg (facing north) is NED yaw 0; the local_position pose would give yaw 0 too,
    # but the Imu type ranks first and has a valid orientation
    np.testing.assert_allclose(channels['euler']['yaw'], 0.0, atol=1e-12)
    # the position setpoint is never the position; ENU (2, 4, 6) -> NED (4, 2, -6)
    np.testing.assert_array_equal(channels['position'].to_numpy()[0], [4.0, 2.0, -6.0])


def test_odometry_twist_is_rotated_into_the_world() -> None:
    t = np.arange(3) * 0.1
    half = np.sqrt(0.5)
    odom = {f'pose.pose.position.{a}': np.zeros(3) for a in 'xyz'}
    odom |= {f'pose.pose.orientation.{a}': np.full(3, v) for a, v in zip('xyzw',
                                                                         (0, 0, half, half),
                                                                         strict=True)}
    odom |= {f'twist.twist.linear.{a}': np.full(3, v) for a, v in zip('xyz', (2.0, 0, 0.5),
                                                                      strict=True)}
    channels = ros_channels(Topics({'/odometry': (t, odom)}),
                            {'/odometry': 'nav_msgs/msg/Odometry'})
    # facing north (ENU yaw 90 deg), 2 m/s forward and 0.5 m/s up in the body: NED (2, 0, -0.5)
    np.testing.assert_allclose(channels['velocity'].to_numpy(), [[2.0, 0.0, -0.5]] * 3,
                               atol=1e-12)


# -- layouts with strings and sequences of varying length, ROS1 and CDR ---------------------

MAVROS_ESC = ('mavros_msgs/msg/ESCStatusItem', 'mavros_msgs/msg/ESCStatus')


def _varied_messages(store, k: int) -> list[tuple[str, str, object]]:
    """(topic, type, message) for message k: frame ids, child frames, cells and ESCs vary."""
    types = store.types
    rng = np.random.default_rng(k)

    def header(frame_id: str):
        extra = {'seq': k} if 'seq' in dict(store.fielddefs['std_msgs/msg/Header'][1]) else {}
        return types['std_msgs/msg/Header'](**extra, stamp=types[TIME](sec=2, nanosec=k * 10**6),
                                            frame_id=frame_id)

    def vec(*v):
        return types['geometry_msgs/msg/Vector3'](*(float(x) for x in v))

    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    quat = types['geometry_msgs/msg/Quaternion'](*q)
    pose = types['geometry_msgs/msg/Pose'](types['geometry_msgs/msg/Point'](*rng.normal(size=3)),
                                           quat)
    twist = types['geometry_msgs/msg/Twist'](vec(*rng.normal(size=3)), vec(*rng.normal(size=3)))
    imu = types['sensor_msgs/msg/Imu'](
        header('imu' * (k % 3)), quat, rng.normal(size=9), vec(*rng.normal(size=3)),
        rng.normal(size=9), vec(0.1, -0.2, 9.81), rng.normal(size=9))
    odom = types['nav_msgs/msg/Odometry'](
        header('odom'), ['', 'base_link', 'b'][k % 3],
        types['geometry_msgs/msg/PoseWithCovariance'](pose, rng.normal(size=36)),
        types['geometry_msgs/msg/TwistWithCovariance'](twist, rng.normal(size=36)))
    battery = types['sensor_msgs/msg/BatteryState'](
        header(''), 15.2 - k * 0.01, 25.0, -(10.0 + k % 5), 1.0, 2.0, 2.2, 0.5, 2, 1, 3, k % 2 == 0,
        np.full(k % 4, 3.8, np.float32), np.full((k % 2) * 2, 30.0, np.float32),
        'bay' * (k % 2), f'SN{k}')
    item = types[MAVROS_ESC[0]]
    esc = types[MAVROS_ESC[1]](header('esc'), [
        item(header('e' * i), rpm=(-1) ** i * (5000 + 10 * i + k), voltage=16.0, current=1.5)
        for i in range(k % 3 + 1)])
    return [('/imu', 'sensor_msgs/msg/Imu', imu), ('/odom', 'nav_msgs/msg/Odometry', odom),
            ('/battery', 'sensor_msgs/msg/BatteryState', battery),
            ('/mavros/esc_status', MAVROS_ESC[1], esc),
            ('/float', 'std_msgs/msg/Float64', types['std_msgs/msg/Float64'](k * 0.5))]


def _write_varied_bag(path: Path, ros1: bool) -> None:
    from rosbags.rosbag1 import Writer as Writer1

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    texts = _shipped_files()
    for name in MAVROS_ESC:
        store.register(get_types_from_msg(texts[name], name))
    if ros1:
        writer = Writer1(path)
        writer.set_compression(Writer1.CompressionFormat.BZ2)
        serialize = store.serialize_ros1
    else:
        writer = Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3)
        serialize = store.serialize_cdr
    with writer:
        conns = {}
        for k in range(60):
            for topic, msgtype, msg in _varied_messages(store, k):
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
                writer.write(conns[topic], 10**9 + k * 10**7, serialize(msg, msgtype))


@pytest.mark.parametrize('ros1', [True, False], ids=['ros1', 'ros2'])
def test_varied_layouts_equal_rosbags(tmp_path: Path, ros1: bool) -> None:
    path = tmp_path / ('varied.bag' if ros1 else 'varied')
    _write_varied_bag(path, ros1)
    ref, start, _ = rosbags_reference(path)
    log = open_quiet(path)
    assert not log.issues
    for topic, (times, msgs) in ref.items():
        assert_topic_equals(log.topics[topic], np.array(times), msgs, start, topic)
    battery = log.channel('battery')
    np.testing.assert_allclose(battery['current'], [10.0 + k % 5 for k in range(60)])
    rotor = log.channel('rotor_speed')  # |rpm| of however many ESCs report, NaN for the rest
    assert list(rotor.columns) == ['m1', 'm2', 'm3']
    np.testing.assert_allclose(rotor['m2'].to_numpy()[1::3], (5010 + np.arange(1, 60, 3))
                               * 2 * np.pi / 60)
    assert np.isnan(rotor['m3'].to_numpy()[0::3]).all()
    if ros1:  # bz2 chunks, read again by the scanner when the index is cut off
        data = path.read_bytes()
        cut = tmp_path / 'cut.bag'
        cut.write_bytes(data[: len(data) - 200])
        salvaged = open_quiet(cut)
        assert salvaged.truncated
        for key in log.topics:
            pd.testing.assert_frame_equal(salvaged.topics[key], log.topics[key])


# -- message types without definitions in the bag: px4_msgs and mavros_msgs ----------------

def _typestore():
    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(complete_types(_shipped_files(), {}))
    store.register(get_types_from_msg('float64 value\nstring name', 'my_msgs/msg/Custom'))
    return store


def _message(store, msgtype: str, **values):
    """A message of `msgtype` with every field zero/empty except `values`."""
    from rosbags.interfaces import Nodetype

    def default(desc):
        node, arg = desc
        if node == Nodetype.BASE:
            return '' if arg[0] == 'string' else False if arg[0] == 'bool' else 0
        if node == Nodetype.NAME:
            return _message(store, arg)
        sub, n = arg
        if sub[0] == Nodetype.BASE and sub[1][0] != 'string':
            code = {'bool': 'bool', 'char': 'uint8', 'byte': 'int8'}.get(sub[1][0], sub[1][0])
            return np.zeros(n if node == Nodetype.ARRAY else 0, dtype=code)
        return [default(sub) for _ in range(n if node == Nodetype.ARRAY else 0)]

    fields = store.fielddefs[msgtype][1]
    return store.types[msgtype](**{name: values.get(name, default(desc))
                                   for name, desc in fields})


def _write_ros2_bag(path: Path) -> None:
    """A ROS2 bag holding no definitions, like sqlite3 bags recorded before ROS2 Iron."""
    store = _typestore()
    types = store.types
    n = 50
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        def conn(topic: str, msgtype: str):
            return writer.add_connection(topic, msgtype, typestore=store, msgdef='',
                                         rihs01='RIHS01_' + '0' * 64)
        rates = conn('/fmu/out/vehicle_angular_velocity', 'px4_msgs/msg/VehicleAngularVelocity')
        esc = conn('/fmu/out/esc_status', 'px4_msgs/msg/EscStatus')
        motors = conn('/fmu/out/actuator_motors', 'px4_msgs/msg/ActuatorMotors')
        rcout = conn('/mavros/rc/out', 'mavros_msgs/msg/RCOut')
        custom = conn('/custom', 'my_msgs/msg/Custom')
        state = conn('/mavros/state', 'mavros_msgs/msg/State')
        px4 = {name: conn(f'/fmu/out/{name}', f'px4_msgs/msg/{kind}') for name, kind in (
            ('vehicle_attitude', 'VehicleAttitude'), ('sensor_combined', 'SensorCombined'),
            ('vehicle_local_position', 'VehicleLocalPosition'),
            ('vehicle_rates_setpoint', 'VehicleRatesSetpoint'),
            ('battery_status', 'BatteryStatus'))}
        rosout = conn('/rosout', 'rcl_interfaces/msg/Log')
        report = types['px4_msgs/msg/EscReport']
        for k in range(n):
            stamp = 10**9 + k * 10**7
            boot_us = 5_000_000 + k * 10_000
            writes = [
                (rates, types['px4_msgs/msg/VehicleAngularVelocity'](
                    timestamp=boot_us, timestamp_sample=boot_us - 2000,
                    xyz=np.array([0.1, -0.2, k * 0.01], np.float32),
                    xyz_derivative=np.zeros(3, np.float32))),
                (esc, types['px4_msgs/msg/EscStatus'](
                    timestamp=boot_us, counter=k, motor_temperature_counter=0, esc_count=4,
                    esc_connectiontype=5, esc_online_flags=15, esc_armed_flags=15,
                    esc=[report(timestamp=boot_us, esc_errorcount=0,
                                esc_rpm=6000 + 100 * i if i < 4 else 0, esc_voltage=16.0,
                                esc_current=3.0, esc_temperature=40.0, motor_temperature=0.0,
                                esc_address=i, esc_cmdcount=0, esc_state=0,
                                actuator_function=101 + i, failures=0, esc_power=50)
                         for i in range(8)])),
                (motors, types['px4_msgs/msg/ActuatorMotors'](
                    timestamp=boot_us, timestamp_sample=boot_us, reversible_flags=0,
                    control=np.array([0.5] * 4 + [np.nan] * 8, np.float32))),
                (rcout, types['mavros_msgs/msg/RCOut'](
                    header=types['std_msgs/msg/Header'](
                        stamp=types[TIME](sec=1, nanosec=k * 10**7), frame_id=''),
                    channels=np.array([1500, 1250, 1750, 2000, 0, 0], np.uint16))),
                (custom, types['my_msgs/msg/Custom'](value=1.0, name='x')),
                (state, types['mavros_msgs/msg/State'](
                    header=types['std_msgs/msg/Header'](stamp=types[TIME](sec=1, nanosec=0),
                                                        frame_id=''),
                    connected=True, armed=k >= 10, guided=k >= 30, manual_input=False,
                    mode='OFFBOARD' if k >= 30 else 'POSCTL', system_status=4)),
            ]
            f32 = np.float32
            writes += [
                (px4['vehicle_attitude'], _message(
                    store, 'px4_msgs/msg/VehicleAttitude', timestamp=boot_us,
                    timestamp_sample=boot_us, q=np.array([0.6, 0.0, 0.0, 0.8], f32))),
                (px4['sensor_combined'], _message(
                    store, 'px4_msgs/msg/SensorCombined', timestamp=boot_us,
                    gyro_rad=np.array([0.0, 0.0, 0.1], f32),
                    accelerometer_m_s2=np.array([0.0, 0.0, -9.81], f32))),
                (px4['vehicle_local_position'], _message(
                    store, 'px4_msgs/msg/VehicleLocalPosition', timestamp=boot_us,
                    timestamp_sample=boot_us, x=1.0, y=2.0, z=-3.0 - k * 0.01, vz=-1.0,
                    # the estimator's validity flags, as a PX4 with a position fix sets them
                    xy_valid=True, z_valid=True, v_xy_valid=True, v_z_valid=True)),
                (px4['vehicle_rates_setpoint'], _message(
                    store, 'px4_msgs/msg/VehicleRatesSetpoint', timestamp=boot_us, roll=0.5,
                    pitch=-0.5, yaw=0.25, thrust_body=np.array([0, 0, -0.6], f32))),
                (px4['battery_status'], _message(
                    store, 'px4_msgs/msg/BatteryStatus', timestamp=boot_us, connected=True,
                    voltage_v=16.2, current_a=12.5, id=1)),
            ]
            if k in (10, 30):
                writes.append((rosout, types['rcl_interfaces/msg/Log'](
                    stamp=types[TIME](sec=1, nanosec=0), level=30, name='mavros',
                    msg=f'event {k}', file='', function='', line=0)))
            for connection, msg in writes:
                writer.write(connection, stamp, store.serialize_cdr(msg, connection.msgtype))


def test_shipped_definitions_are_complete() -> None:
    types = complete_types(_shipped_files(), {})
    for msgtype in _shipped_files():
        assert missing_types(msgtype, types) == [], msgtype


def test_px4_and_mavros_topics_without_definitions_in_the_bag(tmp_path: Path) -> None:
    _write_ros2_bag(tmp_path / 'bag')
    log = open_quiet(tmp_path / 'bag')
    assert [i.kind for i in log.issues] == ['skipped_topic']  # my_msgs/Custom: no definition
    assert log.issues[0].topic == '/custom' and '/custom' not in log.topics
    gyro = log.channel('gyro')  # px4_msgs: already FRD; time from timestamp_sample
    np.testing.assert_allclose(gyro.index.to_numpy(), np.arange(50) * 0.01 - 0.002, atol=1e-9)
    np.testing.assert_allclose(gyro['y'], -0.2, rtol=1e-6)
    rotor = log.channel('rotor_speed')
    assert list(rotor.columns) == ['m1', 'm2', 'm3', 'm4']  # esc_count = 4 of 8 reports
    np.testing.assert_allclose(rotor.iloc[0].to_numpy(),
                               (6000 + 100 * np.arange(4)) * 2 * np.pi / 60)
    # mavros RCOut PWM [us] -> [0, 1] over 1000..2000; the unused (0) outputs are dropped.
    # It wins over px4 actuator_motors: ROS-native channels come first.
    np.testing.assert_allclose(log.channel('motor').iloc[0].to_numpy(), [0.5, 0.25, 0.75, 1.0])
    assert list(log.topics['/mavros/rc/out'].columns)[-1] == 'channels[5]'
    # px4_msgs under their uORB names through the ULog mapping: already NED/FRD, w-x-y-z
    np.testing.assert_allclose(log.channel('attitude').iloc[0].to_numpy(), [0.6, 0, 0, 0.8],
                               rtol=1e-6)
    np.testing.assert_allclose(log.channel('accel')['z'], -9.81, rtol=1e-6)
    np.testing.assert_allclose(log.channel('position').iloc[0].to_numpy(), [1, 2, -3],
                               rtol=1e-6)
    np.testing.assert_allclose(log.channel('velocity')['z'], -1.0)
    np.testing.assert_allclose(log.channel('rate_setpoint').iloc[0].to_numpy(),
                               [0.5, -0.5, 0.25])
    np.testing.assert_allclose(log.channel('battery').iloc[0].to_numpy(), [16.2, 12.5],
                               rtol=1e-6)
    mode = log.channel('mode')  # one row per change of mavros State.mode
    assert list(mode['mode']) == ['POSCTL', 'OFFBOARD']
    np.testing.assert_allclose(mode.index.to_numpy(), [0.0, 0.3])
    assert list(log.messages['text']) == ['event 10', 'event 30']
    assert set(log.messages['severity']) == {'warning'}


# -- damage -------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def full_logs() -> dict[str, FlightLog]:
    return {name: open_quiet(fixture_log(name)) for name in (JAY, ROTORS)}


@pytest.mark.fixture_logs
@DAMAGE
@given(name=st.sampled_from([JAY, ROTORS]), fraction=st.floats(0.0, 1.0, exclude_max=True))
def test_cut_bag_imports_the_complete_chunks(tmp_path_factory, full_logs, name: str,
                                             fraction: float) -> None:
    data = fixture_log(name).read_bytes()
    path = tmp_path_factory.mktemp('cut') / name
    path.write_bytes(data[: int(len(data) * fraction)])
    try:
        log = open_quiet(path)
    except LogReadError as err:
        assert path.name in str(err)
        return
    assert log.truncated
    full = full_logs[name]
    shift = (log.metadata['start_ns'] - full.metadata['start_ns']) * 1e-9
    for key in log.topics:  # a cut keeps the first chunks: each topic is a prefix of the bag's
        got, ref = log.topics[key], full.topics[key]
        ref = ref.iloc[:len(got)]
        np.testing.assert_allclose(got.index.to_numpy() + shift, ref.index.to_numpy(), atol=1e-9)
        values = [c for c in ref.columns if not c.endswith('stamp')]
        np.testing.assert_array_equal(got[values].to_numpy(), ref[values].to_numpy())


@pytest.mark.fixture_logs
@DAMAGE
@given(name=st.sampled_from([JAY, ROTORS]), data=st.data())
def test_corrupt_bag_never_raises_but_log_read_error(tmp_path_factory, name: str, data) -> None:
    raw = bytearray(fixture_log(name).read_bytes())
    n = data.draw(st.integers(1, 64))
    start = data.draw(st.integers(0, len(raw) - 1))
    raw[start:start + n] = data.draw(st.binary(min_size=n, max_size=n))
    path = tmp_path_factory.mktemp('corrupt') / name
    path.write_bytes(bytes(raw))
    try:
        log = open_quiet(path)
    except LogReadError as err:
        assert path.name in str(err)
    else:
        for key in log.topics:
            assert log.topics[key].index.is_monotonic_increasing


@pytest.mark.fixture_logs
def test_unindexed_bag_is_scanned(tmp_path: Path) -> None:
    """A recording that was never closed has index_pos = 0: every chunk is still readable."""
    data = bytearray(fixture_log(ROTORS).read_bytes())
    at = data.index(b'index_pos=') + len(b'index_pos=')
    data[at:at + 8] = bytes(8)
    path = tmp_path / 'unindexed.bag'
    path.write_bytes(bytes(data))
    log = open_quiet(path)
    assert log.issues[0].kind == 'truncated'
    assert {k: v['count'] for k, v in log.summary()['topics'].items()} == manifest_counts(ROTORS)


@pytest.mark.parametrize('tail', [b'', b'\x00' * 100, b'\xff' * 5000])
def test_magic_then_garbage_is_one_clear_error(tmp_path: Path, tail: bytes) -> None:
    path = tmp_path / 'garbage.bag'
    path.write_bytes(b'#ROSBAG V2.0\n' + tail)
    with pytest.raises(LogReadError, match=r'garbage\.bag'):
        open_quiet(path)
