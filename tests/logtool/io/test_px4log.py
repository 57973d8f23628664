"""Legacy PX4 sdlog2 (.px4log) reader against pymavlink's DFReader on the shared sdlog2 log."""

from __future__ import annotations

import collections
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink import DFReader

from logtool.errors import CorruptLogError
from logtool.io import open_log, sniff_format
from logtool.io.dataflash import DataflashReader
from logtool.io.dataflash_scan import scan
from logtool.io.px4log import Px4logReader, looks_like_sdlog2
from logtool.io.registry import read_with_fallback
from logtool.model import FlightLog
from tests.conftest import fixture_bytes, fixture_log, fixture_logs, read_damaged
from tests.logtool.io.test_dataflash import DAMAGE_KINDS, assert_topic_equals, counts_by_type

NAME = 'px4plot_sample.px4log'
FIXTURE_CHECK = HealthCheck.function_scoped_fixture  # tmp_path is only overwritten


class Reference:
    """Every message DFReader returns, by type, with pymavlink's timestamps."""

    def __init__(self, path: Path) -> None:
        reader = DFReader.DFReader_binary(str(path))
        self.messages: dict[str, list[DFReader.DFMessage]] = collections.defaultdict(list)
        while (m := reader.recv_msg()) is not None:
            self.messages[m.get_type()].append(m)
        self.params = dict(reader.params)


@pytest.fixture(scope='module')
def px4log() -> tuple[Path, FlightLog, Reference]:
    path = fixture_log(NAME)
    return path, open_log(path), Reference(path)


@pytest.mark.fixture_logs
def test_sniffed_as_px4_not_ardupilot(px4log: tuple[Path, FlightLog, Reference]) -> None:
    path, log, _ = px4log
    assert sniff_format(path) is Px4logReader
    src = log.source
    assert (src.format, src.autopilot, src.vehicle, src.hardware) == (
        'px4log', 'px4', 'quadrotor', 'PX4FMU_V4')
    assert src.software == 'PX4 40aa78572069088ea9bf295c40b04e28ec7f9642' and src.sitl is False
    assert src.start_time is not None and src.start_time.year == 2017
    for name in fixture_logs('.bin'):  # ArduPilot's logs stay DataFlash
        assert sniff_format(fixture_log(name)) is DataflashReader, name


@pytest.mark.fixture_logs
def test_counts_and_every_field_equal_pymavlink(px4log: tuple[Path, FlightLog, Reference]) -> None:
    _, log, ref = px4log
    assert counts_by_type(log) == {k: len(v) for k, v in ref.messages.items()}
    assert set(log.topics) == set(ref.messages)  # sdlog2 has no instance fields
    for key, frame in log.topics.items():
        assert_topic_equals(frame, ref.messages[key], key)


@pytest.mark.fixture_logs
def test_time_is_time_start_time(px4log: tuple[Path, FlightLog, Reference]) -> None:
    _, log, ref = px4log
    first = ref.messages['TIME'][0]
    assert log.duration == pytest.approx(
        (ref.messages['TIME'][-1].StartTime - first.StartTime) * 1e-6, abs=1e-9)
    assert log.duration == pytest.approx(72.33, abs=0.01)  # the README's TIME span
    for key, frame in log.topics.items():  # pymavlink: each message at the latest TIME
        ts = np.array([m._timestamp for m in ref.messages[key]]) - first._timestamp
        np.testing.assert_allclose(frame.index.to_numpy(), ts, atol=1e-6, err_msg=key)
        assert frame.index.is_monotonic_increasing, key
    np.testing.assert_array_equal(log.topics['TIME'].index.to_numpy(), (
        log.topics['TIME']['StartTime'].to_numpy().astype(np.int64) - first.StartTime) * 1e-6)
    assert not log.issues and not len(log.messages)  # sdlog2 logs no text: none, as pymavlink
    assert len(ref.messages['MSG']) == 0


@pytest.mark.fixture_logs
def test_parameters_equal_pymavlink(px4log: tuple[Path, FlightLog, Reference]) -> None:
    _, log, ref = px4log
    changes = {name: value for _, name, value in log.metadata['parameter_changes']}
    assert dict(log.parameters) | changes == ref.params
    assert (log.parameters['PWM_MIN'], log.parameters['PWM_MAX']) == (1075.0, 1950.0)


@pytest.mark.fixture_logs
def test_canonical_channels_in_si(px4log: tuple[Path, FlightLog, Reference]) -> None:
    _, log, _ = px4log
    assert {'gyro', 'gyro_raw', 'accel', 'attitude', 'euler', 'rate_setpoint',
            'attitude_setpoint', 'euler_setpoint', 'thrust_setpoint', 'torque_setpoint',
            'position', 'velocity', 'position_setpoint', 'velocity_setpoint', 'motor',
            'battery', 'rc', 'mode'} <= set(log.channels)
    att, cts = log.topics['ATT'], log.topics['CTS']
    np.testing.assert_array_equal(log.channel('gyro')['x'], cts['P'].to_numpy(np.float64))
    np.testing.assert_array_equal(log.channel('euler')['roll'], att['Roll'].to_numpy(np.float64))
    gyro, raw = log.channel('gyro'), log.channel('gyro_raw')
    for axis in 'xyz':  # control_state rates [rad/s] follow the IMU gyro [rad/s]
        assert np.corrcoef(gyro[axis], np.interp(gyro.index, raw.index, raw[axis]))[0, 1] > 0.9
    accel = np.linalg.norm(log.channel('accel').to_numpy(), axis=1)
    assert 9.0 < np.median(accel) < 10.6  # m/s^2: the whole log is in hover-like flight
    q = log.channel('attitude').to_numpy()
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    yaw = log.channel('euler')['yaw'].to_numpy()
    assert np.all(np.abs(yaw) <= np.pi + 1e-6)  # rad
    motor = log.channel('motor')
    assert list(motor.columns) == ['m1', 'm2', 'm3', 'm4']
    out = log.topics['OUT0']['Out0'].to_numpy(np.float64)
    np.testing.assert_allclose(motor['m1'], np.clip((out - 1075.0) / (1950.0 - 1075.0), 0, 1))
    np.testing.assert_array_equal(log.channel('thrust_setpoint')['z'],
                                  -log.topics['ATSP']['ThrustSP'].to_numpy(np.float64))
    volt = log.channel('battery')['voltage']
    assert 9.0 < np.median(volt) < 12.8  # V, BAT_N_CELLS 3
    assert list(log.channel('mode')['mode']) == ['STAB', 'POSCTL']
    assert log.channel('rc').shape[1] == 12 and np.nanmax(np.abs(log.channel('rc'))) <= 1.0


@pytest.mark.fixture_logs
def test_dataflash_reader_refuses_it_and_the_fallback_reads_it() -> None:
    path = fixture_log(NAME)
    with pytest.raises(CorruptLogError, match='log clock'):
        DataflashReader().read(path)
    assert read_with_fallback(path, DataflashReader).source.format == 'px4log'
    assert read_with_fallback(path, Px4logReader).source.format == 'px4log'


def test_sniffing_rule_on_crafted_fmt_records() -> None:
    def fmt(ftype: int, name: str, form: str, cols: str) -> bytes:
        return b'\xa3\x95\x80' + struct.pack('<BB4s16s64s', ftype, 3 + 8, name.encode(),
                                             form.encode(), cols.encode())

    ardupilot = fmt(0x80, 'FMT', 'BBnNZ', 'Type,Length,Name,Format,Columns') + fmt(
        2, 'ATT', 'Qf', 'TimeUS,Roll')
    assert not looks_like_sdlog2(ardupilot)
    assert looks_like_sdlog2(fmt(2, 'ATT', 'ff', 'Roll,Pitch') + fmt(129, 'TIME', 'Q',
                                                                      'StartTime'))
    assert looks_like_sdlog2(fmt(3, 'ATSP', 'ff', 'RollSP,PitchSP') + fmt(14, 'ARSP', 'f', 'R'))
    assert not looks_like_sdlog2(b'\xa3\x95\x80' + bytes(20))


# Damage ----------------------------------------------------------------------------------------

_SOURCE = fixture_bytes(NAME)


@pytest.mark.fixture_logs
@settings(max_examples=25, deadline=None, suppress_health_check=[FIXTURE_CHECK])
@given(data=st.data())
def test_cut_or_corrupted_px4log_gives_partial_log_or_one_error(data: st.DataObject,
                                                                tmp_path: Path) -> None:
    raw = bytearray(_SOURCE or fixture_log(NAME).read_bytes())
    cut = data.draw(st.integers(0, len(raw)), label='cut')
    for _ in range(data.draw(st.integers(0, 3), label='n_corrupt')):
        at = data.draw(st.integers(0, len(raw) - 1))
        junk = data.draw(st.binary(min_size=1, max_size=400))
        raw[at:at + len(junk)] = junk
    result = read_damaged(bytes(raw[:cut]), tmp_path / 'damaged.px4log')
    if isinstance(result, FlightLog):
        assert all(i.kind in DAMAGE_KINDS for i in result.issues)
        assert result.duration <= 72.33 + 1e-6
    else:
        assert 'damaged.px4log' in str(result)


@pytest.mark.fixture_logs
@settings(max_examples=20, deadline=None, suppress_health_check=[FIXTURE_CHECK])
@given(fraction=st.floats(0.0, 1.0))
def test_a_cut_px4log_is_truncated_with_pymavlinks_counts(fraction: float,
                                                          tmp_path: Path) -> None:
    raw = _SOURCE or fixture_log(NAME).read_bytes()
    cut = int(fraction * len(raw))
    pos, types, _ = scan(np.frombuffer(raw, np.uint8), Path(NAME))
    starts = set(pos.tolist())
    first_time_end = pos[types == 129][0] + 11  # TIME: 3-byte header + uint64 StartTime
    path = tmp_path / 'cut.px4log'
    result = read_damaged(raw[:cut], path)
    if isinstance(result, FlightLog):
        assert result.source.format == 'px4log'
        assert result.truncated == (cut not in starts and cut < len(raw)), cut
        ref = Reference(path)
        assert counts_by_type(result) == {k: len(v) for k, v in ref.messages.items()}
    else:  # a cut before the end of the first TIME record leaves no timed message
        assert cut < first_time_end, cut


@pytest.mark.fixture_logs
def test_damaged_time_records_are_skipped_and_reported(tmp_path: Path) -> None:
    raw = bytearray(fixture_log(NAME).read_bytes())
    log = Px4logReader().read(fixture_log(NAME))
    pos, types, _ = scan(np.frombuffer(bytes(raw), np.uint8), Path(NAME))
    time_at = pos[types == 129]
    for k in (100, 3000):  # StartTime of two TIME records: one far future, one 2^63-ish
        raw[time_at[k] + 3:time_at[k] + 11] = struct.pack('<Q', 2**40 if k == 100 else 2**63 + 5)
    path = tmp_path / 'time.px4log'
    path.write_bytes(bytes(raw))
    damaged = Px4logReader().read(path)
    issue = next(i for i in damaged.issues if i.topic == 'TIME')
    assert issue.kind == 'corrupt' and issue.detail.startswith('2 of 6240 TIME records')
    assert damaged.duration == pytest.approx(log.duration, abs=1e-9)
    for key, frame in damaged.topics.items():
        assert frame.index.is_monotonic_increasing, key
        assert len(frame) == len(log.topics[key]), key


@pytest.mark.fixture_logs
@pytest.mark.parametrize('value', [float('inf'), float('nan'), 1e30, -3.0])
def test_damaged_frame_parameters_are_no_traceback(value: float, tmp_path: Path) -> None:
    raw = bytearray(fixture_log(NAME).read_bytes())
    for name in (b'MAV_TYPE', b'PWM_MIN', b'PWM_MAX'):
        at = raw.index(b'\xa3\x95\x83' + name.ljust(16, b'\0'))  # PARM: Name[16], Value f
        raw[at + 19:at + 23] = struct.pack('<f', value)
    path = tmp_path / 'params.px4log'
    path.write_bytes(bytes(raw))
    log = open_log(path)
    assert log.source.format == 'px4log' and log.duration == pytest.approx(72.33, abs=0.01)
    if not np.isfinite(value) or value > 100:
        assert log.source.vehicle is None and not log.has('motor')  # frame unknown: no motors
