"""LADRC and MC-LADRC of paper 001: fhan TD (31)-(32), LESO (33)/(41), LSEF (37)/(42).

* TD (eq. 31, corrected to Han's 2nd-order form, E001-11): v1' = v2, v2' = fhan(v1 - v0, v2, r, h).
* fhan (eq. 32, sgn(y) restored, E001-12): d = r h, d0 = h d, y = x1 + h x2,
  a0 = sqrt(d^2 + 8 r |y|), a = x2 + (a0 - d)/2 sgn(y) if |y| > d0 else x2 + y/h,
  fhan = -r sgn(a) if |a| > d else -r a / d.
* LESO (eq. 33; with the known disturbance w0 of eq. 41, units made consistent, E001-14):
  e = y - z1, z1' = z2 + b1 e, z2' = z3 + b2 e + b (u + w0), z3' = b3 e; (s + omega_o)^3 gives
  b1 = 3 w_o, b2 = 3 w_o^2, b3 = w_o^3 (eq. 36).
* LSEF (eq. 37 / 42): u0 = k_p (v1 - z1) + k_d (v2 - z2), u = u0 - z3 / b - w0. Here k_p, k_d
  carry 1/b (E001-13); Gao's rule gives k_p = w_c^2 / b, k_d = 2 w_c / b.

LADRC is MC-LADRC with w0 = 0. Discretised by forward Euler in the per-tick order of digest
section 2.9 (TD, LESO output from the previous step, LSEF, saturation, LESO update with the applied
u and w0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D


@njit(cache=True)
def fhan(x1: float, x2: float, r: float, h: float) -> float:
    """Han's time-optimal synthesis function (eq. 32, corrected E001-12) [unit of x1 / s^2]."""
    d = r * h
    d0 = h * d
    y = x1 + h * x2
    if abs(y) > d0:
        a0 = np.sqrt(d * d + 8.0 * r * abs(y))
        a = x2 + 0.5 * (a0 - d) * np.sign(y)
    else:
        a = x2 + y / h
    if abs(a) > d:
        return -r * np.sign(a)
    return -r * a / d


@njit(cache=True)
def td_update(v: np.ndarray, v0: float, r: float, h: float, dt: float) -> None:
    """Advance the TD state v = [v1, v2] in place towards the reference v0 by dt [s]."""
    f = fhan(v[0] - v0, v[1], r, h)
    v[0] += dt * v[1]
    v[1] += dt * f


@njit(cache=True)
def leso_update(z: np.ndarray, y: float, u: float, w0: float, beta: np.ndarray, b: float,
                dt: float) -> None:
    """Advance the LESO state z = [y_hat, y'_hat, f_hat] in place by dt [s]."""
    e = y - z[0]
    z0 = z[0] + dt * (z[1] + beta[0] * e)
    z1 = z[1] + dt * (z[2] + beta[1] * e + b * (u + w0))
    z[2] += dt * beta[2] * e
    z[0] = z0
    z[1] = z1


@njit(cache=True)
def td_run(v0: np.ndarray, r: float, h: float, dt: float, v: np.ndarray) -> np.ndarray:
    """Run the TD over a reference signal; returns (n, 2): v1, v2 (after each update)."""
    out = np.empty((v0.shape[0], 2))
    for k in range(v0.shape[0]):
        td_update(v, v0[k], r, h, dt)
        out[k, 0] = v[0]
        out[k, 1] = v[1]
    return out


@njit(cache=True)
def leso_run(y: np.ndarray, u: np.ndarray, w0: np.ndarray, beta: np.ndarray, b: float,
             dt: float, z: np.ndarray) -> np.ndarray:
    """Run the LESO over signals; returns (n, 3): z1, z2, z3 before each update."""
    out = np.empty((y.shape[0], 3))
    for k in range(y.shape[0]):
        out[k, :] = z
        leso_update(z, y[k], u[k], w0[k], beta, b, dt)
    return out


@njit(cache=True)
def lsef(v: np.ndarray, z: np.ndarray, w0: float, b: float, kp: float, kd: float, umin: float,
         umax: float) -> float:
    """LSEF (37)/(42) with saturation: u = k_p (v1 - z1) + k_d (v2 - z2) - z3 / b - w0."""
    u = kp * (v[0] - z[0]) + kd * (v[1] - z[1]) - z[2] / b - w0
    return min(max(u, umin), umax)


@njit(cache=True)
def ladrc_step(v: np.ndarray, z: np.ndarray, v0: float, w0: float, r: float, h: float,
               b: float, kp: float, kd: float, umin: float, umax: float, dt: float) -> float:
    """One tick of a (MC-)LADRC channel up to the command (digest 2.9 steps 1-3).

    Advances the TD towards v0 and returns the saturated u; the caller then runs
    `leso_update(z, y, u_applied, w0, beta, b, dt)` with the input the plant really got.
    """
    td_update(v, v0, r, h, dt)
    return lsef(v, z, w0, b, kp, kd, umin, umax)


@njit(cache=True)
def ladrc_run(v0: np.ndarray, y: np.ndarray, w0: np.ndarray, u_applied: np.ndarray,
              use_applied: bool, r: float, h: float, beta: np.ndarray, b: float, kp: float,
              kd: float, umin: float, umax: float, dt: float, v: np.ndarray,
              z: np.ndarray) -> np.ndarray:
    """Run one (MC-)LADRC channel; returns (n, 6): u, z1, z2, z3, v1, v2."""
    n = y.shape[0]
    out = np.empty((n, 6))
    for k in range(n):
        u = ladrc_step(v, z, v0[k], w0[k], r, h, b, kp, kd, umin, umax, dt)
        out[k, 0] = u
        out[k, 1] = z[0]
        out[k, 2] = z[1]
        out[k, 3] = z[2]
        out[k, 4] = v[0]
        out[k, 5] = v[1]
        ua = u_applied[k] if use_applied else u
        leso_update(z, y[k], ua, w0[k], beta, b, dt)
    return out


@dataclass(frozen=True, slots=True)
class TrackingDifferentiator:
    """Han TD: speed factor r [unit/s^2] (max |v2'|), filter factor h [s] (h >= dt)."""

    r: float
    h: float
    state: Float1D = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (self.r > 0 and self.h > 0):
            msg = f'TD needs r > 0 and h > 0, got r={self.r}, h={self.h}'
            raise ValueError(msg)
        object.__setattr__(self, 'state', np.zeros(2))

    def reset(self, v0: float = 0.0) -> None:
        """Start at rest at the reference value v0."""
        self.state[:] = (v0, 0.0)

    def run(self, v0: Float1D, dt: float) -> Float2D:
        """Track the reference v0 (shape (n,)) every dt [s]; returns (n, 2): v1, v2."""
        return td_run(np.ascontiguousarray(v0, dtype=np.float64), self.r, self.h, float(dt),
                      self.state)


@dataclass(frozen=True, slots=True)
class Leso:
    """Linear extended state observer: bandwidth omega_o [rad/s], input gain b [y''/u]."""

    omega_o: float
    b: float
    state: Float1D = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.omega_o > 0 or not np.isfinite(self.b) or self.b == 0:
            msg = f'LESO needs omega_o > 0 and b != 0, got {self.omega_o}, {self.b}'
            raise ValueError(msg)
        object.__setattr__(self, 'state', np.zeros(3))

    @property
    def beta(self) -> Float1D:
        """Gains (beta1, beta2, beta3) = (3 w_o, 3 w_o^2, w_o^3) [1/s, 1/s^2, 1/s^3]."""
        w = self.omega_o
        return np.array([3.0 * w, 3.0 * w * w, w**3])

    def error_matrix(self) -> Float2D:
        """A_e of eq. (35); its eigenvalues are all -omega_o (eq. 36)."""
        b1, b2, b3 = self.beta
        return np.array([[-b1, 1.0, 0.0], [-b2, 0.0, 1.0], [-b3, 0.0, 0.0]])

    def reset(self, y0: float = 0.0, ydot0: float = 0.0) -> None:
        """Initialise to the first measurement with zero disturbance."""
        self.state[:] = (y0, ydot0, 0.0)

    def run(self, y: Float1D, u: Float1D, dt: float, w0: Float1D | None = None) -> Float2D:
        """Observe y with the applied u and known disturbance w0 [u unit]; returns (n, 3)."""
        yy = np.ascontiguousarray(y, dtype=np.float64)
        ww = np.zeros_like(yy) if w0 is None else np.ascontiguousarray(w0, dtype=np.float64)
        return leso_run(yy, np.ascontiguousarray(u, dtype=np.float64), ww, self.beta, self.b,
                        float(dt), self.state)


@dataclass(frozen=True, slots=True)
class Ladrc:
    """One (MC-)LADRC channel: TD + LESO + LSEF gains k_p, k_d (carrying 1/b) + u limits."""

    td: TrackingDifferentiator
    leso: Leso
    k_p: float
    k_d: float
    u_min: float = -np.inf
    u_max: float = np.inf

    def __post_init__(self) -> None:
        if not (self.k_p > 0 and self.k_d > 0 and self.u_min < self.u_max):
            msg = f'LADRC needs k_p, k_d > 0 and u_min < u_max, got {self}'
            raise ValueError(msg)

    @classmethod
    def from_bandwidth(cls, omega_o: float, omega_c: float, b: float, r: float, h: float,
                       u_min: float = -np.inf, u_max: float = np.inf) -> Ladrc:
        """Gao's rule: k_p = w_c^2 / b, k_d = 2 w_c / b; LESO (s + w_o)^3; TD (r, h)."""
        return cls(TrackingDifferentiator(r, h), Leso(omega_o, b), omega_c**2 / b,
                   2.0 * omega_c / b, u_min, u_max)

    def reset(self, y0: float = 0.0, ydot0: float = 0.0) -> None:
        """Initialise TD at y0 and the LESO to the first measurement."""
        self.td.reset(y0)
        self.leso.reset(y0, ydot0)

    def run(self, v0: Float1D, y: Float1D, dt: float, w0: Float1D | None = None,
            u_applied: Float1D | None = None) -> dict[str, Float1D]:
        """Run over reference v0 and measurement y; w0 = known disturbance (None -> LADRC).

        Returns:
            'u', 'z1', 'z2', 'f_hat' (z3, [y unit/s^2]), 'v1', 'v2'.
        """
        vv, yy = (np.ascontiguousarray(a, dtype=np.float64) for a in (v0, y))
        ww = np.zeros_like(yy) if w0 is None else np.ascontiguousarray(w0, dtype=np.float64)
        use = u_applied is not None
        ua = np.ascontiguousarray(u_applied if use else np.zeros_like(yy), dtype=np.float64)
        out = ladrc_run(vv, yy, ww, ua, use, self.td.r, self.td.h, self.leso.beta, self.leso.b,
                        self.k_p, self.k_d, self.u_min, self.u_max, float(dt), self.td.state,
                        self.leso.state)
        return dict(zip(('u', 'z1', 'z2', 'f_hat', 'v1', 'v2'), out.T, strict=True))


def nozzle_torque(n5: Float1D, n6: Float1D, q_flow: float, disc_radius: float = 0.04,
                  rho: float = 1000.0, k_m3: float = 0.0) -> Float1D:
    """Known nozzle disturbance w0 [N m] of 001 section 2.4, as printed (k_pest = 2 pi r Q rho/60).

    Args:
        n5, n6: Nozzle speeds [r/min]. q_flow: pump flow per nozzle [m^3/s].
        disc_radius: Disc radius r [m]; rho: liquid density [kg/m^3]; k_m3 [N m/(r/min)^2].

    With n = 20 000 r/min, Q = 7.5e-5 m^3/s, r = 0.04 m and k_m3 omitted this reproduces the
    paper's w0 = -12.56 N m (digest 2.4, computed).
    """
    k_pest = 2.0 * np.pi * disc_radius * q_flow * rho / 60.0
    n5, n6 = np.asarray(n5, dtype=np.float64), np.asarray(n6, dtype=np.float64)
    return -k_m3 * (n5**2 + n6**2) - k_pest * (n5 + n6)
