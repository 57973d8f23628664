"""Motor trim decomposition on a layout with a known imbalance; the section states the
findings' trim."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from logtool import LogImportWarning, open_log
from logtool.analysis import analyse
from logtool.model import FlightLog, SourceInfo, make_channel
from reports.sections import actuators
from reports.sections.actuators import trim_components
from tests.conftest import fixture_log

# PX4 quad X: 1 front-right CCW, 2 rear-left CCW, 3 front-left CW, 4 rear-right CW
PX4_QUAD_X = {'CA_ROTOR_COUNT': 4,
              'CA_ROTOR0_PX': 0.15, 'CA_ROTOR0_PY': 0.15, 'CA_ROTOR0_KM': 0.05,
              'CA_ROTOR1_PX': -0.15, 'CA_ROTOR1_PY': -0.15, 'CA_ROTOR1_KM': 0.05,
              'CA_ROTOR2_PX': 0.15, 'CA_ROTOR2_PY': -0.15, 'CA_ROTOR2_KM': -0.05,
              'CA_ROTOR3_PX': -0.15, 'CA_ROTOR3_PY': 0.15, 'CA_ROTOR3_KM': -0.05}


def _log(parameters) -> FlightLog:
    t = np.arange(10.0)
    motor = make_channel('motor', t, {f'm{i}': np.full(10, 0.5) for i in range(1, 5)})
    return FlightLog(SourceInfo('ulog', 'x.ulg', 'px4'), topics={}, parameters=parameters,
                     channels={'motor': motor})


@pytest.mark.parametrize(('mean', 'axis', 'share'), [
    ([0.55, 0.55, 0.45, 0.45], 'yaw', 0.1),      # CCW pair harder
    ([0.55, 0.45, 0.55, 0.45], 'pitch', 0.1),    # front pair harder: CG forward
    ([0.45, 0.55, 0.55, 0.45], 'roll', 0.1),     # left pair harder: CG left
])
def test_trim_recovers_the_imbalance(mean, axis, share) -> None:
    trim = trim_components(_log(PX4_QUAD_X), np.array(mean))
    assert trim is not None
    assert trim['collective'] == pytest.approx(0.5)
    assert trim[axis] == pytest.approx(share)
    for other in {'roll', 'pitch', 'yaw'} - {axis}:
        assert trim[other] == pytest.approx(0.0, abs=1e-12)


def test_unknown_layout_gives_no_trim() -> None:
    assert trim_components(_log({}), np.array([0.5, 0.5, 0.5, 0.5])) is None


def test_section_states_the_trim_the_findings_state() -> None:
    """fsyrh octo (under 5 s of hover): the section's load split and trim are the steady
    level flight's the yaw_trim finding states (+4.2 % yaw), not the whole in-air mean's
    (+2.3 %, "well trimmed" before)."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log('fsyrh_log_61_2024-2-6.ulg'))
    got = analyse(log, identify=False, replay=False)
    yaw = [f for f in got.findings if f.code == 'yaw_trim']
    assert len(yaw) == 1
    section, _ = actuators.build(log, got.actuators)
    hover = got.actuators['hover']
    assert section.data['trim']['yaw'] == pytest.approx(hover['trim']['yaw'])
    share = f'{100 * hover["trim"]["yaw"]:+.1f} %'
    assert share in yaw[0].evidence
    text = ' '.join(section.paragraphs)
    assert f'yaw {share}' in text and 'steady level flight' in text
    assert 'well trimmed' not in text


def test_without_a_steady_window_the_trim_stops_at_a_failure() -> None:
    """rrc_sitl motor 1 failure (ArduPilot SITL, no steady hover): the load split, trim and
    hover throttle are those before the failure at 17.1 s (an ideal SITL frame: every trim
    within 0.5 %), not the whole in-air mean with the crash in it (yaw -14.6 % before)."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log('rrc_sitl_quadx_motorfail_m1.bin'))
    got = analyse(log, identify=False, replay=False)
    assert 'hover' not in got.actuators
    assert got.actuators['until_s'] == pytest.approx(17.12, abs=0.05)
    section, _ = actuators.build(log, got.actuators)
    assert max(abs(section.data['trim'][k]) for k in ('roll', 'pitch', 'yaw')) < 0.005
    text = ' '.join(section.paragraphs)
    assert 'before the critical event at 17.1 s' in text and 'before 17.1 s)' in text


def test_a_vtol_load_split_leaves_out_its_forward_flight() -> None:
    """uavlogviewer_vtol (ArduPlane tilt-tricopter QuadPlane, SITL): in CIRCLE and GUIDED the
    lift motors idle at their floor (m3 47 % of the in-air time), so the load split is taken
    where every rotor lifts (QLOITER and QLAND), not over the whole in-air mean."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log('uavlogviewer_vtol.tlog'))
    got = analyse(log, identify=False, replay=False)
    section, _ = actuators.build(log, got.actuators)
    assert 'every rotor above 5%' in section.data['trim_basis']
    assert section.data['saturated_low'][2] > 0.4   # the table keeps the whole in-air time
