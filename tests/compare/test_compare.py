"""logtool compare: simulated pairs against the truth, the CrazyPAD cut-propeller pair, a log with
itself, two different vehicles, the CLI's stable JSON and its bad-input exit."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import logtool
from logtool.cli import app
from logtool.comparison import compare_logs
from logtool.sim.random_frames import random_airframe
from tests.compare.simflights import draw, fly, open_with_truth_phases
from tests.conftest import REPO, fixture_log

PAIRS = 10
MIN_RIGHT = 9            # of 10 pairs: the right motor and its thrust change
THRUST_TOL = 3.0         # percentage points, estimated vs injected rotor thrust loss
CHANGE_KEYS = {'code', 'severity', 'title', 'evidence', 'motor', 'quantity', 'baseline', 'other',
               'delta', 'delta_ci'}
CRAZY = {'airframe': REPO / 'fixtures' / 'airframes' / 'crazyflie21_owner.toml',
         'mapping': REPO / 'fixtures' / 'mappings' / 'crazyflie_usd.toml'}


def _pair(tmp: Path, k: int, fault: bool):
    """Baseline and other flight of one random vehicle: its own CG offset on both, battery
    (3.9-4.2 V per cell, 2-5 Ah, sagging) and mass (+-10 %) drawn per flight."""
    rng = np.random.default_rng([k, 11])
    frame = random_airframe(int(rng.integers(1_000_000)))
    cg = tuple(rng.uniform(-0.005, 0.005, 2))
    a = fly(tmp / f'a{k}.ulg', frame, seed=2 * k + 1, cg=cg, **draw(rng))
    loss = (int(rng.integers(1, 5)), float(rng.uniform(0.05, 0.15))) if fault else None
    b = fly(tmp / f'b{k}.ulg', frame, seed=2 * k + 2, cg=cg, loss=loss, **draw(rng))
    result = compare_logs(open_with_truth_phases(a), open_with_truth_phases(b), airframe=frame)
    return loss, result


def test_simulated_pairs_name_the_weak_rotor_and_its_thrust_loss(tmp_path) -> None:
    right = []
    for k in range(PAIRS):
        (motor, loss), result = _pair(tmp_path, k, fault=True)
        weak = [c for c in result.changes if c.code == 'weak_rotor']
        ok = len(weak) == 1 and weak[0].motor == motor and \
            abs(-weak[0].delta - 100 * loss) <= THRUST_TOL
        right.append(ok)
    assert sum(right) >= MIN_RIGHT, right


def test_simulated_pairs_without_a_rotor_change_report_no_weak_rotor(tmp_path) -> None:
    quiet = []
    for k in range(PAIRS):
        _, result = _pair(tmp_path, 100 + k, fault=False)
        quiet.append('weak_rotor' not in result.codes())
    assert sum(quiet) >= MIN_RIGHT, quiet


def test_crazypad_cut_propeller_names_motor_3_with_its_thrust_deficit() -> None:
    normal = fixture_log('crazypad_E9_normal_log00.csv')
    cut = fixture_log('crazypad_E9_cutM3_3mm_log00.csv')
    result = compare_logs(normal, cut, **CRAZY)
    weak = [c for c in result.changes if c.code == 'weak_rotor']
    assert len(weak) == 1 and weak[0].motor == 3
    # a 3 mm shorter propeller (of ~46 mm): thrust ~ D^4 gives ~25 %, measured ~12 %
    assert -30.0 < weak[0].delta < -3.0 and weak[0].delta_ci[1] < 0
    assert result.changes[0].code == 'weak_rotor'   # ranked first


@pytest.mark.parametrize('name', ['rrc_hw_quad_goodprop_hover1.BIN', 'pyulog_sample.ulg'])
def test_shared_log_compared_with_itself_reports_no_change(name: str) -> None:
    path = fixture_log(name)
    result = compare_logs(path, path)
    assert result.changes == [] and result.parameters_changed == {}
    texts = [str(v) for item in result.unchanged for v in item.values() if isinstance(v, str)]
    assert texts and not any('nan' in t.lower().split() or 'nanx' in t for t in texts), texts


def test_two_different_vehicles_differ_in_identity_and_parameters() -> None:
    a = fixture_log('rrc_hw_quad_goodprop_hover1.BIN')
    b = fixture_log('danigitman_uavsysid_00000001.BIN')
    result = compare_logs(a, b)
    assert {'different_vehicle', 'vehicle_identity'} <= result.codes()
    assert not result.codes() & {'weak_rotor', 'cg_shift', 'yaw_trim'}
    assert len(result.parameters_changed) > 20


def test_cli_json_stable_schema_and_html(tmp_path) -> None:
    normal = fixture_log('crazypad_E9_normal_log00.csv')
    cut = fixture_log('crazypad_E9_cutM3_3mm_log00.csv')
    args = ['compare', str(normal), str(cut), '--airframe', str(CRAZY['airframe']),
            '--mapping', str(CRAZY['mapping'])]
    res = CliRunner().invoke(app, [*args, '--json'])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert {'baseline', 'other', 'changes', 'parameters_changed'} <= set(data)
    assert all(set(c) == CHANGE_KEYS for c in data['changes'])
    assert data['changes'][0]['code'] == 'weak_rotor' and data['changes'][0]['motor'] == 3
    out = tmp_path / 'c.html'
    res = CliRunner().invoke(app, [*args, '-o', str(out)])
    assert res.exit_code == 0 and 'Rotor 3' in out.read_text(encoding='utf-8')
    frame = logtool.compare(normal, cut, **CRAZY)
    assert set(frame.columns) == CHANGE_KEYS
    assert frame.iloc[0]['motor'] == 3


def test_cli_bad_input_is_one_line_exit_2(tmp_path) -> None:
    junk = tmp_path / 'junk.ulg'
    junk.write_bytes(b'not a log')
    res = CliRunner().invoke(app, ['compare', str(junk), str(junk), '--json'])
    assert res.exit_code == 2 and 'Traceback' not in res.output
