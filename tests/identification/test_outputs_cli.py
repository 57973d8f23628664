"""Derived constants (000 eq. 3-37), airframe TOML round trip, Markdown, and `logtool identify`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from identification.estimate import PARAMETERS, estimated, not_identifiable
from identification.geometry import GeometryError, airframe_from_log
from identification.outputs import airframe_toml, derived_constants, markdown_table
from logtool.airframe import Airframe, dump_airframe, load_airframe
from logtool.cli import app
from tests.conftest import REPO, fixture_log

FX450_TOML = REPO / 'fixtures' / 'airframes' / 'fx450.toml'


def test_derived_constants_match_the_digest_for_fx450() -> None:
    frame = load_airframe(FX450_TOML)
    d = derived_constants({}, frame)  # every value from the airframe file
    assert d['th2s'] == pytest.approx(0.040359, rel=1e-3)       # digest 1.16, c_T = 1.105e-5
    assert d['tz2s'] == pytest.approx(2.50683, rel=1e-3)
    assert d['tx2s'] == pytest.approx(0.25367, rel=2e-3)        # l_r = 0.225 m
    assert d['hover_throttle'] == pytest.approx(0.681, abs=0.005)
    assert d['b']['roll'] == pytest.approx(1 / 0.0211) and d['b']['z'] == pytest.approx(-1 / 2.125)
    assert d['sources']['c_T'] == 'airframe file'
    # at the flight's local gravity (from its logged position): hover speed ~ sqrt(g)
    polar = derived_constants({}, frame, gravity=9.8322)
    assert polar['gravity'] == 9.8322 and d['gravity'] == pytest.approx(9.80665)
    assert polar['hover_rotor_speed'] / d['hover_rotor_speed'] == \
        pytest.approx((9.8322 / 9.80665) ** 0.5)


def test_identified_values_override_file_and_toml_round_trips(tmp_path: Path) -> None:
    frame = load_airframe(FX450_TOML)
    params = {'c_T': estimated('c_T', 1.2e-5, 1e-7),
              'J_xx': not_identifiable('J_xx', 'roll axis not excited')}
    d = derived_constants(params, frame)
    assert d['th2s'] == pytest.approx(1 / (4 * 748.72**2 * 1.2e-5))
    text = airframe_toml(frame, params, d)
    path = tmp_path / 'out.toml'
    path.write_text(text)
    back = load_airframe(path)
    assert back.c_T == pytest.approx(1.2e-5)
    assert back.J_xx == pytest.approx(0.0211)  # kept from the file, not identified
    prov = back.extra['identification']
    assert prov['c_T_stderr'] == pytest.approx(1e-7)
    assert prov['J_xx_identifiable'] is False and 'not excited' in prov['J_xx_reason']
    md = markdown_table(frame, params, d)
    assert '| Thrust coefficient $c_T$ | 1.2e-05 ± 1e-07 |' in md
    assert 'not identifiable — roll axis not excited' in md


def test_cli_both_methods_on_a_simulated_ulog(tmp_path: Path) -> None:
    runner = CliRunner()
    flight = tmp_path / 'flight.ulg'
    res = runner.invoke(app, ['simulate', '--airframe', str(FX450_TOML), '--manoeuvre',
                              'identification', '--duration', '60', '--seed', '3',
                              '-o', str(flight)])
    assert res.exit_code == 0, res.output
    owner = tmp_path / 'owner.toml'
    frame = load_airframe(FX450_TOML)
    owner.write_text(dump_airframe(Airframe(frame.name, frame.mass, frame.rotors)))
    out = tmp_path / 'identified.toml'
    res = runner.invoke(app, ['identify', str(flight), '--airframe', str(owner), '--method', 'both',
                              '--json', '-o', str(out)])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    c_T = doc['parameters']['c_T']
    assert c_T['method'] == 'ls' and c_T['ekf']['method'] == 'ekf'
    assert c_T['value'] == pytest.approx(1.105e-5, rel=0.03)
    assert c_T['ekf']['value'] == pytest.approx(1.105e-5, rel=0.06)
    assert doc['derived']['th2s'] == pytest.approx(0.040359, rel=0.05)
    back = load_airframe(out)
    assert back.C_r == pytest.approx(748.72, rel=0.02)
    assert back.J_xx == pytest.approx(0.0211, rel=0.1)
    assert back.c_M is None  # J_zz not given: only c_M/J_zz
    assert back.extra['identification']['c_M_over_J_zz_identifiable'] is True
    res = runner.invoke(app, ['identify', str(flight), '--airframe', str(owner)])
    assert res.exit_code == 0 and '| Thrust coefficient $c_T$ |' in res.stdout


def test_cli_json_is_stable(tmp_path: Path) -> None:
    log = fixture_log('pyulog_sample_px4_events.ulg')
    runner = CliRunner()
    res = runner.invoke(app, ['identify', str(log), '--mass', '0.8', '--json',
                              '-o', str(tmp_path / 'id.toml')])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert set(doc) >= {'parameters', 'derived', 'segments'}
    assert set(doc['parameters']) == set(PARAMETERS)
    for entry in doc['parameters'].values():
        assert set(entry) >= {'value', 'stderr', 'unit', 'method', 'identifiable', 'reason'}
        assert entry['method'] == 'ls'
        assert entry['identifiable'] is (entry['value'] is not None)
        if not entry['identifiable']:
            assert entry['reason']
    assert not doc['parameters']['C_r']['identifiable']
    assert 'echoes the command' in doc['parameters']['C_r']['reason']
    assert load_airframe(tmp_path / 'id.toml').mass == pytest.approx(0.8)


def test_cli_names_what_is_missing() -> None:
    log = fixture_log('pyulog_sample_px4_events.ulg')
    res = CliRunner().invoke(app, ['identify', str(log)])
    assert res.exit_code == 1
    assert '--mass' in res.output and 'Traceback' not in res.output
    res = CliRunner().invoke(app, ['identify', str(log), '--mass', '1', '--method', 'magic'])
    assert res.exit_code == 2


def test_geometry_errors_name_the_gap() -> None:
    with pytest.raises(GeometryError, match='arm length'):
        airframe_from_log({'FRAME_CLASS': 1, 'FRAME_TYPE': 1}, mass=1.0)
    frame = airframe_from_log({'FRAME_CLASS': 1, 'FRAME_TYPE': 1}, mass=1.0, arm_length=0.2)
    assert frame.rotors[0].x == pytest.approx(0.2 * np.cos(np.pi / 4))
    assert [r.direction for r in frame.rotors] == ['ccw', 'ccw', 'cw', 'cw']
    with pytest.raises(GeometryError, match='rotor geometry'):
        airframe_from_log({}, mass=1.0)


def test_px4_before_v1_13_takes_the_airframe_groups_layout() -> None:
    """No CA_ROTOR*: SYS_AUTOSTART 4xxx is PX4's quad_x (1 front right CCW, 2 rear left CCW,
    3 front left CW, 4 rear right CW), 5xxx quad_plus, 12xxx octa_cox; a group whose mixer is
    not known (8xxx octo x) says what is missing."""
    px4 = {'MC_ROLLRATE_P': 0.15}
    with pytest.raises(GeometryError, match='arm length'):
        airframe_from_log({**px4, 'SYS_AUTOSTART': 4050}, mass=1.0)
    x = airframe_from_log({**px4, 'SYS_AUTOSTART': 4050}, mass=1.0, arm_length=0.2).rotors
    assert [(np.sign(r.x), np.sign(r.y), r.direction) for r in x] == [
        (1, 1, 'ccw'), (-1, -1, 'ccw'), (1, -1, 'cw'), (-1, 1, 'cw')]
    plus = airframe_from_log({**px4, 'SYS_AUTOSTART': 5001}, mass=1.0, arm_length=0.2).rotors
    assert [round(r.y / 0.2) for r in plus] == [1, -1, 0, 0]
    assert [round(r.x / 0.2) for r in plus] == [0, 0, 1, -1]
    with pytest.raises(GeometryError, match='SYS_AUTOSTART 8001'):
        airframe_from_log({**px4, 'SYS_AUTOSTART': 8001}, mass=1.0, arm_length=0.2)
    # 12xxx octo coax (octa_cox.toml): 1 front right CCW, 2 front left CW, 3 rear left CCW ...
    octo = airframe_from_log({**px4, 'SYS_AUTOSTART': 12001}, mass=1.0, arm_length=0.2).rotors
    assert [(np.sign(r.x), np.sign(r.y), r.direction) for r in octo] == [
        (1, 1, 'ccw'), (1, -1, 'cw'), (-1, -1, 'ccw'), (-1, 1, 'cw'),
        (1, -1, 'ccw'), (1, 1, 'cw'), (-1, 1, 'ccw'), (-1, -1, 'cw')]


def test_cli_c_T_of_a_fault_flight_with_a_bad_fit_is_not_identifiable(tmp_path: Path) -> None:
    """Rotor m2 loses 30 % thrust at 10 s: sum w^2 no longer predicts the thrust (R^2 about -5.8,
    n_eff about 3 < FIT_N_EFF_MIN 20); c_T must be not identifiable with the fit's reason, while
    the same hover without the fault still gives c_T (n_eff about 430)."""
    runner = CliRunner()
    owner = REPO / 'fixtures' / 'airframes' / 'fx450_owner.toml'
    for fault, ok in (('rotor_loss:m2:30%@10', False), (None, True)):
        flight = tmp_path / f'{ok}.ulg'
        res = runner.invoke(app, ['simulate', '--airframe', str(FX450_TOML), '--manoeuvre',
                                  'hover', '--duration', '20', '--seed', '1', '-o', str(flight),
                                  *(['--fault', fault] if fault else [])])
        assert res.exit_code == 0, res.output
        res = runner.invoke(app, ['identify', str(flight), '--airframe', str(owner), '--json'])
        assert res.exit_code == 0, res.output
        c_T = json.loads(res.stdout)['parameters']['c_T']
        assert c_T['identifiable'] is ok, c_T
        if not ok:
            assert c_T['value'] is None and 'effective independent samples' in c_T['reason']
        else:
            assert c_T['value'] == pytest.approx(1.105e-5, rel=0.03)
