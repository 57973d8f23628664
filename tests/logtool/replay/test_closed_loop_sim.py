"""Closed-loop replay against logtool.sim along a real log's attitude setpoints."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from logtool.airframe import load_airframe
from logtool.cli import app
from logtool.errors import LogtoolError
from logtool.io import open_log
from logtool.replay.closed_loop import run_closed_loop
from logtool.sim.disturbances import Disturbances
from tests.conftest import REPO, fixture_log

FX450 = REPO / 'fixtures' / 'airframes' / 'fx450.toml'
pytestmark = [pytest.mark.fixture_logs,
              pytest.mark.filterwarnings('ignore::logtool.errors.LogImportWarning')]


@pytest.fixture(scope='module')
def quad() -> object:
    return open_log(fixture_log('auterion_quadrotor_local.ulg'))


@pytest.mark.parametrize('stack', ['pid', 'mcc', 'ladrc', 'mc-ladrc'])
def test_every_stack_follows_the_logged_attitude_setpoint(quad: object, stack: str) -> None:
    res = run_closed_loop(quad, stack, load_airframe(FX450), max_duration=30.0)
    m = res.metrics()
    assert res.mode == 'closed' and len(res.t) == pytest.approx(30 * 250, abs=2)
    for axis in ('roll', 'pitch', 'yaw'):
        assert m[axis]['rms_error'] < 0.05, (axis, m)     # rad
    assert np.mean(res.states['mixer_saturated']) < 0.05
    if stack != 'pid':
        assert np.isfinite(res.states['f_hat_roll']).all()


def test_known_yaw_torque_step_is_rejected_best_by_mc_ladrc(quad: object) -> None:
    """001's ordering on the quad: a known 0.1 N m yaw torque step at 20 s."""
    frame = load_airframe(FX450)
    dist = Disturbances(step_torque=(0.0, 0.0, 0.1), step_time=20.0)
    peaks = {}
    for stack in ('mc-ladrc', 'ladrc', 'pid'):
        res = run_closed_loop(quad, stack, frame, disturbances=dist, max_duration=26.0)
        quiet = run_closed_loop(quad, stack, frame, max_duration=26.0)
        win = (res.t >= res.t[0] + 20.0) & (res.t < res.t[0] + 24.0)
        dev = res.states['sim_yaw'][win] - quiet.states['sim_yaw'][win]
        peaks[stack] = np.abs(dev).max()
    assert peaks['mc-ladrc'] < 0.5 * peaks['ladrc'] < 0.5 * peaks['pid'], peaks


def test_closed_loop_rejects_unsupported_stack_and_airframe(quad: object) -> None:
    with pytest.raises(LogtoolError, match='closed loop supports'):
        run_closed_loop(quad, 'indi', load_airframe(FX450))
    with pytest.raises(LogtoolError, match='simulation needs'):
        run_closed_loop(quad, 'pid', load_airframe(REPO / 'fixtures' / 'airframes' /
                                                   'tiltrotor001.toml'))


def test_cli_closed_mode(tmp_path: Path) -> None:
    gains = tmp_path / 'g.toml'
    gains.write_text('omega_c = 3.0\nmax_duration = 10.0\n[disturbances]\n'
                     'step_torque = [0.0, 0.0, 0.05]\nstep_time = 5.0\n')
    r = CliRunner().invoke(app, ['replay', str(fixture_log('auterion_quadrotor_local.ulg')),
                                 '-c', 'ladrc', '--mode', 'closed', '--airframe', str(FX450),
                                 '--gains', str(gains), '--json'])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out['mode'] == 'closed' and set(out['axes']) == {'roll', 'pitch', 'yaw'}
    assert all(v['fidelity_r2'] is None for v in out['axes'].values())
