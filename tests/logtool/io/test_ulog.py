"""PX4 ULog import against pyulog, the reference reader, on the shared real logs."""

from __future__ import annotations

import contextlib
import io
import warnings

import numpy as np
import pytest
from pyulog import ULog

from logtool import LogImportWarning, open_log
from tests.conftest import fixture_log, fixture_logs

ULOGS = fixture_logs('.ulg')
pytestmark = pytest.mark.fixture_logs


def _open_quiet(path):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        return open_log(path)


@pytest.fixture(scope='module', params=ULOGS or ['(no shared logs)'])
def pair(request):
    path = fixture_log(request.param)
    with contextlib.redirect_stdout(io.StringIO()):
        ref = ULog(str(path))
    return ref, _open_quiet(path)


def test_topic_counts_equal_pyulog(pair) -> None:
    ref, log = pair
    expected = {(d.name if d.multi_id == 0 else f'{d.name}.{d.multi_id}'): len(d.data['timestamp'])
                for d in ref.data_list}
    dropped = log.metadata.get('time_outliers', {})  # far-off stamps excluded with an issue
    got = {k: v['count'] + dropped.get(k, 0) for k, v in log.summary()['topics'].items()}
    assert got == expected


def test_values_and_time_base_equal_pyulog(pair) -> None:
    ref, log = pair
    for d in ref.data_list:
        key = d.name if d.multi_id == 0 else f'{d.name}.{d.multi_id}'
        if key in log.metadata.get('time_outliers', {}):
            continue  # far-off stamps excluded with an issue (tests/logtool/model)
        frame = log.topics[key]
        t = (d.data['timestamp'].astype(np.int64) - ref.start_timestamp) * 1e-6
        # samples stamped before the log start are placed at t = 0 ('clamped' issue)
        np.testing.assert_allclose(frame.index.to_numpy(), np.maximum(t, 0.0), rtol=0, atol=1e-9)
        for field, values in d.data.items():
            if field in {'timestamp', 'timestamp_sample'}:
                continue
            np.testing.assert_array_equal(frame[field].to_numpy(), values, err_msg=f'{key}.{field}')
    assert log.parameters == ref.initial_parameters


def test_canonical_units(pair) -> None:
    _, log = pair
    if log.has('gyro'):
        gyro = log.channel('gyro').to_numpy()
        # rad/s, not deg/s: a multirotor's median rate is well below 2 rad/s (115 deg/s)
        assert np.nanmedian(np.abs(gyro)) < 2.0
    if log.has('accel'):
        mag = np.linalg.norm(log.channel('accel').to_numpy(), axis=1)
        # m/s^2, not g (~1) or mg (~1000). Bounds are wide because some real logs sample a
        # vibrating airframe at 8 Hz (auterion_esc_status_log: median 12.9 m/s^2).
        assert 5.0 < np.nanmedian(mag) < 20.0
    if log.has('attitude'):
        q = log.channel('attitude').to_numpy()
        q = q[np.isfinite(q).all(axis=1)]
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    if log.has('motor'):
        m = log.channel('motor').to_numpy()
        finite = m[np.isfinite(m)]
        assert finite.min() >= -1.0 and finite.max() <= 1.0
    for name, frame in log.channels.items():
        assert frame.index.is_monotonic_increasing, name


def test_time_is_monotonic_per_topic(pair) -> None:
    _, log = pair
    for name, frame in log.topics.items():
        dt = np.diff(frame.index.to_numpy())
        assert len(dt) == 0 or (dt >= 0).mean() > 0.999, name


def test_accelerometer_reads_g_at_rest() -> None:
    log = _open_quiet(fixture_log('pyulog_sample.ulg'))
    accel = log.channel('accel').loc[:2.0].to_numpy()
    np.testing.assert_allclose(np.median(np.linalg.norm(accel, axis=1)), 9.81, atol=0.3)
    assert np.median(accel[:, 2]) < -9.0, 'FRD: at rest the specific force points up (-z)'


def test_esc_rpm_is_converted_to_rad_per_s() -> None:
    log = _open_quiet(fixture_log('auterion_esc_status_log.ulg'))
    esc = log.topics['esc_status']
    rpm = esc['esc[0].esc_rpm'].to_numpy(np.float64)[esc['esc_count'].to_numpy() > 0]
    np.testing.assert_allclose(log.channel('rotor_speed')['m1'].to_numpy(), rpm * np.pi / 30)
    assert list(log.channel('rotor_speed').columns) == ['m1', 'm2', 'm3', 'm4']


def test_raw_gyro_is_the_imu_rate_gyro() -> None:
    log = _open_quiet(fixture_log('auterion_quadrotor_local.ulg'))
    raw, ctrl = log.channel('gyro_raw'), log.channel('gyro')
    assert len(raw) == log.summary()['topics']['sensor_combined']['count']
    assert len(raw) > 3 * len(ctrl), 'sensor_combined ~219 Hz vs vehicle_angular_velocity 50 Hz'
    np.testing.assert_allclose(np.median(raw.to_numpy(), axis=0),
                               np.median(ctrl.to_numpy(), axis=0), atol=0.02)


def test_roboto_log_with_zero_esc_count_has_no_rotor_speed() -> None:
    log = _open_quiet(fixture_log('roboto_test.ulg'))
    assert 'esc_status' in log.topics
    assert not log.has('rotor_speed')


def test_multi_instance_and_appended_data() -> None:
    log = _open_quiet(fixture_log('pyulog_sample_appended_multiple.ulg'))
    assert {'actuator_outputs', 'actuator_outputs.1'} <= set(log.topics)
    assert not log.truncated


def test_motor_count_follows_rotor_geometry() -> None:
    log = _open_quiet(fixture_log('fsyrh_log_61_2024-2-6.ulg'))
    assert log.source.vehicle == 'octorotor'
    assert list(log.channel('motor').columns) == [f'm{i}' for i in range(1, 9)]


def test_corrupt_fixture_is_flagged_but_read() -> None:
    with pytest.warns(LogImportWarning, match='corrupt'):
        log = open_log(fixture_log('auterion_corrupt_actuator_armed_wrong_size.ulg'))
    assert any(i.kind == 'corrupt' for i in log.issues)
    assert log.has('gyro')


@pytest.mark.parametrize('fraction', [0.3, 0.77, 0.999])
def test_truncated_file_imports_readable_part(tmp_path, fraction) -> None:
    src = fixture_log('pyulog_sample.ulg')
    data = src.read_bytes()
    cut = tmp_path / 'cut.ulg'
    cut.write_bytes(data[: int(len(data) * fraction)])
    with pytest.warns(LogImportWarning, match='truncated'):
        log = open_log(cut)
    assert log.truncated
    full = _open_quiet(src)
    assert 0 < log.duration <= full.duration
    assert log.summary()['topics']['sensor_combined']['count'] <= 17070


def test_intact_files_are_not_truncated() -> None:
    for name in ULOGS:
        if 'corrupt' in name:
            continue
        assert not _open_quiet(fixture_log(name)).truncated, name


def test_motors_are_the_output_instance_driving_every_motor() -> None:
    """toopazo's octo-coax (PX4 v1.7) logs actuator_outputs twice: the main instance drives the
    8 motors (noutputs 8), the aux one 4 channels held at 1500 us and zeros beyond. The motor
    channel is the main one: 8 motors that each move in the air (it was the aux one, padded
    with zeros, m5-m8 NaN)."""
    log = open_log(fixture_log('toopazo_firefly_octocoax_log_78_2019-5-30.ulg'))
    motors = log.channel('motor')
    assert motors.shape[1] == 8
    air = motors.to_numpy()[(motors.index > 10.0) & (motors.index < 90.0)]
    assert np.isfinite(air).all()
    assert (air.std(axis=0) > 0.03).all() and (air.mean(axis=0) > 0.3).all()


def test_gyro_fifo_is_the_raw_gyro_at_the_sensor_rate(tmp_path) -> None:
    """sensor_gyro_fifo (IMU FIFO logging): 8 int16 samples per message, 1 ms apart, the last at
    timestamp_sample, rad/s = count x scale; gyro_raw takes every sample at 1 kHz over the
    250 Hz sensor_combined."""
    from logtool.io.write_ulog import T0_US, Topic, encode_ulog

    n_msg, per = 500, 8
    last_us = T0_US + 10_000 + (np.arange(n_msg) + 1) * per * 1000 - 1000   # last sample [us]
    t_all = (np.arange(n_msg * per) * 1000 + 10_000) * 1e-6
    tone = np.round(0.1 * np.sin(2 * np.pi * 80 * t_all) / 1e-3).reshape(n_msg, per)
    x = np.zeros((n_msg, 32), np.int16)
    x[:, :per] = tone
    fifo = Topic('sensor_gyro_fifo', (
        ('uint64_t', 'timestamp', 0), ('uint64_t', 'timestamp_sample', 0),
        ('uint32_t', 'device_id', 0), ('float', 'dt', 0), ('float', 'scale', 0),
        ('uint8_t', 'samples', 0), ('int16_t', 'x', 32), ('int16_t', 'y', 32),
        ('int16_t', 'z', 32)),
        {'timestamp': last_us + 300, 'timestamp_sample': last_us,
         'device_id': np.ones(n_msg, np.uint32), 'dt': np.full(n_msg, 1000.0),
         'scale': np.full(n_msg, 1e-3), 'samples': np.full(n_msg, per, np.uint8),
         'x': x, 'y': np.zeros_like(x), 'z': np.zeros_like(x)})
    t_sc = np.arange(0, 4.0, 0.004)
    combined = Topic('sensor_combined', (('uint64_t', 'timestamp', 0), ('float', 'gyro_rad', 3),
                                         ('float', 'accelerometer_m_s2', 3)),
                     {'timestamp': T0_US + np.round(t_sc * 1e6).astype(np.int64),
                      'gyro_rad': np.zeros((len(t_sc), 3)),
                      'accelerometer_m_s2': np.tile([0.0, 0.0, -9.81], (len(t_sc), 1))})
    path = tmp_path / 'fifo.ulg'
    path.write_bytes(encode_ulog([fifo, combined], parameters={'SYS_AUTOSTART': 4001},
                                 info={'sys_name': 'PX4'}))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path)
    raw = log.channel('gyro_raw')
    assert len(raw) == n_msg * per
    np.testing.assert_allclose(np.diff(raw.index.to_numpy()), 1e-3, atol=1e-6)
    assert raw['x'].abs().max() == pytest.approx(0.1, rel=0.01)
    assert (raw['y'] == 0).all()
