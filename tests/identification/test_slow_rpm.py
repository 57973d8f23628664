"""ESC RPM at 10 Hz (PX4 logs esc_status at about that rate): what it cannot give is refused,
and nothing is stated more precisely than it is (bench/sweep_identify.py flights)."""

from __future__ import annotations

import dataclasses
import sys
import tempfile
from pathlib import Path

import pytest

from identification import identify_airframe
from logtool import open_log
from logtool.airframe import Airframe
from logtool.sim import save_flight, simulate
from tests.conftest import REPO


@pytest.mark.slow
@pytest.mark.parametrize(('suffix', 'seed'), [('.bin', 2000), ('.ulg', 1001)])
def test_ten_hz_rpm_never_gives_a_confident_wrong_value(suffix: str, seed: int) -> None:
    """Before: .bin 2000 (thrust curve f 0.66) had w_b +97 % at z 1469 and C_r +3.1 % at z 28
    (an affine map through the idle and hover steady points), and every case c_M/J_zz 14-21 %
    off at z 3.7-4.6 (trapezoid means over 100 ms RPM intervals, near the motor lag). Now the
    steady map profiles the curve (w_b refused, C_r +3.3 % at z 0.4) and the yaw fit carries its
    discretisation error (refused at 10 Hz)."""
    sys.path.insert(0, str(REPO / 'bench'))
    from sweep_identify import case_settings, truth_of

    frame, cfg = case_settings(suffix, seed, 88.0)
    cfg = dataclasses.replace(cfg, sensors=dataclasses.replace(cfg.sensors, esc_rate_hz=10.0))
    result = simulate(frame, cfg)
    with tempfile.TemporaryDirectory() as d:
        path, _ = save_flight(result, Path(d) / f'f{suffix}', groundtruth=False)
        ident = identify_airframe(open_log(path), Airframe(frame.name, frame.mass, frame.rotors,
                                                           J_zz=frame.J_zz))
    truth = truth_of(frame, result)
    p = ident.parameters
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
    z -5.5: below 20 Hz it no longer claims the motor map, T_m or the yaw terms; what it does
    claim stays within 3 of its stderr."""
    from identification.ekf import RPM_DYNAMIC

    sys.path.insert(0, str(REPO / 'bench'))
    from sweep_identify import case_settings, truth_of

    frame, cfg = case_settings('.ulg', 1004, 88.0)
    cfg = dataclasses.replace(cfg, sensors=dataclasses.replace(cfg.sensors, esc_rate_hz=10.0))
    result = simulate(frame, cfg)
    with tempfile.TemporaryDirectory() as d:
        path, _ = save_flight(result, Path(d) / 'f.ulg', groundtruth=False)
        ident = identify_airframe(open_log(path), Airframe(frame.name, frame.mass, frame.rotors,
                                                           J_zz=frame.J_zz), method='ekf')
    p = ident.parameters
    for name in RPM_DYNAMIC:
        assert not p[name].identifiable
    assert 'logged at 10.0 Hz' in p['T_m'].reason
    for name, true in truth_of(frame, result).items():
        if p[name].identifiable:
            assert abs(p[name].value - true) <= 3.0 * p[name].stderr, name
