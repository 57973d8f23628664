"""Open-loop plant of the in-line tilt-rotor of 001 (digest §2.3-2.4), body FRD.

001 uses X_b along the beam and Z_b up; here x_F = Y_b (forward), y_F = X_b (along the beam),
z_F = -Z_b (a proper rotation, so cross products carry over). Rotors 2 and 3 tilt by alpha about
the beam (body y): thrust axis [-sin a, 0, -cos a], which is R_x(alpha) of eq. 3 in FRD. The
rigid-body kernel supplies thrust moments (10), reaction torques (11) and rotor gyro (12) along
the tilted axes; this module adds, per step,

* the servo tilt reaction (13), -J_ilt (alpha''_2 + alpha''_3) about the beam, and the tilt
  gyroscopic torque (14), J_gyro2 sum_i (s_i n_i a_i) x (alpha'_i e_beam);
* the optional centrifugal-nozzle torque (15)-(20): anti-torque and pesticide torque w0 about
  Z_b (k_pest = 2 pi r Q rho / 60 as printed, logtool.control.ladrc.nozzle_torque) and the nozzle
  gyro term -J_gyro3 sum [0, 0, n_i] x Omega as printed (E001-05), nozzle speeds in r/min.

Limitation: one c_T / c_M for all four rotors (001 allows k_f1 != k_f2). Tilt servos are ideal
(alpha follows its command; rates by finite differences).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D
from logtool.airframe import Airframe, AirframeError
from logtool.control.ladrc import nozzle_torque
from logtool.sim.rigid_body import rk4_step
from logtool.sim.rotors import plant_from_airframe

TILTING = (1, 2)  # 0-based indices of rotors 2 and 3


@dataclass(frozen=True, slots=True)
class Nozzles:
    """Centrifugal nozzles 5 and 6 (both CCW), switched on at t_on [s].

    Attributes:
        speed_rpm: Nozzle speed [r/min]; flow: pump flow per nozzle [m^3/s].
        disc_radius: [m]; rho: liquid density [kg/m^3]; k_m3: anti-torque [N m/(r/min)^2].
        j_gyro3: Nozzle gyro coefficient [kg m^2 per r/min]; t_on: switch-on time [s].
    """

    speed_rpm: float = 20000.0
    flow: float = 7.5e-5
    disc_radius: float = 0.04
    rho: float = 1000.0
    k_m3: float = 0.0
    j_gyro3: float = 0.0
    t_on: float = 0.0

    @property
    def w0(self) -> float:
        """Return the known yaw disturbance w0 [N m] about 001's Z_b (up)."""
        n = np.array([self.speed_rpm])
        return float(nozzle_torque(n, n, self.flow, self.disc_radius, self.rho, self.k_m3)[0])


@njit(cache=True, nogil=True)
def tilt_step_torque(x: np.ndarray, alpha: np.ndarray, alpha_d: np.ndarray, alpha_dd: np.ndarray,
                     nozzle_on: bool, w0_frd: float, n_noz: float, j_gyro3: float, j_ilt: float,
                     j_gyro2: float, r_spin: np.ndarray, axis: np.ndarray,
                     tau: np.ndarray) -> None:
    """Set the thrust axes of rotors 2, 3 to alpha [rad] and write the extra torque [N m FRD].

    Args:
        x: State (rigid_body layout); alpha, alpha_d, alpha_dd: tilts [rad], rates [rad/s] and
            accelerations [rad/s^2] of rotors 2 and 3, shape (2,).
        nozzle_on: Whether the nozzles run; w0_frd: their yaw torque [N m] about FRD z;
            n_noz: nozzle speed [r/min]; j_gyro3, j_ilt, j_gyro2: coefficients of (16), (13), (14).
        r_spin: Rotor spins; axis: thrust axes (n, 3), rows 1 and 2 updated; tau: output (3,).
    """
    tau[:] = 0.0
    for j in range(2):
        i = 1 + j
        axis[i, 0], axis[i, 1], axis[i, 2] = -np.sin(alpha[j]), 0.0, -np.cos(alpha[j])
        h = r_spin[i] * x[13 + i]
        # (14): (s n a) x (alpha' e_y) = s n alpha' (-a_z, 0, a_x) since a_y = 0
        tau[0] += j_gyro2 * h * (-axis[i, 2] * alpha_d[j])
        tau[2] += j_gyro2 * h * (axis[i, 0] * alpha_d[j])
    tau[1] -= j_ilt * (alpha_dd[0] + alpha_dd[1])   # (13), about the beam
    if nozzle_on:
        tau[2] += w0_frd
        # (16) as printed: -J3 sum [0, 0, n] x Omega with [0, 0, 1]_001 = -e_z (FRD)
        tau[0] += -j_gyro3 * 2.0 * n_noz * x[11]
        tau[1] -= -j_gyro3 * 2.0 * n_noz * x[10]


@njit(cache=True, nogil=True)
def _tilt_loop(x0: np.ndarray, dt: float, w_ss: np.ndarray, alpha: np.ndarray,
               alpha_d: np.ndarray, alpha_dd: np.ndarray, nozzle_on: np.ndarray, w0_frd: float,
               n_noz: float, j_gyro3: float, j_ilt: float, j_gyro2: float, prm: np.ndarray,
               r_pos: np.ndarray, r_axis: np.ndarray, r_spin: np.ndarray) -> np.ndarray:
    n_steps = w_ss.shape[0]
    out = np.empty((n_steps + 1, x0.shape[0]))
    x = x0.copy()
    axis = r_axis.copy()
    work = np.empty((5, x0.shape[0]))
    zero = np.zeros(3)
    tau = np.zeros(3)
    out[0] = x
    for k in range(n_steps):
        tilt_step_torque(x, alpha[k], alpha_d[k], alpha_dd[k], nozzle_on[k], w0_frd, n_noz,
                         j_gyro3, j_ilt, j_gyro2, r_spin, axis, tau)
        rk4_step(x, dt, w_ss[k], zero, zero, tau, prm, r_pos, axis, r_spin, work)
        out[k + 1] = x
    return out


def simulate_tiltrotor(frame: Airframe, t: Float1D, rotor_speed: Float2D, tilt: Float2D, *,
                       nozzles: Nozzles | None = None, j_ilt: float = 0.0,
                       j_gyro2: float | None = None, x0: Float1D | None = None) -> Float2D:
    """Integrate the tilt-rotor open loop; return states (len(t), 17) as in rigid_body.

    Args:
        frame: A four-rotor airframe in 001's order (rotors 2 and 3 tilt).
        t: Uniform time grid [s].
        rotor_speed: Commanded steady rotor speeds [rad/s], shape (len(t) - 1, 4).
        tilt: Tilt angles alpha_2, alpha_3 [rad], shape (len(t) - 1, 2).
        nozzles: Nozzle disturbance, or None for none.
        j_ilt: Servo tilt reaction coefficient [kg m^2]; j_gyro2: tilt gyro coefficient
            [kg m^2] (default: the airframe's J_r).
        x0: Initial state (default: level at rest, rotors at their first command).

    Raises:
        AirframeError: Not four rotors, or a simulation parameter is missing.
    """
    if frame.n_rotors != 4:
        msg = f'airframe {frame.name!r}: the 001 tilt-rotor has 4 rotors, not {frame.n_rotors}'
        raise AirframeError(msg)
    plant = plant_from_airframe(frame)
    dt = float(t[1] - t[0])
    w_ss = np.ascontiguousarray(rotor_speed, dtype=np.float64)
    alpha = np.ascontiguousarray(tilt, dtype=np.float64)
    alpha_d = np.gradient(alpha, dt, axis=0)
    alpha_dd = np.gradient(alpha_d, dt, axis=0)
    if x0 is None:
        x0 = np.zeros(plant.n_state)
        x0[6] = 1.0
        x0[13:] = w_ss[0]
    noz = nozzles or Nozzles(t_on=np.inf)
    on = t[:-1] >= noz.t_on
    jr = frame.J_r or 0.0
    return _tilt_loop(np.asarray(x0, dtype=np.float64), dt, w_ss, alpha, alpha_d, alpha_dd, on,
                      -noz.w0, noz.speed_rpm, noz.j_gyro3, j_ilt,
                      jr if j_gyro2 is None else j_gyro2, plant.prm, plant.r_pos, plant.r_axis,
                      plant.r_spin)


def effectiveness_001(alpha2: float, alpha3: float, *, kf: float, km: float, l1: float,
                      l2: float, l3: float, l4: float) -> Float2D:
    """Return 001's corrected eq. 22 A(alpha) in FRD (rows F_x..M_z, columns n_1^2..n_4^2).

    Args:
        alpha2, alpha3: Tilt angles [rad]; kf [N/(rad/s)^2], km [N m/(rad/s)^2] for all rotors;
        l1..l4: the offsets L_1..L_4 of 001 eq. 5 [m].
    """
    s2, c2, s3, c3 = np.sin(alpha2), np.cos(alpha2), np.sin(alpha3), np.cos(alpha3)
    a = np.array([
        [0, 0, 0, 0],
        [0, -kf * s2, -kf * s3, 0],
        [kf, kf * c2, kf * c3, kf],
        [0, l1 * kf * s2, l1 * kf * s3, 0],
        [l4 * kf, l3 * kf * c2 - km * s2, km * s3 - l3 * kf * c3, -l4 * kf],
        [-km, km * c2 + l3 * kf * s2, -km * c3 - l3 * kf * s3, km],
    ], dtype=np.float64)
    p = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # 001 body -> FRD
    return np.vstack([p @ a[:3], p @ a[3:]])

