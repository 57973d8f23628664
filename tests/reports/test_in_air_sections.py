"""Report sections analyse in-air data only, say so, and saturate against the real range."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest

from logtool import LogImportWarning, open_log
from logtool.model import FlightLog, SourceInfo, make_channel
from reports.sections import actuators, noise, summary, tracking
from tests.conftest import fixture_log

HOVER_LOG = 'rrc_hw_quad_goodprop_hover1.BIN'


def _open(name: str) -> FlightLog:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        return open_log(fixture_log(name))


def test_sections_on_the_hover_log_use_in_air_data() -> None:
    log = _open(HOVER_LOG)
    for module in (tracking, noise, actuators):
        section, _ = module.build(log)
        assert section.paragraphs[0].startswith('In-air data only: 69.5 s in the air')
    act, _ = actuators.build(log)
    assert act.data['flying_s'] == pytest.approx(log.phases.in_air_s)
    assert act.data['limits']['ceiling'] == pytest.approx([0.95] * 4, abs=0.002)
    # yaw-rate error on the ground (stick input while landed) is gone: measured 26.9 deg/s over
    # the whole log before, 7.9 deg/s in the air
    rate = tracking.build(log)[0].data['rate']
    assert rate['yaw']['rms_error'] < 12.0
    assert rate['yaw']['max_error'] < 60.0


@pytest.mark.parametrize(('name', 'line'), [
    ('danigitman_uavsysid_00000001.BIN', 'never left the ground'),
    ('pyulog_sample.ulg', 'never armed'),
])
def test_a_log_that_did_not_fly_says_so_in_one_line(name: str, line: str) -> None:
    log = _open(name)
    top = summary.build(log)[0].paragraphs[0]
    assert line in top and top.endswith('.') and '\n' not in top
    for module in (tracking, noise, actuators):
        section, findings = module.build(log)
        assert findings == []
        assert section.missing is not None


def test_summary_messages_modes_and_flight() -> None:
    log = _open('rrc_sitl_quadx_motorfail_m1.bin')
    section = summary.build(log)[0]
    messages = next(t for t in section.tables if t.columns[1] == 'severity')
    ranks = ['warning' in r[1] or r[1] in {'error', 'critical', 'alert', 'emergency'}
             for r in messages.rows]
    assert ranks[0] and ranks == sorted(ranks, reverse=True)  # warnings and above first
    assert section.data['messages']['count'] == len(log.messages)
    assert section.data['flight']['in_air'] == [[2.505, 26.025]]
    assert section.data['modes'] == [{'mode': 'GUIDED', 't0': 0.0, 't1': pytest.approx(26.03,
                                                                                        abs=0.01)}]


def test_repeated_modes_collapse_into_spans() -> None:
    t = np.array([0.0, 5.0, 6.0, 10.0])
    mode = make_channel('mode', t, {'mode': np.array(['STAB', 'STAB', 'ALT', 'ALT'], object)})
    gyro = make_channel('gyro', np.arange(0.0, 20.0, 0.1), {c: np.zeros(200) for c in 'xyz'})
    topic = pd.DataFrame({'v': np.zeros(200)}, index=pd.Index(gyro.index.to_numpy(), name='t'))
    log = FlightLog(SourceInfo('ulog', 'x', 'px4'), topics={'x': topic},
                    channels={'mode': mode, 'gyro': gyro})
    assert summary.mode_spans(log) == [('STAB', 0.0, 6.0), ('ALT', 6.0, pytest.approx(19.9))]


def test_actuator_saturation_at_mot_spin_max() -> None:
    t = np.arange(0.0, 30.0, 0.1)
    n = len(t)
    pinned = np.where((t > 10) & (t < 20), 0.95, 0.6)  # front motors at MOT_SPIN_MAX
    motor = make_channel('motor', t, {'m1': pinned, 'm2': np.full(n, 0.5), 'm3': pinned,
                                      'm4': np.full(n, 0.5)})
    ev = pd.DataFrame({'Id': np.array([10, 28, 18, 11], np.uint8)},
                      index=pd.Index([0.5, 1.0, 29.0, 29.5], name='t'))
    log = FlightLog(SourceInfo('dataflash', 'x.bin', 'ardupilot', 'quadrotor'),
                    topics={'EV': ev}, channels={'motor': motor},
                    parameters={'MOT_SPIN_MAX': 0.95, 'MOT_PWM_MIN': 1000, 'MOT_PWM_MAX': 2000})
    section, findings = actuators.build(log)
    high = section.data['saturated_high']
    assert high[0] == pytest.approx(10.0 / 28.0, abs=0.02) and high[1] == 0.0
    assert any('saturate' in f.title for f in findings)


def test_no_flight_replay_and_actuators_say_so_not_ground_numbers() -> None:
    """pyulog_sample.ulg never armed (vehicle_status.arming_state 0 throughout, outputs at the
    900 us disarmed PWM): the replay section must not report ground-time tracking or what-if
    numbers, and the actuators section says the log holds no flight (not 'no motor commands':
    actuator_outputs is logged)."""
    from reports.sections import replay

    log = _open('pyulog_sample.ulg')
    section, findings = replay.build(log, None)
    assert findings == [] and section.data == {}
    assert section.missing is not None and 'never armed' in section.missing
    act, _ = actuators.build(log)
    assert act.missing is not None and 'never armed' in act.missing


def test_step_table_shows_a_dash_not_nan() -> None:
    """auterion_esc_status_log.ulg: yaw attitude steps are detected but their rise and settling
    times are not determinable (NaN medians); the step table printed 'nan' before."""
    log = _open('auterion_esc_status_log.ulg')
    section, _ = tracking.build(log)
    cells = [c for table in section.tables for row in table.rows for c in row]
    assert cells and not any('nan' in str(c).lower() for c in cells)
