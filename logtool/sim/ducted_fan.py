"""Open-loop plant of the ducted-fan UAV of 003 (digest §4.5-4.7, eqs. 1-40..1-43), body FRD.

Forces: fan -k_fan Omega^2 e3 (1-19); fuselage drag (1-20); momentum drag -V' rho S [u, v, 0]
(1-30); vanes F_i = k_delta V_e^2 delta_i, F = [F4 - F2, F1 - F3, 0] (1-34, 1-35).
Moments: fan -k_q Omega^2 e3; fuselage l_a e3 x F_aero (1-21); lip C_duct rho R [v|v|, -u|u|, 0]
(1-31); vanes [-l1 (F1 - F3), l1 (F4 - F2), l2 sum F] (1-36); fan gyro J_fan Omega [-q, p, 0]
(1-38); flap V_e^2 phi0 d_af + V_e Omega d_ds about z (1-39, off unless asked: E003-09 finds the
d_ds term implausibly large). V_e and V' from momentum theory (1-16, 1-17) with the axial inflow
V_0 = -w_r. Not modelled: duct lift/drag L, D of (1-22)-(1-29) (003 gives no duct airfoil data).
The fan speed follows its command with the lag T_m of the airframe (0.05 s when not given:
003 gives none). Vanes are clipped to +-delta_max.

State: [p (3) m NED, v (3) m/s NED, q (4) w-x-y-z, w (3) rad/s FRD, Omega rad/s].
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D
from logtool.airframe import Airframe, AirframeError
from logtool.sim.rigid_body import GRAVITY, dcm, quat_rate

_KEYS: Final = ('sigma_d', 'rho', 'R', 'k_fan', 'k_q', 'C_D_x', 'C_D_y', 'C_D_z', 'S_x', 'S_y',
                'S_z', 'l_a', 'C_duct', 'J_fan', 'd_af', 'd_ds')
_VANE_KEYS: Final = ('k_delta', 'l_1', 'l_2', 'delta_max')
# parameter vector layout
(D_M, D_G, D_JX, D_JY, D_JZ, D_SIG, D_RHO, D_R, D_KFAN, D_KQ, D_CDX, D_CDY, D_CDZ, D_SX, D_SY,
 D_SZ, D_LA, D_CDUCT, D_JFAN, D_DAF, D_DDS, D_KD, D_L1, D_L2, D_DMAX, D_TM, D_PHI0,
 D_FLAP) = range(28)
N_DF: Final = 28


def ducted_fan_params(frame: Airframe, *, phi0: float = 0.0, flap: bool = False,
                      g: float = GRAVITY) -> Float1D:
    """Pack the [ducted_fan] table of an airframe file (see dfuav003.toml) for the kernel.

    Raises:
        AirframeError: A key of [ducted_fan] or [ducted_fan.vanes] is missing.
    """
    table = frame.extra.get('ducted_fan')
    vanes = table.get('vanes') if isinstance(table, dict) else None
    missing = [k for k in _KEYS if not isinstance(table, dict) or k not in table]
    missing += [f'vanes.{k}' for k in _VANE_KEYS if not isinstance(vanes, dict) or k not in vanes]
    frame.require(('J_xx', 'J_yy', 'J_zz'), purpose='the ducted-fan model')
    if missing:
        msg = f'airframe {frame.name!r}: [ducted_fan] lacks {", ".join(missing)}'
        raise AirframeError(msg)
    values = [frame.mass, g, frame.J_xx, frame.J_yy, frame.J_zz, *(table[k] for k in _KEYS),
              *(vanes[k] for k in _VANE_KEYS), frame.T_m or 0.05, phi0, float(flap)]
    return np.array(values, dtype=np.float64)


@njit(cache=True, nogil=True)
def exit_velocity(thrust: float, v0: float, sigma_d: float, rho: float, area: float) -> float:
    """Return the duct exit velocity V_e [m/s] of 003 eq. 1-16 for fan thrust [N], inflow V_0."""
    return 0.5 * v0 + math.sqrt(0.25 * v0 * v0 + max(thrust, 0.0) / (sigma_d * rho * area))


@njit(cache=True, nogil=True)
def df_derivative(x: np.ndarray, omega_cmd: float, delta: np.ndarray, wind: np.ndarray,
                  d: np.ndarray, dx: np.ndarray) -> None:
    """Write dx/dt of the ducted-fan state x for fan command [rad/s] and vanes delta [rad]."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = dcm(x[6], x[7], x[8], x[9])
    vrx, vry, vrz = x[3] - wind[0], x[4] - wind[1], x[5] - wind[2]
    u = r00 * vrx + r10 * vry + r20 * vrz
    v = r01 * vrx + r11 * vry + r21 * vrz
    w = r02 * vrx + r12 * vry + r22 * vrz
    p, q, r = x[10], x[11], x[12]
    fan = x[13]
    rho, area = d[D_RHO], math.pi * d[D_R] ** 2
    t_fan = d[D_KFAN] * fan * fan
    v0 = -w
    ve = exit_velocity(t_fan, v0, d[D_SIG], rho, area)
    sig = d[D_SIG]
    vind = (0.5 * sig - 1.0) * v0 + math.sqrt((0.5 * v0 * sig) ** 2
                                             + max(t_fan, 0.0) * sig / (rho * area))
    dm = d[D_DMAX]
    f = np.empty(4)
    for i in range(4):
        f[i] = d[D_KD] * ve * ve * min(max(delta[i], -dm), dm)
    fax = -0.5 * rho * d[D_CDX] * d[D_SX] * u * abs(u)
    fay = -0.5 * rho * d[D_CDY] * d[D_SY] * v * abs(v)
    faz = -0.5 * rho * d[D_CDZ] * d[D_SZ] * w * abs(w)
    fx = fax - vind * rho * area * u + f[3] - f[1]
    fy = fay - vind * rho * area * v + f[0] - f[2]
    fz = faz - t_fan
    la = d[D_LA]
    mx = -la * fay + d[D_CDUCT] * rho * d[D_R] * v * abs(v) - d[D_L1] * (f[0] - f[2]) \
        - d[D_JFAN] * fan * q
    my = la * fax - d[D_CDUCT] * rho * d[D_R] * u * abs(u) + d[D_L1] * (f[3] - f[1]) \
        + d[D_JFAN] * fan * p
    mz = -d[D_KQ] * fan * fan + d[D_L2] * (f[0] + f[1] + f[2] + f[3])
    if d[D_FLAP] > 0:
        mz += ve * ve * d[D_PHI0] * d[D_DAF] + ve * fan * d[D_DDS]
    m = d[D_M]
    dx[0], dx[1], dx[2] = x[3], x[4], x[5]
    dx[3] = (r00 * fx + r01 * fy + r02 * fz) / m
    dx[4] = (r10 * fx + r11 * fy + r12 * fz) / m
    dx[5] = (r20 * fx + r21 * fy + r22 * fz) / m + d[D_G]
    quat_rate(x, dx)
    jx, jy, jz = d[D_JX], d[D_JY], d[D_JZ]
    dx[10] = (mx + (jy - jz) * q * r) / jx
    dx[11] = (my + (jz - jx) * r * p) / jy
    dx[12] = (mz + (jx - jy) * p * q) / jz
    dx[13] = (omega_cmd - fan) / d[D_TM]


@njit(cache=True, nogil=True)
def _df_loop(x0: np.ndarray, dt: float, omega_cmd: np.ndarray, delta: np.ndarray,
             wind: np.ndarray, d: np.ndarray) -> np.ndarray:
    n = omega_cmd.shape[0]
    nx = x0.shape[0]
    out = np.empty((n + 1, nx))
    x = x0.copy()
    work = np.empty((5, nx))
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    out[0] = x
    for k in range(n):
        df_derivative(x, omega_cmd[k], delta[k], wind[k], d, k1)
        xt[:] = x + 0.5 * dt * k1
        df_derivative(xt, omega_cmd[k], delta[k], wind[k], d, k2)
        xt[:] = x + 0.5 * dt * k2
        df_derivative(xt, omega_cmd[k], delta[k], wind[k], d, k3)
        xt[:] = x + dt * k3
        df_derivative(xt, omega_cmd[k], delta[k], wind[k], d, k4)
        x += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        x[6:10] /= math.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2 + x[9] ** 2)
        out[k + 1] = x
    return out


def hover_fan_speed(frame: Airframe) -> float:
    """Return the model hover fan speed sqrt(m g / k_fan) [rad/s] (1348.5 for 003, E003-08)."""
    d = ducted_fan_params(frame)
    return math.sqrt(d[D_M] * d[D_G] / d[D_KFAN])


def simulate_ducted_fan(frame: Airframe, t: Float1D, fan_speed: Float1D, vanes: Float2D, *,
                        wind: Float2D | None = None, phi0: float = 0.0, flap: bool = False,
                        x0: Float1D | None = None) -> Float2D:
    """Integrate the ducted fan open loop with RK4; return states, shape (len(t), 14).

    Args:
        frame: Airframe with a [ducted_fan] table (fixtures/airframes/dfuav003.toml).
        t: Uniform time grid [s].
        fan_speed: Fan speed command [rad/s], shape (len(t) - 1,).
        vanes: Vane deflections delta_1..4 [rad], shape (len(t) - 1, 4).
        wind: NED wind [m/s], shape (len(t) - 1, 3); default none.
        phi0, flap: Flap torque of eq. 1-39 (phi0 is not given in 003; off by default).
        x0: Initial state (default: level at rest, fan at its first command).
    """
    d = ducted_fan_params(frame, phi0=phi0, flap=flap)
    n = len(t) - 1
    if x0 is None:
        x0 = np.zeros(14)
        x0[6] = 1.0
        x0[13] = fan_speed[0]
    wind = np.zeros((n, 3)) if wind is None else np.ascontiguousarray(wind, dtype=np.float64)
    return _df_loop(np.asarray(x0, dtype=np.float64), float(t[1] - t[0]),
                    np.ascontiguousarray(fan_speed, dtype=np.float64),
                    np.ascontiguousarray(vanes, dtype=np.float64), wind, d)
