"""Compensation function observer (CFO) of manual 000, eqs. (3-9)-(3-14); 2nd and 3rd order.

3rd order (angle channels; both y and y' measured), eq. (3-10) with the corrected gain vector
L_c = [l_c2, l_c1] (erratum E000-08):

    e = [y - z1, y' - z2],  Le = l_c2 e1 + l_c1 e2,
    z1' = z2,  z2' = z3 + Le + b u,  z3' = lambda Le,   f_hat = z3 + Le.

Error polynomial s^3 + l_c1 s^2 + (lambda l_c1 + l_c2) s + lambda l_c2 (eq. 3-13); the
(s + a_c)(s + 4 a_c)^2 placement of eq. (3-14) (corrected, E000-09) has the unique solution
l_c1 = 9 a_c, l_c2 = 12 a_c^2, lambda = 4 a_c / 3.

2nd order (first-order channels: yaw rate, velocities; x1 measured), reconstructed in digest
section 1.7 (E000-15): z1' = z2 + l_c e + b u, z2' = lambda l_c e, f_hat = z2 + l_c e, error
polynomial s^2 + l_c s + lambda l_c; Table 1 rule (s + a_c)^2 -> l_c = 2 a_c, lambda = a_c / 2.

Forward Euler at the control period (000 section 1.12): the output uses the current measurement,
the update uses the input u actually applied.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D
from logtool.control.hod import poly_gains


@njit(cache=True)
def cfo3_output(z: np.ndarray, y: float, ydot: float, lc1: float, lc2: float) -> float:
    """Return f_hat of the 3rd-order CFO from its state and the current measurements."""
    return z[2] + lc2 * (y - z[0]) + lc1 * (ydot - z[1])


@njit(cache=True)
def cfo3_update(z: np.ndarray, y: float, ydot: float, u: float, lc1: float, lc2: float,
                lam: float, b: float, dt: float) -> None:
    """Advance the 3rd-order CFO state in place with the applied input u by dt [s]."""
    le = lc2 * (y - z[0]) + lc1 * (ydot - z[1])
    z0 = z[0] + dt * z[1]
    z1 = z[1] + dt * (z[2] + le + b * u)
    z[2] += dt * lam * le
    z[0] = z0
    z[1] = z1


@njit(cache=True)
def cfo2_output(z: np.ndarray, x1: float, lc: float) -> float:
    """Return f_hat of the 2nd-order CFO from its state and the current measurement."""
    return z[1] + lc * (x1 - z[0])


@njit(cache=True)
def cfo2_update(z: np.ndarray, x1: float, u: float, lc: float, lam: float, b: float,
                dt: float) -> None:
    """Advance the 2nd-order CFO state in place with the applied input u by dt [s]."""
    e = x1 - z[0]
    z0 = z[0] + dt * (z[1] + lc * e + b * u)
    z[1] += dt * lam * lc * e
    z[0] = z0


@njit(cache=True)
def cfo3_run(y: np.ndarray, ydot: np.ndarray, u: np.ndarray, lc1: float, lc2: float,
             lam: float, b: float, dt: float, z: np.ndarray) -> np.ndarray:
    """Run the 3rd-order CFO over whole signals; returns (n, 3): f_hat, y_hat, y'_hat."""
    out = np.empty((y.shape[0], 3))
    for k in range(y.shape[0]):
        out[k, 0] = cfo3_output(z, y[k], ydot[k], lc1, lc2)
        out[k, 1] = z[0]
        out[k, 2] = z[1]
        cfo3_update(z, y[k], ydot[k], u[k], lc1, lc2, lam, b, dt)
    return out


@njit(cache=True)
def cfo2_run(x1: np.ndarray, u: np.ndarray, lc: float, lam: float, b: float, dt: float,
             z: np.ndarray) -> np.ndarray:
    """Run the 2nd-order CFO over whole signals; returns (n, 2): f_hat, x1_hat."""
    out = np.empty((x1.shape[0], 2))
    for k in range(x1.shape[0]):
        out[k, 0] = cfo2_output(z, x1[k], lc)
        out[k, 1] = z[0]
        cfo2_update(z, x1[k], u[k], lc, lam, b, dt)
    return out


def _check_positive(**values: float) -> None:
    for name, v in values.items():
        if not np.isfinite(v) or v <= 0:
            msg = f'CFO parameter {name} must be finite and > 0, got {v}'
            raise ValueError(msg)


@dataclass(frozen=True, slots=True)
class Cfo3:
    """3rd-order CFO: l_c1 [1/s], l_c2 [1/s^2], lambda [1/s], input gain b [y''/u]."""

    l_c1: float
    l_c2: float
    lam: float
    b: float
    state: Float1D = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_positive(l_c1=self.l_c1, l_c2=self.l_c2, lam=self.lam)
        if not np.isfinite(self.b) or self.b == 0:
            msg = f'CFO input gain b must be finite and non-zero, got {self.b}'
            raise ValueError(msg)
        object.__setattr__(self, 'state', np.zeros(3))

    @classmethod
    def from_bandwidth(cls, a_c: float, b: float) -> Cfo3:
        """Eq. (3-14) [corrected, E000-09]: (s + a_c)(s + 4 a_c)^2, a_c [1/s] > 0."""
        return cls(9.0 * a_c, 12.0 * a_c**2, 4.0 * a_c / 3.0, b)

    @classmethod
    def from_poles(cls, poles: Sequence[complex], b: float) -> Cfo3:
        """Place three poles; raises ValueError when no real positive (l_c1, l_c2, lambda) fits.

        Matching s^3 + c2 s^2 + c1 s + c0 gives l_c1 = c2 and c2 lambda^2 - c1 lambda + c0 = 0.
        """
        c2, c1, c0 = poly_gains(poles)
        disc = c1 * c1 - 4.0 * c2 * c0
        if disc < -1e-9 * c1 * c1 or c2 <= 0:
            msg = f'poles {list(poles)} are not reachable by the CFO structure (3-10)'
            raise ValueError(msg)
        root = np.sqrt(max(disc, 0.0))
        for lam in sorted(((c1 - root) / (2 * c2), (c1 + root) / (2 * c2))):
            if lam > 0 and c1 - lam * c2 > 0:
                return cls(c2, c1 - lam * c2, lam, b)
        msg = f'poles {list(poles)} need a non-positive CFO gain'
        raise ValueError(msg)

    def error_matrix(self) -> Float2D:
        """A_c of eq. (3-12) in (e_c1, e_c2, e_c3); eigenvalues = placed poles."""
        lam, l1, l2 = self.lam, self.l_c1, self.l_c2
        return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0],
                         [-lam * l2, -(lam * l1 + l2), -l1]])

    def reset(self, y0: float = 0.0, ydot0: float = 0.0) -> None:
        """Initialise to the first measurement with zero disturbance (digest section 6.2)."""
        self.state[:] = (y0, ydot0, 0.0)

    def run(self, y: Float1D, ydot: Float1D, u: Float1D, dt: float) -> Float2D:
        """Estimate f from y, y' and the applied u (shape (n,) each) every dt [s].

        Returns:
            Array (n, 3): f_hat [unit of y''], y_hat, y'_hat.
        """
        return cfo3_run(*_arrays(y, ydot, u), self.l_c1, self.l_c2, self.lam, self.b,
                        float(dt), self.state)


@dataclass(frozen=True, slots=True)
class Cfo2:
    """2nd-order CFO: l_c [1/s], lambda [1/s], input gain b [x1'/u]."""

    l_c: float
    lam: float
    b: float
    state: Float1D = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_positive(l_c=self.l_c, lam=self.lam)
        if not np.isfinite(self.b) or self.b == 0:
            msg = f'CFO input gain b must be finite and non-zero, got {self.b}'
            raise ValueError(msg)
        object.__setattr__(self, 'state', np.zeros(2))

    @classmethod
    def from_bandwidth(cls, a_c: float, b: float) -> Cfo2:
        """Table 1 rule (s + a_c)^2: l_c = 2 a_c, lambda = a_c / 2."""
        return cls(2.0 * a_c, a_c / 2.0, b)

    @classmethod
    def from_poles(cls, poles: Sequence[complex], b: float) -> Cfo2:
        """Place two poles: s^2 + c1 s + c0 -> l_c = c1, lambda = c0 / c1."""
        c1, c0 = poly_gains(poles)
        return cls(c1, c0 / c1, b)

    def error_matrix(self) -> Float2D:
        """Error matrix in (x1 - z1, f - z2) for constant f; eigenvalues = placed poles."""
        return np.array([[-self.l_c, 1.0], [-self.lam * self.l_c, 0.0]])

    def reset(self, x0: float = 0.0) -> None:
        """Initialise to the first measurement with zero disturbance."""
        self.state[:] = (x0, 0.0)

    def run(self, x1: Float1D, u: Float1D, dt: float) -> Float2D:
        """Estimate f from x1 and the applied u (shape (n,) each) every dt [s].

        Returns:
            Array (n, 2): f_hat [unit of x1'], x1_hat.
        """
        x, uu = _arrays(x1, u)
        return cfo2_run(x, uu, self.l_c, self.lam, self.b, float(dt), self.state)


def _arrays(*signals: Float1D) -> tuple[np.ndarray, ...]:
    arrs = tuple(np.ascontiguousarray(s, dtype=np.float64) for s in signals)
    if len({a.shape for a in arrs}) != 1 or arrs[0].ndim != 1:
        msg = f'signals must be 1-D of one length, got shapes {[a.shape for a in arrs]}'
        raise ValueError(msg)
    return arrs
