"""Identification from odometry (no IMU channel): the shared RotorS bag against its published
constants (../shared/spec/simulator-models.md section 4), and body rates from a known rotation."""

from __future__ import annotations

import math

import numpy as np

from identification.odometry import identify_odometry, odometry_rates
from logtool import open_log
from logtool.airframe import Airframe, Rotor
from tests.conftest import fixture_log

C_T_ROTORS = 9.9865e-6   # motor_constant, N/(rad/s)^2


def rotors_asymmetric_quadrotor() -> Airframe:
    """RotorS asymmetric_quadrotor: arms at yaw 0, 120, 180, -120 deg (FLU) of 0.6, 0.6, 0.2,
    0.6 m, dir +1 ccw / -1 cw; total mass about 1.08 kg (body, arms, rotors). FLU -> FRD."""
    arms = ((0.0, 0.6, 1), (2.0944, 0.6, -1), (3.1416, 0.2, 1), (4.1888, 0.6, -1))
    rotors = tuple(Rotor(x=a * math.cos(ang), y=-a * math.sin(ang), z=0.0,
                         direction='ccw' if d > 0 else 'cw') for ang, a, d in arms)
    return Airframe('rotors_asymmetric_quadrotor', 1.08, rotors)


def test_rates_from_quaternion() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    yaw = 0.3 * np.sin(2 * np.pi * 0.5 * t)
    q = np.c_[np.cos(yaw / 2), 0 * t, 0 * t, np.sin(yaw / 2)]
    rates, alpha = odometry_rates(t, q)
    mid = slice(200, -200)
    dyaw = 0.3 * np.pi * np.cos(np.pi * t)
    assert np.allclose(rates[mid, 2], dyaw[mid], atol=0.01)
    assert np.allclose(alpha[mid, 2], np.gradient(dyaw, t)[mid], atol=0.05)


def test_rotors_bag_against_published_constants() -> None:
    log = open_log(fixture_log('rotors_waypoint_example.bag'))
    out = identify_odometry(log, rotors_asymmetric_quadrotor())
    c_T = out['c_T']
    # measured 9.848e-6 (-1.4 %); provenance combined with the 1.08 kg mass
    assert c_T.identifiable and abs(c_T.value / C_T_ROTORS - 1) < 0.05
    assert c_T.extra['provenance'] == 'combined'
    # the waypoint flight barely yaws (yaw-acceleration RMS ~0.2 rad/s^2, rel. stderr ~11 %)
    yaw = out['c_M_over_J_zz']
    assert not yaw.identifiable and 'not excited' in yaw.reason


def test_identify_on_bag_uses_odometry() -> None:
    import json

    from identification import identify_airframe
    log = open_log(fixture_log('rotors_waypoint_example.bag'))
    res = identify_airframe(log, rotors_asymmetric_quadrotor())
    doc = json.loads(json.dumps(res.to_json(), allow_nan=False))
    assert doc['parameters']['c_T']['identifiable']
    assert abs(doc['parameters']['c_T']['value'] / C_T_ROTORS - 1) < 0.05
    assert not doc['parameters']['J_xx']['identifiable']
    assert 'no IMU' in doc['parameters']['J_xx']['reason']
