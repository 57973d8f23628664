"""MAVLink .tlog reader against pymavlink's mavlink_connection() on the shared telemetry logs."""

from __future__ import annotations

import collections
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from pymavlink import mavutil

from logtool.errors import CorruptLogError, UnsupportedFormatError
from logtool.io import open_log, sniff_format
from logtool.io.mavlink_frames import frame_len
from logtool.io.tlog import TlogReader
from logtool.io.tlog_clock import boot_seconds, log_times
from logtool.model import FlightLog
from tests.conftest import fixture_bytes, fixture_log, fixture_logs, read_damaged

TLOGS = fixture_logs('.tlog')
SMALL = 'danigitman_uavsysid_mav.tlog'
FIXTURE_CHECK = HealthCheck.function_scoped_fixture  # tmp_path is only overwritten
# what damage may report: lost bytes, a cut tail, damaged time stamps excluded by the model
DAMAGE_KINDS = frozenset({'corrupt', 'truncated', 'time_jump'})


def pymavlink_messages(path: Path) -> dict[str, list[object]]:
    """Every message recv_msg() returns, by type, as in a fresh process.

    pymavlink switches its module-wide dialect to MAVLink 2 when it meets a v2 file and keeps
    it (MAVLINK20 in os.environ); reset that so each file is read as on its own.
    """
    os.environ.pop('MAVLINK20', None)
    mavutil.set_dialect('all')
    conn = mavutil.mavlink_connection(str(path))
    out: dict[str, list[object]] = collections.defaultdict(list)
    while (m := conn.recv_msg()) is not None:
        out[m.get_type()].append(m)
    conn.close()
    return out


_CACHE: dict[str, dict[str, list[object]]] = {}


@pytest.fixture(scope='module', params=TLOGS or ['(no shared .tlog logs)'])
def tlog(request: pytest.FixtureRequest) -> tuple[Path, FlightLog, dict[str, list[object]]]:
    path = fixture_log(request.param)
    if request.param not in _CACHE:
        _CACHE[request.param] = pymavlink_messages(path)
    return path, TlogReader().read(path), _CACHE[request.param]


def counts(ref: dict[str, list[object]]) -> dict[str, int]:
    return {k: len(v) for k, v in ref.items()}


@pytest.mark.fixture_logs
def test_counts_per_type_equal_pymavlink(tlog: tuple[Path, FlightLog, dict]) -> None:
    path, log, ref = tlog
    assert sniff_format(path) is TlogReader
    assert log.metadata['message_counts'] == counts(ref)
    by_type: collections.Counter[str] = collections.Counter()
    for key, frame in log.topics.items():
        by_type[key.split('.')[0]] += len(frame)
    assert dict(by_type) == {k: n for k, n in counts(ref).items()
                             if k != 'BAD_DATA' and not k.startswith('UNKNOWN_')}


@pytest.mark.fixture_logs
def test_every_field_equals_pymavlink(tlog: tuple[Path, FlightLog, dict]) -> None:
    _, log, ref = tlog
    for key, frame in log.topics.items():
        senders = set(zip(frame['srcSystem'], frame['srcComponent'], strict=True))
        msgs = [m for m in ref[key.split('.')[0]]
                if (m.get_srcSystem(), m.get_srcComponent()) in senders]
        assert len(msgs) == len(frame), key
        if on_vehicle_clock(frame):  # rows in the order the vehicle sampled them
            own = [getattr(m, 'time_boot_ms', None) or m.time_usec for m in msgs]
            msgs = [msgs[i] for i in np.argsort(own, kind='stable')]
        for field in msgs[0].fieldnames:
            values = [getattr(m, field) for m in msgs]
            if isinstance(values[0], list) and field in frame:  # bulk uint8 data as bytes
                assert [list(b) for b in frame[field]] == values, f'{key}.{field}'
            elif isinstance(values[0], list):
                ours = np.column_stack([frame[f'{field}[{j}]'] for j in range(len(values[0]))])
                np.testing.assert_array_equal(ours.astype(np.float64),
                                              np.array(values, dtype=np.float64), err_msg=key)
            elif isinstance(values[0], str):
                assert list(frame[field]) == values, f'{key}.{field}'
            else:
                np.testing.assert_array_equal(frame[field].to_numpy(np.float64),
                                              np.array(values, dtype=np.float64),
                                              err_msg=f'{key}.{field}')
        extra = {c.split('[')[0] for c in frame.columns} - set(msgs[0].fieldnames)
        assert extra <= {'srcSystem', 'srcComponent', 'time_msg_s'}, key


@pytest.mark.fixture_logs
def test_instances_parameters_messages_time(tlog: tuple[Path, FlightLog, dict]) -> None:
    _, log, ref = tlog
    hb = log.topics['HEARTBEAT']
    assert np.all(hb['autopilot'] != 8)  # instance 0 is the autopilot, GCS heartbeats are .N
    for key in (k for k in log.topics if k.startswith('HEARTBEAT.')):
        assert len(set(log.topics[key]['srcSystem'])) == 1
    last = {m.param_id: m.param_value for m in ref['PARAM_VALUE']}
    assert dict(log.parameters) == last
    texts = sorted(m.text for m in ref['STATUSTEXT'])
    assert sorted(log.messages['text']) == texts
    # no chunked texts (MAVLink 2 id != 0) in the shared logs: one row per STATUSTEXT
    assert all('id' not in m.fieldnames or m.id == 0 for m in ref['STATUSTEXT'])
    assert log.messages['source'].value_counts().to_dict() == {'STATUSTEXT': len(texts)}
    att = log.topics['ATTITUDE']
    np.testing.assert_array_equal(att['time_msg_s'], att['time_boot_ms'] * 1e-3)
    for key, frame in log.topics.items():
        assert frame.index.is_monotonic_increasing, key
    assert min(float(log.topics.times(k)[0]) for k in log.topics) == 0.0


def on_vehicle_clock(frame) -> bool:
    """True if a topic's t is its own time_boot_ms / time_usec plus one offset [s]."""
    if 'time_msg_s' not in frame or len(frame) < 2:
        return False
    offset = frame.index.to_numpy() - frame['time_msg_s'].to_numpy()
    return bool(np.ptp(offset) < 1e-6)


@pytest.mark.fixture_logs
def test_time_follows_the_vehicle_clock(tlog: tuple[Path, FlightLog, dict]) -> None:
    _, log, ref = tlog
    for key in ('ATTITUDE', 'SCALED_IMU2', 'SYSTEM_TIME', 'SERVO_OUTPUT_RAW', 'RAW_IMU'):
        assert on_vehicle_clock(log.topics[key]), key  # time_boot_ms (RAW_IMU: time_usec)
    boot = np.concatenate([log.topics[k]['time_boot_ms'].to_numpy() * 1e-3
                           for k in ('ATTITUDE', 'SYSTEM_TIME')])
    att = log.topics['ATTITUDE']
    span = att['time_boot_ms'].iloc[-1] * 1e-3 - att['time_boot_ms'].iloc[0] * 1e-3
    assert log.topic_stats()['ATTITUDE']['rate_hz'] == pytest.approx((len(att) - 1) / span,
                                                                     abs=1e-3)
    assert log.duration >= np.ptp(boot) - 1e-9  # the vehicle clock's span at least
    assert log.duration == pytest.approx(np.ptp(boot), abs=20.0)  # + receive-time ends
    hb = log.topics['HEARTBEAT']  # no clock of its own: between its neighbours, by receive time
    sender = (hb['srcSystem'].iloc[0], hb['srcComponent'].iloc[0])
    recv = np.array([m._timestamp for m in ref['HEARTBEAT']
                     if (m.get_srcSystem(), m.get_srcComponent()) == sender])
    rate_recv = (len(recv) - 1) / np.ptp(recv)
    assert log.topic_stats()['HEARTBEAT']['rate_hz'] == pytest.approx(rate_recv, rel=0.02)


@pytest.mark.fixture_logs
def test_bursty_receive_times_change_no_rate_or_duration(tmp_path: Path) -> None:
    raw = fixture_log(SMALL).read_bytes()
    out, at = bytearray(), 0
    while at + 11 <= len(raw):  # the shared file is whole records back to back
        size = 8 + frame_len(raw, at + 8)
        stamp = int.from_bytes(raw[at:at + 8], 'big') // 1_000_000 * 1_000_000  # 1 s bursts
        out += stamp.to_bytes(8, 'big') + raw[at + 8:at + size]
        at += size
    path = tmp_path / 'bursty.tlog'
    path.write_bytes(bytes(out))
    clean, bursty = TlogReader().read(fixture_log(SMALL)), TlogReader().read(path)
    for key in ('ATTITUDE', 'RAW_IMU', 'SERVO_OUTPUT_RAW'):
        np.testing.assert_allclose(np.diff(bursty.topics.times(key)),
                                   np.diff(clean.topics.times(key)), atol=1e-9, err_msg=key)
        assert bursty.topic_stats()[key]['rate_hz'] == clean.topic_stats()[key]['rate_hz'] < 5
    assert bursty.duration == pytest.approx(clean.duration, abs=1.0)


@pytest.mark.fixture_logs
@pytest.mark.parametrize('lead', ['random', 'text', 'zeros'])
def test_leading_non_mavlink_bytes_are_skipped_as_pymavlink_does(lead: str,
                                                                 tmp_path: Path) -> None:
    junk = {'random': np.random.default_rng(7).integers(0, 256, 1024, np.uint8).tobytes(),
            'text': (b'ground station session header\r\n' * 40)[:1024],
            'zeros': bytes(1024)}[lead]
    path = tmp_path / 'lead.tlog'
    path.write_bytes(junk + fixture_log(SMALL).read_bytes())
    assert sniff_format(path) is TlogReader
    log, clean = open_log(path), TlogReader().read(fixture_log(SMALL))
    assert log.metadata['message_counts'] == counts(pymavlink_messages(path))
    ours = {k: n for k, n in log.metadata['message_counts'].items() if k != 'BAD_DATA'}
    assert ours == {k: n for k, n in clean.metadata['message_counts'].items()
                    if k != 'BAD_DATA'}
    assert log.duration == pytest.approx(clean.duration, abs=1e-6)
    assert any('starts at byte 1024' in i.detail for i in log.issues)


@pytest.mark.fixture_logs
def test_channels_are_si(tlog: tuple[Path, FlightLog, dict]) -> None:
    _, log, _ = tlog
    accel = log.channel('accel')
    first = accel[accel.index < accel.index[0] + 5.0].to_numpy()
    assert 9.5 < np.median(np.linalg.norm(first, axis=1)) < 10.1  # mG converted to m/s^2
    raw = log.topics['RAW_IMU']
    np.testing.assert_allclose(log.channel('gyro')['z'], raw['zgyro'] * 1e-3)
    q = log.channel('attitude')[list('wxyz')].to_numpy()
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    status = log.topics['SYS_STATUS']['voltage_battery'].to_numpy()
    if np.any(status != 0):
        volt = log.channel('battery')['voltage'].to_numpy()
        assert 5.0 < np.nanmedian(volt) < 60.0  # mV converted to V
    else:  # SITL without a battery monitor reports 0 mV: no battery channel
        assert not log.has('battery')
    motor = log.channel('motor').to_numpy()
    assert np.nanmin(motor) >= 0.0 and np.nanmax(motor) <= 1.0
    assert log.source.autopilot == 'ardupilot' and log.source.sitl is True
    assert log.has('mode')


@pytest.mark.fixture_logs
def test_source_facts() -> None:
    copter = TlogReader().read(fixture_log(SMALL))
    assert copter.source.vehicle == 'quadrotor'
    assert copter.source.software == 'ArduCopter V4.7.0-dev (26920e3b)'
    plane = TlogReader().read(fixture_log('uavlogviewer_vtol.tlog'))
    assert plane.source.vehicle == 'vtol'  # ArduPlane with Q_ENABLE = 1
    assert plane.channel('motor').shape[1] == 3  # Q_FRAME_CLASS 7: tricopter
    assert 'onboard_control_sensors_present_extended' not in plane.topics['SYS_STATUS']  # v1


# Damage ----------------------------------------------------------------------------------------

_SOURCES = {name: fixture_bytes(name) for name in TLOGS}


@pytest.mark.fixture_logs
def test_bad_crc_frames_are_dropped_as_pymavlink_drops_them(tmp_path: Path) -> None:
    raw = bytearray(fixture_log(SMALL).read_bytes())
    for at in (20_000, 150_000, 250_000):
        raw[at] ^= 0x5A
    path = tmp_path / 'crc.tlog'
    path.write_bytes(bytes(raw[:-7]))
    log = TlogReader().read(path)
    ref = counts(pymavlink_messages(path))
    assert log.metadata['message_counts'] == ref and ref.get('BAD_DATA', 0) >= 1
    crc = next(i for i in log.issues if 'checksum' in i.detail)
    assert 1 <= int(crc.detail.split()[0]) <= ref['BAD_DATA'], crc  # counted, not silent
    # (a flipped byte also damages one record's receive stamp: excluded as a time_jump)
    assert {i.kind for i in log.issues} - {'time_jump'} == {'corrupt', 'truncated'}


@pytest.mark.fixture_logs
@settings(max_examples=15, deadline=None, suppress_health_check=[FIXTURE_CHECK])
@given(cut=st.floats(0.0, 1.0), at=st.floats(0.0, 1.0), junk=st.binary(max_size=64))
def test_damage_matches_pymavlink_counts(cut: float, at: float, junk: bytes,
                                         tmp_path: Path) -> None:
    raw = bytearray(_SOURCES.get(SMALL) or fixture_log(SMALL).read_bytes())
    i = int(at * len(raw))
    raw[i:i + len(junk)] = junk
    path = tmp_path / 'damaged.tlog'
    path.write_bytes(bytes(raw[:int(cut * len(raw))]))
    try:
        ref = counts(pymavlink_messages(path))
    except AttributeError:  # pymavlink's own index pass fails on some cut files: no reference
        assume(False)
    try:  # the reader itself: a damaged first record no longer sniffs as a tlog
        assert TlogReader().read(path).metadata['message_counts'] == ref
    except CorruptLogError:
        assert not any(k != 'BAD_DATA' and not k.startswith('UNKNOWN_') for k in ref)


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', TLOGS)
@settings(max_examples=25, deadline=None, suppress_health_check=[FIXTURE_CHECK])
@given(data=st.data())
def test_cut_or_corrupted_tlog_gives_partial_log_or_one_error(name: str, data: st.DataObject,
                                                              tmp_path: Path) -> None:
    raw = bytearray(_SOURCES[name])
    cut = data.draw(st.integers(0, len(raw)), label='cut')
    for _ in range(data.draw(st.integers(0, 3), label='n_corrupt')):
        at = data.draw(st.integers(0, len(raw) - 1))
        junk = data.draw(st.binary(min_size=1, max_size=300))
        raw[at:at + len(junk)] = junk
    result = read_damaged(bytes(raw[:cut]), tmp_path / 'damaged.tlog')
    if isinstance(result, FlightLog):
        assert all(i.kind in DAMAGE_KINDS for i in result.issues)
    else:
        assert 'damaged.tlog' in str(result)


def test_garbage_is_one_clear_error(tmp_path: Path) -> None:
    path = tmp_path / 'noise.tlog'
    path.write_bytes(np.random.default_rng(1).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    with pytest.raises(UnsupportedFormatError, match=r'noise\.tlog'):
        open_log(path)


def test_esc_telemetry_rotor_speed() -> None:
    import pandas as pd

    from logtool.io.tlog import _esc_rpm

    t = np.arange(4, dtype=np.float64)
    first = pd.DataFrame({f'rpm[{j}]': np.full(4, 1000.0 * (j + 1)) for j in range(4)},
                         index=pd.Index(t, name='t'))
    second = first.set_axis(pd.Index(t + 0.5, name='t')) * 2
    speed = _esc_rpm({'ESC_TELEMETRY_1_TO_4': first, 'ESC_TELEMETRY_5_TO_8': second})
    assert speed is not None and list(speed.columns) == [f'm{i}' for i in range(1, 9)]
    np.testing.assert_allclose(speed['m2'], 2000 * 2 * np.pi / 60)
    np.testing.assert_allclose(speed['m5'], 2000 * 2 * np.pi / 60)
    assert _esc_rpm({'ESC_TELEMETRY_1_TO_4': first * 0}) is None


def test_clock_reboot_stale_value_and_untimed_frames() -> None:
    recv = np.arange(12, dtype=np.float64) + 1000.0  # one frame per second received
    nan = np.nan
    boot = np.array([nan, 10.0, 11.0, nan, 12.0, 2.0, 13.0, 14.0, 1.0, nan, 2.0, 3.0])
    t, reboots = log_times(recv, boot)
    # frame 5 (boot 2.0) is stale: the next frame carries on at 13 s; frame 8 is a reboot
    assert reboots == 1
    np.testing.assert_allclose(t[[1, 2, 4, 6, 7]], [10.0, 11.0, 12.0, 13.0, 14.0])
    assert t[0] == pytest.approx(9.0)  # before the first timed frame: by receive time
    assert t[3] == pytest.approx(12.0)  # between 11 and 12 s: 1 s after 11, kept <= 12
    assert 12.0 <= t[5] <= 13.0  # the stale frame is placed as an untimed one
    np.testing.assert_allclose(t[[8, 10, 11]], [15.0, 16.0, 17.0])  # continues by receive time
    assert t[9] == pytest.approx(16.0)
    assert np.all(np.diff(t) >= 0)
    fallback, none = log_times(recv, np.full(12, np.nan))
    assert none == 0
    np.testing.assert_array_equal(fallback, recv)


def test_boot_clock_fields() -> None:
    ms, kind = boot_seconds('ATTITUDE', {'time_boot_ms': np.array([0, 1500], np.uint32)})
    assert kind == 'ms' and np.isnan(ms[0]) and ms[1] == 1.5
    us, kind = boot_seconds('RAW_IMU', {'time_usec': np.array([2_000_000, 1.7e15])})
    assert kind == 'us' and us[0] == 2.0 and np.isnan(us[1])  # UNIX time is not boot time
    assert boot_seconds('GPS_RAW_INT', {'time_usec': np.array([5_000_000])}) == (None, '')
