"""High-order differentiator (HOD) of manual 000, eqs. (3-2)-(3-8), any order (2nd and 3rd used).

Continuous form of order n with reference y_r and error e = y_r - z_1 (eq. 3-2, the 2nd-order
form is the reconstructed truncation of digest section 1.6):

    z_i' = z_{i+1} + l_i e   (i < n),      z_n' = l_n e,
    y_hat = z_1,   d^i y_hat = z_{i+1} + l_i e = z_i'   (i = 1..n-1).

The error polynomial is s^n + l_1 s^(n-1) + ... + l_n (eq. 3-6, forcing by the n-th derivative of
y_r as corrected by erratum E000-07). Discretised by forward Euler at the control period (000
section 1.12): outputs from the current state and the current y_r, then the state update.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D


@njit(cache=True)
def hod_output(z: np.ndarray, y_r: float, gains: np.ndarray, out: np.ndarray) -> None:
    """Write [y_hat, y_hat', ...] (n values) from the state `z` and reference `y_r` into `out`."""
    n = z.shape[0]
    e = y_r - z[0]
    out[0] = z[0]
    for i in range(n - 1):
        out[i + 1] = z[i + 1] + gains[i] * e


@njit(cache=True)
def hod_update(z: np.ndarray, y_r: float, gains: np.ndarray, dt: float) -> None:
    """Advance the HOD state `z` in place by one forward-Euler step dt [s]."""
    n = z.shape[0]
    e = y_r - z[0]
    for i in range(n - 1):
        z[i] += dt * (z[i + 1] + gains[i] * e)
    z[n - 1] += dt * gains[n - 1] * e


@njit(cache=True)
def hod_run(y_r: np.ndarray, gains: np.ndarray, dt: float, z: np.ndarray) -> np.ndarray:
    """Run the HOD over a whole reference signal; `z` is updated in place.

    Returns:
        Array (len(y_r), n): y_hat and its n-1 derivative estimates.
    """
    n = z.shape[0]
    out = np.empty((y_r.shape[0], n))
    row = np.empty(n)
    for k in range(y_r.shape[0]):
        hod_output(z, y_r[k], gains, row)
        out[k, :] = row
        hod_update(z, y_r[k], gains, dt)
    return out


def poly_gains(poles: Sequence[complex]) -> tuple[float, ...]:
    """Return the monic polynomial coefficients (without the leading 1) of the given poles."""
    coeffs = np.poly(np.asarray(poles, dtype=complex))
    if np.max(np.abs(coeffs.imag)) > 1e-9 * max(1.0, float(np.max(np.abs(coeffs.real)))):
        msg = f'poles {list(poles)} are not closed under conjugation'
        raise ValueError(msg)
    return tuple(float(c) for c in coeffs.real[1:])


@dataclass(frozen=True, slots=True)
class Hod:
    """High-order differentiator with gains l_1..l_n [1/s, 1/s^2, ...]; n = len(gains).

    The state (z_1..z_n, in the reference's unit and its derivatives) is explicit: `run` starts
    from it and leaves it at the end of the signal; `reset` re-initialises it.
    """

    gains: tuple[float, ...]
    state: Float1D = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.gains) < 1:
            msg = f'HOD needs at least one gain, got {self.gains}'
            raise ValueError(msg)
        if not all(np.isfinite(self.gains)) or min(self.gains) <= 0:
            msg = f'HOD gains must be finite and > 0 (Hurwitz), got {self.gains}'
            raise ValueError(msg)
        object.__setattr__(self, 'gains', tuple(float(g) for g in self.gains))
        object.__setattr__(self, 'state', np.zeros(len(self.gains)))

    @classmethod
    def from_poles(cls, poles: Sequence[complex]) -> Hod:
        """Place the error poles [1/s] (e.g. [-10, -10, -10]); order = number of poles."""
        return cls(poly_gains(poles))

    @classmethod
    def from_bandwidth(cls, a_h: float, order: int = 3) -> Hod:
        """Table 1 rule (s + a_h)^order: (3a, 3a^2, a^3) or (2a, a^2); a_h [1/s] > 0."""
        return cls.from_poles([-a_h] * order)

    @classmethod
    def flown_second_order(cls, a: float) -> Hod:
        """Rule of the flown values of Table 6 (E000-16): (s + a)(s + 3a) -> (4a, 3a^2)."""
        return cls.from_poles([-a, -3.0 * a])

    @property
    def order(self) -> int:
        """Number of states n."""
        return len(self.gains)

    def error_matrix(self) -> Float2D:
        """Continuous error matrix (companion form of eq. 3-4/3-5); eigenvalues = placed poles."""
        n = self.order
        a = np.zeros((n, n))
        a[:, 0] = -np.asarray(self.gains)
        a[: n - 1, 1:] += np.eye(n - 1)
        return a

    def discrete_matrix(self, dt: float) -> Float2D:
        """Forward-Euler state-transition matrix of the error, I + dt A."""
        return np.eye(self.order) + dt * self.error_matrix()

    def reset(self, y0: float = 0.0) -> None:
        """Set the state to the reference value y0 with zero derivatives."""
        self.state[:] = 0.0
        self.state[0] = y0

    def run(self, y_r: Float1D, dt: float) -> Float2D:
        """Differentiate the reference y_r (shape (n,)) sampled every dt [s].

        Returns:
            Array (n, order): y_hat, y_hat', (y_hat'') in the reference's unit per s^i.
        """
        return hod_run(np.ascontiguousarray(y_r, dtype=np.float64),
                       np.asarray(self.gains), float(dt), self.state)

    @property
    def gains_array(self) -> Float1D:
        """Gains as a float64 array (for compiled stacks)."""
        return np.asarray(self.gains, dtype=np.float64)
