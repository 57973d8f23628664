"""Standalone MCAP files against mcap-ros2-support's decoder, and against the ROS1 bag."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag1 import Reader as Reader1
from rosbags.typesys.msg import denormalize_msgtype

from logtool import FlightLog, LogReadError
from tests.conftest import fixture_log
from tests.logtool.io.test_rosbag import (
    DAMAGE,
    ROTORS,
    assert_topic_equals,
    flatten,
    manifest_counts,
    open_quiet,
)

FOLDER = 'rotors_waypoint_example_ros2_mcap'
MCAP = f'{FOLDER}/{FOLDER}.mcap'
pytestmark = pytest.mark.fixture_logs


@pytest.fixture(scope='module')
def reference() -> tuple[dict, dict[str, int], int]:
    """topic -> (log times ns, decoded messages) by mcap-ros2; summary counts; start ns."""
    topics: dict[str, tuple[list, list]] = {}
    with fixture_log(MCAP).open('rb') as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        counts = {summary.channels[cid].topic: n
                  for cid, n in summary.statistics.channel_message_counts.items()}
        start = summary.statistics.message_start_time
        for _, channel, message, decoded in reader.iter_decoded_messages():
            times, msgs = topics.setdefault(channel.topic, ([], []))
            times.append(message.log_time)
            msgs.append(flatten(decoded))
    return topics, counts, start


@pytest.fixture(scope='module')
def log() -> FlightLog:
    return open_quiet(fixture_log(MCAP))


def test_counts_equal_summary_and_manifest(reference, log) -> None:
    _, counts, _ = reference
    got = {k: v['count'] for k, v in log.summary()['topics'].items()}
    assert got == counts == manifest_counts(FOLDER)
    assert not log.issues
    assert log.source.format == 'mcap' and log.source.sitl is True


def test_values_equal_mcap_ros2(reference, log) -> None:
    topics, _, start = reference
    assert log.metadata['start_ns'] == start
    for topic, (times, msgs) in topics.items():
        assert_topic_equals(log.topics[topic], np.array(times), msgs, start, topic)


def test_same_channels_as_the_ros1_bag(log) -> None:
    ros1 = open_quiet(fixture_log(ROTORS))
    assert set(log.channels) == set(ros1.channels)
    for name, frame in ros1.channels.items():
        pd.testing.assert_frame_equal(log.channels[name], frame, check_exact=True)


def _rewrite(src: Path, dst: Path, compression: CompressionType) -> None:
    """Copy an MCAP file's schemas, channels and messages into new chunks."""
    with src.open('rb') as fh, dst.open('wb') as out:
        reader = make_reader(fh)
        writer = McapWriter(out, compression=compression, chunk_size=64 * 1024)
        writer.start(profile='ros2', library='logtool-test')
        summary = reader.get_summary()
        for schema in summary.schemas.values():
            writer.register_schema(schema.name, schema.encoding, schema.data)
        for channel in summary.channels.values():
            writer.register_channel(channel.topic, channel.message_encoding, channel.schema_id)
        for _, channel, message in reader.iter_messages(log_time_order=False):
            writer.add_message(channel.id, message.log_time, message.data, message.publish_time)
        writer.finish()


@pytest.mark.parametrize('compression', [CompressionType.ZSTD, CompressionType.LZ4])
def test_compressed_chunks(tmp_path: Path, log, compression: CompressionType) -> None:
    path = tmp_path / 'compressed.mcap'
    _rewrite(fixture_log(MCAP), path, compression)
    other = open_quiet(path)
    assert not other.issues
    for key in log.topics:
        pd.testing.assert_frame_equal(other.topics[key], log.topics[key], check_exact=True)


def test_ros1_messages_in_mcap(tmp_path: Path) -> None:
    """ROS1-serialised messages with ros1msg schemas, plus a JSON channel that is skipped."""
    path = tmp_path / 'ros1.mcap'
    with Reader1(fixture_log(ROTORS)) as bag, path.open('wb') as out:
        writer = McapWriter(out, compression=CompressionType.ZSTD)
        writer.start(profile='ros1', library='logtool-test')
        ids = {}
        for conn in bag.connections:
            schema = writer.register_schema(denormalize_msgtype(conn.msgtype), 'ros1msg',
                                            conn.msgdef.data.encode())
            ids[conn.id] = writer.register_channel(conn.topic, 'ros1', schema)
        for conn, stamp, raw in bag.messages():
            writer.add_message(ids[conn.id], stamp, raw, stamp)
        status = writer.register_channel('/status', 'json', 0)
        writer.add_message(status, 10**9, json.dumps({'ok': True}).encode(), 10**9)
        writer.finish()
    got, ros1 = open_quiet(path), open_quiet(fixture_log(ROTORS))
    assert [(i.kind, i.topic) for i in got.issues] == [('skipped_topic', '/status')]
    for key in ros1.topics:
        pd.testing.assert_frame_equal(got.topics[key], ros1.topics[key], check_exact=True)
    for name in ros1.channels:
        pd.testing.assert_frame_equal(got.channels[name], ros1.channels[name], check_exact=True)


# -- damage -------------------------------------------------------------------------------

@DAMAGE
@given(fraction=st.floats(0.0, 1.0, exclude_max=True))
def test_cut_mcap_imports_the_complete_chunks(tmp_path_factory, log, fraction: float) -> None:
    data = fixture_log(MCAP).read_bytes()
    path = tmp_path_factory.mktemp('cut') / 'cut.mcap'
    path.write_bytes(data[: int(len(data) * fraction)])
    try:
        got = open_quiet(path)
    except LogReadError as err:
        assert path.name in str(err)
        return
    assert got.truncated
    for key in got.topics:  # each recovered topic is a prefix of the whole file's
        ref = log.topics[key].iloc[:len(got.topics[key])]
        pd.testing.assert_frame_equal(got.topics[key], ref, check_exact=True)


@DAMAGE
@given(data=st.data())
def test_corrupt_mcap_never_raises_but_log_read_error(tmp_path_factory, data) -> None:
    raw = bytearray(fixture_log(MCAP).read_bytes())
    n = data.draw(st.integers(1, 64))
    start = data.draw(st.integers(0, len(raw) - 1))
    raw[start:start + n] = data.draw(st.binary(min_size=n, max_size=n))
    path = tmp_path_factory.mktemp('corrupt') / 'corrupt.mcap'
    path.write_bytes(bytes(raw))
    try:
        got = open_quiet(path)
    except LogReadError as err:
        assert path.name in str(err)
    else:
        assert all(got.topics[k].index.is_monotonic_increasing for k in got.topics)


def test_cut_ros2_mcap_folder_is_salvaged(tmp_path: Path, log) -> None:
    folder = tmp_path / FOLDER
    shutil.copytree(fixture_log(FOLDER), folder)
    file = folder / f'{FOLDER}.mcap'
    file.chmod(0o644)
    data = file.read_bytes()
    file.write_bytes(data[: len(data) * 3 // 5])
    got = open_quiet(folder)
    assert got.source.format == 'rosbag2' and got.truncated
    assert 0 < len(got.topics['/ground_truth/pose']) < len(log.topics['/ground_truth/pose'])
    for key in got.topics:
        ref = log.topics[key].iloc[:len(got.topics[key])]
        pd.testing.assert_frame_equal(got.topics[key], ref, check_exact=True)


@pytest.mark.parametrize('tail', [b'', b'\x00' * 100, b'\x06' + b'\xff' * 5000])
def test_magic_then_garbage_is_one_clear_error(tmp_path: Path, tail: bytes) -> None:
    path = tmp_path / 'garbage.mcap'
    path.write_bytes(b'\x89MCAP0\r\n' + tail)
    with pytest.raises(LogReadError, match=r'garbage\.mcap'):
        open_quiet(path)
