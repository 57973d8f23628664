"""6-DOF multirotor rigid body with rotor lag, integrated by RK4 (numba kernels on float arrays).

Model (000 eqs. 1-14..1-19, 002 eqs. 2.6-2.10, 3.4-3.5; world NED, body FRD, q w-x-y-z body->NED):

    p' = v
    v' = g e3 + R (F_rot + F_drag) / m + f_ext / m
    q' = 0.5 q * [0, w]
    J w' = tau_rot + tau_drag + tau_ext - w x (J w) - w x h_r - sum_i J_r s_i w_i' a_i
    w_i' = (w_ss_i - w_i) / T_m                                   (000 eq. 3-27)
           (T_m down = prm[P_TM_DOWN] while the rotor slows; T_m by default)

with per rotor i (thrust axis a_i, body; spin s_i = +1 for CCW seen from above):
T_i = c_T w_i^2 along a_i, reaction torque -s_i c_M w_i^2 a_i, rotor momentum
h_r = sum_i J_r s_i w_i a_i (gyroscopic torque -w x h_r, equal to 000 eq. 1-18 / 002 eq. 2.9 with
the body axis, E002-01), F_drag = -C_d (.) v_b|v_b| on the air-relative body velocity (000 eq. 1-15,
the 1/m made explicit as in eq. 2-1), tau_drag = -C_dm w|w| (000 eq. 1-17).
Below the ground plane z = prm[P_GROUND] (NED; inf = none) a spring-damper pushes up and the
horizontal and angular velocities are damped (a crash's impact shows in the specific force).

State layout x: [p(3), v(3), q(4), w(3), rotor speeds(n)]. Parameter vector: see `P_*` indices.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numba import njit

from logtool.geodesy import STANDARD_GRAVITY

P_MASS: Final = 0
P_G: Final = 1
P_JXX: Final = 2
P_JYY: Final = 3
P_JZZ: Final = 4
P_CT: Final = 5
P_CM: Final = 6
P_TM: Final = 7
P_JR: Final = 8
P_CDX: Final = 9
P_CDY: Final = 10
P_CDZ: Final = 11
P_CDM: Final = 12
P_GROUND: Final = 13  # NED z [m] of a flat ground (inf: no ground)
P_TM_DOWN: Final = 14  # motor time constant when slowing down [s] (T_m: symmetric)
N_PARAMS: Final = 15
# ground contact per unit mass: spring [1/s^2], damping [1/s], horizontal and angular damping [1/s]
GROUND_K: Final = 900.0
GROUND_C: Final = 60.0
GROUND_FRICTION: Final = 5.0
N_BODY: Final = 13  # p, v, q, w
GRAVITY: Final = STANDARD_GRAVITY
MAX_ROTORS: Final = 16
UNIT_GAIN: Final = np.ones((MAX_ROTORS, 2))  # nominal rotors (a numba compile-time constant)


@njit(cache=True, nogil=True)
def dcm(qw: float, qx: float, qy: float, qz: float) -> tuple[float, ...]:
    """Return the body -> NED rotation matrix of a unit quaternion, row-major (9 floats)."""
    return (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy),
            2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx),
            2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy))


@njit(cache=True, nogil=True)
def quat_rate(x: np.ndarray, dx: np.ndarray) -> None:
    """Write q' = 0.5 q * [0, w] (x[6:10] = q w-x-y-z, x[10:13] = w [rad/s]) into dx[6:10]."""
    qw, qx, qy, qz, p, q, r = x[6], x[7], x[8], x[9], x[10], x[11], x[12]
    dx[6] = 0.5 * (-qx * p - qy * q - qz * r)
    dx[7] = 0.5 * (qw * p + qy * r - qz * q)
    dx[8] = 0.5 * (qw * q + qz * p - qx * r)
    dx[9] = 0.5 * (qw * r + qx * q - qy * p)


@njit(cache=True, nogil=True)
def derivative(x: np.ndarray, w_ss: np.ndarray, wind: np.ndarray, f_ext: np.ndarray,
               tau_ext: np.ndarray, prm: np.ndarray, r_pos: np.ndarray, r_axis: np.ndarray,
               r_spin: np.ndarray, dx: np.ndarray) -> None:
    """Write dx/dt of state x into dx (every rotor at its nominal c_T, c_M); see `derivative_g`."""
    derivative_g(x, w_ss, wind, f_ext, tau_ext, prm, r_pos, r_axis, r_spin, UNIT_GAIN, dx)


@njit(cache=True, nogil=True)
def derivative_g(x: np.ndarray, w_ss: np.ndarray, wind: np.ndarray, f_ext: np.ndarray,
                 tau_ext: np.ndarray, prm: np.ndarray, r_pos: np.ndarray, r_axis: np.ndarray,
                 r_spin: np.ndarray, r_gain: np.ndarray, dx: np.ndarray) -> None:
    """Write dx/dt of state x into dx, rotor i's thrust and drag torque scaled by r_gain[i].

    Args:
        x: State [p m, v m/s (NED), q (w-x-y-z), w rad/s (FRD), rotor speeds rad/s].
        w_ss: Steady-state rotor speeds [rad/s] commanded (C_r sigma + w_b), shape (n,).
        wind: Wind velocity [m/s] in NED, shape (3,).
        f_ext: External force [N] in NED, shape (3,).
        tau_ext: External torque [N m] in FRD, shape (3,).
        prm: Parameters, see P_* indices.
        r_pos: Rotor positions [m] FRD, shape (n, 3).
        r_axis: Unit thrust axes (FRD), shape (n, 3).
        r_spin: +1 CCW / -1 CW seen from above, shape (n,).
        r_gain: Per-rotor factors (thrust c_T, drag torque c_M), shape (>= n, 2): c_T spread,
            a damaged propeller; 1 is nominal.
        dx: Output, same shape as x.
    """
    n = r_spin.shape[0]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = dcm(x[6], x[7], x[8], x[9])
    p, q, r = x[10], x[11], x[12]
    ct, cm, tm, jr = prm[P_CT], prm[P_CM], prm[P_TM], prm[P_JR]
    fx = fy = fz = 0.0
    tx = ty = tz = 0.0
    hx = hy = hz = 0.0
    for i in range(n):
        wi = x[N_BODY + i]
        wdot = (w_ss[i] - wi) / (tm if w_ss[i] >= wi else prm[P_TM_DOWN])
        dx[N_BODY + i] = wdot
        thrust = ct * r_gain[i, 0] * wi * wi
        ax, ay, az = r_axis[i, 0], r_axis[i, 1], r_axis[i, 2]
        fix, fiy, fiz = thrust * ax, thrust * ay, thrust * az
        fx += fix
        fy += fiy
        fz += fiz
        px, py, pz = r_pos[i, 0], r_pos[i, 1], r_pos[i, 2]
        s = r_spin[i]
        # reaction + spin-up torque (002 eq. 3.5)
        react = -s * (cm * r_gain[i, 1] * wi * wi + jr * wdot)
        tx += py * fiz - pz * fiy + react * ax
        ty += pz * fix - px * fiz + react * ay
        tz += px * fiy - py * fix + react * az
        hx += jr * s * wi * ax
        hy += jr * s * wi * ay
        hz += jr * s * wi * az
    # air-relative velocity in body
    vrx, vry, vrz = x[3] - wind[0], x[4] - wind[1], x[5] - wind[2]
    ub = r00 * vrx + r10 * vry + r20 * vrz
    vb = r01 * vrx + r11 * vry + r21 * vrz
    wb = r02 * vrx + r12 * vry + r22 * vrz
    fx -= prm[P_CDX] * ub * abs(ub)
    fy -= prm[P_CDY] * vb * abs(vb)
    fz -= prm[P_CDZ] * wb * abs(wb)
    m = prm[P_MASS]
    gx = gy = gz = 0.0  # ground contact acceleration [m/s^2] NED
    jxx, jyy, jzz = prm[P_JXX], prm[P_JYY], prm[P_JZZ]
    depth = x[2] - prm[P_GROUND]
    if depth > 0.0:
        gz = min(-(GROUND_K * depth + GROUND_C * x[5]), 0.0)  # pushes up, never pulls
        gx, gy = -GROUND_FRICTION * x[3], -GROUND_FRICTION * x[4]
        tx -= GROUND_FRICTION * jxx * p
        ty -= GROUND_FRICTION * jyy * q
        tz -= GROUND_FRICTION * jzz * r
    dx[0], dx[1], dx[2] = x[3], x[4], x[5]
    dx[3] = (r00 * fx + r01 * fy + r02 * fz + f_ext[0]) / m + gx
    dx[4] = (r10 * fx + r11 * fy + r12 * fz + f_ext[1]) / m + gy
    dx[5] = (r20 * fx + r21 * fy + r22 * fz + f_ext[2]) / m + prm[P_G] + gz
    quat_rate(x, dx)
    cdm = prm[P_CDM]
    # J w' = tau - w x (J w) - w x h
    tx += tau_ext[0] - cdm * p * abs(p) - ((jzz - jyy) * q * r + (q * hz - r * hy))
    ty += tau_ext[1] - cdm * q * abs(q) - ((jxx - jzz) * r * p + (r * hx - p * hz))
    tz += tau_ext[2] - cdm * r * abs(r) - ((jyy - jxx) * p * q + (p * hy - q * hx))
    dx[10] = tx / jxx
    dx[11] = ty / jyy
    dx[12] = tz / jzz


@njit(cache=True, nogil=True)
def rk4_step(x: np.ndarray, dt: float, w_ss: np.ndarray, wind: np.ndarray, f_ext: np.ndarray,
             tau_ext: np.ndarray, prm: np.ndarray, r_pos: np.ndarray, r_axis: np.ndarray,
             r_spin: np.ndarray, work: np.ndarray) -> None:
    """Advance x in place by one classical RK4 step of dt [s] (inputs held), renormalise q.

    Args:
        x: State, updated in place.
        dt: Step [s].
        w_ss, wind, f_ext, tau_ext, prm, r_pos, r_axis, r_spin: As in `derivative`.
        work: Scratch, shape (5, len(x)).
    """
    rk4_step_g(x, dt, w_ss, wind, f_ext, tau_ext, prm, r_pos, r_axis, r_spin, UNIT_GAIN, work)


@njit(cache=True, nogil=True)
def rk4_step_g(x: np.ndarray, dt: float, w_ss: np.ndarray, wind: np.ndarray, f_ext: np.ndarray,
               tau_ext: np.ndarray, prm: np.ndarray, r_pos: np.ndarray, r_axis: np.ndarray,
               r_spin: np.ndarray, r_gain: np.ndarray, work: np.ndarray) -> None:
    """`rk4_step` with per-rotor thrust / drag-torque factors r_gain (see `derivative_g`)."""
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    nx = x.shape[0]
    derivative_g(x, w_ss, wind, f_ext, tau_ext, prm, r_pos, r_axis, r_spin, r_gain, k1)
    for j in range(nx):
        xt[j] = x[j] + 0.5 * dt * k1[j]
    derivative_g(xt, w_ss, wind, f_ext, tau_ext, prm, r_pos, r_axis, r_spin, r_gain, k2)
    for j in range(nx):
        xt[j] = x[j] + 0.5 * dt * k2[j]
    derivative_g(xt, w_ss, wind, f_ext, tau_ext, prm, r_pos, r_axis, r_spin, r_gain, k3)
    for j in range(nx):
        xt[j] = x[j] + dt * k3[j]
    derivative_g(xt, w_ss, wind, f_ext, tau_ext, prm, r_pos, r_axis, r_spin, r_gain, k4)
    for j in range(nx):
        x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    norm = np.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2 + x[9] ** 2)
    for j in range(6, 10):
        x[j] /= norm


@njit(cache=True, nogil=True)
def specific_force(x: np.ndarray, dx: np.ndarray, g: float, out: np.ndarray) -> None:
    """Write the accelerometer's specific force [m/s^2] in FRD, R^T (v' - g e3), into out."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = dcm(x[6], x[7], x[8], x[9])
    ax, ay, az = dx[3], dx[4], dx[5] - g
    out[0] = r00 * ax + r10 * ay + r20 * az
    out[1] = r01 * ax + r11 * ay + r21 * az
    out[2] = r02 * ax + r12 * ay + r22 * az


@njit(cache=True, nogil=True)
def integrate(x0: np.ndarray, dt: float, w_ss: np.ndarray, wind: np.ndarray, f_ext: np.ndarray,
              tau_ext: np.ndarray, prm: np.ndarray, r_pos: np.ndarray, r_axis: np.ndarray,
              r_spin: np.ndarray) -> np.ndarray:
    """Integrate open loop with per-step inputs; return the states, shape (n_steps + 1, len(x0)).

    Args:
        x0: Initial state.
        dt: Step [s].
        w_ss: Steady-state rotor speeds [rad/s] per step, shape (n_steps, n_rotors).
        wind, f_ext: NED wind [m/s] and force [N] per step, shape (n_steps, 3).
        tau_ext: FRD torque [N m] per step, shape (n_steps, 3).
        prm, r_pos, r_axis, r_spin: As in `derivative`.
    """
    n_steps = w_ss.shape[0]
    out = np.empty((n_steps + 1, x0.shape[0]))
    x = x0.copy()
    work = np.empty((5, x0.shape[0]))
    out[0] = x
    for k in range(n_steps):
        rk4_step(x, dt, w_ss[k], wind[k], f_ext[k], tau_ext[k], prm, r_pos, r_axis, r_spin, work)
        out[k + 1] = x
    return out
