"""Each detector on hand-made flights: it fires on the pattern its rule describes (so the test
fails when the rule is removed) and stays quiet on the same flight without the pattern."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from logtool.analysis import damage, flight, motors, power, tuning, vibration
from logtool.analysis.analysis import detect, gate
from logtool.analysis.context import Flight
from logtool.analysis.findings import Finding
from logtool.errors import ImportIssue
from tests.logtool.analysis.synthetic import Synthetic


def codes(findings: list[Finding]) -> set[str]:
    return {f.code for f in findings}


# --- no_flight -------------------------------------------------------------------------------

def test_never_armed_is_no_flight() -> None:
    s = Synthetic()
    fl = s.flight()
    fl.phases = type(fl.phases)(source='test')
    found = flight.no_flight(fl)
    assert codes(found) == {'no_flight'} and 'never armed' in found[0].title


def test_armed_on_the_ground_is_no_flight() -> None:
    s = Synthetic()
    fl = s.flight()
    fl.phases = type(fl.phases)(armed=((0.0, 30.0),), source='test')
    assert 'never left the ground' in flight.no_flight(fl)[0].title


def test_bench_run_rates_commanded_no_motion() -> None:
    s = Synthetic()
    s.z[:] = 0.0
    s.rate_sp[:, 0] = np.radians(40.0) * np.sin(2 * np.pi * 0.5 * s.t)
    s.gyro[:] = 0.0
    assert codes(flight.no_flight(s.flight())) == {'no_flight'}


def test_a_hover_is_not_a_bench_run() -> None:
    s = Synthetic()
    s.z[:] = -5.0                      # starts and stays in the air: no climb either
    s.rate_sp[:, 0] = np.radians(40.0) * np.sin(2 * np.pi * 0.5 * s.t)
    s.gyro[:, 0] = s.rate_sp[:, 0]     # ... but the body follows the rates
    fl = s.flight()
    fl.phases = type(fl.phases)(armed=((0.0, 40.0),), in_air=((0.0, 40.0),), source='test')
    assert flight.no_flight(fl) == []


def test_no_flight_leaves_nothing_above_info() -> None:
    found = gate([Finding('no_flight', 'info', 'x', 'y'),
                  Finding('vibration', 'should_change', 'x', 'y')])
    assert {f.severity for f in found} == {'info'}


def test_tuning_advice_withheld_after_a_crash_and_dropped_without_a_flight() -> None:
    import pandas as pd

    from logtool.analysis.analysis import FlightAnalysis

    base = FlightAnalysis({}, None, pd.DataFrame(columns=['severity', 'source', 'text']))
    notch = Finding('gyro_filter', 'worth_a_look', 'Set a notch', 'peak')
    crashed = base.with_findings([Finding('crash', 'critical', 'x', 'y')])
    assert crashed.with_findings([notch]).codes() == {'crash', 'tuning_withheld'}
    grounded = base.with_findings([Finding('no_flight', 'info', 'x', 'y')])
    assert grounded.with_findings([notch]).codes() == {'no_flight'}
    assert base.with_findings([notch]).codes() == {'gyro_filter'}


# --- crash / loss_of_control -----------------------------------------------------------------

def test_tilt_past_60_deg_then_impact_is_a_crash() -> None:
    s = Synthetic()
    k = s.at(20.0, 20.8)
    s.euler[k, 0] = np.linspace(0, np.radians(120), k.sum())
    s.accel[s.at(21.0, 21.02)] = [0.0, 0.0, -60.0]     # 6 g
    s.landing = 21.0
    found = flight.crash(s.flight())
    assert codes(found) == {'crash'}
    assert found[0].t[0] == pytest.approx(20.0 + 0.8 * 60 / 120, abs=0.05)   # tilt passes 60
    assert found[0].evidence.startswith('first tilt past 60 deg')


def test_recovered_attitude_error_is_loss_of_control() -> None:
    s = Synthetic()
    s.euler[s.at(20.0, 22.0), 1] = np.radians(40.0)     # 40 deg pitch error for 2 s
    found = flight.crash(s.flight())
    assert codes(found) == {'loss_of_control'} and found[0].axis == 'pitch'


def test_commanded_tilt_is_no_loss_of_control() -> None:
    s = Synthetic()
    k = s.at(20.0, 21.0)
    s.euler[k, 0] = s.euler_sp[k, 0] = np.radians(70.0)  # a commanded flip-like lean
    assert flight.crash(s.flight()) == []


def test_autopilot_crash_message_is_a_crash() -> None:
    s = Synthetic(messages=[(30.0, 'critical', 'Crash: Disarming')])
    assert codes(flight.crash(s.flight())) == {'crash'}


# --- motor_failure ---------------------------------------------------------------------------

def _cut_motor(s: Synthetic, motor: int, t0: float) -> None:
    k = s.at(t0)
    s.motor[k, motor - 1] = 0.0
    others = [j for j in range(4) if j != motor - 1]
    s.motor[np.ix_(k, others)] = 0.85
    # motor 2 is rear-left: its corner drops (pitch up, roll left) below the level setpoint
    s.euler[k, 0] = -np.radians(20.0) * np.clip((s.t[k] - t0) / 0.5, 0, 1)
    s.euler[k, 1] = np.radians(20.0) * np.clip((s.t[k] - t0) / 0.5, 0, 1)


def test_cut_motor_is_a_motor_failure_with_its_number() -> None:
    s = Synthetic()
    _cut_motor(s, 2, 20.0)
    found = motors.motor_failure(s.flight())
    assert [(f.code, f.motor) for f in found] == [('motor_failure', 2)]
    assert found[0].t[0] == pytest.approx(20.0, abs=0.05)


def test_all_motors_down_at_landing_is_no_motor_failure() -> None:
    s = Synthetic()
    s.motor[s.at(30.0)] = 0.0
    assert motors.motor_failure(s.flight()) == []


def test_unused_all_zero_output_is_not_live() -> None:
    s = Synthetic()
    s.motor[:, 3] = 0.0                 # an unused output instance: never moved
    fl = s.flight()
    assert fl.live.tolist() == [True, True, True, False]
    assert motors.motor_failure(fl) == []


def test_frozen_output_is_a_motor_failure() -> None:
    s = Synthetic()
    k = s.at(20.0)
    s.motor[k, 0] = 0.5                 # exactly constant: no longer driven
    s.motor[k, 1:] += 0.1 * np.sin(2 * np.pi * s.t[k])[:, None]
    assert [(f.motor, 'frozen' in f.evidence) for f in motors.motor_failure(s.flight())] == \
        [(1, True)]


def test_dead_motor_pinned_at_ceiling_with_rotor_stopped() -> None:
    s = Synthetic()
    s.rpm = np.full((len(s.t), 4), 600.0)
    k = s.at(20.0)
    s.motor[k, 2] = 1.0                 # motor 3 (front-left) commanded to full
    s.rpm[k, 2] = 0.0
    s.euler[k, 0] = -np.radians(25.0)   # left side down
    s.euler[k, 1] = -np.radians(25.0)   # nose down
    found = motors.motor_failure(s.flight())
    assert [(f.motor, 'rotor stopped' in f.title) for f in found] == [(3, True)]


def test_rotor_at_ceiling_still_spinning_is_a_thrust_loss_not_a_dead_motor() -> None:
    """Motor 3 pinned alone at full while its corner sags and control is lost, but its ESC says
    the rotor spins as fast as the others: the propeller lost its thrust, the motor runs."""
    s = Synthetic()
    s.rpm = np.full((len(s.t), 4), 600.0)
    k = s.at(20.0)
    s.motor[k, 2] = 1.0
    s.rpm[k, 2] = 700.0                 # unloaded propeller: faster, not stopped
    ramp = np.clip((s.t[k] - 20.0) / 0.5, 0, 1)
    s.euler[k, 0] = -np.radians(70.0) * ramp
    s.euler[k, 1] = -np.radians(40.0) * ramp
    assert motors.motor_failure(s.flight()) == []
    lost = motors.thrust_loss(s.flight())
    assert [f.motor for f in lost] == [3] and 'its propeller, not its motor' in lost[0].evidence


def test_dead_motor_without_telemetry_pinned_alone_then_out_of_control() -> None:
    s = Synthetic()
    k = s.at(20.0)
    s.motor[k, 2] = 1.0                 # motor 3 (front-left) pinned at full, alone
    ramp = np.clip((s.t[k] - 20.0) / 0.5, 0, 1)
    s.euler[k, 0] = -np.radians(70.0) * ramp   # rolls left and noses down past 60 deg tilt
    s.euler[k, 1] = -np.radians(40.0) * ramp
    found = motors.motor_failure(s.flight())
    assert [(f.motor, 'ceiling' in f.title) for f in found] == [(3, True)]


# --- thrust_loss -----------------------------------------------------------------------------

def test_front_motors_at_ceiling_while_pitch_falls_is_thrust_loss() -> None:
    s = Synthetic()
    k = s.at(20.0, 22.0)
    s.motor[k, 0] = s.motor[k, 2] = 1.0                 # motors 1 and 3: the front pair
    s.euler[k, 1] = -np.radians(np.linspace(15, 45, k.sum()))   # nose falls
    found = motors.thrust_loss(s.flight())
    assert len(found) == 1 and 'motors 1, 3' in found[0].evidence and found[0].axis == 'pitch'


def test_side_at_ceiling_flipping_within_half_a_second_is_thrust_loss_not_a_dead_motor() -> None:
    """Both front motors reach the ceiling together and the nose falls past 60 deg within 0.2 s
    (a loss far beyond the headroom); then the vehicle tumbles and motor 1 stays pinned alone:
    the side lost thrust (thrust_loss), no single motor failed."""
    s = Synthetic()
    k = s.at(20.0, 20.2)
    s.motor[k, 0] = s.motor[k, 2] = 1.0
    s.euler[k, 1] = -np.radians(np.linspace(15, 80, k.sum()))
    after = s.at(20.2, 21.5)
    s.motor[after, 0] = 1.0                          # tumbling: motor 1 alone at full
    s.euler[after, 0] = np.radians(170.0)
    s.euler[after, 1] = -np.radians(60.0)
    lost = motors.thrust_loss(s.flight())
    assert len(lost) == 1 and 'motors 1, 3' in lost[0].evidence and lost[0].axis == 'pitch'
    assert lost[0].t[0] == pytest.approx(20.0, abs=0.05)
    assert motors.motor_failure(s.flight()) == []


def test_side_at_ceiling_briefly_without_losing_control_is_no_thrust_loss() -> None:
    s = Synthetic()
    k = s.at(20.0, 20.3)
    s.motor[k, 0] = s.motor[k, 2] = 1.0
    s.euler[k, 1] = -np.radians(np.linspace(12, 35, k.sum()))   # recovers: under 60 deg
    assert motors.thrust_loss(s.flight()) == []


def test_acro_flip_against_a_stale_attitude_setpoint_is_no_failure() -> None:
    """Attitude setpoints stop at 10 s (PX4 Acro publishes none); a deliberate flip at 20 s
    with the front motors at the ceiling is read against no setpoint, not the last one."""
    s = Synthetic(setpoint_until=10.0)
    k = s.at(20.0, 20.6)
    s.motor[k, 0] = s.motor[k, 2] = 1.0
    s.euler[k, 1] = -np.radians(np.linspace(15, 170, k.sum()))
    fl = s.flight()
    assert np.isnan(fl.euler_sp[fl.attitude_t > 11.0]).all()
    assert motors.thrust_loss(fl) == [] and flight.first_loss(fl) is None
    s.setpoint_until = None                 # the same flip against a live level setpoint
    assert motors.thrust_loss(s.flight()) != []


def test_front_motors_at_ceiling_nose_up_is_no_thrust_loss() -> None:
    s = Synthetic()
    k = s.at(20.0, 22.0)
    s.motor[k, 0] = s.motor[k, 2] = 1.0
    s.euler[k, 1] = np.radians(np.linspace(15, 45, k.sum()))    # the front rises instead
    assert motors.thrust_loss(s.flight()) == []


# --- saturation ------------------------------------------------------------------------------

def test_saturation_counts_only_in_the_air() -> None:
    s = Synthetic()
    s.motor[s.at(10.0, 15.0), 1] = 1.0           # 5 s of 36 s in the air at the ceiling
    found = motors.saturation(s.flight())
    assert [(f.code, f.motor, f.severity) for f in found] == [('saturation', 2, 'should_change')]
    s = Synthetic()
    s.motor[s.at(0.0, 1.5), 1] = 1.0             # on the ground only
    assert motors.saturation(s.flight()) == []


# --- vibration -------------------------------------------------------------------------------

def _vibe(s: Synthetic, level: float, clips: np.ndarray) -> None:
    t = s.t[::10]
    s.topics['VIBE'] = pd.DataFrame({'VibeX': level, 'VibeY': level, 'VibeZ': level,
                                     'Clip0': clips[::10]}, index=pd.Index(t, name='t'))


def test_vibe_level_and_clipping() -> None:
    s = Synthetic()
    _vibe(s, 45.0, np.zeros(len(s.t)))
    assert [f.severity for f in vibration.vibration(s.flight())] == ['worth_a_look']
    s = Synthetic()
    _vibe(s, 10.0, np.cumsum(s.air) // 20)      # clip counter grows in the air
    found = vibration.vibration(s.flight())
    assert codes(found) == {'vibration'} and 'clip' in found[0].title
    s = Synthetic()
    _vibe(s, 10.0, np.zeros(len(s.t)))
    assert vibration.vibration(s.flight()) == []


def test_slow_accelerometer_cannot_tell() -> None:
    s = Synthetic()                              # 100 Hz accel, no VIBE: not resolved
    assert codes(vibration.vibration(s.flight())) == {'vibration_unknown'}


# --- power -----------------------------------------------------------------------------------

def test_power_sag_low_landing_cell_and_brownout() -> None:
    s = Synthetic()
    s.current[s.air] = 20.0 + 20.0 * np.sin(2 * np.pi * 0.2 * s.t[s.air]) ** 2
    # discharge to 3.3 V/cell (4S) plus 60 mOhm of pack resistance: 2.4 V at 40 A
    s.voltage[s.air] = np.linspace(15.6, 14.4, s.air.sum()) - 0.06 * s.current[s.air]
    found = power.power(s.flight())
    titles = ' '.join(f.title for f in found)
    assert 'sags under load' in titles and 'Land earlier' in titles
    s = Synthetic()
    s.voltage[s.at(20.0, 21.0)] = 11.0                         # 2.75 V/cell in the air
    assert any('Brown-out' in f.title for f in power.power(s.flight()))
    assert power.power(Synthetic().flight()) == []


def test_uncompensated_voltage_drop_shows_in_the_hover_command() -> None:
    s = Synthetic()
    s.voltage[s.air] = np.linspace(16.0, 14.4, s.air.sum())
    s.motor[s.air] *= (16.0 / s.voltage[s.air])[:, None]       # command ~ 1 / V
    found = power.power(s.flight())
    assert any('voltage compensation' in f.title for f in found)


# --- log_damaged -----------------------------------------------------------------------------

def test_damage_inside_the_log_but_not_a_partial_last_record() -> None:
    s = Synthetic(issues=(ImportIssue('truncated', 'the log ends inside a message; 12 bytes'),))
    assert damage.log_damaged(s.flight()) == []
    s = Synthetic(issues=(ImportIssue('corrupt', 'lost sync at byte 1000', t=12.0),))
    assert codes(damage.log_damaged(s.flight())) == {'log_damaged'}


# --- tracking gates --------------------------------------------------------------------------

@pytest.mark.parametrize(('est', 'ok'), [
    ({'method': 'steps', 'count': 6, 'rise_time_s': 0.05, 'overshoot': 0.4, 'spread': 0.05}, True),
    ({'method': 'steps', 'count': 2, 'rise_time_s': 0.05, 'overshoot': 0.4, 'spread': 0.05}, False),
    ({'method': 'steps', 'count': 6, 'rise_time_s': 0.0, 'overshoot': 0.4, 'spread': 0.05}, False),
    ({'method': 'deconvolution', 'count': 9, 'rise_time_s': 0.05, 'overshoot': 3.78,
      'spread': 0.5}, False),
    ({'method': 'deconvolution', 'count': 9, 'rise_time_s': 0.05, 'overshoot': 0.4,
      'spread': 0.6}, False),
])
def test_plausibility_gates(est: dict, ok: bool) -> None:
    assert (tuning.plausible(est) is None) == ok


def test_overshooting_rate_loop_from_steps() -> None:
    s = Synthetic()
    step = np.radians(60.0) * np.sign(np.sin(2 * np.pi * 0.5 * s.t)) * s.air
    s.rate_sp[:, 0] = step
    # second-order response, 35 % overshoot (zeta 0.32), wn 40 rad/s
    from scipy import signal

    sys = signal.lti([40.0**2], [1, 2 * 0.32 * 40.0, 40.0**2])
    _, y, _ = signal.lsim(sys, step, s.t)
    s.gyro[:, 0] = y
    found, est = tuning.tracking(s.flight())
    assert est['roll']['method'] == 'steps' and est['roll']['overshoot'] == pytest.approx(
        0.35, abs=0.05)
    assert [(f.code, f.axis) for f in found] == [('tracking_overshoot', 'roll')]


def test_detect_runs_every_detector_on_a_clean_flight() -> None:
    found, data = detect(Synthetic().flight())
    assert not [f for f in found if f.severity in {'critical', 'should_change'}]
    assert set(data) == {'tracking', 'noise', 'actuators'}


def test_no_land_earlier_when_the_log_ends_in_the_air() -> None:
    s = Synthetic(landing=39.9)                 # in the air until the log's end: no landing
    s.voltage[s.air] = np.linspace(15.6, 13.2, s.air.sum())  # 3.3 V/cell at the end
    fl = Flight(s.log(), replace(s.phases(), landings=()))
    assert not any('Land earlier' in f.title for f in power.power(fl))
    assert any('Land earlier' in f.title for f in power.power(s.flight()))


def test_spread_gate_wording() -> None:
    why = tuning.plausible({'method': 'deconvolution', 'count': 9, 'rise_time_s': 0.05,
                            'overshoot': 0.07, 'spread': 0.23})
    assert why == 'step-response estimate too uncertain: spread 0.23 exceeds the value 0.07'


def test_few_time_jumps_are_info_and_tlog_gaps_are_radio_dropouts() -> None:
    s = Synthetic(issues=(ImportIssue('time_jump', "1 samples with time stamps far outside the "
                                      "log's span were excluded", t=3.0),))
    found = damage.log_damaged(s.flight())
    assert [f.severity for f in found] == ['info'] and 'SD card' not in found[0].title
    s = Synthetic(issues=(ImportIssue('time_jump', '500 samples with time stamps far outside',
                                      t=3.0),))
    assert [f.severity for f in damage.log_damaged(s.flight())] == ['worth_a_look']
    s = Synthetic()
    log = s.log()
    keep = (log.channels['motor'].index < 10.0) | (log.channels['motor'].index > 14.0)
    channels = {k: v[keep] for k, v in log.channels.items()}
    src = replace(log.source, format='tlog')
    from logtool.model import FlightLog

    tlog = FlightLog(src, topics=log.topics, parameters=log.parameters, channels=channels,
                     messages=log.messages, issues=())
    phases = replace(s.phases(), gaps=((10.0, 14.0),))
    found = damage.log_damaged(Flight(tlog, phases))
    assert len(found) == 1 and found[0].severity == 'info'
    assert 'telemetry link' in found[0].title and 'SD card' not in found[0].title
    assert 'SD card' in damage.log_damaged(Flight(log, phases))[0].title


def test_unmapped_table_says_so_instead_of_missing_sensors() -> None:
    from logtool.model import FlightLog, SourceInfo

    s = Synthetic()
    log = FlightLog(SourceInfo('tabular', 'x.csv'), topics=s.log().topics, channels={},
                    issues=(ImportIssue('time_unit', "no mapping file: time from 't'"),))
    found = vibration.vibration(Flight(log, s.phases()))
    assert len(found) == 1 and '--mapping' in found[0].title
    assert 'time column was guessed' in found[0].evidence
    assert 'no accelerometer' not in found[0].evidence
