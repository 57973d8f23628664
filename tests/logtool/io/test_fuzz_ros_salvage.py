"""ROS salvage beyond whole chunks, and nothing lost silently (issue 15).

ROS1: a cut bag keeps >= 95 % of the messages whose bytes are in the file; ROS2 sqlite3: a cut
database still yields messages, with issues; MCAP: records after a damaged chunk length are
read; counts stated by metadata.yaml are checked, and rows of no topic are issues.
"""

from __future__ import annotations

import shutil
import sqlite3
import struct
import warnings
from pathlib import Path

import pytest

from logtool import FlightLog, LogImportWarning, LogReadError, open_log
from logtool.io import ros1_scan
from tests.conftest import fixture_log

BAGS = ['ethz_mavsysid_jay_2017-04-10-10-09-32.bag', 'rotors_waypoint_example.bag']
SQLITE = 'rotors_waypoint_example_ros2_sqlite3'
MCAP_DIR = 'rotors_waypoint_example_ros2_mcap'


def _open(path: Path) -> FlightLog:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        return open_log(path)


def _count(log: FlightLog) -> int:
    return sum(v['count'] for v in log.summary()['topics'].values())


def _message_ends(data: bytes) -> list[int]:
    """File offset where each message record of an uncompressed ROS1 bag ends."""
    ends, pos = [], len(ros1_scan.MAGIC)
    while pos < len(data) and data[pos:pos + 4] != bytes(4):
        rec = ros1_scan._record(data, pos)
        if rec is None:
            break
        fields, start, end = rec
        if fields['op'][0] == ros1_scan._OP_CHUNK:
            assert fields.get('compression') == b'none'
            inner = start
            while inner < end:
                sub = ros1_scan._record(data[:end], inner)
                if sub[0]['op'][0] == ros1_scan._OP_MSG:
                    ends.append(sub[2])
                inner = sub[2]
        pos = end
    return ends


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', BAGS)
@pytest.mark.parametrize('fraction', [0.13, 0.52, 0.93])
def test_cut_ros1_bag_keeps_95_percent_of_the_messages_in_the_file(tmp_path, name, fraction):
    data = fixture_log(name).read_bytes()
    cut = int(len(data) * fraction)
    in_file = sum(end <= cut for end in _message_ends(data))
    path = tmp_path / name
    path.write_bytes(data[:cut])
    log = _open(path)
    assert log.truncated
    assert _count(log) >= 0.95 * in_file, (_count(log), in_file)


def _bag_copy(tmp_path: Path, name: str) -> Path:
    folder = tmp_path / name
    shutil.copytree(fixture_log(name), folder)
    for item in folder.iterdir():
        item.chmod(0o644)
    return folder


@pytest.mark.fixture_logs
@pytest.mark.parametrize('fraction', [0.3, 0.7, 0.98])
def test_cut_ros2_sqlite_bag_recovers_messages_with_issues(tmp_path, fraction):
    folder = _bag_copy(tmp_path, SQLITE)
    db = folder / f'{SQLITE}.db3'
    data = db.read_bytes()
    db.write_bytes(data[:int(len(data) * fraction)])
    log = _open(folder)
    assert _count(log) > 0
    kinds = {i.kind for i in log.issues}
    assert 'truncated' in kinds
    assert any('metadata.yaml states' in i.detail for i in log.issues)  # the shortfall


@pytest.mark.fixture_logs
def test_shortfall_against_metadata_counts_is_an_issue(tmp_path):
    folder = _bag_copy(tmp_path, SQLITE)
    meta = folder / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('message_count: 6577', 'message_count: 6600', 1))
    log = _open(folder)
    lost = [i for i in log.issues if 'metadata.yaml states' in i.detail]
    assert len(lost) == 1 and '(23 lost)' in lost[0].detail and lost[0].topic


@pytest.mark.fixture_logs
def test_rows_of_no_topic_are_an_issue(tmp_path):
    folder = _bag_copy(tmp_path, SQLITE)
    with sqlite3.connect(folder / f'{SQLITE}.db3') as con:
        con.execute("INSERT INTO messages (topic_id, timestamp, data) VALUES (99, 1, x'00')")
        con.execute("INSERT INTO messages (topic_id, timestamp, data) VALUES (98, 2, x'00')")
    log = _open(folder)
    assert any('2 messages whose topic id is not in the topics table' in i.detail
               for i in log.issues)


@pytest.mark.fixture_logs
def test_unreadable_metadata_reads_the_storage_files(tmp_path):
    folder = _bag_copy(tmp_path, SQLITE)
    (folder / 'metadata.yaml').write_bytes(b'\x00\xff not yaml: [')
    log = _open(folder)
    assert _count(log) == 20278
    assert any('metadata.yaml is unreadable' in i.detail for i in log.issues)


def _mcap_records(data: bytes) -> list[tuple[int, int]]:
    pos, out = 8, []
    while pos + 9 <= len(data):
        out.append((data[pos], pos))
        pos += 9 + int.from_bytes(data[pos + 1:pos + 9], 'little')
    return out


@pytest.mark.fixture_logs
@pytest.mark.parametrize('which', [0, 1])
def test_mcap_records_after_a_damaged_chunk_length_are_read(tmp_path, which):
    data = bytearray(fixture_log(f'{MCAP_DIR}/{MCAP_DIR}.mcap').read_bytes())
    chunks = [pos for op, pos in _mcap_records(bytes(data)) if op == 0x06]
    struct.pack_into('<Q', data, chunks[which] + 1, 2**63)
    path = tmp_path / 'damaged.mcap'
    path.write_bytes(bytes(data))
    log = _open(path)
    assert _count(log) >= 0.95 * 20278
    assert any('damaged length' in i.detail for i in log.issues)


@pytest.mark.fixture_logs
@pytest.mark.parametrize('fraction', [0.5, 0.9])
def test_cut_mcap_reads_the_records_of_its_last_chunk(tmp_path, fraction):
    data = fixture_log(f'{MCAP_DIR}/{MCAP_DIR}.mcap').read_bytes()
    path = tmp_path / 'cut.mcap'
    path.write_bytes(data[:int(len(data) * fraction)])
    log = _open(path)
    assert log.truncated
    assert _count(log) >= 0.9 * fraction * 20278  # not just the whole chunks before the cut


@pytest.mark.fixture_logs
def test_only_the_magic_in_a_ros2_mcap_folder_is_one_clear_error(tmp_path):
    folder = _bag_copy(tmp_path, MCAP_DIR)
    (folder / f'{MCAP_DIR}.mcap').write_bytes(b'\x89MCAP0\r\n')
    with pytest.raises(LogReadError, match=MCAP_DIR):
        _open(folder)
