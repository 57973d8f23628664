"""Quad-X mixer of 000 §3.5: force/torque -> throttle quantities Sigma -> motor throttles sigma.

(3-33) [F, tau_phi, tau_theta, tau_psi] = D M sigma with, in PX4 Quad-X order (1 front-right CCW,
2 rear-left CCW, 3 front-left CW, 4 rear-right CW; body FRD)::

    M = [[ 1,  1,  1,  1],
         [-1,  1,  1, -1],
         [ 1, -1,  1, -1],
         [ 1,  1, -1, -1]]

(3-36) Sigma = diag(th2s, tx2s, ty2s, tz2s) [F, tau]; (3-37) gains from c_T, c_M, C_r, l_r;
(3-38) sigma = (M/4)^-1 Sigma = M^T Sigma (M M^T = 4 I, E000-20). Sigma_1 is the collective
throttle, Sigma_2..4 the normalised roll/pitch/yaw throttle differences. Pure numerics on arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D

QUAD_X_MATRIX: Float2D = np.array([[1.0, 1.0, 1.0, 1.0],
                                   [-1.0, 1.0, 1.0, -1.0],
                                   [1.0, -1.0, 1.0, -1.0],
                                   [1.0, 1.0, -1.0, -1.0]])


@dataclass(frozen=True, slots=True)
class TauSigmaGains:
    """Force/torque -> Sigma gains of 000 eq. 3-36.

    Attributes:
        th2s: Collective gain [1/N].
        tx2s: Roll gain [1/(N m)].
        ty2s: Pitch gain [1/(N m)].
        tz2s: Yaw gain [1/(N m)].
    """

    th2s: float
    tx2s: float
    ty2s: float
    tz2s: float

    def as_array(self) -> Float1D:
        """Return [th2s, tx2s, ty2s, tz2s] for the kernels."""
        return np.array([self.th2s, self.tx2s, self.ty2s, self.tz2s])


def tau_sigma_gains(c_T: float, c_M: float, C_r: float, l_r: float) -> TauSigmaGains:
    """Return the gains of 000 eq. 3-37 (based on the approximation w^2 ~ C_r^2 sigma, 3-29).

    Args:
        c_T: Thrust coefficient [N/(rad/s)^2].
        c_M: Torque coefficient [N m/(rad/s)^2].
        C_r: Motor gain [rad/s per unit throttle].
        l_r: Centre-to-motor distance [m].
    """
    th2s = 1.0 / (4.0 * C_r**2 * c_T)
    txy = math.sqrt(2.0) / (4.0 * C_r**2 * l_r * c_T)
    return TauSigmaGains(th2s, txy, txy, 1.0 / (4.0 * C_r**2 * c_M))


def quad_x_matrix(x: Float1D, y: Float1D, spin: Float1D) -> Float2D:
    """Return M of eq. 3-33 for rotors at (x, y) [m] FRD with spin +1 CCW / -1 CW from above.

    Rows: collective, roll (-sign y), pitch (sign x), yaw (spin). Equals QUAD_X_MATRIX for the
    PX4 order; other orders (e.g. 000 chapter 1 / 002 numbering) permute its columns.
    """
    x, y, spin = (np.asarray(a, dtype=np.float64) for a in (x, y, spin))
    m = np.vstack([np.ones_like(x), -np.sign(y), np.sign(x), np.sign(spin)])
    if m.shape[1] != 4 or not np.allclose(m @ m.T, 4.0 * np.eye(4)):
        msg = 'rotor layout is not a quad-X (needs 4 rotors, one per quadrant, alternating spin)'
        raise ValueError(msg)
    return m


@njit(cache=True, nogil=True)
def mix_quad_x(force: float, tau: np.ndarray, gains: np.ndarray, m: np.ndarray,
               sigma: np.ndarray, sig: np.ndarray) -> int:
    """Mix F [N] and tau [N m] into throttles sigma in [0, 1]; return 1 if desaturation acted.

    Sigma = diag(gains) [F, tau] (3-36), sigma = M^T Sigma (3-38). Outside [0, 1] the priorities
    are PX4's: roll/pitch first (scaled only if their spread alone exceeds the range), then the
    collective (shifted only as far as roll/pitch need), and yaw is shed last.

    Args:
        force: Collective thrust [N].
        tau: Torques [N m] FRD, shape (3,).
        gains: [th2s, tx2s, ty2s, tz2s].
        m: Mixer matrix M, shape (4, 4).
        sigma: Output throttles, shape (4,).
        sig: Output Sigma actually applied, shape (4,).
    """
    c = gains[0] * force
    s2, s3, s4 = gains[1] * tau[0], gains[2] * tau[1], gains[3] * tau[2]
    acted = 0
    lo, hi = 1e9, -1e9
    for i in range(4):
        d = m[1, i] * s2 + m[2, i] * s3
        lo, hi = min(lo, d), max(hi, d)
    if hi - lo > 1.0:  # roll/pitch alone exceed the throttle range: scale them, drop yaw
        k = 1.0 / (hi - lo)
        s2, s3, s4 = s2 * k, s3 * k, 0.0
        lo, hi = lo * k, hi * k
        acted = 1
    if c + hi > 1.0:
        c = 1.0 - hi
        acted = 1
    if c + lo < 0.0:
        c = -lo
        acted = 1
    a = 1.0  # largest yaw fraction keeping every motor in [0, 1]
    for i in range(4):
        base = c + m[1, i] * s2 + m[2, i] * s3
        y = m[3, i] * s4
        if y == 0.0:  # no yaw share on this motor; rounding may leave base a hair outside
            continue
        if base + y > 1.0:
            a = min(a, max(0.0, (1.0 - base) / y))
        elif base + y < 0.0:
            a = min(a, max(0.0, -base / y))
    if a < 1.0:
        s4 *= a
        acted = 1
    for i in range(4):
        v = c + m[1, i] * s2 + m[2, i] * s3 + m[3, i] * s4
        sigma[i] = min(1.0, max(0.0, v))
    sig[0], sig[1], sig[2], sig[3] = c, s2, s3, s4
    return acted
