"""Tilt-rotor of 001: the kernel's wrench equals the corrected eq. 22; nozzle torque; tilting."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from logtool.airframe import airframe_from_dict, load_airframe
from logtool.model.frames import quat_to_euler
from logtool.sim.rigid_body import GRAVITY, N_BODY, derivative
from logtool.sim.rotors import hover_speed, plant_from_airframe
from logtool.sim.tiltrotor import Nozzles, effectiveness_001, simulate_tiltrotor
from logtool.sim.tiltrotor_flight import allocation_pinv, fly_tiltrotor

AIRFRAMES = Path(__file__).resolve().parents[3] / 'fixtures' / 'airframes'

L1, L2, L3, L4 = 0.1, 0.05, 0.5, 1.5
KF, KM = 3e-4, 6e-6


def _frame(tilt2=0.0, tilt3=0.0):
    rotors = [{'x': 0.0, 'y': -L4, 'z': -L2, 'direction': 'ccw'},
              {'x': 0.0, 'y': -L3, 'z': -L1, 'direction': 'cw', 'tilt': tilt2},
              {'x': 0.0, 'y': L3, 'z': -L1, 'direction': 'ccw', 'tilt': tilt3},
              {'x': 0.0, 'y': L4, 'z': -L2, 'direction': 'cw'}]
    return airframe_from_dict({
        'name': 'tilt', 'mass': 20.0, 'inertia': {'J_xx': 6.0, 'J_yy': 1.0, 'J_zz': 6.5},
        'propulsion': {'c_T': KF, 'c_M': KM, 'C_r': 800.0, 'w_b': 50.0, 'T_m': 0.05},
        'rotor': rotors})


@pytest.mark.parametrize(('a2', 'a3'), [(0.0, 0.0), (0.2, -0.1), (-0.35, 0.3)])
def test_kernel_wrench_equals_corrected_eq_22(a2, a3):
    frame = _frame(a2, a3)
    plant = plant_from_airframe(frame)
    w = np.array([400.0, 420.0, 380.0, 410.0])
    x = np.zeros(plant.n_state)
    x[6] = 1.0
    x[N_BODY:] = w
    dx = np.empty_like(x)
    z = np.zeros(3)
    derivative(x, w, z, z, z, plant.prm, plant.r_pos, plant.r_axis, plant.r_spin, dx)
    force = frame.mass * (dx[3:6] - [0.0, 0.0, GRAVITY])
    moment = np.array([6.0, 1.0, 6.5]) * dx[10:13]
    expected = effectiveness_001(a2, a3, kf=KF, km=KM, l1=L1, l2=L2, l3=L3, l4=L4) @ w**2
    np.testing.assert_allclose(np.r_[force, moment], expected, rtol=1e-12, atol=1e-9)


def test_nozzle_torque_yaws_the_vehicle():
    frame = _frame()
    t = np.arange(0, 1.0 + 1e-9, 1e-3)
    w_h = hover_speed(frame)
    speeds = np.full((len(t) - 1, 4), w_h)
    nozzles = Nozzles(t_on=0.5)
    assert nozzles.w0 == pytest.approx(-12.566, abs=1e-3)   # 001: -12.56 N m
    states = simulate_tiltrotor(frame, t, speeds, np.zeros((len(t) - 1, 2)), nozzles=nozzles)
    r = states[:, 12]
    assert np.abs(r[:500]).max() < 1e-9
    rdot = (r[900] - r[600]) / 0.3
    assert rdot == pytest.approx(12.566 / 6.5, rel=1e-3)     # w0 < 0 about Z_b up = +yaw FRD
    np.testing.assert_allclose(states[:, 10:12], 0.0, atol=1e-9)
    np.testing.assert_allclose(states[:, 5], 0.0, atol=1e-9)  # hover thrust unchanged


def test_tilting_rotors_2_and_3_pushes_forward():
    frame = _frame()
    t = np.arange(0, 2.0 + 1e-9, 1e-3)
    w_h = hover_speed(frame)
    alpha = np.column_stack([np.full(len(t) - 1, -0.1)] * 2)
    states = simulate_tiltrotor(frame, t, np.full((len(t) - 1, 4), w_h), alpha,
                                j_ilt=0.01, j_gyro2=1e-3)
    ax = np.gradient(states[:, 3], 1e-3)
    expected = 2 * KF * w_h**2 * np.sin(0.1) / frame.mass
    assert np.median(ax[2:20]) == pytest.approx(expected, rel=0.01)   # before the body pitches
    assert np.abs(states[-1, 11]) > 0.01   # the z-offset L_1 of rotors 2, 3 pitches the body
    assert np.all(np.isfinite(states))


def test_allocation_inverts_the_plant_wrench():
    frame = load_airframe(AIRFRAMES / 'tiltrotor001_sim.toml')
    a_pinv = allocation_pinv(frame)
    wrench = np.array([200.0, 1.5, -20.0, 8.0])    # f_z [N], M_x, M_y, M_z [N m] in 001 axes
    nv = a_pinv @ wrench
    n = np.sqrt([nv[0], np.hypot(nv[1], nv[2]), np.hypot(nv[3], nv[4]), nv[5]])
    a2, a3 = np.arctan2(nv[1], nv[2]), np.arctan2(nv[3], nv[4])
    r = frame.rotors
    full = effectiveness_001(a2, a3, kf=frame.c_T, km=frame.c_M, l1=-r[1].z, l2=-r[0].z,
                             l3=abs(r[1].y), l4=abs(r[0].y)) @ n**2
    p = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    np.testing.assert_allclose(-full[2], wrench[0], rtol=1e-9)          # FRD z is down
    np.testing.assert_allclose(p @ full[3:], wrench[1:], rtol=1e-9, atol=1e-9)


def test_closed_loop_yaw_step_and_nozzle_disturbance():
    frame = load_airframe(AIRFRAMES / 'tiltrotor001_sim.toml')
    flight = fly_tiltrotor(frame, duration=20.0, yaw_step=np.radians(20.0), yaw_step_time=1.0,
                           nozzles=Nozzles(t_on=10.0))
    yaw = np.degrees(quat_to_euler(flight.state[:, 6:10])[:, 2])
    t = flight.t
    assert np.abs(yaw[t < 1.0]).max() < 1e-6
    assert np.abs(yaw[(t > 5.0) & (t < 10.0)] - 20.0).max() < 0.1      # the step settled
    deviation = np.abs(yaw[t >= 10.0] - 20.0).max()
    assert 0.5 < deviation < 6.0                                      # 001's PID: 3.42 deg
    assert np.abs(yaw[t > 18.0] - 20.0).max() < 0.6                   # rejected by the I term
    assert np.abs(flight.tilt).max() <= 0.5 + 1e-12
    held = flight.tilt[t > 15.0]
    assert np.all(held[:, 0] > 0.1) and np.all(held[:, 1] < -0.1)     # differential tilt holds
    pos = flight.state[:, :3] - [0.0, 0.0, -3.0]
    assert np.abs(pos).max() < 0.2


def test_closed_loop_u_track():
    frame = load_airframe(AIRFRAMES / 'tiltrotor001_sim.toml')
    flight = fly_tiltrotor(frame, manoeuvre='u_track', duration=40.0)
    err = flight.state[:-1:4, :3] - flight.reference.ref[:, :3]
    assert np.abs(err).max() < 1.5
    assert flight.state[-1, 1] == pytest.approx(4.0, abs=0.1)
    assert abs(flight.state[-1, 0]) < 0.3
