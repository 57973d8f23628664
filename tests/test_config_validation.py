"""Bad configuration is one clear line naming the file/option, key and allowed range; exit 2.

One test per case of issue 15 (airframe files, numeric options, gains and mapping files,
output paths); each fails before any work starts.
"""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from logtool.cli import app
from tests.conftest import BUNDLED

runner = CliRunner()
SAMPLE = str(BUNDLED / 'sample.ulg')
FX450 = BUNDLED / 'airframes' / 'fx450.toml'
QUAD = """name = "quad"
mass = 1.5
[[rotor]]
x = 0.15
y = 0.15
direction = "ccw"
[[rotor]]
x = -0.15
y = -0.15
direction = "ccw"
[[rotor]]
x = 0.15
y = -0.15
direction = "cw"
[[rotor]]
x = -0.15
y = 0.15
direction = "cw"
"""


def _one_line_exit_2(result, *needles: str) -> None:
    assert result.exit_code == 2, result.output
    assert 'Traceback' not in result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    text = ' '.join(lines)
    assert text.startswith('error:'), result.output
    for needle in needles:
        assert needle in text, (needle, result.output)


def _airframe(tmp_path: Path, text: str) -> Path:
    path = tmp_path / 'bad.toml'
    path.write_text(text)
    return path


def _simulate(*args: str, airframe: Path = FX450, out: Path | None = None):
    return runner.invoke(app, ['simulate', '--airframe', str(airframe), '--duration', '1',
                               '-o', str(out or Path('/nonexistent-folder-xyz/a.ulg')), *args])


# -- airframe files ---------------------------------------------------------------------------

def _quad_with(old: str, new: str, count: int = -1) -> str:
    return QUAD.replace(old, new, count)


AIRFRAMES = {
    'all rotors at the origin': (
        QUAD.replace('0.15', '0.0'), ['bad.toml', "'rotor[0]'", 'at least 0.005 m']),
    'zero arm length': (
        _quad_with('x = 0.15\ny = 0.15', 'x = 0.0\ny = 0.0', 1), ["'rotor[0]'", '0.005 m']),
    'one rotor': (
        QUAD.split('[[rotor]]\nx = -0.15\ny = -0.15')[0], ['1 rotor', 'at least 3']),
    'all spinning one way': (
        QUAD.replace('"cw"', '"ccw"'), ["'rotor[*].direction'", 'both ways']),
    'a datetime value': (
        QUAD.replace('mass = 1.5', 'mass = 2024-05-01T10:00:00'), ["'mass'", 'finite number']),
    'a datetime in an extra table': (
        QUAD + '[meta]\nflown = 2024-05-01\n', ["'meta.flown'", 'numbers, text']),
    'non-finite mass': (QUAD.replace('mass = 1.5', 'mass = nan'), ["'mass'", 'finite']),
    'negative mass': (QUAD.replace('mass = 1.5', 'mass = -1.5'), ["'mass'", 'range']),
    'negative inertia': (QUAD + '[inertia]\nJ_xx = -0.01\n', ["'inertia.J_xx'", 'range']),
    'infinite inertia': (QUAD + '[inertia]\nJ_zz = inf\n', ["'inertia.J_zz'", 'finite']),
    'negative motor delay': (QUAD + '[propulsion]\nT_m = -0.05\n', ["'propulsion.T_m'", 'range']),
    'rotors on one side of the CG': (
        QUAD.replace('x = -0.15', 'x = 0.05'), ['do not surround the CG']),
}


@pytest.mark.parametrize('case', list(AIRFRAMES))
def test_bad_airframe_is_one_line_exit_2(tmp_path: Path, case: str) -> None:
    text, needles = AIRFRAMES[case]
    result = _simulate(airframe=_airframe(tmp_path, text), out=tmp_path / 'a.ulg')
    _one_line_exit_2(result, 'bad.toml', *needles)
    assert not (tmp_path / 'a.ulg').exists()


def test_shipped_airframes_still_load() -> None:
    from logtool.airframe import load_airframe

    for path in sorted((BUNDLED / 'airframes').glob('*.toml')):
        load_airframe(path)  # a ducted fan (one rotor) and tilt-rotors stay valid


# -- numeric options --------------------------------------------------------------------------

@pytest.mark.parametrize(('args', 'needles'), [
    (['--duration', '1e9'], ['--duration = 1000000000.0', '(0, 3600] s']),
    (['--duration', 'nan'], ['--duration = nan', '(0, 3600] s']),
    (['--duration', 'inf'], ['--duration = inf']),
    (['--ctrl-rate', '0'], ['--ctrl-rate = 0.0', '(0, 10000] Hz']),
    (['--wind', 'nan,0,0'], ['--wind', 'finite numbers']),
    (['--imu-rate', '-5'], ['--imu-rate']),
    (['--esc-delay', '-0.1'], ['--esc-delay', '[0, 1] s']),
])
def test_bad_simulate_option_is_one_line_exit_2(tmp_path: Path, args, needles) -> None:
    result = _simulate(*args, out=tmp_path / 'a.ulg')
    _one_line_exit_2(result, *needles)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize('mass', ['-1', 'nan'])
@pytest.mark.parametrize('command', ['report', 'identify'])
def test_bad_mass_is_one_line_exit_2(tmp_path: Path, command: str, mass: str) -> None:
    extra = ['-q', '-o', str(tmp_path / 'r.html')] if command == 'report' else []
    result = runner.invoke(app, [command, SAMPLE, '--mass', mass, *extra])
    _one_line_exit_2(result, f'--mass = {float(mass)}', '[0.001, 500] kg')


def test_non_numeric_gain_is_rejected_not_defaulted(tmp_path: Path) -> None:
    gains = tmp_path / 'gains.toml'
    gains.write_text('MC_ROLLRATE_P = "0.2x"\n')
    result = runner.invoke(app, ['replay', SAMPLE, '-c', 'px4', '--gains', str(gains)])
    _one_line_exit_2(result, 'gains.toml', 'MC_ROLLRATE_P', 'finite number')
    gains.write_text('integrator = "sometimes"\n')
    result = runner.invoke(app, ['replay', SAMPLE, '-c', 'px4', '--gains', str(gains)])
    _one_line_exit_2(result, 'integrator', "'logged' or 'replay'")


# -- output paths -----------------------------------------------------------------------------

def test_simulate_into_a_missing_folder_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / 'missing' / 'a.ulg'
    result = _simulate(out=out)
    _one_line_exit_2(result, 'does not exist')
    assert not out.parent.exists()


def test_simulate_leaves_no_partial_log_on_failure(tmp_path: Path, monkeypatch) -> None:
    import logtool.sim.output as output

    def half_written(result, path, **kwargs):  # the log is written, then truth.json fails
        Path(path).write_bytes(b'ULog partial')
        raise OSError(28, 'No space left on device')

    monkeypatch.setattr(output, 'save_flight', half_written, raising=True)
    result = _simulate('--manoeuvre', 'hover', out=tmp_path / 'a.ulg')
    assert result.exit_code == 1 and 'No space left' in result.output
    assert 'Traceback' not in result.output
    assert not (tmp_path / 'a.ulg').exists() and not (tmp_path / 'truth.json').exists()
    assert not list(tmp_path.iterdir())  # the staging folder is gone too


@pytest.mark.skipif(not hasattr(os, 'mkfifo'), reason='no FIFOs here')
def test_export_onto_a_special_file_or_a_file_where_a_folder_goes(tmp_path: Path) -> None:
    fifo = tmp_path / 'out.parquet'
    os.mkfifo(fifo)
    result = runner.invoke(app, ['export', SAMPLE, '-o', str(fifo)])
    _one_line_exit_2(result, 'out.parquet', 'special file')
    (tmp_path / 'table').write_text('x')
    result = runner.invoke(app, ['export', SAMPLE, '-o', str(tmp_path / 'table.csv')])
    _one_line_exit_2(result, 'table', 'not a folder')


def test_export_overwrites_an_existing_parquet(tmp_path: Path) -> None:
    out = tmp_path / 'out.parquet'
    out.write_text('old')
    result = runner.invoke(app, ['export', SAMPLE, '-o', str(out)])
    assert result.exit_code == 0, result.output
    assert len(pd.read_parquet(out)) > 0


# -- mapping files ----------------------------------------------------------------------------

def _csv(tmp_path: Path, mapping: str | None, rows: str = '0.0,1,2\n0.1,3,4\n') -> Path:
    path = tmp_path / 'log.csv'
    path.write_text('time,u0,u1\n' + rows)
    if mapping is not None:
        (tmp_path / 'log.mapping.toml').write_text(mapping)
    return path


@pytest.mark.parametrize(('mapping', 'needles'), [
    ('[time]\ncolumn = "time"\n[[motor]]\npattern = "u{j}"\n', ['[[motor]].pattern', "'u{j}'",
                                                                '{i}', '{n}']),
    ('[time]\ncolumn = "time"\n[[motor]]\npattern = "u{i:>3}"\n', ['[[motor]].pattern']),
    ('[time]\ncolumn = "time"\n[[motor]]\npattern = "u{i"\n', ['[[motor]].pattern']),
    ('[time]\ncolumn = "time"\n[[gyro]]\nx = { field = "u0", scale = "big" }\ny = "u0"\n'
     'z = "u0"\n', ['[[gyro]].x.scale', 'finite number']),
    ('[time]\ncolumn = "time"\n[[gyro]]\nx = { value = "zero" }\ny = "u0"\nz = "u0"\n',
     ['[[gyro]].x.value', 'finite number']),
    ('[time]\ncolumn = "time"\n[[motor]]\npattern = "u{i}"\ncount = "two"\n',
     ['[[motor]].count', '1..64']),
    ('[time]\ncolumn = 3\n', ['[time] needs column']),
    ('[time]\ncolumn = "time"\nunit = 1\n', ['[time] unit must be one of']),
    ('[time]\ncolumn = "time"\n[meta]\npwm_min = "low"\n', ['[meta] pwm_min', '0..5000']),
    ('[time]\ncolumn = "time"\n[meta]\nn_motors = 2.5\n', ['[meta] n_motors', '1..16']),
    ('[time]\ncolumn = "time"\n[meta]\nsitl = "yes"\n', ['[meta] sitl', 'true or false']),
    ('gyro = 3\n[time]\ncolumn = "time"\n', ['[gyro] must be a table']),
])
def test_bad_mapping_value_is_one_line_exit_2(tmp_path: Path, mapping: str, needles) -> None:
    result = runner.invoke(app, ['info', str(_csv(tmp_path, mapping))])
    _one_line_exit_2(result, 'log.mapping.toml', *needles)


def test_csv_without_mapping_with_text_in_the_time_column(tmp_path: Path) -> None:
    path = _csv(tmp_path, None, rows='0.0,1,2\nabc,3,4\n0.2,5,6\n0.3,7,8\n')
    result = runner.invoke(app, ['info', '--json', str(path)])
    assert result.exit_code == 0, result.output
    assert 'Traceback' not in result.output
    assert "1 rows whose 'time' cell is not a number were dropped" in result.output
