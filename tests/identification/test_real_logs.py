"""Shared real logs with RPM telemetry: physically consistent results or reasons, never a guess."""

from __future__ import annotations

import math

import pytest

from identification import identify_airframe
from identification.geometry import airframe_from_log
from logtool import open_log
from logtool.airframe import Airframe, Rotor
from tests.conftest import fixture_log

pytestmark = pytest.mark.fixture_logs


def _quad_x(mass: float, half: float) -> Airframe:
    return Airframe('quad-x', mass, (Rotor(half, half, 0.0, 'ccw'), Rotor(-half, -half, 0.0, 'ccw'),
                                     Rotor(half, -half, 0.0, 'cw'), Rotor(-half, half, 0.0, 'cw')))


def test_auterion_slow_real_esc_rpm_is_consistent_or_not_identifiable() -> None:
    log = open_log(fixture_log('auterion_esc_status_log.ulg'))
    result = identify_airframe(log, _quad_x(1.5, 0.125))
    codes = {f.code for f in result.findings}
    assert {'slow_motor_logging', 'slow_rotor_speed_logging', 'pole_count_unchecked'} <= codes
    assert 'rpm_echoes_command' not in codes  # real ESC telemetry lags and scatters
    p = result.parameters
    assert not p['T_m'].identifiable and '3.2 Hz' in p['T_m'].reason
    for est in p.values():
        if est.identifiable:
            assert est.value > 0 and math.isfinite(est.stderr) and est.stderr < abs(est.value)
        else:
            assert est.reason and est.value is None
    if p['c_T'].identifiable:  # thrust fit and hover check agree within the errors
        hover = p['c_T'].note
        assert hover and 'hover check' in hover
        assert 1e-7 < p['c_T'].value < 1e-3
    # steady RPM at 3.2 Hz over hover commands only (0.30-0.63): the thrust curve is open, so
    # w_b (the speed extrapolated to zero command) is not determined; the affine map gave
    # 9.1 +- 2.1 rad/s, an artefact of assuming f = 1 (over f in [0, 1]: -182 to 7 rad/s)
    assert not p['w_b'].identifiable and 'thrust curve' in p['w_b'].reason
    if p['C_r'].identifiable:
        assert 'thrust-curve factor' in p['C_r'].note
    if p['C_r'].identifiable and p['w_b'].identifiable:
        sigma_h = result.derived['hover_throttle']
        assert 0.2 < sigma_h < 0.9
        assert 1.0 < result.derived['thrust_to_weight'] < 8.0


def test_px4_sitl_echoed_rpm_is_detected() -> None:
    log = open_log(fixture_log('pyulog_sample_px4_events.ulg'))
    frame = airframe_from_log(log.parameters, mass=0.8)  # jMAVSim iris: 0.8 kg
    result = identify_airframe(log, frame)
    echo = [f for f in result.findings if f.code == 'rpm_echoes_command']
    assert echo and '6000' in echo[0].detail
    for name in ('C_r', 'w_b', 'T_m', 'c_T', 'c_M_over_J_zz', 'J_xx'):
        assert not result.parameters[name].identifiable
        assert 'echoes the command' in result.parameters[name].reason
    # jMAVSim thrust is linear in the command, 4.0 N per rotor at full command
    tmap = result.throttle_map
    assert tmap is not None
    slope = tmap.k1 if tmap.linear else tmap.k2 + tmap.k1
    assert slope == pytest.approx(4.0, rel=0.15)


def test_geometry_from_px4_parameters() -> None:
    log = open_log(fixture_log('pyulog_sample_px4_events.ulg'))
    frame = airframe_from_log(log.parameters, mass=0.8)
    assert frame.n_rotors == 4
    assert [r.direction for r in frame.rotors] == ['ccw', 'ccw', 'cw', 'cw']
    assert frame.rotors[0].x == pytest.approx(0.1515) and frame.rotors[0].y == pytest.approx(0.245)


def test_ground_hop_is_refused_with_the_land_detectors_reason() -> None:
    """roboto_test: armed 8 s, two hops the land detector calls in air (1.7 s, 1.0 s); after
    the 1 s trimmed from each end nothing is left to identify, and the error says why."""
    from identification.least_squares import IdentificationError
    log = open_log(fixture_log('roboto_test.ulg'))
    with pytest.raises(IdentificationError, match=r'land detector reports only 1\.7 s, 1\.0 s'):
        identify_airframe(log, _quad_x(1.5, 0.125))


def test_auterion_motor_map_takes_the_idle_after_landing() -> None:
    """auterion_esc_status: after the landing (42.9 s) the commands sit at 0.3 with the rotors at
    140 rad/s until disarming (43.9 s); the map takes that idle (its steady run ends after the
    landing) and passes through it within 1 % (0.2 % measured; 1.2 % before the armed time on
    the ground was used, C_r 433 +- 13, w_b 12 +- 7 against 439 +- 5, 8 +- 2 with the affine
    map). The steady map now profiles the thrust curve: these steady points (0.30-0.63) leave
    it open, so w_b is not given and C_r's error holds its range over the curves (441 +- 75,
    440.6-584.1); at the best factor the map still passes through the idle."""
    log = open_log(fixture_log('auterion_esc_status_log.ulg'))
    p = identify_airframe(log, _quad_x(1.5, 0.125)).parameters
    assert p['C_r'].identifiable and not p['w_b'].identifiable
    # the steady-segment map (RPM at 3.2 Hz) has a steady run that ends after the landing
    ends = [float(s.split('-')[-1].split()[0]) for s in p['C_r'].segments]
    assert max(ends) > 43.0
    f = p['C_r'].extra['thrust_curve_factor']
    w_b = p['C_r'].extra['w_b_at_thrust_curve_factor']
    assert p['C_r'].value * math.sqrt(f * 0.09 + (1 - f) * 0.3) + w_b == \
        pytest.approx(140.2, rel=0.01)
