"""Round trips: each writer's file read by its reference reader and by the project's importer."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pymavlink import DFReader
from pyulog import ULog

from logtool.airframe import load_airframe
from logtool.io import open_log
from logtool.io.ulog import UlogReader
from logtool.io.write_dataflash import ardupilot_parameters, write_dataflash
from logtool.io.write_tabular import write_tabular
from logtool.io.write_ulog import T0_US, px4_parameters, write_ulog
from logtool.sim import OutputFormatError, SimConfig, save_flight, simulate

AIRFRAMES = Path(__file__).resolve().parents[3] / 'fixtures' / 'airframes'
RPM = 60.0 / (2.0 * np.pi)


@pytest.fixture(scope='module')
def flight():
    frame = load_airframe(AIRFRAMES / 'fx450.toml')
    return simulate(frame, SimConfig(manoeuvre='identification', duration=8.0, seed=5,
                                     log_rate_hz=125.0))


@pytest.fixture(scope='module')
def ulog_path(flight, tmp_path_factory):
    path = tmp_path_factory.mktemp('ulog') / 'flight.ulg'
    params = px4_parameters(flight.airframe, hover_throttle=0.68)
    write_ulog(path, flight.streams, n_motors=4, parameters=params,
               messages=[(0.5, 54, 'hello from the simulator')])
    return path


def test_ulog_read_by_pyulog(flight, ulog_path):
    ulog = ULog(str(ulog_path))
    assert not ulog.file_corruption
    s = flight.streams
    sc = ulog.get_dataset('sensor_combined').data
    np.testing.assert_array_equal(sc['timestamp'], T0_US + np.round(s['imu']['t'] * 1e6))
    np.testing.assert_allclose(sc['gyro_rad[1]'], s['imu']['gyro_y'], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(sc['accelerometer_m_s2[2]'], s['imu']['accel_z'], rtol=1e-6)
    esc = ulog.get_dataset('esc_status').data
    for i in range(4):
        np.testing.assert_array_equal(esc[f'esc[{i}].esc_rpm'],
                                      np.round(s['rotor_speed'][f'm{i + 1}'] * RPM))
    assert np.all(esc['esc_count'] == 4)
    att = ulog.get_dataset('vehicle_attitude').data
    np.testing.assert_allclose(att['q[0]'], s['attitude']['w'], rtol=1e-6)
    motors = ulog.get_dataset('actuator_motors').data
    np.testing.assert_allclose(motors['control[3]'], s['motors']['m4'], rtol=1e-6)
    assert np.all(np.isnan(motors['control[4]']))
    out = ulog.get_dataset('actuator_outputs').data
    np.testing.assert_allclose(out['output[0]'], 1000 + 1000 * s['motors_slow']['m1'], rtol=1e-6)
    p = ulog.initial_parameters
    assert p['CA_ROTOR_COUNT'] == 4 and p['MAV_TYPE'] == 2 and p['PWM_MAIN_MAX'] == 2000
    rotors = flight.airframe.rotors
    for i, r in enumerate(rotors):
        assert p[f'CA_ROTOR{i}_PX'] == pytest.approx(r.x, rel=1e-6)
        assert p[f'CA_ROTOR{i}_PY'] == pytest.approx(r.y, rel=1e-6)
        assert np.sign(p[f'CA_ROTOR{i}_KM']) == r.spin
    assert [m.message for m in ulog.logged_messages] == ['hello from the simulator']
    assert ulog.msg_info_dict['sys_name'] == 'PX4'


def test_ulog_data_messages_are_in_time_order(ulog_path):
    data = ulog_path.read_bytes()
    pos, last, n = 16, -1, 0
    while pos + 3 <= len(data):
        size, kind = struct.unpack_from('<HB', data, pos)
        if kind == ord('D'):
            (ts,) = struct.unpack_from('<Q', data, pos + 5)
            assert ts >= last
            last, n = ts, n + 1
        pos += 3 + size
    assert pos == len(data) and n > 1000


def test_ulog_read_by_project_importer(flight, ulog_path):
    log = UlogReader().read(ulog_path)
    s = flight.streams
    assert log.source.autopilot == 'px4' and log.source.sitl
    assert not log.issues
    gyro = log.channel('gyro')
    np.testing.assert_allclose(gyro.index, s['angular_velocity']['t'], atol=1e-6)
    np.testing.assert_allclose(gyro['z'], s['angular_velocity']['z'], rtol=1e-6, atol=1e-9)
    rotor = log.channel('rotor_speed')
    np.testing.assert_allclose(rotor['m2'], np.round(s['rotor_speed']['m2'] * RPM) / RPM,
                               rtol=1e-9)
    motor = log.channel('motor')
    np.testing.assert_allclose(motor['m1'], s['motors']['m1'], rtol=1e-6)
    pos = log.channel('position')
    np.testing.assert_allclose(pos['z'], s['local_position']['z'], rtol=1e-6)
    thrust = log.channel('thrust_setpoint')
    assert np.all(thrust['z'] < 0)
    assert list(log.channel('mode')['mode']) == ['POSCTL']
    # the ground-truth topics carry the simulated state
    truth = log.topics['vehicle_local_position_groundtruth']
    k = np.searchsorted(s['truth']['t'], truth.index.to_numpy())
    np.testing.assert_allclose(truth['vx'], s['truth']['vx'][k], rtol=1e-5, atol=1e-6)


@pytest.fixture(scope='module')
def bin_path(flight, tmp_path_factory):
    path = tmp_path_factory.mktemp('df') / 'flight.bin'
    params = ardupilot_parameters(flight.airframe, hover_throttle=0.68)
    write_dataflash(path, flight.streams, n_motors=4, parameters=params,
                    texts=[(0.0, 'Frame: QUAD/X')])
    return path


def _df_messages(path, kind):
    """Read every `kind` message with pymavlink; return them and the parameters."""
    reader = DFReader.DFReader_binary(str(path))
    out = []
    while (m := reader.recv_match(type=kind)) is not None:
        out.append(m.to_dict())
    params = dict(reader.params)
    reader.close()
    return pd.DataFrame(out), params


def test_dataflash_read_by_pymavlink(flight, bin_path):
    s = flight.streams
    imu, params = _df_messages(bin_path, 'IMU')
    np.testing.assert_array_equal(imu['TimeUS'], T0_US + np.round(s['imu']['t'] * 1e6))
    np.testing.assert_allclose(imu['GyrX'], s['imu']['gyro_x'], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(imu['AccZ'], s['imu']['accel_z'], rtol=1e-6)
    assert params['FRAME_CLASS'] == 1 and params['MOT_PWM_MAX'] == 2000
    assert params['SERVO3_FUNCTION'] == 35
    esc, _ = _df_messages(bin_path, 'ESC')
    for i in range(4):
        rows = esc[esc['Instance'] == i]
        np.testing.assert_allclose(rows['RPM'], s['rotor_speed'][f'm{i + 1}'] * RPM, atol=0.005)
    att, _ = _df_messages(bin_path, 'ATT')
    q = np.column_stack([s['attitude'][c] for c in 'wxyz'])
    roll = np.degrees(np.arctan2(2 * (q[:, 0] * q[:, 1] + q[:, 2] * q[:, 3]),
                                 1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2)))
    np.testing.assert_allclose(att['Roll'], roll, atol=0.005 + 1e-9)   # centi-degrees
    rcou, _ = _df_messages(bin_path, 'RCOU')
    np.testing.assert_allclose(rcou['C2'], np.round(1000 + 1000 * s['motors']['m2']))
    mode, _ = _df_messages(bin_path, 'MODE')
    assert list(mode['ModeNum']) == [16]   # POSHOLD
    bat, _ = _df_messages(bin_path, 'BAT')
    np.testing.assert_allclose(bat['Volt'], s['battery']['voltage'], rtol=1e-6)


def test_dataflash_read_by_project_importer(flight, bin_path):
    log = open_log(bin_path)
    assert log.source.format == 'dataflash' and log.source.vehicle == 'quadrotor'
    s = flight.streams
    assert not log.issues
    gyro = log.channel('gyro')
    np.testing.assert_allclose(gyro['x'], s['imu']['gyro_x'], rtol=1e-6, atol=1e-9)
    rotor = log.channel('rotor_speed')
    np.testing.assert_allclose(rotor['m3'], s['rotor_speed']['m3'], atol=0.005 / RPM + 1e-9)
    motor = log.channel('motor')
    np.testing.assert_allclose(motor['m4'], np.round(1000 * s['motors']['m4']) / 1000, atol=1e-9)
    assert list(log.channel('mode')['mode']) == ['POSHOLD']
    pos = log.channel('position')
    assert np.abs(pos['z'].to_numpy() + 5.0).max() < 2.0


def test_csv_read_back_with_its_mapping(flight, tmp_path):
    csv, mapping = write_tabular(tmp_path / 'flight.csv', flight.streams, n_motors=4)
    assert mapping.name == 'flight.mapping.toml'
    table = pd.read_csv(csv)
    s = flight.streams
    np.testing.assert_allclose(table['motor_3'], s['motors']['m3'], rtol=1e-8)
    log = open_log(csv)
    assert log.source.format == 'tabular'
    motor = log.channel('motor')
    np.testing.assert_allclose(motor['m3'], s['motors']['m3'], rtol=1e-8)
    rotor = log.channel('rotor_speed')
    k = np.clip(np.searchsorted(s['rotor_speed']['t'], s['motors']['t'], side='right') - 1, 0,
                None)
    np.testing.assert_allclose(rotor['m1'], s['rotor_speed']['m1'][k], rtol=1e-8)
    att = log.channel('attitude')
    assert np.allclose(np.linalg.norm(att.to_numpy(), axis=1), 1.0)
    np.testing.assert_allclose(log.channel('thrust_setpoint')['z'], -s['rates_setpoint']['thrust'],
                               rtol=1e-8)


@pytest.mark.parametrize('suffix', ['.ulg', '.bin', '.csv'])
def test_save_flight_writes_log_and_truth(flight, tmp_path, suffix):
    log, truth = save_flight(flight, tmp_path / f'f{suffix}')
    assert log.exists() and truth == tmp_path / 'truth.json'
    data = json.loads(truth.read_text())
    assert data['seed'] == 5 and data['airframe']['mass'] == 2.125 and data['log'] == log.name
    imported = open_log(log)
    assert imported.has('gyro') and imported.has('rotor_speed') and imported.has('motor')


def test_save_flight_rejects_unknown_format(flight, tmp_path):
    with pytest.raises(OutputFormatError, match=r'\.mcap'):
        save_flight(flight, tmp_path / 'f.mcap')
