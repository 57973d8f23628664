"""CSV/Parquet logs through a mapping file."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from logtool import LogImportWarning, open_log
from logtool.cli import app
from logtool.errors import MappingError
from tests.conftest import fixture_log

DDD_MAPPING = """
[time]
column = "timestamp"
unit = "us"
[meta]
vehicle = "quadrotor"
autopilot = "px4"
sitl = true
n_motors = 4
[[gyro]]
x = "ang_vel_x"
y = "ang_vel_y"
z = "ang_vel_z"
[[accel]]
x = "acc_b_x"
y = "acc_b_y"
z = "acc_b_z"
[[attitude]]
w = "q0"
x = "q1"
y = "q2"
z = "q3"
[[velocity]]
x = "vx"
y = "vy"
z = "vz"
[[motor]]
pattern = "u{i}"
normalize = "pwm"
"""


@pytest.mark.fixture_logs
def test_ddd_csv_with_mapping(tmp_path) -> None:
    mapping = tmp_path / 'ddd.toml'
    mapping.write_text(DDD_MAPPING)
    log = open_log(fixture_log('ddd_quadrotor_model_sitl_iris.csv'), mapping=mapping)
    assert log.source.vehicle == 'quadrotor' and log.source.sitl is True
    assert log.duration == pytest.approx(55.63, abs=0.01)
    assert {'gyro', 'accel', 'attitude', 'euler', 'velocity', 'motor'} <= set(log.channels)
    q = log.channel('attitude').to_numpy()
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
    assert np.median(np.linalg.norm(log.channel('accel').to_numpy(), axis=1)) == pytest.approx(
        9.8, abs=0.6)
    m = log.channel('motor')
    assert list(m.columns) == ['m1', 'm2', 'm3', 'm4']
    raw = pd.read_csv(fixture_log('ddd_quadrotor_model_sitl_iris.csv'))
    np.testing.assert_allclose(m['m1'].to_numpy(), (raw['u0'].to_numpy() - 1000) / 1000)


def _write(tmp_path, frame, mapping, suffix='.csv'):
    path = tmp_path / f'flight{suffix}'
    if suffix == '.csv':
        frame.to_csv(path, index=False)
    else:
        frame.to_parquet(path)
    (tmp_path / 'flight.mapping.toml').write_text(mapping)
    return path


@pytest.mark.parametrize('suffix', ['.csv', '.parquet'])
def test_default_mapping_beside_the_log_with_scales(tmp_path, suffix) -> None:
    t_ms = np.arange(0, 2000, 10.0)
    frame = pd.DataFrame({'t_ms': t_ms, 'p_deg': np.full(len(t_ms), 57.29577951308232),
                          'q': 0.0, 'r': 0.0})
    path = _write(tmp_path, frame, """
[time]
column = "t_ms"
unit = "ms"
[[gyro]]
x = { field = "p_deg", scale = 0.017453292519943295 }
y = "q"
z = "r"
""", suffix)
    log = open_log(path)
    np.testing.assert_allclose(log.channel('gyro')['x'].to_numpy(), 1.0)
    assert log.channel('gyro').index[-1] == pytest.approx(1.99)


def test_mapping_typo_names_the_column(tmp_path) -> None:
    frame = pd.DataFrame({'time': [0.0, 0.1], 'gx': [0.0, 0.0]})
    path = _write(tmp_path, frame, '[time]\ncolumn = "time"\n[[gyro]]\nx = "gx"\ny = "gy"\n'
                                   'z = "gz"\n')
    with pytest.raises(MappingError, match="'gy'"):
        open_log(path)
    result = CliRunner().invoke(app, ['info', str(path)])
    assert result.exit_code == 2 and 'gy' in result.output and 'Traceback' not in result.output


def test_unknown_channel_in_mapping(tmp_path) -> None:
    frame = pd.DataFrame({'time': [0.0, 0.1], 'x': [0.0, 0.0]})
    path = _write(tmp_path, frame, '[time]\ncolumn = "time"\n[[gyroscope]]\nx = "x"\n')
    with pytest.raises(MappingError, match='gyroscope'):
        open_log(path)


def test_truncated_csv_drops_the_partial_row(tmp_path) -> None:
    path = tmp_path / 'cut.csv'
    path.write_text('time,a\n0.0,1\n0.1,2\n0.2,3')
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always', LogImportWarning)
        log = open_log(path)
    assert log.truncated and caught
    assert log.summary()['topics']['cut']['count'] == 2


def test_no_time_column_is_said_not_invented(tmp_path) -> None:
    path = tmp_path / 'stand.csv'
    path.write_text('pwm,rpm\n1000,0\n1500,9000\n')
    log = open_log(path)
    assert any(i.kind == 'no_time' for i in log.issues)


def test_cli_error_line_keeps_brackets(tmp_path) -> None:
    frame = pd.DataFrame({'time': [0.0, 0.1], 'gx': [0.0, 0.0]})
    path = _write(tmp_path, frame, '[time]\ncolumn = "time"\n[[gyro]]\nx = "gx"\ny = "gy"\n'
                                   'z = "gz"\n')
    result = CliRunner().invoke(app, ['info', str(path)])
    flat = result.output.replace('\n', '')
    assert "[[gyro]] names columns not in the table: ['gy', 'gz']" in flat
