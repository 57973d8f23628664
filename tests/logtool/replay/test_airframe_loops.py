"""Tilt-rotor (001) and ducted-fan (003) closed loops: documented properties, run from the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from logtool.airframe import load_airframe
from logtool.cli import app
from logtool.replay.airframe_loops import PAPER_001, fly_gust, tiltrotor_result
from tests.conftest import REPO

AIRFRAMES = REPO / 'fixtures' / 'airframes'
SAMPLE = str(REPO / 'fixtures' / 'sample.ulg')
runner = CliRunner()


@pytest.fixture(scope='module')
def dfuav() -> object:
    return load_airframe(AIRFRAMES / 'dfuav003.toml')


def test_tiltrotor_yaw_test_has_the_papers_shape() -> None:
    """001 Fig. 7: MC-LADRC < LADRC < PID in peak yaw deviation and in recovery time."""
    frame = load_airframe(AIRFRAMES / 'tiltrotor001.toml')
    res = {c: tiltrotor_result(frame, c).extra['tiltrotor_001'] for c in PAPER_001}
    assert res['mc-ladrc']['peak_deg'] < res['ladrc']['peak_deg'] < res['pid']['peak_deg']
    assert (res['mc-ladrc']['recovery_s'] < res['ladrc']['recovery_s']
            < res['pid']['recovery_s'])
    assert res['mc-ladrc']['recovery_s'] < 1.0          # paper: < 0.55 s
    assert abs(res['pid']['recovery_s'] - 3.65) < 0.5   # paper: 3.65 s
    for c, (peak, rec) in PAPER_001.items():
        assert res[c]['paper_peak_deg'] == peak and res[c]['paper_recovery_s'] == rec


def test_cli_tiltrotor_closed_loop() -> None:
    r = runner.invoke(app, ['replay', SAMPLE, '-c', 'mc-ladrc', '--mode', 'closed',
                            '--airframe', str(AIRFRAMES / 'tiltrotor001.toml'), '--json'])
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    assert data['mode'] == 'closed' and data['tiltrotor_001']['w0_nm'] == -12.56
    r = runner.invoke(app, ['replay', SAMPLE, '-c', 'indi', '--mode', 'closed',
                            '--airframe', str(AIRFRAMES / 'tiltrotor001.toml')])
    assert r.exit_code == 1


def test_ducted_fan_indi_holds_attitude_against_a_gust(dfuav: object) -> None:
    f = fly_gust(dfuav)
    assert np.degrees(np.max(np.abs(f.euler[:, :2]))) < 1.0      # 2 m/s gust, deg
    assert np.all(f.alpha == 1.0) and np.max(f.alloc_error) < 1e-9
    assert abs(f.fan[0] - 1348.5) < 1.0                           # E003-08: model hover


def test_ducted_fan_gyro_compensation_decouples_roll(dfuav: object) -> None:
    """The gust pitches the duct; without 2-53/2-54 the fan gyro couples it into roll."""
    on = fly_gust(dfuav)
    off = fly_gust(dfuav, gyro_compensation=False)
    assert np.max(np.abs(on.euler[:, 0])) < 0.5 * np.max(np.abs(off.euler[:, 0]))


def test_ducted_fan_priority_beats_pseudo_inverse_with_vane_bias(dfuav: object) -> None:
    """003 2.4.1.2: biased vanes; priority allocation keeps nu_i and gives less attitude error."""
    pri = fly_gust(dfuav, bias=True)
    pinv = fly_gust(dfuav, bias=True, priority=False)
    assert np.max(pri.alloc_error) < np.max(pinv.alloc_error)
    assert np.max(np.abs(pri.euler[:, 0])) < np.max(np.abs(pinv.euler[:, 0]))


def test_ducted_fan_gust_beyond_vane_authority_departs(dfuav: object) -> None:
    """3 m/s: the duct lip moment (0.99 N m) exceeds the vanes' 0.90 N m, attitude is lost."""
    f = fly_gust(dfuav, gust_mps=3.0)
    assert np.degrees(np.max(np.abs(f.euler[:, :2]))) > 20.0


def test_cli_ducted_fan_closed_loop() -> None:
    af = str(AIRFRAMES / 'dfuav003.toml')
    r = runner.invoke(app, ['replay', SAMPLE, '-c', 'indi', '--mode', 'closed',
                            '--airframe', af, '--json'])
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    assert data['ducted_fan_003']['peak_tilt_deg'] < 1.0
    assert any('E003-08' in n for n in data['notes'])
    r = runner.invoke(app, ['replay', SAMPLE, '-c', 'pid', '--mode', 'closed', '--airframe', af])
    assert r.exit_code == 1
