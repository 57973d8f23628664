"""Flight phases: per shared log against the autopilot's own signals, and synthetic cases."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pandas as pd
import pytest

from logtool import LogImportWarning, open_log
from logtool.model import FlightLog, SourceInfo, make_channel
from logtool.model import intervals as iv
from logtool.model.phases import FlightPhases
from tests.conftest import fixture_log

EDGE_TOL_S = 2.0  # each in-air edge within 2 s of the autopilot's own signal

# In-air intervals [s] read from each log's own land detector / events (the raw topic, by hand):
# PX4 vehicle_land_detected.landed (sdlog2 LAND.Landed), ArduPilot EV 28 NOT_LANDED / 18
# LAND_COMPLETE, clipped to the armed time and to the first flight-data sample.
AUTOPILOT_IN_AIR = {
    'auterion_esc_status_log.ulg': [(4.4, 42.85)],          # logging starts in the air
    'auterion_quadrotor_local.ulg': [(5.2, 90.77)],
    'beastayyg_ap344_pixhawk_log_0036_mechanical_failure.bin': [(3.48, 150.67)],
    'frrs_motor_failure_label_trap.ulg': [(4.4, 42.85)],
    'fsyrh_log_61_2024-2-6.ulg': [(2.39, 76.89)],
    # LAND.Landed 0 in its only 2 records (t = 0, 65.9 s): cut by physics at motors off (~66 s)
    'px4plot_sample.px4log': [(0.0, 66.0)],
    'pyulog_sample_log_small.ulg': [(2.36, 3.51)],
    'pyulog_sample_px4_events.ulg': [(16.74, 28.13)],
    'roboto_test.ulg': [(1.83, 3.53), (5.08, 6.06)],
    'rrc_hw_quad_goodprop_hover1.BIN': [(12.10, 81.65)],     # EV 28 at 12.10, EV 18 at 81.65
    'rrc_sitl_quadx_motorfail_m1.bin': [(2.5, 26.03)],      # crashes; no LAND_COMPLETE logged
    'stifael_14_19_29.ulg': [(44.89, 53.57)],
    'toopazo_firefly_octocoax_log_78_2019-5-30.ulg': [(2.68, 93.59)],
}
# Land detector logged under SPARSE_LAND_SAMPLES times: its in-air time is cut by physics.
SPARSE_LAND = ('px4plot_sample.px4log',)
# Logs the autopilot says never armed (armed_s == 0) or armed but never took off.
NEVER_ARMED = ('auterion_corrupt_actuator_armed_wrong_size.ulg', 'danigitman_uavsysid_mav.tlog',
               'px4tools_19_56_46.ulg', 'pyulog_sample.ulg',
               'pyulog_sample_appended_multiple.ulg',
               'pyulog_sample_logging_tagged_and_default_params.ulg')
# armed on the ground, no EV 28; its arm event (MSG 'Arming motors' 17.02 s) fell into the
# logging gap 14.46-17.05 s: armed 17.05-24.08 s (to the disarm), not from the log start
NEVER_FLEW = ('danigitman_uavsysid_00000001.BIN',)
# Logs without a land detector: physics fallback; (min, max) in-air time [s].
PHYSICS_IN_AIR = {
    'ethz_mavsysid_jay_2017-04-10-10-09-32.bag': (40.0, 49.5),
    'rotors_waypoint_example.bag': (55.0, 65.8),
    'uavlogviewer_vtol.tlog': (150.0, 207.6),
}


def _open(name: str) -> FlightLog:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        return open_log(fixture_log(name))


@pytest.mark.parametrize('name', sorted(AUTOPILOT_IN_AIR))
def test_in_air_matches_the_autopilot(name: str) -> None:
    phases = _open(name).phases
    expected = AUTOPILOT_IN_AIR[name]
    assert len(phases.in_air) == len(expected), phases
    for (a, b), (ea, eb) in zip(phases.in_air, expected, strict=True):
        assert abs(a - ea) <= EDGE_TOL_S and abs(b - eb) <= EDGE_TOL_S, (phases.in_air, expected)
    assert ('physics' in phases.source) == (name in SPARSE_LAND)
    assert iv.total(iv.subtract(phases.in_air, phases.armed)) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize('name', NEVER_ARMED)
def test_never_armed_log_has_no_flight(name: str) -> None:
    phases = _open(name).phases
    assert phases.known
    assert phases.armed_s == 0.0
    assert phases.in_air_s == 0.0


def test_armed_on_the_ground_is_not_flight() -> None:
    phases = _open(NEVER_FLEW[0]).phases
    assert len(phases.armed) == 1 and phases.armed[0] == pytest.approx((17.05, 24.08), abs=0.01)
    assert phases.in_air_s == 0.0 and phases.takeoffs == ()


@pytest.mark.parametrize('name', sorted(PHYSICS_IN_AIR))
def test_physics_fallback_is_plausible(name: str) -> None:
    phases = _open(name).phases
    lo, hi = PHYSICS_IN_AIR[name]
    assert 'physics' in phases.source
    assert lo <= phases.in_air_s <= hi


def test_takeoff_landing_and_hover_on_the_hover_log() -> None:
    phases = _open('rrc_hw_quad_goodprop_hover1.BIN').phases
    assert phases.takeoffs == pytest.approx((12.10,), abs=0.05)
    assert phases.landings == pytest.approx((81.65,), abs=0.05)
    assert phases.hover and iv.total(iv.subtract(phases.hover, phases.in_air)) == 0.0
    assert all(b - a >= 2.0 for a, b in phases.hover)


@pytest.mark.parametrize(('name', 'after'), [
    # ArduCopter 3.4: in the air from 3.5 s while the throttle spools up 0.09 -> 0.30 by 15 s
    ('beastayyg_ap344_pixhawk_log_0036_mechanical_failure.bin', 16.0),
    # PX4 STAB, no GPS: take-off detected at 5.2 s, the throttle ramps 0.26 -> 0.65 to 18 s
    ('auterion_quadrotor_local.ulg', 18.0),
])
def test_hover_is_not_the_spool_up_before_lift_off(name: str, after: float) -> None:
    # steady over 1 s and slow, but at half the hover thrust: not a hover
    phases = _open(name).phases
    assert phases.hover and phases.hover[0][0] >= after
    assert iv.total(phases.hover) > 10.0


def test_tabular_landed_column() -> None:
    # data-driven-dynamics export: PX4's landed flag resampled, 0 throughout (all in the air)
    phases = _open('ddd_quadrotor_model_sitl_iris.csv').phases
    assert phases.in_air_s == pytest.approx(55.6, abs=0.1)
    assert '.landed' in phases.source


CRAZYFLIE_MAPPING = '''
[time]
column = "timestamp"
unit = "ms"
[meta]
vehicle = "quadrotor"
n_motors = 4
[[motor]]
pattern = "motor.m{n}"
scale = 1.52590218966964e-05
[[position]]
x = "stateEstimate.x"
y = { field = "stateEstimate.y", scale = -1.0 }
z = { field = "stateEstimate.z", scale = -1.0 }
'''


def test_crazyflie_two_flights_from_physics(tmp_path) -> None:
    # mission: take off to 0.5 m, land, take off, land; the log's own height leaves the ground
    # at 3.5 s and 17.3 s and is back at 11.9 s; the log ends in the air near its end
    mapping = tmp_path / 'cf.toml'
    mapping.write_text(CRAZYFLIE_MAPPING)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log('crazypad_E9_normal_log00.csv'), mapping=mapping)
    phases = log.phases
    assert len(phases.in_air) == 2
    (a0, b0), (a1, b1) = phases.in_air
    for got, want in ((a0, 3.5), (b0, 11.9), (a1, 17.3), (b1, 25.7)):
        assert abs(got - want) <= EDGE_TOL_S


def test_tabular_without_signals_is_not_determinable() -> None:
    phases = _open('crazypad_E9_normal_log00.csv').phases
    assert not phases.known and phases.in_air == ()
    t = np.linspace(0, 10, 11)
    assert phases.analysis_mask(t).all()


# --- synthetic logs -------------------------------------------------------------------------

def _frame(t: np.ndarray, **cols: np.ndarray) -> pd.DataFrame:
    return pd.DataFrame(cols, index=pd.Index(np.asarray(t, dtype=np.float64), name='t'))


def _log(topics: dict[str, pd.DataFrame], *, autopilot: str = 'px4', vehicle: str = 'quadrotor',
         channels: dict[str, pd.DataFrame] | None = None,
         parameters: dict[str, float] | None = None, software: str | None = None) -> FlightLog:
    source = SourceInfo(format='ulog', path='synthetic', autopilot=autopilot, vehicle=vehicle,
                        software=software)
    return FlightLog(source=source, topics=topics, channels=channels or {},
                     parameters=parameters or {})


def _gyro(t: np.ndarray) -> pd.DataFrame:
    z = np.zeros(len(t))
    return make_channel('gyro', t, {'x': z, 'y': z, 'z': z})


def test_never_armed_synthetic() -> None:
    t = np.arange(0.0, 30.0, 0.1)
    log = _log({'actuator_armed': _frame(t, armed=np.zeros(len(t), dtype=bool)),
                'vehicle_land_detected': _frame(t, landed=np.zeros(len(t), dtype=bool))},
               channels={'gyro': _gyro(t)})
    assert log.phases.armed_s == 0.0 and log.phases.in_air_s == 0.0
    flight = log.summary()['flight']
    assert flight == {'armed_s': 0.0, 'in_air_s': 0.0, 'in_air': []}


def test_logging_gap_is_never_in_air() -> None:
    t = np.r_[np.arange(0.0, 20.0, 0.01), np.arange(200.0, 220.0, 0.01)]  # 180 s gap
    landed = (t < 5.0) | (t > 215.0)
    log = _log({'actuator_armed': _frame(t, armed=np.ones(len(t), dtype=bool)),
                'vehicle_land_detected': _frame(t, landed=landed)},
               channels={'gyro': _gyro(t)})
    phases = log.phases
    assert len(phases.gaps) == 1
    assert phases.gaps[0][0] == pytest.approx(20.0, abs=0.02)
    assert phases.gaps[0][1] == pytest.approx(200.0, abs=0.02)
    assert phases.in_air_s == pytest.approx(15.0 + 15.0, abs=0.05)
    assert not phases.in_air_mask(np.array([100.0]))[0]
    assert phases.in_air_mask(np.array([10.0, 210.0])).all()
    assert phases.takeoffs == pytest.approx((5.0,), abs=0.02)   # gap edges are no take-offs
    assert phases.landings == pytest.approx((215.0,), abs=0.02)


@pytest.mark.parametrize(('software', 'armed_s'), [('v1.7.3', 10.0), ('v1.9.0', 0.0)])
def test_px4_arming_state_three_by_version(software: str, armed_s: float) -> None:
    # arming_state 3 was ARMED_ERROR before v1.8 and STANDBY_ERROR from v1.8
    t = np.arange(0.0, 30.0, 0.1)
    state = np.where((t >= 10) & (t < 20), 3, 1)
    log = _log({'vehicle_status': _frame(t, arming_state=state)}, channels={'gyro': _gyro(t)},
               software=software)
    assert log.phases.armed_s == pytest.approx(armed_s, abs=0.01)


def test_ardupilot_events() -> None:
    t = np.arange(0.0, 60.0, 0.02)
    ev = _frame(np.array([5.0, 10.0, 40.0, 45.0]), Id=np.array([10, 28, 18, 11], np.uint8))
    log = _log({'EV': ev}, autopilot='ardupilot', channels={'gyro': _gyro(t)})
    assert log.phases.armed == ((5.0, 45.0),)
    assert log.phases.in_air == ((10.0, 40.0),)
    assert log.phases.takeoffs == (10.0,) and log.phases.landings == (40.0,)


def test_ardupilot_disarm_after_a_logging_gap_was_armed_in_the_gap() -> None:
    """A disarm with no arm event before it: armed from the end of the logging gap before it;
    an 'Arming motors' MSG text is an arm event of its own."""
    t = np.r_[np.arange(0.0, 10.0, 0.02), np.arange(15.0, 30.0, 0.02)]  # gap 10-15 s
    ev = _frame(np.array([25.0]), Id=np.array([11], np.uint8))
    log = _log({'EV': ev, 'IMU': _frame(t, GyrX=0 * t)}, autopilot='ardupilot',
               channels={'gyro': _gyro(t)})
    assert len(log.phases.armed) == 1
    assert log.phases.armed[0] == pytest.approx((15.0, 25.0), abs=0.03)
    assert 'logging gap' in log.phases.source
    msg = _frame(np.array([17.0]), Message=np.array(['Arming motors'], dtype=object))
    log = _log({'EV': ev, 'MSG': msg, 'IMU': _frame(t, GyrX=0 * t)}, autopilot='ardupilot',
               channels={'gyro': _gyro(t)})
    assert len(log.phases.armed) == 1
    assert log.phases.armed[0] == pytest.approx((17.0, 25.0), abs=0.03)
    no_gap = np.arange(0.0, 30.0, 0.02)   # no gap: armed from the log start, as before
    log = _log({'EV': ev, 'IMU': _frame(no_gap, GyrX=0 * no_gap)}, autopilot='ardupilot',
               channels={'gyro': _gyro(no_gap)})
    assert len(log.phases.armed) == 1
    assert log.phases.armed[0] == pytest.approx((0.0, 25.0), abs=0.03)


def test_ardupilot_events_without_takeoff() -> None:
    t = np.arange(0.0, 60.0, 0.02)
    ev = _frame(np.array([5.0, 45.0]), Id=np.array([10, 11], np.uint8))
    log = _log({'EV': ev}, autopilot='ardupilot', channels={'gyro': _gyro(t)})
    assert log.phases.armed_s == pytest.approx(40.0)
    assert log.phases.in_air == () and log.phases.known


def test_mavlink_heartbeat_and_extended_sys_state() -> None:
    t = np.arange(0.0, 50.0, 0.5)
    base = np.where((t >= 10) & (t < 40), 128 | 81, 81)
    gcs = _frame(t, type=np.full(len(t), 6), autopilot=np.full(len(t), 8),
                 base_mode=np.zeros(len(t)))
    hb = _frame(t, type=np.full(len(t), 2), autopilot=np.full(len(t), 3), base_mode=base)
    ess = _frame(t, landed_state=np.where((t >= 15) & (t < 35), 2, 1))
    log = _log({'HEARTBEAT': gcs, 'HEARTBEAT.1': hb, 'EXTENDED_SYS_STATE': ess},
               autopilot='ardupilot', channels={'gyro': _gyro(np.arange(0, 50, 0.1))})
    assert log.phases.armed == ((10.0, 40.0),)
    assert log.phases.in_air == ((15.0, 35.0),)


def test_ros_mavros_state_and_arduplane_stat() -> None:
    t = np.arange(0.0, 40.0, 0.2)
    state = _frame(t, armed=(t >= 5) & (t < 35))
    ext = _frame(t, landed_state=np.where((t >= 8) & (t < 30), 2, 1))
    ros = _log({'/uav/mavros/state': state, '/uav/mavros/extended_state': ext},
               autopilot='ros', channels={'gyro': _gyro(t)})
    assert ros.phases.armed == ((5.0, 35.0),) and ros.phases.in_air == ((8.0, 30.0),)
    stat = _frame(t, Armed=(t >= 5) & (t < 35), isFlying=(t >= 10) & (t < 25))
    plane = _log({'STAT': stat}, autopilot='ardupilot', vehicle='fixed_wing',
                 channels={'gyro': _gyro(t)})
    assert plane.phases.in_air == ((10.0, 25.0),)
    assert plane.phases.source == 'armed: STAT.Armed; in air: STAT.isFlying'


def test_physics_fallback_synthetic() -> None:
    t = np.arange(0.0, 60.0, 0.05)
    fly = (t > 10) & (t < 50)
    thrust = np.where(fly, 0.5, 0.05)
    z = np.where(fly, -np.clip((t - 10) * 2, 0, 5), 0.0)
    zeros = np.zeros(len(t))
    channels = {'motor': make_channel('motor', t, {f'm{i}': thrust for i in range(1, 5)}),
                'position': make_channel('position', t, {'x': zeros, 'y': zeros, 'z': z}),
                'gyro': _gyro(t)}
    log = _log({'x': _frame(t, a=zeros)}, autopilot=None, channels=channels)
    assert 'physics' in log.phases.source
    assert len(log.phases.in_air) == 1
    a, b = log.phases.in_air[0]
    assert a == pytest.approx(10.0, abs=0.2) and b == pytest.approx(50.0, abs=0.2)
    # motors spinning on the ground without a climb are not flight
    ground = _log({'x': _frame(t, a=zeros)}, autopilot=None, channels={
        'motor': channels['motor'], 'gyro': _gyro(t),
        'position': make_channel('position', t, {'x': zeros, 'y': zeros, 'z': zeros})})
    assert ground.phases.in_air == ()


@pytest.mark.parametrize(('thrust', 'in_air_s'), [(0.68, 59.95), (0.05, 0.0)])
def test_steady_thrust_all_log(thrust: float, in_air_s: float) -> None:
    # a log that starts and stays in hover (no take-off in it) vs one idling on the ground
    t = np.arange(0.0, 60.0, 0.05)
    zeros = np.zeros(len(t))
    wobble = thrust + 0.005 * np.sin(t)
    channels = {'thrust_setpoint': make_channel('thrust_setpoint', t,
                                                {'x': zeros, 'y': zeros, 'z': -wobble}),
                'position': make_channel('position', t, {'x': zeros, 'y': zeros,
                                                         'z': zeros - 5.0}),
                'gyro': _gyro(t)}
    log = _log({'x': _frame(t, a=zeros)}, autopilot=None, channels=channels)
    assert log.phases.in_air_s == pytest.approx(in_air_s, abs=0.1)


def test_phases_are_cached_and_json_safe() -> None:
    t = np.arange(0.0, 20.0, 0.1)
    log = _log({'vehicle_land_detected': _frame(t, landed=t < 5)}, channels={'gyro': _gyro(t)})
    assert log.phases is log.phases
    assert isinstance(log.phases, FlightPhases)
    text = json.dumps(log.summary()['flight'], allow_nan=False)
    assert json.loads(text)['in_air'] == [[5.0, 19.9]]  # to the last sample


def test_interval_algebra() -> None:
    a = ((0.0, 10.0), (20.0, 30.0))
    b = ((5.0, 25.0),)
    assert iv.intersect(a, b) == ((5.0, 10.0), (20.0, 25.0))
    assert iv.subtract(a, b) == ((0.0, 5.0), (25.0, 30.0))
    assert iv.complement(a, 0.0, 40.0) == ((10.0, 20.0), (30.0, 40.0))
    assert iv.bridge(((0.0, 1.0), (1.2, 2.0)), 0.5) == ((0.0, 2.0),)
    assert iv.mask(a, np.array([0.0, 10.0, 15.0, 30.0])).tolist() == [True, True, False, True]
    assert iv.runs(np.array([0.0, 1.0, 2.0, 3.0]), np.array([0, 1, 1, 0]), 5.0) == ((1.0, 3.0),)


@pytest.mark.fixture_logs
def test_sparse_land_detector_is_cut_where_the_motors_stop() -> None:
    """px4plot: LAND.Landed 0 in its 2 records, crash at 59.5-61 s, motors ~0 from ~66 s: the
    in-air time ends there (not at the log's end, 72.3 s), a landing the log contains."""
    phases = _open('px4plot_sample.px4log').phases
    assert phases.in_air[-1][1] == pytest.approx(66.0, abs=EDGE_TOL_S)
    assert phases.landings and phases.landings[-1] == pytest.approx(66.0, abs=EDGE_TOL_S)
    assert len(phases.in_air) == 1          # the tumble (59.4-60.1 s) does not split the flight


def test_land_detector_logged_once_does_not_hold_to_the_end() -> None:
    t = np.arange(0.0, 60.0, 0.1)
    air = (t > 5.0) & (t < 40.0)
    cmd = np.where(air, 0.6, 0.0)
    z = np.where(air, -3.0, 0.0)
    log = FlightLog(SourceInfo('px4log', 'x.px4log', 'px4', 'quadrotor'), topics={
        'LAND': pd.DataFrame({'Landed': [0]}, index=pd.Index([0.0], name='t')),
        'STAT': pd.DataFrame({'ArmS': [2]}, index=pd.Index([0.0], name='t')),
        'OUT0': pd.DataFrame({'Out0': cmd}, index=pd.Index(t, name='t'))},
        channels={'motor': make_channel('motor', t, {f'm{i}': cmd for i in range(1, 5)}),
                  'position': make_channel('position', t, {'x': 0 * t, 'y': 0 * t, 'z': z})})
    phases = log.phases
    assert len(phases.in_air) == 1 and phases.in_air[0][1] == pytest.approx(40.0, abs=0.5)
    assert 'logged under' in phases.source
