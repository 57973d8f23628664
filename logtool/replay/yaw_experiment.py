"""Closed-loop replay experiments: paper 001's yaw disturbance test (section 3, Fig. 7).

001 gives no airframe data (E001-17), so the yaw channel is simulated as the single axis its
controllers act on: J_z psi'' = u_a + w0 1(t >= t_on) + n(t), with the yaw torque u_a produced by
a first-order actuator (tilt servos, time constant `tau_act`) saturated at `u_max`, the nozzle
torque w0 = -12.56 N m (digest 2.4) switched on at 10 s and Gaussian white torque noise of
variance 25 N^2 m^2 from t = 0 (digest 2.10, "presumably a torque disturbance with sigma = 5").
The quadrotor simulator (logtool.sim) cannot carry this experiment: a quad-X's reaction torque
(c_M w^2 differences) is two orders of magnitude below 12.56 N m.

The LADRC laws are logtool.control.ladrc's (ladrc_step, leso_update); the PID baseline is 001's
own, which no other module holds. Controllers on the yaw angle. 001 tunes none of them
numerically; their bandwidths are set so that the undisturbed 20 deg yaw step settles (2 %) in
the times of 001's Fig. 6: 1.6 s for LADRC and MC-LADRC, 3.7 s for PID (`paper_bandwidth`);
the LESO runs at omega_o = 5 omega_c.
* 'pid': parallel PID, J (k_p e + k_i int e + k_d e'), poles (s + omega_c)^3;
* 'ladrc': TD + LESO (omega_o) + LSEF (Gao: k_p = omega_c^2 / b, k_d = 2 omega_c / b), eq. (37);
* 'mc-ladrc': the same with the known nozzle torque w0 in the LESO and the law, eqs. (41)/(42).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from logtool._typing import Float1D
from logtool.control.ladrc import ladrc_step, leso_update

CONTROLLERS = ('pid', 'ladrc', 'mc-ladrc')
FIG6_SETTLING_S = {'pid': 3.7, 'ladrc': 1.6, 'mc-ladrc': 1.6}   # 001 Fig. 6, digest 2.10
OBSERVER_RATIO = 5.0


@njit(cache=True)
def _yaw_loop(kind: int, dt: float, n: int, j_z: float, tau_act: float, u_max: float,
              w_true: np.ndarray, w_known: np.ndarray, ref: np.ndarray, omega_c: float,
              omega_o: float, r_td: float, h_td: float) -> np.ndarray:
    """Simulate n steps; kind 0 PID, 1 LADRC, 2 MC-LADRC. Returns (n, 3): psi, r, u_applied."""
    out = np.empty((n, 3))
    psi = 0.0
    rate = 0.0
    ua = 0.0
    b = 1.0 / j_z
    beta = np.array([3.0 * omega_o, 3.0 * omega_o**2, omega_o**3])
    z = np.zeros(3)
    v = np.zeros(2)
    integ = 0.0
    kp, kd = omega_c**2 / b, 2.0 * omega_c / b
    pk, pi, pd = 3.0 * omega_c**2, omega_c**3, 3.0 * omega_c
    a_act = dt / (tau_act + dt)
    for k in range(n):
        w0 = w_known[k] if kind == 2 else 0.0
        if kind == 0:
            e = ref[k] - psi
            integ += e * dt
            u = min(max(j_z * (pk * e + pi * integ - pd * rate), -u_max), u_max)
        else:
            u = ladrc_step(v, z, ref[k], w0, r_td, h_td, b, kp, kd, -u_max, u_max, dt)
        if kind != 0:
            leso_update(z, psi, u, w0, beta, b, dt)  # observer sees the commanded u (001 2.9)
        out[k, 0] = psi
        out[k, 1] = rate
        out[k, 2] = ua
        ua += a_act * (u - ua)
        acc = (ua + w_true[k]) / j_z
        psi += dt * rate + 0.5 * dt * dt * acc
        rate += dt * acc
    return out


@dataclass(frozen=True, slots=True)
class YawDisturbanceResult:
    """One controller's response: yaw psi [rad] on t [s]; peak deviation [deg] and recovery [s]."""

    controller: str
    omega_c: float
    t: Float1D
    psi: Float1D
    torque: Float1D
    peak_deg: float
    recovery_s: float


def _kind(controller: str) -> int:
    try:
        return CONTROLLERS.index(controller)
    except ValueError:
        msg = f'unknown controller {controller!r}; choose from {CONTROLLERS}'
        raise ValueError(msg) from None


def step_settling_time(controller: str, omega_c: float, *, step_deg: float = 20.0,
                       duration: float = 12.0, dt: float = 0.001, j_z: float = 4.0,
                       tau_act: float = 0.04, u_max: float = 40.0) -> float:
    """2 % settling time [s] of an undisturbed yaw step of step_deg [deg] (001 Fig. 6 set-up)."""
    n = round(duration / dt)
    ref = np.full(n, np.radians(step_deg))
    zero = np.zeros(n)
    out = _yaw_loop(_kind(controller), dt, n, j_z, tau_act, u_max, zero, zero, ref, omega_c,
                    OBSERVER_RATIO * omega_c, 50.0, 0.01)
    outside = np.nonzero(np.abs(out[:, 0] - ref) > 0.02 * abs(ref[0]))[0]
    return float((outside[-1] + 1) * dt) if len(outside) else 0.0


def paper_bandwidth(controller: str, **axis: float) -> float:
    """Smallest omega_c [rad/s] whose step settles within 001's Fig. 6 time.

    A log-spaced scan from 0.2 rad/s, then bisection inside the first bracket; saturation can
    make the settling time non-monotonic at high bandwidth, which the scan never reaches.

    Raises:
        ValueError: No bandwidth up to 40 rad/s meets the settling time.
    """
    target = FIG6_SETTLING_S[controller]
    grid = np.geomspace(0.2, 40.0, 49)
    prev = grid[0]
    for w in grid:
        if step_settling_time(controller, w, **axis) <= target:
            lo, hi = prev, w
            break
        prev = w
    else:
        msg = f'{controller}: no bandwidth <= 40 rad/s settles within {target} s'
        raise ValueError(msg)
    for _ in range(30):
        mid = np.sqrt(lo * hi)
        if step_settling_time(controller, mid, **axis) > target:
            lo = mid
        else:
            hi = mid
    return float(hi)


def yaw_disturbance_test(controller: str, *, w0: float = -12.56, t_on: float = 10.0,
                         noise_variance: float = 25.0, duration: float = 16.0,
                         dt: float = 0.001, j_z: float = 20.0, tau_act: float = 0.04,
                         u_max: float = 60.0, omega_c: float | None = None,
                         seed: int = 0) -> YawDisturbanceResult:
    """Run 001's yaw disturbance test for one controller (hover, yaw reference 0).

    Args:
        w0: Nozzle torque [N m] switched on at t_on [s]. noise_variance: white torque noise
            [N^2 m^2] per step of dt [s]. j_z [kg m^2], tau_act [s], u_max [N m]: the yaw axis;
            001 gives none (E001-17); 20 kg m^2 is an estimate for a 3 m beam carrying two
            end motors and a spray tank, 60 N m for two tilted auxiliary rotors.
        omega_c: Controller bandwidth [rad/s]; None tunes it to 001's Fig. 6 settling time
            (`paper_bandwidth`). The LESO bandwidth is OBSERVER_RATIO omega_c.

    Returns:
        Peak |psi| after t_on [deg] and recovery time [s]: from t_on to the last exit from the
        band 2 x max |psi| over the 5 s before t_on (the pre-disturbance noise envelope).
    """
    kind = _kind(controller)
    if omega_c is None:
        omega_c = paper_bandwidth(controller, dt=dt, j_z=j_z, tau_act=tau_act, u_max=u_max)
    n = round(duration / dt)
    t = np.arange(n) * dt
    rng = np.random.default_rng(seed)
    step = np.where(t >= t_on, w0, 0.0)
    w_true = step + rng.normal(0.0, np.sqrt(noise_variance), n)
    out = _yaw_loop(kind, dt, n, j_z, tau_act, u_max, w_true, step, np.zeros(n), omega_c,
                    OBSERVER_RATIO * omega_c, 50.0, 0.01)
    psi = out[:, 0]
    pre = (t >= t_on - 5.0) & (t < t_on)
    band = 2.0 * np.max(np.abs(psi[pre]))
    after = t >= t_on
    outside = np.nonzero(after & (np.abs(psi) > band))[0]
    recovery = float(t[outside[-1]] - t_on) if len(outside) else 0.0
    return YawDisturbanceResult(controller, omega_c, t, psi, out[:, 2],
                                float(np.degrees(np.max(np.abs(psi[after])))), recovery)
