"""Control allocation: priority LP of thesis 003 (eq. 2-60), pseudo-inverse (2-57), and the
decoupling + pseudo-inverse allocation of the tilt-rotor of paper 001 (eqs. 24-28).

Priority allocation solves exactly, for an effectiveness B (m x p) of full row rank with a
one-dimensional null space n (p = m + 1, the 4-vane DFUAV: n = [1, -1, 1, -1]):

    max alpha  s.t.  B delta = nu_i + alpha nu_f,  lo <= delta <= hi,  0 <= alpha <= 1.

Every solution is delta = B+ (nu_i + alpha nu_f) + t n; each box bound is an affine bound on t in
alpha, so the feasible alpha is the intersection of pairwise half-lines (an exact O(p^2) solve, no
iterations). Among the optimal delta the one with least ||delta||_1 is returned (secondary
objective recommended by erratum E003-16, since delta is not unique). If nu_i itself is not
attainable (the case the printed procedure leaves undefined, E003-16) the largest attainable
multiple beta nu_i is allocated with alpha = 0 and status 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D

STATUS_OK, STATUS_SCALED_INDI, STATUS_INFEASIBLE = 0, 1, 2


@njit(cache=True)
def _max_alpha(p0: np.ndarray, p1: np.ndarray, nv: np.ndarray, lo: np.ndarray,
               hi: np.ndarray) -> tuple[float, float]:
    """Return (alpha_min, alpha_max) of the feasible set of delta = p0 + alpha p1 + t n."""
    p = p0.shape[0]
    la = np.empty(p)
    lc = np.empty(p)
    ua = np.empty(p)
    uc = np.empty(p)
    nl = 0
    nu = 0
    amin, amax = 0.0, 1.0
    for j in range(p):
        if abs(nv[j]) < 1e-12:
            # bound on alpha alone: lo - p0 <= alpha p1 <= hi - p0
            if abs(p1[j]) < 1e-15:
                if p0[j] < lo[j] - 1e-12 or p0[j] > hi[j] + 1e-12:
                    return 1.0, 0.0
            elif p1[j] > 0:
                amin = max(amin, (lo[j] - p0[j]) / p1[j])
                amax = min(amax, (hi[j] - p0[j]) / p1[j])
            else:
                amin = max(amin, (hi[j] - p0[j]) / p1[j])
                amax = min(amax, (lo[j] - p0[j]) / p1[j])
            continue
        a_lo = (lo[j] - p0[j]) / nv[j]
        a_hi = (hi[j] - p0[j]) / nv[j]
        c = -p1[j] / nv[j]
        if nv[j] < 0:
            a_lo, a_hi = a_hi, a_lo
        la[nl] = a_lo
        lc[nl] = c
        nl += 1
        ua[nu] = a_hi
        uc[nu] = c
        nu += 1
    for i in range(nl):
        for k in range(nu):
            dc = lc[i] - uc[k]
            rhs = ua[k] - la[i]
            if dc > 1e-15:
                amax = min(amax, rhs / dc)
            elif dc < -1e-15:
                amin = max(amin, rhs / dc)
            elif rhs < -1e-12:
                return 1.0, 0.0
    return amin, amax


@njit(cache=True)
def _best_t(d: np.ndarray, nv: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Null-space coordinate t keeping d + t n in the box with least ||d + t n||_1."""
    t_lo, t_hi = -np.inf, np.inf
    for j in range(d.shape[0]):
        if abs(nv[j]) < 1e-12:
            continue
        a = (lo[j] - d[j]) / nv[j]
        b = (hi[j] - d[j]) / nv[j]
        if a > b:
            a, b = b, a
        t_lo = max(t_lo, a)
        t_hi = min(t_hi, b)
    if t_lo > t_hi:  # rounding at the optimum: the interval collapsed to a point
        t_lo = t_hi = 0.5 * (t_lo + t_hi)
    best_t, best = t_lo, np.inf
    for j in range(-2, d.shape[0]):
        if j == -2:
            t = t_lo
        elif j == -1:
            t = t_hi
        elif abs(nv[j]) < 1e-12:
            continue
        else:
            t = min(max(-d[j] / nv[j], t_lo), t_hi)
        if not np.isfinite(t):
            continue
        cost = 0.0
        for i in range(d.shape[0]):
            cost += abs(d[i] + t * nv[i])
        if cost < best - 1e-15:
            best, best_t = cost, t
    return best_t if np.isfinite(best_t) else 0.0


@njit(cache=True)
def priority_allocate(nu_i: np.ndarray, nu_f: np.ndarray, bpinv: np.ndarray, nv: np.ndarray,
                      lo: np.ndarray, hi: np.ndarray, delta: np.ndarray) -> tuple[float, int]:
    """Solve LP (2-60) into `delta`; returns (alpha, status)."""
    p0 = bpinv @ nu_i
    p1 = bpinv @ nu_f
    amin, amax = _max_alpha(p0, p1, nv, lo, hi)
    if amin <= amax + 1e-12 and amax >= -1e-12:
        alpha = min(max(amax, 0.0), 1.0)
        d = p0 + alpha * p1
        t = _best_t(d, nv, lo, hi)
        for j in range(d.shape[0]):
            delta[j] = min(max(d[j] + t * nv[j], lo[j]), hi[j])
        return alpha, 0
    zero = np.zeros_like(p0)
    bmin, bmax = _max_alpha(zero, p0, nv, lo, hi)
    if bmin <= bmax + 1e-12 and bmax >= -1e-12:
        beta = min(max(bmax, 0.0), 1.0)
        d = beta * p0
        t = _best_t(d, nv, lo, hi)
        for j in range(d.shape[0]):
            delta[j] = min(max(d[j] + t * nv[j], lo[j]), hi[j])
        return 0.0, 1
    for j in range(p0.shape[0]):
        delta[j] = min(max(p0[j], lo[j]), hi[j])
    return 0.0, 2


@njit(cache=True)
def priority_allocate_many(nu_i: np.ndarray, nu_f: np.ndarray, bpinv: np.ndarray,
                           nv: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Row-wise priority allocation; returns (n, p + 2): delta, alpha, status."""
    n, p = nu_i.shape[0], bpinv.shape[0]
    out = np.empty((n, p + 2))
    delta = np.empty(p)
    for k in range(n):
        alpha, status = priority_allocate(nu_i[k], nu_f[k], bpinv, nv, lo, hi, delta)
        out[k, :p] = delta
        out[k, p] = alpha
        out[k, p + 1] = status
    return out


@dataclass(frozen=True, slots=True)
class PriorityAllocator:
    """Box-limited allocation for nu = B delta; B (m, m + 1) full row rank; limits [rad]."""

    B: Float2D
    lower: Float1D
    upper: Float1D
    pinv: Float2D = field(init=False, repr=False)
    null: Float1D = field(init=False, repr=False)

    def __post_init__(self) -> None:
        b = np.atleast_2d(np.asarray(self.B, dtype=np.float64))
        lo = np.asarray(self.lower, dtype=np.float64)
        hi = np.asarray(self.upper, dtype=np.float64)
        m, p = b.shape
        if p != m + 1 or np.linalg.matrix_rank(b) != m:
            msg = f'priority allocation needs B of shape (m, m+1) with rank m, got {b.shape}'
            raise ValueError(msg)
        if lo.shape != (p,) or hi.shape != (p,) or np.any(lo > hi):
            msg = f'limits must be ({p},) with lower <= upper, got {lo} / {hi}'
            raise ValueError(msg)
        null = np.linalg.svd(b)[2][-1]
        object.__setattr__(self, 'B', b)
        object.__setattr__(self, 'lower', lo)
        object.__setattr__(self, 'upper', hi)
        object.__setattr__(self, 'pinv', b.T @ np.linalg.inv(b @ b.T))  # eq. (2-12)
        object.__setattr__(self, 'null', null / np.max(np.abs(null)))

    def allocate(self, nu_i: Float2D, nu_f: Float2D) -> tuple[Float2D, Float1D, Float1D]:
        """Priority allocation of rows nu_i (kept exactly) + alpha nu_f; shapes (n, m).

        Returns:
            delta (n, p) [rad], alpha (n,), status (n,) (0 ok, 1 nu_i scaled, 2 infeasible box).
        """
        ni = np.ascontiguousarray(np.atleast_2d(nu_i), dtype=np.float64)
        nf = np.ascontiguousarray(np.atleast_2d(nu_f), dtype=np.float64)
        out = priority_allocate_many(ni, nf, self.pinv, self.null, self.lower, self.upper)
        p = self.B.shape[1]
        return out[:, :p], out[:, p], out[:, p + 1]

    def allocate_pinv(self, nu_d: Float2D) -> Float2D:
        """Baseline (2-57): delta = clip(B+ nu_d) to the box; rows of nu_d (n, m)."""
        return np.clip(np.atleast_2d(nu_d) @ self.pinv.T, self.lower, self.upper)

    def error(self, nu_d: Float2D, delta: Float2D) -> Float2D:
        """Allocation error nu_d - B delta (eqs. 2-66/2-67), rows (n, m)."""
        return np.atleast_2d(nu_d) - np.atleast_2d(delta) @ self.B.T


# Vane effectiveness of 003 eq. (2-27): nu = B delta (roll, pitch, yaw virtual angles).
DFUAV_B = np.array([[-0.5, 0.0, 0.5, 0.0], [0.0, -0.5, 0.0, 0.5], [0.25, 0.25, 0.25, 0.25]])


def decouple(force: Float2D, psi_d: Float1D, mass: float, g: float = 9.81) -> Float2D:
    """Eq. (24) of 001 [corrected: psi_d in the trigonometric terms, E001-09], world Z-up.

    Args:
        force: Virtual world force [F_x, F_y, F_z] [N], shape (n, 3); F_z is the net vertical
            force (gravity term corrected, E001-08).
        psi_d: Desired yaw [rad], shape (n,).

    Returns:
        (n, 3): theta_d, phi_d [rad] (001's pitch about X_b, roll about Y_b) and f_z [N].
    """
    f = np.atleast_2d(np.asarray(force, dtype=np.float64))
    fx, fy, fz_net = f[:, 0], f[:, 1], f[:, 2] + mass * g
    fz = np.sqrt(fx**2 + fy**2 + fz_net**2)
    c, s = np.cos(psi_d), np.sin(psi_d)
    with np.errstate(divide='ignore', invalid='ignore'):
        phi = np.arcsin(np.clip((c * fx + s * fy) / fz, -1.0, 1.0))
        theta = np.arcsin(np.clip((s * fx - c * fy) / (np.cos(phi) * fz), -1.0, 1.0))
    return np.column_stack([theta, phi, fz])


def tiltrotor_effectiveness(k_f1: float, k_f2: float, k_m1: float, k_m2: float, l1: float,
                            l3: float, l4: float) -> Float2D:
    """Eq. (26) of 001: rows f_z, M_x, M_y, M_z over N = [n1^2, s2 n2^2, c2 n2^2, s3 n3^2,
    c3 n3^2, n4^2] (eq. 25); k_f [N/(rad/s)^2], k_m [N m/(rad/s)^2], L [m]."""
    return np.array([[k_f1, 0.0, k_f2, 0.0, k_f2, k_f1],
                     [0.0, l1 * k_f2, 0.0, l1 * k_f2, 0.0, 0.0],
                     [l4 * k_f1, -k_m2, l3 * k_f2, k_m2, -l3 * k_f2, -l4 * k_f1],
                     [-k_m1, l3 * k_f2, k_m2, -l3 * k_f2, -k_m2, k_m1]])


def tiltrotor_pinv(a: Float2D) -> Float2D:
    """Eq. (27) of 001: the minimum-norm right inverse A+ = A^T (A A^T)^-1 (6, 4) of A (4, 6)."""
    a = np.asarray(a, dtype=np.float64)
    return a.T @ np.linalg.inv(a @ a.T)


@njit(cache=True, nogil=True)
def tiltrotor_speeds(nv: np.ndarray, n_max: float, speeds: np.ndarray,
                     tilts: np.ndarray) -> None:
    """Eq. (28) of 001: N = [n1^2, s2 n2^2, c2 n2^2, s3 n3^2, c3 n3^2, n4^2] (6,) -> rotor
    speeds n1..n4 [rad/s] (n1^2, n4^2 clipped at 0, all at n_max) into speeds (4,) and the
    tilts alpha2, alpha3 [rad] into tilts (2,)."""
    speeds[0] = min(math.sqrt(max(nv[0], 0.0)), n_max)
    speeds[1] = min(math.sqrt(math.hypot(nv[1], nv[2])), n_max)
    speeds[2] = min(math.sqrt(math.hypot(nv[3], nv[4])), n_max)
    speeds[3] = min(math.sqrt(max(nv[5], 0.0)), n_max)
    tilts[0] = math.atan2(nv[1], nv[2])
    tilts[1] = math.atan2(nv[3], nv[4])


@njit(cache=True)
def _speeds_many(nvec: np.ndarray, n_max: float) -> np.ndarray:
    out = np.empty((nvec.shape[0], 6))
    for k in range(nvec.shape[0]):
        tiltrotor_speeds(nvec[k], n_max, out[k, :4], out[k, 4:])
    return out


def tiltrotor_allocate(a: Float2D, wrench: Float2D, n_max: float = np.inf) -> Float2D:
    """Eqs. (27)-(28) of 001: minimum-norm N = A+ [f_z, M], then speeds and tilts.

    Args:
        a: Effectiveness (4, 6) from `tiltrotor_effectiveness`.
        wrench: Rows [f_z N, M_x, M_y, M_z N m], shape (n, 4).
        n_max: Largest rotor speed [rad/s].

    Returns:
        (n, 6): n1, n2, n3, n4 [rad/s] (n1^2, n4^2 clipped at 0) and alpha2, alpha3 [rad].
    """
    nvec = np.atleast_2d(np.asarray(wrench, dtype=np.float64)) @ tiltrotor_pinv(a).T
    return _speeds_many(np.ascontiguousarray(nvec), float(n_max))
