"""weak_rotor, cg_offset and yaw_trim on hand-made flights (logtool.analysis.rotor): the rule
fires on its pattern and stays quiet on the same flight without it."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from logtool.analysis import rotor, thrust_curve
from logtool.analysis.findings import Finding
from tests.logtool.analysis.synthetic import Synthetic


def codes(findings: list[Finding]) -> set[str]:
    return {f.code for f in findings}

# --- weak_rotor / cg_offset / yaw_trim -------------------------------------------------------

@pytest.mark.parametrize('motor', [1, 2, 3, 4])
def test_one_rotor_needing_more_command_is_weak(motor: int) -> None:
    s = Synthetic()
    beta = thrust_curve.BETA      # no motor map: rotor speed ~ command + beta, thrust ~ speed^2
    k = s.air
    s.motor[k, motor - 1] = (s.motor[k, motor - 1] + beta) / np.sqrt(0.9) - beta   # -10 %
    found = rotor.weak_rotor(s.flight())
    assert [(f.code, f.motor) for f in found] == [('weak_rotor', motor)]
    assert f'about {10:.0f} %' in found[0].title
    assert 'w_b/C_r assumed 0.2' in found[0].evidence
    assert 'over its uncertainty' in found[0].evidence


def test_weak_rotor_deficit_uses_the_autopilots_thrust_curve() -> None:
    """PX4 THR_MDL_FAC 0.6 with actuator_motors (thrust demand): thrust ~ command, so a command
    1/0.9 of the others' is a 10 % deficit (the assumed speed map would say about 15 %)."""
    s = Synthetic()
    s.parameters['THR_MDL_FAC'] = 0.6
    s.topics['actuator_motors'] = pd.DataFrame({'v': s.t}, index=pd.Index(s.t, name='t'))
    s.motor[s.air, 1] /= 0.9
    found = rotor.weak_rotor(s.flight())
    assert [(f.code, f.motor) for f in found] == [('weak_rotor', 2)]
    assert 'about 10 %' in found[0].title and 'THR_MDL_FAC 0.6' in found[0].evidence


def test_cut_propeller_yaw_beyond_the_pattern_is_still_its_rotor() -> None:
    """A cut propeller also loses torque per thrust: the one-rotor pattern plus extra yaw toward
    it (2x the pattern, as the CrazyPAD cut-M3 pair shows) is still that rotor."""
    s = Synthetic()
    k = s.air
    s.motor[k, 0] += 0.05                          # rotor 1 (CCW) alone: pattern d = 0.05
    s.motor[k, :2] += 0.05 / 4                     # + the same yaw again on the CCW pair
    s.motor[k, 2:] -= 0.05 / 4
    found = rotor.weak_rotor(s.flight())
    assert [(f.code, f.motor) for f in found] == [('weak_rotor', 1)]
    assert 'yaw trim is 2.0x' in found[0].evidence


def test_diagonal_cg_offset_without_yaw_is_not_a_weak_rotor() -> None:
    s = Synthetic()
    s.motor[s.air, 0] += 0.03                      # toward rotor 1's corner: 1 up, 2 down
    s.motor[s.air, 1] -= 0.03
    found = rotor.weak_rotor(s.flight())
    assert codes(found) == {'cg_offset'}
    assert 'points at rotor 1' in found[0].evidence and 'a CG offset toward it' in \
        found[0].evidence


def test_weak_rotor_on_level_flight_without_enough_hover() -> None:
    """Under 5 s of steady hover (a short mission): the trim is measured on the steady level
    flight (slow, |vz| < 0.3 m/s) instead; climbs and fast legs are left out."""
    s = Synthetic()
    s.hover = ((10.0, 12.0),)
    s.velocity = np.zeros((len(s.t), 3))
    s.velocity[s.at(20.0, 30.0), 0] = 3.0          # a fast leg (rotor drag moments): left out
    s.motor[s.at(20.0, 30.0), 2] += 0.1            # ... whatever it does there
    s.motor[s.air, 1] = (s.motor[s.air, 1] + 0.2) / np.sqrt(0.9) - 0.2
    found = rotor.weak_rotor(s.flight())
    assert [(f.code, f.motor) for f in found] == [('weak_rotor', 2)]
    assert 'steady level flight' in found[0].evidence and 'about 10 %' in found[0].title
    s.velocity = None                              # no velocity: no steady flight to use
    assert rotor.weak_rotor(s.flight()) == []


def test_level_flight_leaves_out_a_spool_up_the_land_detector_calls_airborne() -> None:
    """Commands ramping up on the ground (ground reaction, not a torque balance) with a large
    imbalance: the collective is far below its in-air level, so it is no steady flight."""
    s = Synthetic()
    s.hover = ((4.0, 8.0),)                        # the phases call the spool-up a hover
    s.velocity = np.zeros((len(s.t), 3))
    s.velocity[s.at(9.0, 38.0), 0] = 5.0           # then it cruises fast
    k = s.at(2.0, 9.0)
    ramp = np.linspace(0.1, 0.4, k.sum())[:, None]
    s.motor[k] = ramp * np.array([1.3, 1.0, 0.7, 1.0])
    assert rotor.weak_rotor(s.flight()) == []


def test_cg_offset_is_not_a_weak_rotor() -> None:
    s = Synthetic()
    s.motor[s.air, 0] *= 1.10            # front pair (1 front-right, 3 front-left) harder
    s.motor[s.air, 2] *= 1.10
    assert codes(rotor.weak_rotor(s.flight())) == {'cg_offset'}


def test_yaw_trim_is_not_a_weak_rotor() -> None:
    s = Synthetic()
    s.motor[s.air, 0] *= 1.10            # the CCW pair (1, 2) harder
    s.motor[s.air, 1] *= 1.10
    assert codes(rotor.weak_rotor(s.flight())) == {'yaw_trim'}


def test_balanced_hover_has_no_trim_finding() -> None:
    assert rotor.weak_rotor(Synthetic().flight()) == []
