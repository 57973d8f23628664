"""DataFlash .bin and text .log readers against pymavlink on the shared ArduPilot logs."""

from __future__ import annotations

import collections
import struct
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink import DFReader

from logtool.errors import CorruptLogError, LogImportWarning, LogReadError, UnsupportedFormatError
from logtool.io import open_log, sniff_format
from logtool.io.ardupilot import COPTER_MODES, esc_rotor_speed
from logtool.io.ardupilot_events import EVENT_IDS, EVENTS, decode_errors, decode_events
from logtool.io.dataflash import DataflashReader, decode_types
from logtool.io.dataflash_scan import scan
from logtool.io.dataflash_text import DataflashTextReader
from logtool.model import SEVERITIES, FlightLog
from tests.conftest import fixture_bytes, fixture_log, fixture_logs, read_damaged

BINS = fixture_logs('.bin')
FIXTURE_CHECK = HealthCheck.function_scoped_fixture  # tmp_path is only overwritten
# what damage may report: lost bytes, a cut tail, damaged time stamps excluded by the model
DAMAGE_KINDS = frozenset({'corrupt', 'truncated', 'time_jump'})
TEXT_SOURCE = 'rrc_sitl_quadx_motorfail_m1.bin'
MANIFEST_SOFTWARE = {
    'rrc_hw_quad_goodprop_hover1.BIN': ('ArduCopter V4.1.3 (2fb939a1)', 'CUAVv5Nano', False),
    'rrc_sitl_quadx_motorfail_m1.bin': ('ArduCopter V4.2.0-dev (308f4e99)', 'SITL', True),
    'danigitman_uavsysid_00000001.BIN': ('ArduCopter V4.7.0-dev (26920e3b)', 'SITL', True),
    'beastayyg_ap344_pixhawk_log_0036_mechanical_failure.bin': (
        'APM:Copter V3.4.4-rc1 (65ffe9d7)', 'PX4v2', False),
}


class Reference:
    """Every message pymavlink's DFReader returns, by type (parsed once per file)."""

    def __init__(self, reader: DFReader.DFReader) -> None:
        self.messages: dict[str, list[DFReader.DFMessage]] = collections.defaultdict(list)
        self.first_time_us = None
        while (m := reader.recv_msg()) is not None:
            self.messages[m.get_type()].append(m)
            if self.first_time_us is None and 'TimeUS' in m.fmt.columns:
                self.first_time_us = int(m.TimeUS)
        self.params = dict(reader.params)
        self.formats = {f.name: f for f in reader.formats.values()}

    def counts(self) -> dict[str, int]:
        return {k: len(v) for k, v in self.messages.items()}


_CACHE: dict[str, Reference] = {}


def reference(path: Path) -> Reference:
    key = str(path)
    if key not in _CACHE:
        reader_cls = DFReader.DFReader_text if path.suffix == '.log' else DFReader.DFReader_binary
        _CACHE[key] = Reference(reader_cls(key))
    return _CACHE[key]


@pytest.fixture(scope='module', params=BINS or ['(no shared .bin logs)'])
def binlog(request: pytest.FixtureRequest) -> tuple[Path, FlightLog, Reference]:
    path = fixture_log(request.param)
    return path, DataflashReader().read(path), reference(path)


def counts_by_type(log: FlightLog) -> dict[str, int]:
    out: collections.Counter[str] = collections.Counter()
    for key, frame in log.topics.items():
        out[key.split('.')[0]] += len(frame)
    return dict(out)


def instance_messages(key: str, log: FlightLog, ref: Reference) -> list[DFReader.DFMessage]:
    """The pymavlink messages that belong to topic `key` (type NAME, instance N)."""
    name, _, number = key.partition('.')
    msgs = ref.messages[name]
    field = log.metadata['instance_fields'].get(name)
    if field is None:
        return msgs
    values = [getattr(m, field) for m in msgs]
    k = int(number or 0)
    if isinstance(values[0], str):
        k_value = list(dict.fromkeys(values))[k]
        return [m for m, v in zip(msgs, values, strict=True) if v == k_value]
    return [m for m, v in zip(msgs, values, strict=True) if v == k]


def assert_topic_equals(frame: pd.DataFrame, msgs: list[DFReader.DFMessage], key: str) -> None:
    fmt = msgs[0].fmt
    for col in dict.fromkeys(c for c in fmt.columns if c):
        ref = [getattr(m, col) for m in msgs]
        if fmt.format[fmt.colhash[col]] == 'a':
            ours = np.column_stack([frame[f'{col}[{j}]'].to_numpy() for j in range(32)])
            np.testing.assert_array_equal(ours, np.array([list(r) for r in ref]), err_msg=key)
        elif isinstance(ref[0], str | bytes):
            assert list(frame[col]) == ref, f'{key}.{col}'
        else:
            np.testing.assert_array_equal(frame[col].to_numpy(dtype=np.float64),
                                          np.array(ref, dtype=np.float64), err_msg=f'{key}.{col}')


@pytest.mark.fixture_logs
def test_counts_per_type_equal_pymavlink(binlog: tuple[Path, FlightLog, Reference]) -> None:
    _, log, ref = binlog
    assert counts_by_type(log) == ref.counts()


@pytest.mark.fixture_logs
def test_every_field_of_every_type_equals_pymavlink(
        binlog: tuple[Path, FlightLog, Reference]) -> None:
    _, log, ref = binlog
    for key, frame in log.topics.items():
        msgs = instance_messages(key, log, ref)
        assert len(msgs) == len(frame), key
        assert_topic_equals(frame, msgs, key)


@pytest.mark.fixture_logs
def test_parameters_are_first_values_and_changes_give_pymavlinks_last(
        binlog: tuple[Path, FlightLog, Reference]) -> None:
    _, log, ref = binlog
    first: dict[str, float] = {}
    for m in ref.messages['PARM']:
        first.setdefault(m.Name, m.Value)
    assert dict(log.parameters) == first
    changes = {name: value for _, name, value in log.metadata['parameter_changes']}
    assert dict(log.parameters) | changes == ref.params


@pytest.mark.fixture_logs
def test_messages_and_time_base(binlog: tuple[Path, FlightLog, Reference]) -> None:
    _, log, ref = binlog
    msgs = log.messages
    assert list(msgs[msgs['source'] == 'MSG']['text']) == [m.Message for m in ref.messages['MSG']]
    t0 = ref.first_time_us
    for key, frame in log.topics.items():
        assert frame.index.is_monotonic_increasing, key
        if 'TimeUS' in frame:
            np.testing.assert_array_equal(
                frame.index.to_numpy(),
                (frame['TimeUS'].to_numpy().astype(np.int64) - t0).astype(float) * 1e-6)


@pytest.mark.fixture_logs
def test_msg_err_ev_counts_and_words_equal_pymavlink(
        binlog: tuple[Path, FlightLog, Reference]) -> None:
    _, log, ref = binlog
    counts = log.messages['source'].value_counts().to_dict()
    assert counts == {k: len(ref.messages[k]) for k in ('MSG', 'ERR', 'EV') if ref.messages[k]}
    events = log.metadata['events']
    assert list(events['id']) == [m.Id for m in ref.messages['EV']]
    assert list(events['name']) == [EVENTS.get(m.Id, f'EVENT_{m.Id}') for m in ref.messages['EV']]
    assert 'EVENT_' not in ''.join(events['name'])  # every id of the shared logs is known
    np.testing.assert_array_equal(events.index.to_numpy(), log.topics['EV'].index.to_numpy())
    errors = log.metadata['errors']
    assert list(zip(errors['subsystem'], errors['code'], strict=True)) == [
        (m.Subsys, m.ECode) for m in ref.messages['ERR']]
    ev = log.messages[log.messages['source'] == 'EV']
    assert list(ev['text']) == list(events['name'])
    assert set(log.messages['severity']) <= set(SEVERITIES)


@pytest.mark.fixture_logs
def test_motor_failure_log_says_thrust_loss_and_core_change() -> None:
    log = DataflashReader().read(fixture_log('rrc_sitl_quadx_motorfail_m1.bin'))
    err = log.messages[log.messages['source'] == 'ERR']
    assert list(err['text']) == ['THRUST_LOSS_CHECK: FAILSAFE_OCCURRED',
                                 'EKF_PRIMARY: PRIMARY_CORE_1']
    assert list(err['severity']) == ['critical', 'warning']
    assert {'AUTO_ARMED', 'NOT_LANDED'} <= set(log.metadata['events']['name'])


def test_error_and_event_tables() -> None:
    err = pd.DataFrame({'Subsys': [5, 5, 12, 10, 16, 99], 'ECode': [1, 0, 1, 6, 2, 3]},
                       index=pd.Index([0.0, 1.0, 2.0, 3.0, 4.0, 5.0], name='t'))
    out = decode_errors(err, COPTER_MODES)
    assert list(out['text']) == ['FAILSAFE_RADIO: FAILSAFE_OCCURRED',
                                 'FAILSAFE_RADIO: FAILSAFE_RESOLVED', 'CRASH_CHECK: CRASH',
                                 'FLIGHT_MODE: MODE_CHANGE_FAILED(RTL)',
                                 'EKFCHECK: BAD_VARIANCE', 'SUBSYSTEM_99: CODE_3']
    assert list(out['severity']) == ['error', 'notice', 'critical', 'warning', 'error', 'error']
    assert (EVENT_IDS['ARMED'], EVENT_IDS['DISARMED'], EVENT_IDS['AUTO_ARMED'],
            EVENT_IDS['LAND_COMPLETE_MAYBE'], EVENT_IDS['LAND_COMPLETE'],
            EVENT_IDS['NOT_LANDED']) == (10, 11, 15, 17, 18, 28)
    ev = pd.DataFrame({'Id': np.array([10, 200], dtype=np.uint8)},
                      index=pd.Index([0.5, 0.7], name='t'))
    assert list(decode_events(ev)['name']) == ['ARMED', 'EVENT_200']


@pytest.mark.fixture_logs
def test_physical_sanity(binlog: tuple[Path, FlightLog, Reference]) -> None:
    path, log, _ = binlog
    accel = log.channel('accel')
    first = accel[accel.index < accel.index[0] + 3.0].to_numpy()
    assert 9.5 < np.median(np.linalg.norm(first, axis=1)) < 10.1, 'at rest |a| = g [m/s^2]'
    q = log.channel('attitude')[list('wxyz')].to_numpy()
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    gyro, rate = log.channel('gyro'), log.topics['RATE']
    if np.std(rate['R']) > 1.0:  # the vehicle moved: RATE.R [deg/s] tracks the gyro [rad/s]
        gx = np.interp(rate.index, gyro.index, gyro['x'])
        assert 0.7 < np.std(rate['R']) / np.std(np.degrees(gx)) < 1.4
    np.testing.assert_allclose(log.channel('rate_setpoint')['x'].to_numpy(),
                               np.radians(rate['RDes'].to_numpy(np.float64)), rtol=1e-12)
    yaw = log.channel('euler')['yaw'].to_numpy()
    assert np.all((yaw >= -np.pi) & (yaw < np.pi))
    motor = log.channel('motor')
    assert list(motor.columns) == ['m1', 'm2', 'm3', 'm4']
    assert np.nanmin(motor.to_numpy()) >= 0 and np.nanmax(motor.to_numpy()) <= 1
    software, hardware, sitl = MANIFEST_SOFTWARE[path.name]
    assert (log.source.software, log.source.hardware, log.source.sitl) == (software, hardware,
                                                                           sitl)
    assert log.source.autopilot == 'ardupilot' and log.source.vehicle == 'quadrotor'
    assert set(log.channel('mode')['mode']) <= set(COPTER_MODES.values())


@pytest.mark.fixture_logs
def test_instances_and_old_names() -> None:
    new = DataflashReader().read(fixture_log('rrc_hw_quad_goodprop_hover1.BIN'))
    assert {'IMU', 'IMU.1', 'IMU.2', 'XKF1', 'XKF1.1'} <= set(new.topics)
    assert set(new.topics['IMU.2']['I']) == {2}
    assert 'PIDR.1' not in new.topics  # PIDR's I is the integrator, not an instance
    old = DataflashReader().read(fixture_log(
        'beastayyg_ap344_pixhawk_log_0036_mechanical_failure.bin'))
    assert {'IMU', 'IMU2', 'NKF1', 'CURR'} <= set(old.topics) and 'IMU.1' not in old.topics
    assert old.has('battery') and list(old.channel('mode')['mode']) == [
        COPTER_MODES[int(v)] for v in old.topics['MODE']['ModeNum']]


@pytest.mark.fixture_logs
def test_motor_normalisation_uses_rc3_range_when_mot_pwm_is_zero() -> None:
    log = DataflashReader().read(fixture_log('rrc_hw_quad_goodprop_hover1.BIN'))
    assert log.parameters['MOT_PWM_MIN'] == 0
    lo, hi = log.parameters['RC3_MIN'], log.parameters['RC3_MAX']
    expected = np.clip((log.topics['RCOU']['C2'].to_numpy() - lo) / (hi - lo), 0, 1)
    np.testing.assert_allclose(log.channel('motor')['m2'].to_numpy(), expected)


def test_rotor_speed_from_esc_instances() -> None:
    t = np.arange(5, dtype=np.float64)
    esc = {f'ESC{"" if i == 0 else f".{i}"}': pd.DataFrame(
        {'RPM': np.full(5, 600.0 * (i + 1))}, index=pd.Index(t + 0.01 * i, name='t'))
        for i in range(4)}
    raw = esc_rotor_speed(esc, 4)
    assert raw is not None
    speed = raw.frame()
    assert list(speed.columns) == ['m1', 'm2', 'm3', 'm4']
    np.testing.assert_allclose(speed['m3'].iloc[1:].to_numpy(), 1800 * 2 * np.pi / 60)
    zero = {k: f.assign(RPM=0.0) for k, f in esc.items()}
    assert esc_rotor_speed(zero, 4) is None


# Damage ----------------------------------------------------------------------------------------

_DAMAGE_SOURCES = {name: fixture_bytes(name) for name in BINS}


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', BINS)
@settings(max_examples=25, deadline=None, suppress_health_check=[FIXTURE_CHECK])
@given(data=st.data())
def test_cut_or_corrupted_bin_gives_partial_log_or_one_error(name: str, data: st.DataObject,
                                                             tmp_path: Path) -> None:
    raw = bytearray(_DAMAGE_SOURCES[name])
    cut = data.draw(st.integers(0, len(raw)), label='cut')
    if data.draw(st.booleans(), label='corrupt'):
        at = data.draw(st.integers(0, len(raw) - 1))
        junk = data.draw(st.binary(min_size=1, max_size=400))
        raw[at:at + len(junk)] = junk
    result = read_damaged(bytes(raw[:cut]), tmp_path / 'damaged.bin')
    if isinstance(result, FlightLog):
        assert all(i.kind in DAMAGE_KINDS for i in result.issues)
    else:
        assert 'damaged.bin' in str(result)


@pytest.mark.fixture_logs
def test_a_damaged_fmt_record_is_an_issue_not_a_crash(tmp_path: Path) -> None:
    # found by the test above: four bytes into FMTU's FMT record shift its column names by
    # one, so 'FmtType' named a text field and the instance lookup raised ValueError
    raw = bytearray(_DAMAGE_SOURCES[TEXT_SOURCE])
    raw[200:204] = b'\x00\x00\x00,'
    result = read_damaged(bytes(raw[:57103]), tmp_path / 'damaged.bin')
    assert isinstance(result, FlightLog)
    damaged = [i for i in result.issues if i.topic == 'FMTU']
    assert len(damaged) == 1 and damaged[0].kind == 'corrupt'
    assert '5 columns for 4 fields' in damaged[0].detail


@pytest.mark.fixture_logs
@settings(max_examples=25, deadline=None, suppress_health_check=[FIXTURE_CHECK])
@given(fraction=st.floats(0.0, 1.0))
def test_a_cut_inside_a_message_is_reported_as_truncated(fraction: float, tmp_path: Path) -> None:
    raw = _DAMAGE_SOURCES.get(TEXT_SOURCE) or fixture_log(TEXT_SOURCE).read_bytes()
    cut = int(fraction * len(raw))
    buf = np.frombuffer(raw, np.uint8)
    pos, types, _ = scan(buf, Path(TEXT_SOURCE))
    starts = set(pos.tolist())
    first = min(int(d.index[0]) for d in decode_types(buf, pos, types) if d.fmt.time_field())
    result = read_damaged(raw[:cut], tmp_path / 'damaged.bin')
    if isinstance(result, FlightLog):
        assert result.truncated == (cut not in starts), cut
    else:  # only a cut before the first message with the log clock leaves nothing
        assert cut < pos[first + 1], cut
        assert cut == 0 or 'DataFlash' in str(result) or 'not a flight log' in str(result)


@pytest.mark.fixture_logs
def test_cut_and_zeroed_bytes_match_pymavlink(tmp_path: Path) -> None:
    raw = bytearray(fixture_log('danigitman_uavsysid_00000001.BIN').read_bytes())
    raw[500_000:500_300] = bytes(300)
    path = tmp_path / 'damaged.bin'
    path.write_bytes(bytes(raw[:1_234_567]))
    log = DataflashReader().read(path)
    assert {i.kind for i in log.issues} == {'corrupt', 'truncated'}
    corrupt = next(i for i in log.issues if i.kind == 'corrupt')
    assert 'bytes in 1 region' in corrupt.detail
    assert counts_by_type(log) == Reference(DFReader.DFReader_binary(str(path))).counts()


def test_garbage_is_one_clear_error(tmp_path: Path) -> None:
    noise = np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes()
    path = tmp_path / 'noise.bin'
    path.write_bytes(b'\x00' + noise)
    with pytest.raises(UnsupportedFormatError, match=r'noise\.bin'):
        open_log(path)
    path.write_bytes(b'\xa3\x95' + noise)
    with pytest.raises(CorruptLogError, match=r'noise\.bin'):
        open_log(path)


# Text logs -------------------------------------------------------------------------------------

def write_text_log(source: Path, target: Path) -> None:
    """Dump a .bin as a DataFlash text log, one 'NAME, v1, v2, ...' line per message."""
    reader = DFReader.DFReader_binary(str(source))
    with target.open('w') as fh:
        while (m := reader.recv_msg()) is not None:
            if m.get_type() == 'FILE':
                continue
            values = [getattr(m, c) for c in m.fmt.columns]
            fh.write(', '.join([m.get_type(), *(repr(v) if isinstance(v, float) else str(v)
                                               for v in values)]) + '\n')


@pytest.fixture(scope='module')
def textlog(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    source = fixture_log(TEXT_SOURCE)
    target = tmp_path_factory.mktemp('text') / 'dump.log'
    write_text_log(source, target)
    return source, target


@pytest.mark.fixture_logs
def test_text_log_equals_pymavlink_text_reader(textlog: tuple[Path, Path]) -> None:
    _, path = textlog
    assert sniff_format(path) is DataflashTextReader
    log = DataflashTextReader().read(path)
    ref = reference(path)
    assert counts_by_type(log) == ref.counts()
    for key, frame in log.topics.items():
        msgs = instance_messages(key, log, ref)
        for col in frame.columns:
            values = [getattr(m, col) for m in msgs]
            fmt = msgs[0].fmt
            if fmt.format[fmt.colhash[col]] == 'M':  # pymavlink leaves text 'M' unparsed
                values = [int(v) for v in values]
            if isinstance(values[0], str):
                assert list(frame[col]) == values, f'{key}.{col}'
            else:
                np.testing.assert_array_equal(frame[col].to_numpy(dtype=np.float64),
                                              np.array(values, dtype=np.float64), err_msg=key)


@pytest.mark.fixture_logs
def test_text_log_equals_binary(textlog: tuple[Path, Path]) -> None:
    source, path = textlog
    text, binary = DataflashTextReader().read(path), DataflashReader().read(source)
    assert dict(text.parameters) == dict(binary.parameters)
    assert set(text.topics) == set(binary.topics)
    for key, b in binary.topics.items():
        if key == 'UNIT':  # a text line cannot end in an empty field (UNIT '-' has no label)
            b = b[b['Label'] != '']
        a = text.topics[key]
        assert list(a.columns) == list(b.columns), key
        np.testing.assert_array_equal(a.index.to_numpy(), b.index.to_numpy(), err_msg=key)
        for col in b.columns:
            if b[col].dtype.kind in 'biuf':
                np.testing.assert_array_equal(a[col].to_numpy(np.float64),
                                              b[col].to_numpy(np.float64), err_msg=key)
            else:
                assert list(a[col]) == list(b[col]), f'{key}.{col}'
    assert set(text.channels) == set(binary.channels)
    for name, frame in binary.channels.items():
        pd.testing.assert_frame_equal(text.channels[name], frame, check_dtype=False)


@pytest.mark.fixture_logs
@settings(max_examples=25, deadline=None, suppress_health_check=[FIXTURE_CHECK])
@given(data=st.data())
def test_cut_or_corrupted_text_log_gives_partial_log_or_one_error(
        textlog: tuple[Path, Path], data: st.DataObject, tmp_path: Path) -> None:
    raw = bytearray(textlog[1].read_bytes())
    cut = data.draw(st.integers(0, len(raw)), label='cut')
    for _ in range(data.draw(st.integers(0, 3), label='n_corrupt')):
        at = data.draw(st.integers(0, len(raw) - 1))
        junk = data.draw(st.binary(min_size=1, max_size=300))
        raw[at:at + len(junk)] = junk
    path = tmp_path / 'damaged.log'
    path.write_bytes(bytes(raw[:cut]))
    try:
        log = DataflashTextReader().read(path)
    except LogReadError as err:
        assert 'damaged.log' in str(err)
    else:
        assert all(i.kind in DAMAGE_KINDS for i in log.issues)


def test_text_log_damage(tmp_path: Path) -> None:
    path = tmp_path / 'small.log'
    path.write_text('FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns\n'
                    'FMT, 1, 23, ATT, Qcc, TimeUS,Roll,Pitch\n'
                    'ATT, 1000, 1.5, -2.25\n'
                    'XYZ, 1, 2\n'
                    'ATT, 2000, 1.75\n'
                    'ATT, 3000, 2.5, 3.5\n'
                    'ATT, 4000, 9')
    log = DataflashTextReader().read(path)
    att = log.topics['ATT']
    np.testing.assert_array_equal(att.index.to_numpy(), [0.0, 0.002])
    np.testing.assert_array_equal(att['Pitch'].to_numpy(), [-2.25, 3.5])
    assert {i.kind for i in log.issues} == {'corrupt', 'truncated'}
    assert Reference(DFReader.DFReader_text(str(path))).counts() == counts_by_type(log)
    path.write_text('no FMT here\n')
    with pytest.raises(UnsupportedFormatError):
        open_log(path)


def test_text_log_with_bare_comma_delimiter(tmp_path: Path) -> None:
    path = tmp_path / 'bare.log'
    path.write_text('FMT,128,89,FMT,BBnNZ,Type,Length,Name,Format,Columns\n'
                    'FMT,2,20,MSG,QZ,TimeUS,Message\n'
                    'FMT,3,20,PARM,QNf,TimeUS,Name,Value\n'
                    'PARM,10,MOT_PWM_MIN,1100\n'
                    'MSG,20,ArduCopter V4.5.0 (abc)\n'
                    'PARM,30,MOT_PWM_MIN,1000\n')
    log = DataflashTextReader().read(path)
    ref = Reference(DFReader.DFReader_text(str(path)))
    assert counts_by_type(log) == ref.counts()
    assert dict(log.parameters) == {'MOT_PWM_MIN': 1100.0}
    assert log.metadata['parameter_changes'] == [(20 * 1e-6, 'MOT_PWM_MIN', 1000.0)]  # t [s]
    assert log.source.software == 'ArduCopter V4.5.0 (abc)'
    assert list(log.messages['text']) == [m.Message for m in ref.messages['MSG']]


@pytest.mark.fixture_logs
def test_user_mapping_overrides_a_channel(tmp_path: Path) -> None:
    mapping = tmp_path / 'map.toml'
    mapping.write_text('[[gyro]]\ntopic = "IMU.1"\nx = "GyrX"\ny = "GyrY"\nz = "GyrZ"\n')
    path = fixture_log('rrc_hw_quad_goodprop_hover1.BIN')
    log = DataflashReader().read(path, mapping=mapping)
    np.testing.assert_array_equal(log.channel('gyro')['x'].to_numpy(),
                                  log.topics['IMU.1']['GyrX'].to_numpy(np.float64))
    assert log.has('accel')  # channels the user file does not name keep the packaged source


# Memory ----------------------------------------------------------------------------------------
# tracemalloc sees every numpy/pandas allocation (the index buffers are numpy arrays too); the
# input is memory-mapped, so the file's pages are the OS file cache, not process memory.

MEMORY_CONSTANT = 4 << 20  # bytes: allocations that do not grow with the file


def info_peak_bytes(path: Path) -> int:
    """Peak traced memory [bytes] of what `logtool info` does: open the log, summarise it."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        open_log(path).summary()  # warm: compiled kernels and caches stay out of the figure
        tracemalloc.start()
        try:
            open_log(path).summary()
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', BINS)
def test_info_peak_memory_is_below_twice_the_file_plus_a_constant(name: str) -> None:
    path = fixture_log(name)
    size = path.stat().st_size
    assert info_peak_bytes(path) < 2 * size + MEMORY_CONSTANT


@pytest.mark.fixture_logs
def test_info_memory_grows_less_than_twice_the_added_bytes(tmp_path: Path) -> None:
    one = fixture_log('rrc_hw_quad_goodprop_hover1.BIN')
    three = tmp_path / 'three.bin'  # the log three times over: three times the messages
    three.write_bytes(one.read_bytes() * 3)
    added = three.stat().st_size - one.stat().st_size
    assert info_peak_bytes(three) - info_peak_bytes(one) < 2 * added


@pytest.mark.fixture_logs
def test_zero_padding_costs_no_memory(tmp_path: Path) -> None:
    raw = fixture_log(TEXT_SOURCE).read_bytes()
    pos = scan(np.frombuffer(raw, np.uint8), Path(TEXT_SOURCE))[0]
    cut = int(pos[np.searchsorted(pos, 256 * 1024)])  # a 256 KB log, whole messages
    plain, padded = tmp_path / 'plain.bin', tmp_path / 'padded.bin'
    plain.write_bytes(raw[:cut])
    with padded.open('wb') as fh:  # sparse: 64 MiB of zeros after it (1 GiB measured by hand)
        fh.write(raw[:cut])
        fh.truncate(64 << 20)
    assert info_peak_bytes(padded) < 2 * cut + MEMORY_CONSTANT
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(padded)
    assert counts_by_type(log) == counts_by_type(DataflashReader().read(plain))
    zeros = next(i for i in log.issues if i.kind == 'corrupt')
    assert zeros.detail.startswith(f'{(64 << 20) - cut - 2} bytes in 1 region')


def test_repeated_time_column_is_no_traceback(tmp_path: Path) -> None:
    def fmt(ftype: int, name: str, form: str, cols: str, length: int) -> bytes:
        return b'\xa3\x95\x80' + struct.pack('<BB4s16s64s', ftype, length, name.encode(),
                                             form.encode(), cols.encode())

    head = fmt(0x80, 'FMT', 'BBnNZ', 'Type,Length,Name,Format,Columns', 89)
    text = head + fmt(5, 'ATT', 'QNf', 'TimeUS,TimeUS,Roll', 31) + b''.join(
        b'\xa3\x95\x05' + struct.pack('<Q16sf', 1000 * i, b'abc', 1.0) for i in range(5))
    path = tmp_path / 'dup.bin'
    path.write_bytes(text)  # the last TimeUS is text: no clock, one clear error
    with pytest.raises(CorruptLogError, match='log clock'):
        open_log(path)
    numbers = head + fmt(5, 'ATT', 'QQf', 'TimeUS,TimeUS,Roll', 23) + b''.join(
        b'\xa3\x95\x05' + struct.pack('<QQf', 7, 1000 * i, 1.0) for i in range(5))
    path.write_bytes(numbers)  # as pymavlink: the later column of a repeated name is the value
    log = open_log(path)
    np.testing.assert_array_equal(log.topics['ATT']['TimeUS'], [0, 1000, 2000, 3000, 4000])
    np.testing.assert_allclose(log.topics['ATT'].index, [0, 1e-3, 2e-3, 3e-3, 4e-3])
    ref = Reference(DFReader.DFReader_binary(str(path)))
    assert [m.TimeUS for m in ref.messages['ATT']] == [0, 1000, 2000, 3000, 4000]


def _open_quiet(path: Path) -> FlightLog:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        return open_log(path)


def _fmt(type_id: int, name: str, fmt: str, cols: str, length: int) -> bytes:
    return (b'\xa3\x95\x80' + struct.pack('<BB', type_id, length) + name.encode().ljust(4, b'\0')
            + fmt.encode().ljust(16, b'\0') + cols.encode().ljust(64, b'\0'))


def _raw_gyro_log(path: Path, raw_log_opt: float, damaged: int | None = None) -> None:
    """GYR at 1 kHz (SampleUS) written in bursts of ten (TimeUS), pre-filter at instance 0 and
    its filtered copy at instance 1 (0 + the gyro count, 1), an 80 Hz tone 0.1 / 0.01 rad/s."""
    out = [_fmt(128, 'FMT', 'BBnNZ', 'Type,Length,Name,Format,Columns', 89),
           _fmt(200, 'GYR', 'QBQfff', 'TimeUS,I,SampleUS,GyrX,GyrY,GyrZ', 32),
           _fmt(201, 'PARM', 'QNf', 'TimeUS,Name,Value', 31),
           b'\xa3\x95\xc9' + struct.pack('<Q', 1_000_000) + b'INS_RAW_LOG_OPT'.ljust(16, b'\0')
           + struct.pack('<f', raw_log_opt)]
    sample_us = 1_000_000 + np.arange(2000) * 1000
    for i, s_us in enumerate(sample_us):
        write_us = int(sample_us[(i // 10) * 10 + 9]) + 500
        tone = np.sin(2 * np.pi * 80 * (s_us - 1_000_000) * 1e-6)
        stamp = 2**60 if i == damaged else int(s_us)
        for inst, amp in ((0, 0.1), (1, 0.01)):
            out.append(b'\xa3\x95\xc8' + struct.pack('<QBQfff', write_us, inst, stamp,
                                                     amp * tone, 0.0, 0.0))
    path.write_bytes(b''.join(out))


def test_raw_gyro_takes_each_samples_own_time_and_the_pre_filter_instance(tmp_path) -> None:
    """INS_RAW_LOG_OPT 9 (primary gyro, pre and post filter): gyro_raw is GYR instance 0 on
    SampleUS, 1 ms apart, not on the bursts' TimeUS; with 4 (post filter only) GYR holds the
    filtered samples and is no raw gyro."""
    path = tmp_path / 'gyr.bin'
    _raw_gyro_log(path, 9)
    log = _open_quiet(path)
    raw = log.channel('gyro_raw')
    assert len(raw) == 2000
    np.testing.assert_allclose(np.diff(raw.index.to_numpy()), 1e-3, atol=1e-9)
    assert raw['x'].abs().max() == pytest.approx(0.1, rel=0.01)      # instance 0: pre-filter
    _raw_gyro_log(path, 4)
    assert not _open_quiet(path).has('gyro_raw')
    _raw_gyro_log(path, 9, damaged=700)     # one damaged SampleUS keeps its write time
    t = _open_quiet(path).channel('gyro_raw').index.to_numpy()
    assert len(t) == 2000 and t.max() < 2.1


def _batch_log(path: Path, bat_opt: float | None) -> None:
    """Two batch-sampler bursts of the first IMU's gyro (ISBH type 1, instance 0, mul 938,
    64 samples at 1 kHz from SampleUS), 2 s apart and with the same batch number N, an 80 Hz
    tone of 0.1 rad/s on x, and an accelerometer batch (type 0) between them that must not be
    taken for the gyro."""
    out = [_fmt(128, 'FMT', 'BBnNZ', 'Type,Length,Name,Format,Columns', 89),
           _fmt(150, 'ISBH', 'QHBBHHQf', 'TimeUS,N,type,instance,mul,smp_cnt,SampleUS,smp_rate',
                31),
           _fmt(151, 'ISBD', 'QHHaaa', 'TimeUS,N,seqno,x,y,z', 207),
           _fmt(201, 'PARM', 'QNf', 'TimeUS,Name,Value', 31)]
    if bat_opt is not None:
        out.append(b'\xa3\x95\xc9' + struct.pack('<Q', 1_000_000)
                   + b'INS_LOG_BAT_OPT'.ljust(16, b'\0') + struct.pack('<f', bat_opt))
    zeros = np.zeros(32, '<i2').tobytes()
    # the third batch's N repeats the first's: the 16-bit counter wraps on a long log
    for n, kind, start_us in ((1, 1, 1_000_000), (2, 0, 2_000_000), (1, 1, 3_000_000)):
        out.append(b'\xa3\x95\x96' + struct.pack('<QHBBHHQf', start_us + 70_000, n, kind, 0, 938,
                                                 64, start_us, 1000.0))
        for seq in range(2):
            k = seq * 32 + np.arange(32)
            x = np.round(938 * 0.1 * np.sin(2 * np.pi * 80 * k / 1000) * kind).astype('<i2')
            out.append(b'\xa3\x95\x97' + struct.pack('<QHH', start_us + 80_000, n, seq)
                       + x.tobytes() + zeros + zeros)
    path.write_bytes(b''.join(out))


def test_batch_sampler_gyro_is_the_raw_gyro_on_its_sample_times(tmp_path) -> None:
    """ISBH/ISBD (INS_LOG_BAT_MASK): the gyro batches become gyro_raw, each sample at SampleUS
    + k / smp_rate, x / mul in rad/s, the gap between bursts kept; INS_LOG_BAT_OPT 2 (after
    the filters only) gives no raw gyro."""
    from logtool.analysis.model_noise import covered

    path = tmp_path / 'batches.bin'
    _batch_log(path, 0)
    log = _open_quiet(path)
    raw = log.channel('gyro_raw')
    t = raw.index.to_numpy()
    assert len(raw) == 128
    np.testing.assert_allclose(t[:3], [0.0, 0.001, 0.002], atol=1e-9)
    np.testing.assert_allclose(t[64], 2.0, atol=1e-9)               # the second gyro burst
    assert raw['x'].abs().max() == pytest.approx(0.1, rel=0.01)
    grid = np.arange(0.0, 2.1, 0.001)
    inside = covered(t, grid, 1000.0)
    assert inside[:64].all() and not inside[100:1990].any() and inside[2000:2063].all()
    _batch_log(path, 2)
    assert not _open_quiet(path).has('gyro_raw')
