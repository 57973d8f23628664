"""The report on flights with known parameters: identified values and recommendations match
the truth within the identification issue's tolerances; without RPM it says what is missing."""

from __future__ import annotations

import warnings

import pytest

from logtool import LogImportWarning, open_log
from logtool.airframe import load_airframe
from logtool.control.mixer import tau_sigma_gains
from logtool.sim import SimConfig, save_flight, simulate
from reports import build_report
from tests.conftest import REPO, fixture_log
from tests.identification.test_synthetic_flights import TOL

FX450 = REPO / 'fixtures' / 'airframes' / 'fx450.toml'
OWNER = REPO / 'fixtures' / 'airframes' / 'fx450_owner.toml'


@pytest.fixture(scope='module')
def report_of_simulated_flight(tmp_path_factory):
    truth = load_airframe(FX450)
    flight = simulate(truth, SimConfig(manoeuvre='identification', duration=90.0, seed=7))
    path, _ = save_flight(flight, tmp_path_factory.mktemp('sim') / 'flight.ulg',
                          groundtruth=False)
    return truth, build_report(open_log(path), airframe=OWNER).to_dict()['sections']


def test_identified_values_match_the_truth(report_of_simulated_flight) -> None:
    truth, sections = report_of_simulated_flight
    params = sections['identification']['data']['parameters']
    expected = {k: getattr(truth, k) for k in TOL if k != 'c_M_over_J_zz'}
    expected['c_M_over_J_zz'] = truth.c_M / truth.J_zz
    for name, tol in TOL.items():
        est = params[name]
        if name.startswith('C_d_') and not est['identifiable']:
            # drag is claimed only where its 95 % interval fits the drag tolerance
            # (identification.drag); otherwise the report must say why
            assert est['value'] is None and est['reason'], name
            continue
        assert est['identifiable'], f'{name}: {est["reason"]}'
        assert est['value'] == pytest.approx(expected[name], rel=tol), name
        assert abs(est['value'] - expected[name]) <= 3 * est['stderr'], name
    assert not params['J_zz']['identifiable']  # the owner's file gives J_zz, not c_M


def test_recommendations_match_those_of_the_true_airframe(report_of_simulated_flight) -> None:
    truth, sections = report_of_simulated_flight
    data = sections['controller']['data']
    true_ts = tau_sigma_gains(truth.c_T, truth.c_M, truth.C_r, truth.arm_length)
    # th2s ~ 1/(C_r^2 c_T): the tolerances of C_r (2 %, twice) and c_T (3 %) add up
    assert data['tau_sigma']['th2s'] == pytest.approx(true_ts.th2s, rel=0.07)
    assert data['tau_sigma']['tz2s'] == pytest.approx(true_ts.tz2s, rel=0.09)
    assert data['b']['roll'] == pytest.approx(1 / truth.J_xx, rel=0.10)
    assert data['bandwidth_rad_s'] == pytest.approx(min(15.0, 0.6 / truth.T_m), rel=0.10)
    assert sections['replay']['data']['closed_loop'], 'closed loop runs on the identified plant'


@pytest.mark.fixture_logs
def test_log_without_rpm_says_what_is_missing(tmp_path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log('pyulog_sample.ulg'))   # 2016 PX4 quad: no ESC telemetry
    no_frame = build_report(log).to_dict()['sections']['identification']
    # SYS_AUTOSTART 10020: the quadrotor-wide group's layout, at an arm length the log lacks
    assert 'mass' in no_frame['missing'] and 'arm length' in no_frame['missing']
    owner = tmp_path / 'quad.toml'
    owner.write_text(OWNER.read_text().replace('mass = 2.125', 'mass = 1.5'))
    ident = build_report(log, airframe=owner).to_dict()['sections']['identification']
    params = ident['data']['parameters']
    for name in ('C_r', 'w_b', 'T_m'):
        assert not params[name]['identifiable']
        assert 'RPM' in params[name]['reason'], params[name]['reason']
    assert any(name in p for p in ident['paragraphs'] for name in ('C_r', 'w_b', 'T_m'))
