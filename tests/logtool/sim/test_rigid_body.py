"""Physics of the 6-DOF kernel: hover, free fall, yaw decoupling, conservation, RK4 order."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from logtool.airframe import Airframe, Rotor, airframe_from_dict, load_airframe
from logtool.sim.rigid_body import GRAVITY, N_BODY, derivative, integrate
from logtool.sim.rotors import hover_speed, hover_state, plant_from_airframe

AIRFRAMES = Path(__file__).resolve().parents[3] / 'fixtures' / 'airframes'
FX450 = load_airframe(AIRFRAMES / 'fx450.toml')


def _kernel_body(data):
    """A purpose-built body for kernel physics (one rotor): the Airframe without the file checks."""
    rotors = tuple(Rotor(r['x'], r['y'], r.get('z', 0.0), r['direction']) for r in data['rotor'])
    return Airframe(name=data['name'], mass=data['mass'], rotors=rotors, **data['inertia'],
                    **data['propulsion'])


def _inputs(n, w_ss):
    zeros = np.zeros((n, 3))
    return np.tile(np.asarray(w_ss, dtype=np.float64), (n, 1)), zeros, zeros.copy(), zeros.copy()


def _deriv(plant, x, w_ss=None):
    dx = np.empty_like(x)
    z = np.zeros(3)
    derivative(x, x[N_BODY:] if w_ss is None else w_ss, z, z, z, plant.prm, plant.r_pos,
               plant.r_axis, plant.r_spin, dx)
    return dx


@pytest.mark.parametrize('name', ['fx200', 'fx310', 'fx350', 'fx450', 'sunqi002'])
def test_hover_needs_total_thrust_equal_to_weight(name):
    frame = load_airframe(AIRFRAMES / f'{name}.toml')
    plant = plant_from_airframe(frame)
    x = hover_state(frame, plant, altitude=5.0)
    w = x[N_BODY:]
    assert np.sum(frame.c_T * w**2) == pytest.approx(frame.mass * GRAVITY, rel=1e-12)
    dx = _deriv(plant, x)
    np.testing.assert_allclose(dx[3:6], 0.0, atol=1e-12)
    np.testing.assert_allclose(dx[10:], 0.0, atol=1e-12)  # no torque, rotors in steady state
    states = integrate(x, 1e-3, *_inputs(2000, w), plant.prm, plant.r_pos, plant.r_axis,
                       plant.r_spin)
    np.testing.assert_allclose(states[-1, :3], [0.0, 0.0, -5.0], atol=1e-9)


def test_free_fall_accelerates_at_g():
    plant = plant_from_airframe(FX450)
    x = hover_state(FX450, plant)
    x[N_BODY:] = 0.0
    states = integrate(x, 1e-3, *_inputs(1000, np.zeros(4)), plant.prm, plant.r_pos,
                       plant.r_axis, plant.r_spin)
    # with quadratic drag: v = sqrt(g/k) tanh(t sqrt(g k)), k = C_d_z / m
    k = FX450.C_d_z / FX450.mass
    v_term = np.sqrt(GRAVITY / k)
    assert states[-1, 5] == pytest.approx(v_term * np.tanh(np.sqrt(GRAVITY * k)), rel=1e-9)
    assert states[-1, 2] == pytest.approx(np.log(np.cosh(np.sqrt(GRAVITY * k))) / k, rel=1e-9)
    nodrag = plant_from_airframe(airframe_from_dict({**FX450.to_dict(), 'drag': {}}))
    states = integrate(x, 1e-3, *_inputs(1000, np.zeros(4)), nodrag.prm, nodrag.r_pos,
                       nodrag.r_axis, nodrag.r_spin)
    assert states[-1, 5] == pytest.approx(GRAVITY, rel=1e-12)
    assert states[-1, 2] == pytest.approx(0.5 * GRAVITY, rel=1e-9)


def test_pure_yaw_command_produces_no_roll_or_pitch():
    plant = plant_from_airframe(FX450)
    x = hover_state(FX450, plant)
    w_h = hover_speed(FX450)
    # CCW rotors 1, 2 faster, CW 3, 4 slower with the same total thrust: a pure yaw torque
    dw2 = 0.05 * w_h**2
    w = np.sqrt(w_h**2 + dw2 * np.array([1.0, 1.0, -1.0, -1.0]))
    x[N_BODY:] = w
    states = integrate(x, 1e-3, *_inputs(2000, w), plant.prm, plant.r_pos, plant.r_axis,
                       plant.r_spin)
    r = states[:, 12]
    assert r[-1] > 0.5   # CCW reaction torque yaws the nose right (+z FRD)
    np.testing.assert_allclose(states[:, 10:12], 0.0, atol=1e-10)
    q = states[-1, 6:10]
    np.testing.assert_allclose(q[1:3], 0.0, atol=1e-10)  # rotation about z only
    np.testing.assert_allclose(states[:, 2], 0.0, atol=1e-9)  # thrust unchanged


def _spinning_body():
    frame = _kernel_body({
        'name': 'tumbler', 'mass': 1.0,
        'inertia': {'J_xx': 0.01, 'J_yy': 0.02, 'J_zz': 0.025},
        'propulsion': {'c_T': 1e-6, 'c_M': 1e-8, 'C_r': 1000.0, 'w_b': 0.0, 'T_m': 0.05},
        'rotor': [{'x': 0.1, 'y': 0.0, 'direction': 'ccw'}]})
    plant = plant_from_airframe(frame)
    x = np.zeros(plant.n_state)
    x[6] = 1.0
    x[10:13] = [1.0, 0.3, 2.0]  # near the unstable intermediate axis: a real tumble
    return frame, plant, x


def _world_momentum(states, j):
    out = []
    for s in states:
        w, x, y, z = s[6:10]
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        out.append(r @ (j * s[10:13]))
    return np.array(out)


def test_torque_free_spin_conserves_momentum_and_energy():
    _, plant, x = _spinning_body()
    states = integrate(x, 1e-3, *_inputs(5000, np.zeros(1)), plant.prm, plant.r_pos,
                       plant.r_axis, plant.r_spin)
    j = plant.prm[2:5]
    h = _world_momentum(states, j)
    np.testing.assert_allclose(h, np.broadcast_to(h[0], h.shape), atol=1e-9)
    energy = 0.5 * np.sum(j * states[:, 10:13] ** 2, axis=1)
    np.testing.assert_allclose(energy, energy[0], rtol=1e-9)
    assert np.ptp(states[:, 10]) > 0.1  # the body does tumble (the test is not trivial)


def test_rk4_converges_at_fourth_order():
    _, plant, x = _spinning_body()
    x[N_BODY] = 300.0  # rotor lag and gyroscopic coupling in play too
    args = (plant.prm, plant.r_pos, plant.r_axis, plant.r_spin)
    t_end = 2.0

    def final(dt):
        n = round(t_end / dt)
        return integrate(x, dt, *_inputs(n, np.array([800.0])), *args)[-1]

    ref = final(1e-4)
    errors = [np.linalg.norm(final(dt)[6:13] - ref[6:13]) for dt in (0.02, 0.01, 0.005)]
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 12) & (ratios < 20)), (errors, ratios)


def test_gyroscopic_torque_matches_000_eq_1_18():
    frame = _kernel_body({
        'name': 'one', 'mass': 1.0, 'inertia': {'J_xx': 0.01, 'J_yy': 0.01, 'J_zz': 0.02},
        'propulsion': {'c_T': 0.0 + 1e-9, 'c_M': 1e-12, 'C_r': 1000.0, 'w_b': 0.0, 'T_m': 0.05,
                       'J_r': 1e-4},
        'rotor': [{'x': 0.0, 'y': 0.0, 'direction': 'ccw'}]})
    plant = plant_from_airframe(frame)
    x = np.zeros(plant.n_state)
    x[6] = 1.0
    x[11] = 2.0         # pitch rate q
    x[N_BODY] = 500.0   # CCW rotor speed
    dx = _deriv(plant, x)
    # G_a = J_r (w x e3) w_rotor for a CCW rotor: (J_r q w_rotor, -J_r p w_rotor, 0)
    assert dx[10] * 0.01 == pytest.approx(1e-4 * 2.0 * 500.0, rel=1e-9)
    # a CCW rotor's reaction torque yaws the body nose-right (+z FRD, E000-03)
    assert dx[12] == pytest.approx(1e-12 * 500.0**2 / 0.02, rel=1e-6)


def test_body_drag_opposes_air_relative_velocity():
    plant = plant_from_airframe(FX450)
    x = hover_state(FX450, plant)
    x[3] = 10.0
    dx = _deriv(plant, x)
    assert dx[3] == pytest.approx(-FX450.C_d_x * 100.0 / FX450.mass, rel=1e-9)
    wind = np.array([10.0, 0.0, 0.0])
    dx2 = np.empty_like(x)
    z = np.zeros(3)
    derivative(x, x[N_BODY:], wind, z, z, plant.prm, plant.r_pos, plant.r_axis, plant.r_spin,
               dx2)
    assert dx2[3] == pytest.approx(0.0, abs=1e-12)  # moving with the wind: no drag
