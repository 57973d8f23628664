"""`logtool simulate` and the bundled sample it generated."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from logtool.airframe import load_airframe
from logtool.cli import app
from logtool.io import open_log

REPO = Path(__file__).resolve().parents[3]
FX450 = REPO / 'fixtures' / 'airframes' / 'fx450.toml'
runner = CliRunner()


def test_simulate_writes_log_and_truth(tmp_path):
    out = tmp_path / 'flight.ulg'
    result = runner.invoke(app, ['simulate', '--airframe', str(FX450), '--manoeuvre',
                                 'identification', '--duration', '6', '--seed', '1', '-o', str(out),
                                 '--esc-rate', '200'])
    assert result.exit_code == 0, result.output
    truth = json.loads((tmp_path / 'truth.json').read_text())
    assert truth['seed'] == 1 and truth['manoeuvre'] == 'identification'
    assert truth['airframe']['propulsion']['c_T'] == 1.105e-5
    assert truth['sensors']['esc_rate_hz'] == 200.0
    log = open_log(out)
    assert log.duration > 5.9
    assert np.median(np.diff(log.channel('rotor_speed').index)) == pytest.approx(0.005)


def test_simulate_csv_and_bin(tmp_path):
    for suffix in ('.csv', '.bin'):
        out = tmp_path / suffix[1:] / f'flight{suffix}'
        out.parent.mkdir()
        result = runner.invoke(app, ['simulate', '--airframe', str(FX450), '--manoeuvre', 'hover',
                                     '--duration', '2', '-o', str(out)])
        assert result.exit_code == 0, result.output
        assert (out.parent / 'truth.json').exists()
        assert open_log(out).has('motor')


def test_simulate_errors_are_one_line(tmp_path):
    bad = tmp_path / 'bad.toml'
    bad.write_text('name = "x"\nmass = -2\n')
    result = runner.invoke(app, ['simulate', '--airframe', str(bad), '-o', str(tmp_path / 'a.ulg')])
    assert result.exit_code in (1, 2)   # 2 once airframe errors are ConfigErrors (issue 15)
    assert "'mass'" in result.output and 'Traceback' not in result.output
    result = runner.invoke(app, ['simulate', '--airframe', str(FX450), '--manoeuvre', 'loop',
                                 '-o', str(tmp_path / 'a.ulg')])
    assert result.exit_code == 1 and 'unknown manoeuvre' in result.output
    result = runner.invoke(app, ['simulate', '--airframe', str(FX450), '-o',
                                 str(tmp_path / 'a.txt'), '--duration', '1'])
    assert result.exit_code == 1 and '.txt' in result.output
    result = runner.invoke(app, ['simulate', '--airframe', str(FX450), '--wind', '1,2',
                                 '-o', str(tmp_path / 'a.ulg')])
    assert result.exit_code == 2


def test_bundled_sample_matches_its_truth():
    sample = REPO / 'fixtures' / 'sample.ulg'
    truth = json.loads((REPO / 'fixtures' / 'sample.truth.json').read_text())
    assert sample.stat().st_size < 2_000_000
    assert truth['log'] == 'sample.ulg' and truth['seed'] == 1
    assert truth['airframe'] == load_airframe(FX450).to_dict()
    log = open_log(sample)
    assert not log.issues
    assert 59.9 < log.duration <= 60.0
    rates = log.topic_stats()
    assert abs(rates['esc_status']['rate_hz'] - 100) < 1
    assert abs(rates['sensor_combined']['rate_hz'] - 250) < 1
    for name in ('gyro', 'accel', 'attitude', 'motor', 'rotor_speed', 'position', 'battery'):
        assert log.has(name), name


def test_simulate_home_logs_the_position_and_its_gravity(tmp_path):
    """--home logs the global position; without --gravity the flight has the normal gravity
    there (truth.json), which identification reads back from the log."""
    import math

    from identification.signals import build_signals
    from logtool.geodesy import normal_gravity

    out = tmp_path / 'flight.bin'
    result = runner.invoke(app, ['simulate', '--airframe', str(FX450), '--manoeuvre', 'hover',
                                 '--duration', '4', '--home', '64.15,-21.94,40', '-o', str(out)])
    assert result.exit_code == 0, result.output
    g = normal_gravity(math.radians(64.15), 40.0)
    truth = json.loads((tmp_path / 'truth.json').read_text())
    assert truth['gravity_m_s2'] == pytest.approx(g) and truth['realism']['gravity'] == g
    sig = build_signals(open_log(out), 4)
    # at the flight's median altitude, a few m above the origin: -3e-6 m/s^2 per m
    assert sig.gravity == pytest.approx(g, abs=5e-5) and 'logged position' in sig.gravity_note[1]
    result = runner.invoke(app, ['simulate', '--airframe', str(FX450), '--home', '95,0,0',
                                 '-o', str(tmp_path / 'a.ulg'), '--duration', '2'])
    assert result.exit_code != 0 and 'home' in result.output and 'Traceback' not in result.output
