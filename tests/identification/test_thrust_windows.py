"""c_T from the navigation velocity by window integrals (identification.thrust._nav_rows): the
body-z momentum equation integrated over each window, checked on exact kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from identification.signals import FlightSignals
from identification.thrust import WINDOW_S, _nav_rows, _windows, fit_thrust

FS, MASS, C_T, G_LOCAL = 200.0, 1.6, 1.1e-5, 9.7912


def _kinematics(seconds: float = 40.0) -> FlightSignals:
    """Arbitrary body rates, body velocity and tilt with w from w' = f_z + q u - p v + g R33,
    m f_z = -c_T sum w_i^2 (no drag): the identity the windows integrate, whatever the rest.
    The thrust holds w near hover, within the thrust gate."""
    t = np.arange(0.0, seconds, 1.0 / FS)
    p, q = 0.3 * np.sin(1.3 * t), 0.2 * np.cos(0.7 * t)
    u, v = 2.0 * np.sin(0.2 * t), 1.0 * np.cos(0.3 * t)
    tilt = 0.2 * np.sin(0.5 * t)
    r33 = np.cos(tilt)
    f_z = -G_LOCAL * r33 * (1.0 + 0.05 * np.sin(2.1 * t)) - (q * u - p * v)
    s2 = -MASS * f_z / (4.0 * C_T)   # per rotor
    wdot = f_z + q * u - p * v + G_LOCAL * r33
    w = np.r_[0.0, np.cumsum(0.5 * (wdot[1:] + wdot[:-1]) / FS)]
    R = np.zeros((len(t), 3, 3))
    R[:, 0, 0] = 1.0
    R[:, 1, 1], R[:, 1, 2], R[:, 2, 1], R[:, 2, 2] = r33, -np.sin(tilt), np.sin(tilt), r33
    vb = np.column_stack([u, v, w])
    vel = np.einsum('nij,nj->ni', R, vb)
    omega = np.sqrt(np.repeat(s2[:, None], 4, axis=1))
    return FlightSignals(t=t, fs=FS, gyro=np.column_stack([p, q, 0 * t]),
                         accel=np.full((len(t), 3), np.nan), R=R, vel_ned=vel, v_body=vb,
                         sigma=None, omega=omega, rates={'velocity': FS, 'rotor_speed': FS},
                         omega2=omega**2, gravity=G_LOCAL,
                         gravity_note=(5e-4, 'normal gravity at the logged position'))


def test_windows_stay_inside_the_runs() -> None:
    gate = np.zeros(30, dtype=bool)
    gate[2:13] = True    # 11 samples: two 5-sample windows, ends at 7 and 12
    gate[20:24] = True   # too short
    a, b = _windows(gate, 5)
    assert a.tolist() == [2, 7] and b.tolist() == [7, 12] and gate[b].all()


def test_window_rows_give_c_t_exactly() -> None:
    sig = _kinematics()
    gate = np.ones(sig.n, dtype=bool)
    A, y, span, mean_fz, covered = _nav_rows(sig, gate, MASS, sig.omega2.sum(axis=1))
    assert span == pytest.approx(np.full(len(y), WINDOW_S))
    assert mean_fz == pytest.approx(G_LOCAL, rel=0.05) and covered.sum() == len(y) * FS
    np.testing.assert_allclose(y / A[:, 0], C_T, rtol=1e-4)


def test_fit_thrust_takes_the_navigation_route_and_its_gravity() -> None:
    """No accelerometer: c_T from the windows, to 1e-4, the local gravity named in the note."""
    sig = _kinematics()
    est, _ = fit_thrust(sig, np.ones(sig.n, dtype=bool), MASS, np.ones(4))
    assert est.identifiable, est.reason
    assert est.value == pytest.approx(C_T, rel=1e-4)
    assert est.extra['specific_force_source'] == 'the navigation velocity (window integrals)'
    assert '9.7912 m/s^2' in est.note and 'logged position' in est.note
    assert est.fit.n == (sig.n - 1) // int(FS) * int(FS)   # the samples its windows cover
