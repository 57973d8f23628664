"""Rotor and motor model: geometry arrays, the affine motor map and hover operating point.

Motor map (000 eq. 3-27): steady speed w_ss = C_r sigma + w_b [rad/s] for throttle sigma in [0, 1],
reached through a first-order lag T_m [s] (integrated in `rigid_body`). Thrust T = c_T w^2 [N],
reaction torque M = c_M w^2 [N m] (000 eq. 3-26).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.airframe import Airframe, AirframeError
from logtool.control.mixer import quad_x_matrix
from logtool.sim.rigid_body import GRAVITY, N_BODY, N_PARAMS

SIM_KEYS = ('J_xx', 'J_yy', 'J_zz', 'c_T', 'c_M', 'C_r', 'w_b', 'T_m')


@dataclass(frozen=True, slots=True)
class Plant:
    """Float arrays the numba kernels take, built from an Airframe.

    Attributes:
        prm: Parameter vector (see rigid_body.P_* indices).
        r_pos: Rotor positions [m] FRD, shape (n, 3).
        r_axis: Unit thrust axes FRD, shape (n, 3).
        r_spin: +1 CCW / -1 CW seen from above, shape (n,).
        C_r: Motor gain [rad/s per unit throttle].
        w_b: Motor bias [rad/s].
    """

    prm: Float1D
    r_pos: Float2D
    r_axis: Float2D
    r_spin: Float1D
    C_r: float
    w_b: float

    @property
    def n_rotors(self) -> int:
        """Return the number of rotors."""
        return int(self.r_spin.shape[0])

    @property
    def n_state(self) -> int:
        """Return the state length 13 + n_rotors."""
        return N_BODY + self.n_rotors


def plant_from_airframe(frame: Airframe, *, g: float = GRAVITY) -> Plant:
    """Build the kernel arrays; J_r, drag and C_dm default to 0 when not given; no ground.

    Raises:
        AirframeError: A parameter the simulator needs (inertia, c_T, c_M, C_r, w_b, T_m) is
            missing.
    """
    frame.require(SIM_KEYS, purpose='simulation')
    prm = np.zeros(N_PARAMS)
    prm[:] = [frame.mass, g, frame.J_xx, frame.J_yy, frame.J_zz, frame.c_T, frame.c_M,
              frame.T_m, frame.J_r or 0.0, frame.C_d_x or 0.0, frame.C_d_y or 0.0,
              frame.C_d_z or 0.0, frame.C_dm or 0.0, math.inf, frame.T_m]
    r_pos = np.array([[r.x, r.y, r.z] for r in frame.rotors], dtype=np.float64)
    r_axis = np.array([[-math.sin(r.tilt), 0.0, -math.cos(r.tilt)] for r in frame.rotors])
    r_spin = np.array([float(r.spin) for r in frame.rotors])
    return Plant(prm, r_pos, r_axis, r_spin, float(frame.C_r), float(frame.w_b))  # type: ignore[arg-type]


def quad_x_plant(frame: Airframe, *, purpose: str) -> tuple[Plant, Float2D]:
    """Return the kernel arrays and the quad-X mixer matrix M (000 eq. 3-33) of an airframe.

    Raises:
        AirframeError: A simulation parameter is missing or the rotors are not a quad-X.
    """
    plant = plant_from_airframe(frame)
    try:
        mix_m = quad_x_matrix(plant.r_pos[:, 0], plant.r_pos[:, 1], plant.r_spin)
    except ValueError as err:
        msg = f'airframe {frame.name!r}: {purpose} needs a quad-X ({err})'
        raise AirframeError(msg) from err
    return plant, mix_m


def motor_speed(sigma: np.ndarray, C_r: float, w_b: float) -> np.ndarray:
    """Return the steady rotor speed [rad/s] C_r sigma + w_b for throttle sigma in [0, 1]."""
    return C_r * np.asarray(sigma, dtype=np.float64) + w_b


def hover_speed(frame: Airframe, *, g: float = GRAVITY) -> float:
    """Return the equal-share hover rotor speed sqrt(m g / (n c_T cos tilt)) [rad/s]."""
    frame.require(('c_T',), purpose='hover speed')
    lift = sum(math.cos(r.tilt) for r in frame.rotors)
    return math.sqrt(frame.mass * g / (lift * frame.c_T))  # type: ignore[operator]


def hover_throttle(frame: Airframe, *, g: float = GRAVITY) -> float:
    """Return the hover throttle (w_h - w_b) / C_r; raise if it is not inside (0, 1)."""
    frame.require(('c_T', 'C_r', 'w_b'), purpose='hover throttle')
    sigma = (hover_speed(frame, g=g) - frame.w_b) / frame.C_r  # type: ignore[operator]
    if not 0.0 < sigma < 1.0:
        msg = (f'airframe {frame.name!r}: hover throttle {sigma:.3f} is outside (0, 1); '
               'check c_T, C_r and w_b')
        raise AirframeError(msg)
    return sigma


def hover_state(frame: Airframe, plant: Plant, *, altitude: float = 0.0) -> Float1D:
    """Return the hover state at z = -altitude [m NED], level, rotors at hover speed."""
    x = np.zeros(plant.n_state)
    x[2] = -altitude
    x[6] = 1.0
    x[N_BODY:] = hover_speed(frame)
    return x
