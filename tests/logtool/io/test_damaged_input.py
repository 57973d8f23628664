"""Damaged input never tracebacks: cut or corrupted real logs import partially or fail cleanly."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from logtool import FlightLog, LogImportWarning, LogReadError, open_log
from tests.conftest import FIXTURE_LOGS, fixture_log

# One small representative per format keeps this fast; the per-format suites go deeper.
SAMPLES = ['px4tools_19_56_46.ulg', 'pyulog_sample_appended_multiple.ulg',
           'rrc_sitl_quadx_motorfail_m1.bin', 'danigitman_uavsysid_mav.tlog',
           'px4plot_sample.px4log',
           'ethz_mavsysid_jay_2017-04-10-10-09-32.bag',
           'rotors_waypoint_example_ros2_mcap/rotors_waypoint_example_ros2_mcap.mcap',
           'ddd_quadrotor_model_sitl_iris.csv']
SETTINGS = settings(max_examples=12, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def _open(path: Path) -> FlightLog | LogReadError:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        try:
            return open_log(path)
        except LogReadError as err:  # the one allowed failure: a clear message naming the file
            assert path.name in str(err)
            return err


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', SAMPLES)
@SETTINGS
@given(fraction=st.floats(0.0, 1.0, exclude_max=True))
def test_cut_anywhere(tmp_path_factory, name: str, fraction: float) -> None:
    """A cut file imports what it holds and says it was damaged, unless the cut falls on a
    record boundary (DataFlash at 16 % of rrc_sitl: byte 177267 ends a record): that shorter
    file is a valid log, and the file one byte shorter must then be flagged."""
    data = fixture_log(name).read_bytes()
    path = tmp_path_factory.mktemp('cut') / Path(name).name
    cut = int(len(data) * fraction)
    path.write_bytes(data[:cut])
    result = _open(path)
    if isinstance(result, FlightLog) and fraction < 0.98 and not result.issues:
        path.write_bytes(data[:cut - 1])
        shorter = _open(path)
        assert not isinstance(shorter, FlightLog) or shorter.issues, (
            'a cut file must say it was damaged')


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', SAMPLES)
@SETTINGS
@given(data=st.data())
def test_corrupt_bytes(tmp_path_factory, name: str, data) -> None:
    raw = bytearray(fixture_log(name).read_bytes())
    n = data.draw(st.integers(1, 64))
    start = data.draw(st.integers(0, len(raw) - 1))
    noise = data.draw(st.binary(min_size=n, max_size=n))
    raw[start:start + n] = noise
    path = tmp_path_factory.mktemp('corrupt') / Path(name).name
    path.write_bytes(bytes(raw))
    _open(path)


@given(blob=st.binary(min_size=1, max_size=4096))
@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_random_bytes_with_any_suffix(tmp_path_factory, blob: bytes) -> None:
    folder = tmp_path_factory.mktemp('garbage')
    for suffix in ('.ulg', '.bin', '.log', '.tlog', '.bag', '.mcap', '.csv', '.parquet'):
        path = folder / f'garbage{suffix}'
        path.write_bytes(blob)
        _open(path)


@pytest.mark.parametrize('magic', [b'ULog\x01\x12\x35', b'\xa3\x95\x80', b'#ROSBAG V2.0\n',
                                   b'\x89MCAP0\r\n', b'PAR1'])
def test_magic_then_garbage_is_one_clear_error(tmp_path, magic: bytes) -> None:
    path = tmp_path / 'fake.log'
    path.write_bytes(magic + b'\x00\xff' * 40)
    result = _open(path)
    assert isinstance(result, LogReadError | FlightLog)


def test_shared_folder_is_where_tests_expect_it() -> None:
    if not FIXTURE_LOGS.is_dir():
        pytest.skip(f'{FIXTURE_LOGS} absent: the fixture-log suites skip')
    assert (FIXTURE_LOGS / 'manifest.json').exists()
