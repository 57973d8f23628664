"""The CLI's stable JSON, exit codes and error lines (in-process via Typer's runner)."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from logtool.cli import app
from tests.conftest import FIXTURE_LOGS, fixture_log

runner = CliRunner()
SHARED = sorted(p.name for p in FIXTURE_LOGS.iterdir()) if FIXTURE_LOGS.is_dir() else []
SHARED = [n for n in SHARED if n not in {'README.md', 'manifest.json'}]


def _manifest() -> dict[str, dict]:
    data = json.loads((FIXTURE_LOGS / 'manifest.json').read_text())
    return {e['file'].rstrip('/'): e for e in data['files']}


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', SHARED or ['(no shared logs)'])
def test_info_json_on_every_shared_log(name: str) -> None:
    path = fixture_log(name)
    result = runner.invoke(app, ['info', '--json', str(path)])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert set(out) >= {'format', 'duration_s', 'truncated', 'topics', 'parameters', 'channels'}
    assert isinstance(out['duration_s'], float) and out['duration_s'] > 0
    for key, stats in out['topics'].items():
        assert isinstance(key, str) and isinstance(stats['count'], int)
        assert stats['rate_hz'] is None or isinstance(stats['rate_hz'], float)
    ref = _manifest().get(name, {}).get('characterization', {})
    if 'duration_s' in ref and any('far outside' in i for i in out['issues']):
        # stray far-off stamps are excluded with an issue (pyulog_sample_log_small: one mission
        # message at 1174 s in 6.5 s of data): the duration follows the bulk
        assert out['duration_s'] <= ref['duration_s'] + 0.6
    elif 'duration_s' in ref and name.endswith('.tlog'):
        # the manifest's tlog duration is pymavlink's receive-time span; logtool's follows the
        # vehicle's time_boot_ms, whose clock may run off wall time (SITL vtol: +0.5 %)
        assert out['duration_s'] == pytest.approx(ref['duration_s'], rel=0.01, abs=0.6)
    elif 'duration_s' in ref:
        assert out['duration_s'] == pytest.approx(ref['duration_s'], abs=0.6)


@pytest.mark.parametrize(('setup', 'needle'), [
    (lambda p: None, 'no such file'),
    (lambda p: p.write_bytes(b''), 'empty'),
    (lambda p: p.mkdir(), 'folder'),
    (lambda p: p.write_bytes(b'hello, this is not a log\n' * 10), 'not a flight log'),
])
def test_bad_paths_give_one_line_and_exit_2(tmp_path, setup, needle: str) -> None:
    path = tmp_path / 'flight.xyz'
    setup(path)
    result = runner.invoke(app, ['info', str(path)])
    assert result.exit_code == 2
    assert needle in result.output
    assert 'Traceback' not in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_export_writes_parquet_of_canonical_channels(tmp_path) -> None:
    path = fixture_log('px4tools_19_56_46.ulg')
    out = tmp_path / 'flight.parquet'
    result = runner.invoke(app, ['export', str(path), '-o', str(out)])
    assert result.exit_code == 0, result.output
    import pandas as pd
    table = pd.read_parquet(out)
    assert set(table.columns) == {'t', 'group', 'column', 'value'}
    assert {'gyro', 'accel', 'attitude'} <= set(table['group'])
    assert table['t'].dtype == 'float64'


def test_export_csv_folder(tmp_path) -> None:
    path = fixture_log('px4tools_19_56_46.ulg')
    result = runner.invoke(app, ['export', str(path), '-o', str(tmp_path / 'x.csv'), '--topics'])
    assert result.exit_code == 0, result.output
    assert (tmp_path / 'x' / 'gyro.csv').exists()
    assert (tmp_path / 'x' / 'topic_sensor_combined.csv').exists()
