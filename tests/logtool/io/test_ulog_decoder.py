"""logtool's ULog decoder against pyulog (the reference), field by field; damage handling."""

from __future__ import annotations

import contextlib
import io
import struct
import warnings

import numpy as np
import pytest
from pyulog import ULog

from logtool import LogImportWarning, LogReadError, open_log
from logtool.io.ulog_decoder import UlogFile
from tests.conftest import BUNDLED, fixture_log, fixture_logs

ULOGS = fixture_logs('.ulg')


def _pyulog(data: bytes) -> ULog:
    with contextlib.redirect_stdout(io.StringIO()):
        return ULog(io.BytesIO(data), disable_str_exceptions=True)


def _assert_same(ours: UlogFile, ref: ULog) -> None:
    """Every value pyulog exposes, compared exactly (arrays: dtype and values)."""
    assert ours.start_timestamp == ref.start_timestamp
    assert ours.last_timestamp == ref.last_timestamp
    assert ours.info == ref.msg_info_dict
    assert ours.info_multiple == ref.msg_info_multiple_dict
    assert ours.initial_parameters == ref.initial_parameters
    assert ours.default_parameters == {k: ref.get_default_parameters(k) for k in range(8)
                                       if ref.get_default_parameters(k)}
    assert ours.changed_parameters == ref.changed_parameters
    assert ours.formats == {k: v.fields for k, v in ref.message_formats.items()}
    assert [(m.log_level, m.timestamp, m.message) for m in ours.logged_messages] == [
        (m.log_level, m.timestamp, m.message) for m in ref.logged_messages]
    assert {k: [(m.log_level, m.tag, m.timestamp, m.message) for m in v]
            for k, v in ours.logged_messages_tagged.items()} == {
        k: [(m.log_level, m.tag, m.timestamp, m.message) for m in v]
        for k, v in ref.logged_messages_tagged.items()}
    assert [(d.timestamp, d.duration) for d in ours.dropouts] == [
        (d.timestamp, d.duration) for d in ref.dropouts]
    assert ours.file_corruption == bool(ref.file_corruption)
    assert [(t.name, t.multi_id, t.msg_id) for t in ours.topics] == [
        (d.name, d.multi_id, d.msg_id) for d in ref.data_list]
    for topic, d in zip(ours.topics, ref.data_list, strict=True):
        cols = ours.columns(topic)
        assert list(cols) == list(d.data), d.name
        assert list(topic.layout.types) == [f.type_str for f in d.field_data], d.name
        for name, ref_values in d.data.items():
            assert cols[name].dtype == ref_values.dtype, (d.name, name)
            np.testing.assert_array_equal(cols[name], ref_values, err_msg=f'{d.name}.{name}')
        stamps = ours.timestamps(topic)  # gathered apart from the records
        if topic.layout.timestamp_offset >= 0:
            assert stamps.dtype == np.dtype('<u8')
            np.testing.assert_array_equal(stamps, cols['timestamp'], err_msg=d.name)
        else:
            assert stamps is None


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', ULOGS or ['(no shared logs)'])
def test_equal_to_pyulog_on_every_shared_ulog(name: str) -> None:
    data = fixture_log(name).read_bytes()
    _assert_same(UlogFile(data), _pyulog(data))


def test_equal_to_pyulog_on_bundled_sample() -> None:
    data = (BUNDLED / 'sample.ulg').read_bytes()
    _assert_same(UlogFile(data), _pyulog(data))


@pytest.mark.parametrize('cut', [0.13, 0.5, 0.97])
def test_truncated_equal_to_pyulog(cut: float) -> None:
    data = (BUNDLED / 'sample.ulg').read_bytes()
    data = data[:int(len(data) * cut)]
    ours = UlogFile(data)
    _assert_same(ours, _pyulog(data))
    assert ours.stream_end < len(data)


def _read(data: bytes, tmp_path, name: str = 'x.ulg'):
    path = tmp_path / name
    path.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        return open_log(path)


def _data_offsets(data: bytes) -> list[int]:
    ours = UlogFile(data)
    return sorted(o - 5 for t in ours.topics for o in t.offsets)


def test_size_zero_message_is_flagged_and_the_rest_kept(tmp_path) -> None:
    data = bytearray((BUNDLED / 'sample.ulg').read_bytes())
    clean = UlogFile(bytes(data))
    total = sum(len(t.offsets) for t in clean.topics)
    pos = _data_offsets(bytes(data))[total // 10]
    data[pos:pos + 2] = b'\0\0'  # pyulog stops reading here and loses ~90 % silently
    ours = UlogFile(bytes(data))
    assert ours.file_corruption and ours.corruption
    kept = sum(len(t.offsets) for t in ours.topics)
    assert kept >= 0.99 * total - 1
    log = _read(bytes(data), tmp_path)
    assert any(i.kind == 'corrupt' for i in log.issues)


def test_zero_padding_is_skipped_not_crawled(tmp_path) -> None:
    data = (BUNDLED / 'sample.ulg').read_bytes()
    padded = data + bytes(4 << 20)
    ours = UlogFile(padded)
    clean = UlogFile(data)
    assert [len(t.offsets) for t in ours.topics] == [len(t.offsets) for t in clean.topics]
    log = _read(padded, tmp_path)
    assert log.issues  # the zeros are reported


def test_header_timestamp_beyond_int64(tmp_path) -> None:
    data = bytearray((BUNDLED / 'sample.ulg').read_bytes())
    data[8:16] = struct.pack('<Q', (1 << 64) - 1)
    log = _read(bytes(data), tmp_path)
    assert log.summary()['topics']


# -- hand-built logs -------------------------------------------------------------------------

def _msg(typ: bytes, payload: bytes) -> bytes:
    return struct.pack('<HB', len(payload), typ[0]) + payload


def _ulog(formats: list[str], topic: str, records: list[bytes]) -> bytes:
    out = b'ULog\x01\x12\x35\x01' + struct.pack('<Q', 1000)
    out += _msg(b'B', bytes(16) + bytes(24))
    for fmt in formats:
        out += _msg(b'F', fmt.encode())
    out += _msg(b'A', struct.pack('<BH', 0, 7) + topic.encode())
    for rec in records:
        out += _msg(b'D', struct.pack('<H', 7) + rec)
    return out


def test_format_without_timestamp_is_skipped_with_an_issue(tmp_path) -> None:
    good = _ulog(['clock:uint64_t timestamp;float x;', 'plain:float y;'], 'clock',
                 [struct.pack('<Qf', 2000 + i, float(i)) for i in range(5)])
    extra = _msg(b'A', struct.pack('<BH', 0, 8) + b'plain') + b''.join(
        _msg(b'D', struct.pack('<Hf', 8, float(i))) for i in range(3))
    data = good + extra
    ours = UlogFile(data)
    assert {t.name: len(t.offsets) for t in ours.topics} == {'clock': 5, 'plain': 3}
    log = _read(data, tmp_path)
    assert 'clock' in log.topics and 'plain' not in log.topics
    assert any(i.kind == 'skipped_topic' and i.topic == 'plain' for i in log.issues)


def test_self_nesting_format_is_corrupt_not_recursion(tmp_path) -> None:
    data = _ulog(['loop:uint64_t timestamp;loop inner;'], 'loop', [bytes(16)] * 3)
    ours = UlogFile(data)
    assert ours.file_corruption and not ours.topics
    with pytest.raises(LogReadError):
        _read(data, tmp_path)


def test_nested_arrays_and_padding_match_pyulog() -> None:
    data = _ulog(['inner:float a;uint8_t[2] b;uint8_t[1] _padding0;',
                  'outer:uint64_t timestamp;inner[2] s;bool ok;char[3] c;uint8_t[3] _padding0;'],
                 'outer', [struct.pack('<Q', 2000 + i) + struct.pack('<fBBxfBBx', i, 1, 2, -i, 3, 4)
                           + b'\x01abc' + (b'\0\0\0' if i % 2 else b'') for i in range(4)])
    ours = UlogFile(data)
    _assert_same(ours, _pyulog(data))
    assert 's[1].b[1]' in ours.columns(ours.topics[0])
    assert ours.file_corruption  # records longer than the format are corrupt (as pyulog)


@pytest.mark.fixture_logs
def test_px4_events_become_messages_as_pyulog_decodes_them() -> None:
    from pyulog.px4_events import PX4Events

    path = fixture_log('pyulog_sample_px4_events.ulg')
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path)
    events = log.messages[log.messages['source'] == 'event']
    ref_log = _pyulog(path.read_bytes())
    px4 = PX4Events()
    px4.set_default_json_definitions_cb(lambda _has_default: None)  # never download
    ref = px4.get_logged_events(ref_log)
    assert len(events) == len(ref) > 0
    assert events['text'].tolist() == [r[2].strip() for r in ref]  # PX4 texts end in a tab
    assert events['severity'].tolist() == [r[1].lower() for r in ref]
    np.testing.assert_allclose(events.index.to_numpy(),   # before the log start: at t = 0
                               [max((int(r[0]) - ref_log.start_timestamp) * 1e-6, 0.0)
                                for r in ref], atol=1e-9)
    assert (log.messages['source'] == 'logged_message').any()


@pytest.mark.parametrize('name', ['toopazo_firefly_octocoax_log_78_2019-5-30.ulg',
                                  'fsyrh_log_61_2024-2-6.ulg', 'auterion_quadrotor_local.ulg'])
def test_messages_start_at_the_log_start_and_have_no_trailing_whitespace(name: str) -> None:
    """t0 stays the header time stamp (topic times as pyulog's); a message PX4 queued before
    the logger started (toopazo: -18.67 s, fsyrh: -25.31 s) is placed at t = 0 with one
    'clamped' issue (not damage); event and logged texts lose PX4's trailing tab."""
    path = fixture_log(name)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path)
    t = log.messages.index.to_numpy()
    assert len(t) and t.min() >= 0.0 and np.all(np.diff(t) >= 0)
    assert all(text == text.strip() for text in log.messages['text'])
    clamped = [i for i in log.issues if i.kind == 'clamped' and i.topic == 'messages']
    assert len(clamped) == 1 and clamped[0].t == 0.0 and 'before the log start' in \
        clamped[0].detail
    ref = _pyulog(path.read_bytes())
    assert min(int(m.timestamp) for m in ref.logged_messages) < ref.start_timestamp


def test_samples_before_the_log_start_are_at_t0_with_one_issue() -> None:
    """toopazo's ping was published 3.47 s before the logger started (the logger writes each
    topic's last message when it subscribes): it is placed at t = 0, the value the topic held
    at the start, with one 'clamped' issue naming the count; later samples are unchanged."""
    path = fixture_log('toopazo_firefly_octocoax_log_78_2019-5-30.ulg')
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path)
    ref = _pyulog(path.read_bytes())
    ping = ref.get_dataset('ping').data['timestamp'].astype(np.int64)
    t_ref = (ping - ref.start_timestamp) * 1e-6
    assert t_ref[0] == pytest.approx(-3.465419, abs=1e-6)
    np.testing.assert_allclose(log.topics.times('ping'), np.maximum(t_ref, 0.0), atol=1e-9)
    assert min(float(log.topics.times(k).min()) for k in log.topics) == 0.0
    assert all(float(log.channels[k].index.min()) >= 0.0 for k in log.channels
               if len(log.channels[k]))
    samples = [i for i in log.issues if i.kind == 'clamped' and i.topic is None]
    assert len(samples) == 1 and samples[0].detail.startswith('6 sample(s) of 6 topic(s)')
    assert 'ping 1' in samples[0].detail and '-3.465 s' in samples[0].detail


def test_dropout_dated_on_the_data_time_base() -> None:
    """pyulog stamps a dropout with the largest data stamp read so far; one damaged 'mission'
    stamp (1174 s in a 6.5 s log, excluded as a time_jump) made that 1174 s. The dropout is
    dated by the stamps the outlier fence keeps: inside the log's span."""
    path = fixture_log('pyulog_sample_log_small.ulg')
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path)
    ref = _pyulog(path.read_bytes())
    assert (ref.dropouts[0].timestamp - ref.start_timestamp) * 1e-6 > 1000.0  # pyulog's date
    dropouts = [i for i in log.issues if i.kind == 'dropout']
    assert len(dropouts) == 1 and 0.0 <= dropouts[0].t <= log.duration
    assert any(i.kind == 'time_jump' and i.topic == 'mission' for i in log.issues)
    assert all(0.0 <= t <= log.duration for t, _, _ in log.metadata['parameter_changes'])


def test_short_flag_bits_message_is_corrupt_as_pyulog() -> None:
    data = (b'ULog\x01\x12\x35\x01' + struct.pack('<Q', 1000) + _msg(b'B', bytes(10))
            + _msg(b'F', b'clock:uint64_t timestamp;float x;')
            + _msg(b'A', struct.pack('<BH', 0, 7) + b'clock')
            + b''.join(_msg(b'D', struct.pack('<HQf', 7, 2000 + i, 1.0)) for i in range(3)))
    ours = UlogFile(data)
    _assert_same(ours, _pyulog(data))
    assert ours.file_corruption


def test_data_header_inside_a_payload_is_not_a_message() -> None:
    """The numpy index finds every 5-byte data header at once, also inside payloads; the walk
    only follows message sizes from true message starts (as pyulog reads)."""
    fake = struct.pack('<HBH', 18, 68, 7)  # the header of a valid 'clock' message
    data = _ulog(['clock:uint64_t timestamp;uint8_t[4] raw;float x;'], 'clock',
                 [struct.pack('<Q', 2000 + i) + fake[:4] + struct.pack('<f', i) for i in range(6)]
                 + [struct.pack('<Q', 3000) + b'\0' + fake[:3] + struct.pack('<f', 9.0)])
    ours = UlogFile(data)
    _assert_same(ours, _pyulog(data))
    assert len(ours.topics[0].offsets) == 7 and not ours.file_corruption


def test_resubscribed_id_and_data_before_its_subscription_match_pyulog() -> None:
    """A msg_id subscribed again to a topic of another size takes the new size from there on;
    a data message before any subscription of its id is corrupt."""
    head = _ulog(['clock:uint64_t timestamp;float x;', 'wide:uint64_t timestamp;double y;'],
                 'clock', [struct.pack('<Qf', 2000 + i, i) for i in range(3)])
    early = _msg(b'D', struct.pack('<HQd', 9, 1500, 1.0))  # id 9 is subscribed below
    later = (_msg(b'A', struct.pack('<BH', 0, 9) + b'wide')
             + b''.join(_msg(b'D', struct.pack('<HQd', 9, 2500 + i, 2.0)) for i in range(2))
             + _msg(b'A', struct.pack('<BH', 1, 7) + b'wide')  # id 7 again, now 'wide'
             + _msg(b'D', struct.pack('<HQf', 7, 2600, 5.0))  # the old size: corrupt
             + b''.join(_msg(b'D', struct.pack('<HQd', 7, 2700 + i, 3.0)) for i in range(4)))
    data = head + early + later
    ours = UlogFile(data)
    _assert_same(ours, _pyulog(data))
    assert {t.key: len(t.offsets) for t in ours.topics} == {'wide': 2, 'wide.1': 4}
    assert [what for _, what in ours.corruption] == [
        'data message for unsubscribed id 9', 'data message of wide has 12 bytes, expected 16..16']


def test_mapped_and_memoryview_input_decode_as_bytes(tmp_path) -> None:
    """The reader maps files above 256 MiB: the decoder reads an mmap (and a memoryview) as it
    reads bytes."""
    import mmap

    data = (BUNDLED / 'sample.ulg').read_bytes()
    path = tmp_path / 'x.ulg'
    path.write_bytes(data)
    with path.open('rb') as fh:
        mapped = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    ref = UlogFile(data)
    for ours in (UlogFile(mapped), UlogFile(memoryview(data))):
        assert ours.initial_parameters == ref.initial_parameters
        assert [t.key for t in ours.topics] == [t.key for t in ref.topics]
        for topic, ref_topic in zip(ours.topics, ref.topics, strict=True):
            np.testing.assert_array_equal(topic.offsets, ref_topic.offsets)
            for name, values in ref.columns(ref_topic).items():
                np.testing.assert_array_equal(ours.columns(topic)[name], values)
