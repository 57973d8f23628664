"""Every shared real log with the finding codes it must get and the codes it must not get.

The labels come from what each log's data shows (attitude, commands, the autopilot's own
messages and land detector), checked by hand; notes say why where it matters. A new shared log
without a row here fails `test_every_shared_log_has_a_row`.
"""

from __future__ import annotations

import warnings

import pytest

from logtool import LogImportWarning, open_log
from logtool.analysis import analyse
from tests.conftest import FIXTURE_LOGS, REPO, fixture_log

FAULTS = {'crash', 'loss_of_control', 'motor_failure', 'thrust_loss'}
TUNING = {'tracking_overshoot', 'tracking_slow', 'saturation', 'weak_rotor', 'cg_offset',
          'yaw_trim', 'gyro_filter'}
NEVER_FLEW = 'never_flew'   # no_flight, and nothing else above info

# name -> (codes that must appear, codes that must not appear); NEVER_FLEW as the first item
LABELS: dict[str, tuple[set[str] | str, set[str]]] = {
    # deliberately corrupt, on the ground: the corruption is noted, nothing else matters
    'auterion_corrupt_actuator_armed_wrong_size.ulg': (NEVER_FLEW, set()),
    'auterion_esc_status_log.ulg': (set(), FAULTS),
    'auterion_quadrotor_local.ulg': (set(), FAULTS),
    # front motors 1, 3 at ArduPilot's ceiling while the nose falls; then it rolls past 99 deg
    'beastayyg_ap344_pixhawk_log_0036_mechanical_failure.bin': ({'thrust_loss', 'crash'},
                                                               {'motor_failure'}),
    'crazypad_E9_cutM3_3mm_log00.csv': (set(), FAULTS | TUNING),   # no mapping: no channels
    'crazypad_E9_normal_log00.csv': (set(), FAULTS | TUNING),
    'danigitman_uavsysid_00000001.BIN': (NEVER_FLEW, set()),   # armed, ArduCopter saw no take-off
    'danigitman_uavsysid_mav.tlog': (NEVER_FLEW, set()),
    'ddd_quadrotor_model_sitl_iris.csv': (set(), FAULTS | TUNING),
    'ethz_mavsysid_jay_2017-04-10-10-09-32.bag': (set(), FAULTS),
    # an unused all-zero actuator_outputs instance; the live one flies a normal landing
    'frrs_motor_failure_label_trap.ulg': (set(), FAULTS),
    'fsyrh_log_61_2024-2-6.ulg': (set(), FAULTS),
    'imrclab_cf21_thrust_stand_stock_prop.csv': (set(), FAULTS | TUNING),
    # pitches to 80 deg, 5.6 g impact, then lies still at 52 deg tilt to the end; before it the
    # rear motors 2, 4 fly at 0.76 of their range, the front 1, 3 at 0.16-0.24
    'px4plot_sample.px4log': ({'crash', 'cg_offset'}, {'motor_failure'}),
    'px4tools_19_56_46.ulg': (NEVER_FLEW, set()),
    'pyulog_sample.ulg': (NEVER_FLEW, set()),          # arming_state never leaves INIT
    'pyulog_sample_appended_multiple.ulg': (NEVER_FLEW, set()),
    'pyulog_sample_log_small.ulg': (set(), FAULTS),
    'pyulog_sample_logging_tagged_and_default_params.ulg': (NEVER_FLEW, set()),
    'pyulog_sample_px4_events.ulg': (set(), FAULTS),
    'roboto_test.ulg': (NEVER_FLEW, set()),            # "take-off" detected, climbed 0.15 m
    'rotors_waypoint_example.bag': (set(), FAULTS),
    'rotors_waypoint_example_ros2_mcap': (set(), FAULTS),
    'rotors_waypoint_example_ros2_sqlite3': (set(), FAULTS),
    # a hover with no fault; the file ends inside its last record (power-off): no damage
    'rrc_hw_quad_goodprop_hover1.BIN': (set(), FAULTS | {'log_damaged'}),
    # motor 1's output frozen at SERVO1_TRIM (function removed), "Potential Thrust Loss (1)"
    'rrc_sitl_quadx_motorfail_m1.bin': ({'motor_failure', 'crash'}, {'log_damaged'}),
    # Its upstream README calls this the flip log, but vehicle_attitude and
    # vehicle_attitude_groundtruth both stay below 2 deg of tilt through a normal take-off, RTL
    # and landing: the data shows no flip, so no crash is claimed. What must hold either way:
    # no tuning finding from a deconvolution whose spread exceeds its value.
    'stifael_14_19_29.ulg': (set(), FAULTS | TUNING),
    'toopazo_firefly_octocoax_log_78_2019-5-30.ulg': (set(), FAULTS),
    'uavlogviewer_vtol.tlog': (set(), FAULTS),         # quadplane: lift motors stop in cruise
}


def _names() -> list[str]:
    if not FIXTURE_LOGS.is_dir():
        return sorted(LABELS)
    return sorted(p.name for p in FIXTURE_LOGS.iterdir()
                  if not p.name.endswith(('.md', '.json')))


def test_every_shared_log_has_a_row() -> None:
    if not FIXTURE_LOGS.is_dir():
        pytest.skip('shared fixture logs absent')
    assert sorted(set(_names()) - set(LABELS)) == []


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', sorted(LABELS))
def test_labelled_log(name: str) -> None:
    path = fixture_log(name)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path)
    a = analyse(log, identify=False, replay=False)
    got = a.codes()
    expected, forbidden = LABELS[name]
    if expected == NEVER_FLEW:
        assert 'no_flight' in got
        assert {f.code for f in a.findings if f.severity != 'info'} == set()
    else:
        assert expected <= got, a.findings
    assert not (forbidden & got), [f for f in a.findings if f.code in forbidden]


@pytest.mark.fixture_logs
def test_sitl_motor_failure_names_motor_1_and_what_came_first() -> None:
    log = open_log(fixture_log('rrc_sitl_quadx_motorfail_m1.bin'))
    a = analyse(log, identify=False, replay=False)
    failure = [f for f in a.findings if f.code == 'motor_failure']
    assert [f.motor for f in failure] == [1]
    assert failure[0].t[0] == pytest.approx(17.1, abs=0.2)    # TimeUS 70.87 s
    crash = next(f for f in a.findings if f.code == 'crash')
    assert crash.evidence.startswith('first motor failure') and crash.severity == 'critical'


@pytest.mark.fixture_logs
def test_mechanical_failure_names_the_front_motors() -> None:
    log = open_log(fixture_log('beastayyg_ap344_pixhawk_log_0036_mechanical_failure.bin'))
    a = analyse(log, identify=False, replay=False)
    loss = next(f for f in a.findings if f.code == 'thrust_loss')
    assert 'motors 1, 3' in loss.evidence and loss.axis == 'pitch'
    assert loss.t[0] == pytest.approx(144.7, abs=0.5)


@pytest.mark.fixture_logs
def test_label_trap_reads_the_live_output_instance() -> None:
    log = open_log(fixture_log('frrs_motor_failure_label_trap.ulg'))
    a = analyse(log, identify=False, replay=False)
    live = a.actuators['live']
    assert len(live) >= 4 and all(live)   # not the all-zero instance
    assert a.phases.landings, 'a normal landing'


@pytest.mark.fixture_logs
@pytest.mark.parametrize(('name', 'title'), [
    ('uavlogviewer_vtol.tlog', 'telemetry link'),           # radio gaps, not SD-card damage
    ('pyulog_sample_px4_events.ulg', 'bad time stamps'),    # a few stray stamps left out
    ('pyulog_sample_log_small.ulg', 'bad time stamps'),
])
def test_log_damaged_is_info_for_radio_gaps_and_stray_time_stamps(name: str, title: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log(name))
    damaged = [f for f in analyse(log, identify=False, replay=False).findings
               if f.code == 'log_damaged']
    assert any(title in f.title for f in damaged), damaged
    assert all(f.severity == 'info' and 'SD card' not in f.title for f in damaged), damaged


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', ['ddd_quadrotor_model_sitl_iris.csv',
                                  'crazypad_E9_normal_log00.csv'])
def test_unmapped_table_points_to_mapping_not_missing_sensors(name: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log(name))              # no mapping file: no channels
    found = analyse(log, identify=False, replay=False).findings
    text = ' '.join(f'{f.title} {f.evidence}' for f in found)
    assert '--mapping' in text and 'not mapped' in text, found
    assert 'no accelerometer' not in text, found


CRAZY = {'mapping': REPO / 'fixtures' / 'mappings' / 'crazyflie_usd.toml',
         'airframe': REPO / 'fixtures' / 'airframes' / 'crazyflie21_owner.toml'}


@pytest.mark.fixture_logs
def test_crazypad_single_flights_say_what_one_flight_can_tell() -> None:
    """CrazyPAD E9 with its mapping and the owner's layout. The intact flight already carries
    motor 3 at +12 % of the mean command (its trim: pitch -4.8 %, yaw -6.3 % of the collective,
    roll/pitch cosine 0.76 with rotor 3): no weak_rotor. The cut-M3 flight has under 5 s of
    steady hover, so its trim comes from the steady level flight; it points at rotor 3 with a
    roll/pitch cosine of 0.83 (the fault adds about +1 % roll, -3 % pitch, -4 % yaw to the
    vehicle's own trim). One flight cannot separate that from a CG offset plus a yaw trim, so
    it is reported as cg_offset/yaw_trim naming rotor 3 and pointing to `logtool compare`, which
    finds it against the intact flight (tests/compare)."""
    got = {}
    for name in ('crazypad_E9_normal_log00.csv', 'crazypad_E9_cutM3_3mm_log00.csv'):
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', LogImportWarning)
            log = open_log(fixture_log(name), mapping=CRAZY['mapping'])
        got[name] = analyse(log, airframe=CRAZY['airframe'], identify=False, replay=False)
    normal, cut = got.values()
    for a in (normal, cut):
        assert not {'weak_rotor', *FAULTS} & a.codes(), a.findings
    cg = next(f for f in cut.findings if f.code == 'cg_offset')
    assert 'steady level flight' in cg.evidence and 'best single rotor, 3' in cg.evidence
    assert 'logtool compare' in cg.evidence


@pytest.mark.fixture_logs
def test_a_crash_after_flying_on_a_large_pitch_trim_says_so() -> None:
    """px4plot (PX4 sdlog2, SYS_AUTOSTART 4050: quad_x): for 50 s before it pitches over, the
    rear motors fly at 0.76 of their range and the front ones at 0.16-0.24, a pitch trim of 58 %
    of the collective (the rate integrator at its limit, the attitude 6 deg short of its
    setpoint). The trim is measured on the flight before the loss of control and said as a
    change to make."""
    log = open_log(fixture_log('px4plot_sample.px4log'))
    a = analyse(log, identify=False, replay=False)
    crash = next(f for f in a.findings if f.code == 'crash')
    cg = next(f for f in a.findings if f.code == 'cg_offset')
    assert cg.severity == 'should_change' and cg.axis == 'pitch' and 'aft' in cg.title
    assert cg.t is not None and crash.t is not None and cg.t[1] < crash.t[0]
    assert 'pitch -58' in cg.evidence
