"""Saturated cascaded PID of notes 002 (position P, velocity PID, attitude P, rate PID).

Equations (002, corrected readings of the digest §3.4/§3.6 and errata E002-04/E002-09):

* position P (4.13)/(4.18): v_d = K_p (p_d - p) + v_ff (per axis; a zero mask drops the P term);
* velocity PID (4.14)-(4.17): e_vh = sat_gd(v_h - v_hd, a1),
  theta_hd = sat_gd(g^-1 A_psi^-1 (K_vhp e + K_vhi int e + K_vhd de/dt - a_ff), a2), with an
  optional acceleration feed-forward a_ff (the p''_d of the PD form 4.9; zero gives 4.16);
* altitude (4.19)-(4.21): e_vz = sat_gd(v_z - v_zd, a3),
  f_d = m (g + k_vzp e + k_vzi int e + k_vzd de/dt - a_ff,z), divided by cos(phi) cos(theta)
  when `tilt_compensation` (an addition to 002 that PX4 also makes), then clamped to
  [f_min, f_max] with the sat_gd form of E002-04 (not the symmetric (4.22), E002-09);
* attitude P (5.2): w_d = -K_theta (theta - theta_d) + w_ff (yaw error wrapped to [-pi, pi]);
* rate PID (5.5): e_w = sat_gd(w - w_d, a9), tau_d = sat_gd(-K_wp e - K_wi int e - K_wd de/dt, a10);
  or, with RateGains law='px4', PX4's RateControl on the same gains (logtool.control.px4_rate).

Integrators act on the saturated errors (002 §3.8) and are clamped; derivatives are first-order
low-pass filtered. The kernels are numba functions on float arrays, so a replay or simulation loop
compiled with numba can call them: gains are frozen dataclasses packed once with `pack()`, state
is a float array created by `init_state()` and updated in place. No pandas, no FlightLog.
Units: SI (m, m/s, rad, rad/s, N, N m).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Final

import numpy as np
from numba import njit

from logtool._typing import Float1D
from logtool.control.indi import biquad, butter2_into
from logtool.control.px4_rate import P4_STATE, px4_rate_step

# packed gain vector layout
G_KP_H, G_KP_Z = 0, 1
G_VKP_H, G_VKI_H, G_VKD_H, G_VKP_Z, G_VKI_Z, G_VKD_Z = 2, 3, 4, 5, 6, 7
G_A1, G_A2, G_A3, G_FMIN, G_FMAX, G_VIMAX_H, G_VIMAX_Z, G_TILTCOMP, G_MASS, G_G = range(8, 18)
G_KATT = 18          # 3 values: roll, pitch, yaw [1/s]
G_RKP, G_RKI, G_RKD = 21, 24, 27   # 3 values each
G_A9, G_A10 = 30, 31
G_RIMAX = 32         # 3 values [N m]
G_DCUT_V, G_DCUT_R = 35, 36
G_LAW = 37           # rate law: 0 = 002 eq. 5.5, 1 = PX4's RateControl (RateGains.law)
N_GAINS: Final = 38
# state layout (S_P4..: the PX4 law's integrator state, D filter coefficients and states, and
# the previous rate)
S_VI, S_VE, S_VD, S_RI, S_RE, S_RD, S_INIT = 0, 3, 6, 9, 12, 15, 18
S_P4 = 19                 # P4_STATE values: px4_rate_step's state
S_P4C = S_P4 + P4_STATE   # 5: the D filter's biquad coefficients
S_P4F = S_P4C + 5         # 6: its two states per axis
S_P4W = S_P4F + 6         # 3: the previous rate
N_STATE: Final = S_P4W + 3
RATE_LAWS: Final = ('002', 'px4')
# reference vector layout for `cascade_step`
R_POS, R_VFF, R_MASK, R_YAW, R_ATT_ADD, R_RATE_ADD, R_AFF = 0, 3, 6, 9, 10, 13, 16
N_REF: Final = 19
# output vector layout of `cascade_step`
O_VEL_SP, O_EULER_SP, O_RATE_SP, O_FORCE, O_TORQUE = 0, 3, 6, 9, 10
N_OUT: Final = 13


@dataclass(frozen=True, slots=True)
class PositionGains:
    """Position P loop, 002 eqs. 4.13/4.18. kp_h, kp_z [1/s]."""

    kp_h: float = 0.8
    kp_z: float = 1.0


@dataclass(frozen=True, slots=True)
class VelocityGains:
    """Velocity PID, 002 eqs. 4.14-4.21.

    Attributes:
        kp_h, ki_h, kd_h: Horizontal gains [1/s, 1/s^2, 1].
        kp_z, ki_z, kd_z: Vertical gains [1/s, 1/s^2, 1].
        a1: Horizontal velocity-error saturation [m/s].
        a2: Tilt-setpoint saturation [rad].
        a3: Vertical velocity-error saturation [m/s].
        f_min, f_max: Thrust clamp [N].
        i_max_h, i_max_z: Integrator authority [m/s^2].
        tilt_compensation: Divide f_d by cos(phi) cos(theta).
        mass: Vehicle mass [kg] the loop assumes; g: gravity [m/s^2].
        d_cutoff_hz: Derivative low-pass cut-off [Hz].
    """

    mass: float
    f_max: float
    kp_h: float = 1.2
    ki_h: float = 0.3
    kd_h: float = 0.05
    kp_z: float = 3.0
    ki_z: float = 1.0
    kd_z: float = 0.0
    a1: float = 3.0
    a2: float = 0.45
    a3: float = 2.0
    f_min: float = 0.0
    i_max_h: float = 2.0
    i_max_z: float = 4.0
    tilt_compensation: bool = True
    g: float = 9.80665
    d_cutoff_hz: float = 5.0


@dataclass(frozen=True, slots=True)
class AttitudeGains:
    """Attitude P loop, 002 eq. 5.2: k = [roll, pitch, yaw] [1/s]."""

    k: tuple[float, float, float] = (4.0, 4.0, 2.5)


@dataclass(frozen=True, slots=True)
class RateGains:
    """Rate PID, 002 eq. 5.5, per axis [roll, pitch, yaw].

    Attributes:
        kp: [N m s/rad]; ki: [N m/rad]; kd: [N m s^2/rad].
        a9: Rate-error saturation [rad/s]; a10: torque saturation [N m].
        i_max: Integrator authority [N m] per axis.
        d_cutoff_hz: Derivative low-pass cut-off [Hz].
        law: '002' (eq. 5.5: D on the saturated error, first-order D filter, saturated
            output) or 'px4' (PX4 v1.12+ RateControl, logtool.control.px4_rate: D on the
            measured rate's derivative through a 2nd-order low-pass at d_cutoff_hz, the
            integrator's i_factor, no error or output saturation; the same P, I, D and
            i_max in N m units), the law a simulated PX4 flight flies.
    """

    kp: tuple[float, float, float]
    ki: tuple[float, float, float]
    kd: tuple[float, float, float]
    a9: float = 3.0
    a10: float = 1.0
    i_max: tuple[float, float, float] = (0.2, 0.2, 0.1)
    d_cutoff_hz: float = 30.0
    law: str = '002'

    def __post_init__(self) -> None:
        if self.law not in RATE_LAWS:
            msg = f'RateGains.law must be one of {RATE_LAWS}, got {self.law!r}'
            raise ValueError(msg)


@dataclass(frozen=True, slots=True)
class CascadeGains:
    """All gains of the cascade; `pack()` gives the float vector the kernels take."""

    velocity: VelocityGains
    rate: RateGains
    position: PositionGains = field(default_factory=PositionGains)
    attitude: AttitudeGains = field(default_factory=AttitudeGains)

    def pack(self) -> Float1D:
        """Return the packed gain vector (layout: the G_* indices of this module)."""
        g = np.zeros(N_GAINS)
        p, v, a, r = self.position, self.velocity, self.attitude, self.rate
        g[G_KP_H], g[G_KP_Z] = p.kp_h, p.kp_z
        g[G_VKP_H:G_VKD_Z + 1] = [v.kp_h, v.ki_h, v.kd_h, v.kp_z, v.ki_z, v.kd_z]
        g[G_A1:G_G + 1] = [v.a1, v.a2, v.a3, v.f_min, v.f_max, v.i_max_h, v.i_max_z,
                           float(v.tilt_compensation), v.mass, v.g]
        g[G_KATT:G_KATT + 3] = a.k
        g[G_RKP:G_RKP + 3], g[G_RKI:G_RKI + 3], g[G_RKD:G_RKD + 3] = r.kp, r.ki, r.kd
        g[G_A9], g[G_A10] = r.a9, r.a10
        g[G_RIMAX:G_RIMAX + 3] = r.i_max
        g[G_DCUT_V], g[G_DCUT_R] = v.d_cutoff_hz, r.d_cutoff_hz
        g[G_LAW] = float(RATE_LAWS.index(r.law))
        return g

    def to_dict(self) -> dict[str, dict[str, object]]:
        """Return the gains as nested plain dictionaries (for truth.json)."""
        return {'position': asdict(self.position), 'velocity': asdict(self.velocity),
                'attitude': asdict(self.attitude), 'rate': asdict(self.rate)}


def init_state() -> Float1D:
    """Return a fresh controller state (integrators zero, derivative filters unprimed)."""
    return np.zeros(N_STATE)


@njit(cache=True, nogil=True)
def sat_gd(u: np.ndarray, a: float) -> None:
    """Direction-preserving saturation of 002 in place: scale u so that max |u_i| <= a."""
    m = 0.0
    for i in range(u.shape[0]):
        m = max(m, abs(u[i]))
    if m > a:
        k = a / m
        for i in range(u.shape[0]):
            u[i] *= k


@njit(cache=True, nogil=True)
def _alpha(dt: float, cutoff_hz: float) -> float:
    return dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))


@njit(cache=True, nogil=True)
def position_step(g: np.ndarray, pos: np.ndarray, pos_sp: np.ndarray, vel_ff: np.ndarray,
                  mask: np.ndarray, vel_sp: np.ndarray) -> None:
    """Write the velocity setpoint [m/s NED] v_d = mask K_p (p_d - p) + v_ff (002 eq. 4.13/4.18)."""
    for i in range(3):
        k = g[G_KP_H] if i < 2 else g[G_KP_Z]
        vel_sp[i] = mask[i] * k * (pos_sp[i] - pos[i]) + vel_ff[i]


@njit(cache=True, nogil=True)
def velocity_step(g: np.ndarray, s: np.ndarray, vel: np.ndarray, vel_sp: np.ndarray,
                  acc_ff: np.ndarray, yaw: float, tilt_cos: float, dt: float,
                  out: np.ndarray) -> None:
    """Velocity PID (002 eqs. 4.14-4.21): write [roll_d rad, pitch_d rad, f_d N] into out.

    Args:
        g: Packed gains; s: controller state (updated).
        vel, vel_sp: Velocity and its setpoint [m/s NED].
        acc_ff: Acceleration feed-forward [m/s^2 NED] (the p''_d of 002 eq. 4.9; 0 in 4.16).
        yaw: Current yaw [rad]; tilt_cos: cos(roll) cos(pitch) for tilt compensation.
        dt: Controller period [s].
    """
    e = np.empty(2)
    e[0], e[1] = vel[0] - vel_sp[0], vel[1] - vel_sp[1]
    sat_gd(e, g[G_A1])
    ez = np.empty(1)
    ez[0] = vel[2] - vel_sp[2]
    sat_gd(ez, g[G_A3])
    errs = (e[0], e[1], ez[0])
    alpha = _alpha(dt, g[G_DCUT_V])
    u = np.empty(3)
    for i in range(3):
        ei = errs[i]
        kp = g[G_VKP_H] if i < 2 else g[G_VKP_Z]
        ki = g[G_VKI_H] if i < 2 else g[G_VKI_Z]
        kd = g[G_VKD_H] if i < 2 else g[G_VKD_Z]
        imax = g[G_VIMAX_H] if i < 2 else g[G_VIMAX_Z]
        if s[S_INIT] == 0.0:
            s[S_VE + i] = ei
        d_raw = (ei - s[S_VE + i]) / dt
        s[S_VD + i] += alpha * (d_raw - s[S_VD + i])
        s[S_VE + i] = ei
        if ki > 0.0:
            s[S_VI + i] = min(max(s[S_VI + i] + ei * dt, -imax / ki), imax / ki)
        u[i] = kp * ei + ki * s[S_VI + i] + kd * s[S_VD + i] - acc_ff[i]
    sy, cy = math.sin(yaw), math.cos(yaw)
    th = np.empty(2)
    th[0] = (sy * u[0] - cy * u[1]) / g[G_G]   # A_psi^-1 u / g (002 eq. 4.16)
    th[1] = (cy * u[0] + sy * u[1]) / g[G_G]
    sat_gd(th, g[G_A2])
    f = g[G_MASS] * (g[G_G] + u[2])
    if g[G_TILTCOMP] > 0.0:
        f /= max(tilt_cos, 0.5)
    mid = 0.5 * (g[G_FMIN] + g[G_FMAX])
    half = 0.5 * (g[G_FMAX] - g[G_FMIN])
    out[0], out[1] = th[0], th[1]
    out[2] = mid + min(max(f - mid, -half), half)   # E002-04 clamp to [f_min, f_max]


@njit(cache=True, nogil=True)
def attitude_step(g: np.ndarray, euler: np.ndarray, euler_sp: np.ndarray, rate_ff: np.ndarray,
                  rate_sp: np.ndarray) -> None:
    """Attitude P (002 eq. 5.2): rate_sp = -K (euler - euler_sp) + rate_ff [rad/s], yaw wrapped."""
    for i in range(3):
        err = euler[i] - euler_sp[i]
        if i == 2:
            err = (err + math.pi) % (2.0 * math.pi) - math.pi
        rate_sp[i] = -g[G_KATT + i] * err + rate_ff[i]


@njit(cache=True, nogil=True)
def rate_step(g: np.ndarray, s: np.ndarray, omega: np.ndarray, rate_sp: np.ndarray, dt: float,
              tau: np.ndarray) -> None:
    """Rate PID (002 eq. 5.5): write the torque setpoint [N m FRD] into tau.

    Args:
        g: Packed gains; s: controller state (updated).
        omega: Measured body rates [rad/s]; rate_sp: their setpoint [rad/s].
        dt: Controller period [s].
    """
    if g[G_LAW] == 1.0:
        _px4_rate(g, s, omega, rate_sp, dt, tau)
        return
    e = np.empty(3)
    for i in range(3):
        e[i] = omega[i] - rate_sp[i]
    sat_gd(e, g[G_A9])
    alpha = _alpha(dt, g[G_DCUT_R])
    for i in range(3):
        if s[S_INIT] == 0.0:
            s[S_RE + i] = e[i]
        s[S_RD + i] += alpha * ((e[i] - s[S_RE + i]) / dt - s[S_RD + i])
        s[S_RE + i] = e[i]
        ki = g[G_RKI + i]
        if ki > 0.0:
            lim = g[G_RIMAX + i] / ki
            s[S_RI + i] = min(max(s[S_RI + i] + e[i] * dt, -lim), lim)
        tau[i] = -(g[G_RKP + i] * e[i] + ki * s[S_RI + i] + g[G_RKD + i] * s[S_RD + i])
    sat_gd(tau, g[G_A10])


@njit(cache=True, nogil=True)
def _px4_rate(g: np.ndarray, s: np.ndarray, omega: np.ndarray, rate_sp: np.ndarray, dt: float,
              tau: np.ndarray) -> None:
    """PX4 v1.12+ RateControl (px4_rate_step) with the packed gains in N m units: the rate
    derivative differenced, then low-passed at G_DCUT_R (2nd order; off at or above Nyquist)."""
    if s[S_INIT] == 0.0:
        fs = 1.0 / dt
        fc = g[G_DCUT_R]
        if 0.0 < fc < 0.5 * fs:
            butter2_into(fc, fs, s[S_P4C:S_P4C + 5])
        else:
            s[S_P4C:S_P4C + 5] = 0.0
            s[S_P4C] = 1.0   # pass-through
        s[S_P4:S_P4 + P4_STATE] = 0.0
        s[S_P4F:S_P4F + 6] = 0.0
        for i in range(3):
            s[S_P4W + i] = omega[i]
    gains = np.empty((4, 3))
    lim = np.empty(3)
    wdot = np.empty(3)
    for i in range(3):
        gains[0, i], gains[1, i], gains[2, i], gains[3, i] = (g[G_RKP + i], g[G_RKI + i],
                                                              g[G_RKD + i], 0.0)
        lim[i] = g[G_RIMAX + i]
        d = (omega[i] - s[S_P4W + i]) / dt
        s[S_P4W + i] = omega[i]
        wdot[i] = biquad(d, s[S_P4C:S_P4C + 5], s[S_P4F + 2 * i:S_P4F + 2 * i + 2])
    out = np.empty(12)
    px4_rate_step(s[S_P4:S_P4 + P4_STATE], omega, rate_sp, wdot, dt, False, wdot, False, gains,
                  lim, True, 0.0, out)
    for i in range(3):
        tau[i] = out[i]


@njit(cache=True, nogil=True)
def quat_to_euler_scalar(q: np.ndarray, out: np.ndarray) -> None:
    """Write ZYX Euler angles [rad] of the w-x-y-z quaternion q into out (roll, pitch, yaw)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    out[0] = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    out[1] = math.asin(min(1.0, max(-1.0, 2.0 * (w * y - z * x))))
    out[2] = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@njit(cache=True, nogil=True)
def cascade_step(g: np.ndarray, s: np.ndarray, pos: np.ndarray, vel: np.ndarray, q: np.ndarray,
                 omega: np.ndarray, ref: np.ndarray, dt: float, out: np.ndarray) -> None:
    """Run one tick of the whole cascade (002 §3.8 order) and write the N_OUT outputs.

    Args:
        g: Packed gains; s: controller state (updated in place).
        pos, vel: Estimated position [m] and velocity [m/s] NED.
        q: Estimated attitude, w-x-y-z body -> NED.
        omega: Measured body rates [rad/s] FRD.
        ref: Reference, layout R_*: position setpoint [m], velocity feed-forward [m/s], position
            mask (1 = position loop on), yaw setpoint [rad], attitude offsets [rad] added to the
            attitude setpoint, rate offsets [rad/s] added to the rate setpoint, acceleration
            feed-forward [m/s^2].
        dt: Controller period [s].
        out: Outputs, layout O_*: velocity setpoint [m/s], Euler setpoint [rad], rate setpoint
            [rad/s], thrust setpoint f_d [N], torque setpoint [N m].
    """
    euler = np.empty(3)
    quat_to_euler_scalar(q, euler)
    vel_sp = out[O_VEL_SP:O_VEL_SP + 3]
    position_step(g, pos, ref[R_POS:R_POS + 3], ref[R_VFF:R_VFF + 3], ref[R_MASK:R_MASK + 3],
                  vel_sp)
    tilt_cos = math.cos(euler[0]) * math.cos(euler[1])
    vout = np.empty(3)
    velocity_step(g, s, vel, vel_sp, ref[R_AFF:R_AFF + 3], euler[2], tilt_cos, dt, vout)
    euler_sp = out[O_EULER_SP:O_EULER_SP + 3]
    euler_sp[0] = vout[0] + ref[R_ATT_ADD]
    euler_sp[1] = vout[1] + ref[R_ATT_ADD + 1]
    euler_sp[2] = ref[R_YAW] + ref[R_ATT_ADD + 2]
    rate_sp = out[O_RATE_SP:O_RATE_SP + 3]
    attitude_step(g, euler, euler_sp, ref[R_RATE_ADD:R_RATE_ADD + 3], rate_sp)
    out[O_FORCE] = vout[2]
    rate_step(g, s, omega, rate_sp, dt, out[O_TORQUE:O_TORQUE + 3])
    s[S_INIT] = 1.0
