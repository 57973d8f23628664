"""ESC RPM at 10-25 Hz (ESC telemetry is often logged that slowly; the real auterion_esc_status
has 3.2 Hz): what it cannot give is refused, and nothing is stated more precisely than it is
(bench/sweep_identify.py flights)."""

from __future__ import annotations

import pytest

from tests.identification.sweep_flights import identify_sweep_case as _identify


@pytest.mark.slow
def test_25_hz_rpm_refuses_a_motor_lag_it_cannot_resolve() -> None:
    """.ulg 1012, RPM at 25 Hz (40 ms apart) and commands at 50 Hz: T_m came out -51 % at
    z -7.4 (9 of 12 such flights -32 to -52 % at z -4 to -7.4); the samples lie further apart
    than 0.75 T_m, so it is refused, and the rest stays within 3 stderr."""
    p, truth = _identify('.ulg', 1012, 25.0)
    assert not p['T_m'].identifiable and 'not resolved' in p['T_m'].reason
    assert p['C_r'].identifiable and p['c_M_over_J_zz'].identifiable
    for name, true in truth.items():
        if p[name].identifiable:
            assert abs(p[name].value - true) <= 3.0 * p[name].stderr, name


@pytest.mark.slow
@pytest.mark.parametrize(('suffix', 'seed'), [('.bin', 2000), ('.ulg', 1001)])
def test_ten_hz_rpm_never_gives_a_confident_wrong_value(suffix: str, seed: int) -> None:
    """Before: .bin 2000 (thrust curve f 0.66) had w_b +97 % at z 1469 and C_r +3.1 % at z 28
    (an affine map through the idle and hover steady points), and every case c_M/J_zz 14-21 %
    off at z 3.7-4.6 (trapezoid means over 100 ms RPM intervals, near the motor lag). Now the
    steady map profiles the curve (w_b refused, C_r +3.3 % at z 0.4) and the yaw fit carries its
    discretisation error (refused at 10 Hz)."""
    p, truth = _identify(suffix, seed, 10.0)
    assert not p['T_m'].identifiable and '10.0 Hz' in p['T_m'].reason
    for name, true in truth.items():
        est = p[name]
        if est.identifiable:
            z = (est.value - true) / est.stderr
            assert abs(z) <= 3.0, (name, est.value / true - 1, z)
    if not p['w_b'].identifiable:
        assert 'thrust curve' in p['w_b'].reason or 'command level' in p['w_b'].reason


@pytest.mark.slow
def test_ekf_refuses_the_rotor_dynamics_at_ten_hz_rpm() -> None:
    """The EKF on .ulg 1004 with 10 Hz RPM claimed w_b -10 % at z -6.5 and T_m -17 % at
    z -5.5, and J_xx / J_yy +5 % at z 5-6 on .ulg 1009: below 20 Hz it no longer claims the
    motor map, T_m, the inertia or the yaw terms; what it does claim (c_T, drag) stays within 3
    of its stderr."""
    from identification.ekf import RPM_DYNAMIC

    p, truth = _identify('.ulg', 1004, 10.0, 'ekf')
    for name in RPM_DYNAMIC:
        assert not p[name].identifiable
    assert 'logged at 10.0 Hz' in p['T_m'].reason
    for name, true in truth.items():
        if p[name].identifiable:
            assert abs(p[name].value - true) <= 3.0 * p[name].stderr, name
