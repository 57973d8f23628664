"""Without RPM: the combined throttle-to-thrust map and the tau-Sigma constant th2s.

Per rotor T_i = c_T (C_r sigma_i + w_b)^2 = k2 sigma_i^2 + k1 sigma_i + k0 with k2 = c_T C_r^2,
k1 = 2 c_T C_r w_b, k0 = c_T w_b^2, fitted from m f_z = -sum_i T_i (body z, 000 eqs. 3-27/3-30).
c_T, C_r and w_b are then not separately identifiable (any scaling of C_r and w_b with c_T / s^2
fits the same data), nor is T_m (no speed measurement); th2s = 1/(4 C_r^2 c_T) = 1/(4 k2) and
w_b/C_r = k1 / (2 k2) are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from identification import least_squares
from identification.motor_response import TM_BOUNDS, fill_commands, response
from identification.signals import FlightSignals, finite_median, lowpass, row_mean
from logtool.optim import minimize_bounded

NOT_IDENTIFIABLE_WITHOUT_RPM = ('c_T', 'C_r', 'w_b', 'T_m', 'c_M', 'c_M_over_J_zz', 'J_xx',
                                'J_yy', 'J_zz', 'C_d_z')


@dataclass(frozen=True, slots=True)
class ThrottleMap:
    """Throttle-to-thrust map per rotor T = k2 s^2 + k1 s + k0 [N] and derived constants."""

    k2: float
    k2_se: float
    k1: float
    k1_se: float
    k0: float
    k0_se: float
    r2: float
    condition: float
    hover_throttle: float
    lag: float = float('nan')

    @property
    def th2s(self) -> float:
        """Return th2s = 1/(4 c_T C_r^2) [1/N] (eq. 3-37; eq. 3-30 slope if k2 unresolved)."""
        return 1.0 / (4.0 * (self.k2 if self.k2 > 0 else self.k1))

    @property
    def linear(self) -> bool:
        """True when only the eq. 3-30 slope T = c_T C_r^2 sigma was resolvable."""
        return not self.k2 > 0

    def to_dict(self) -> dict[str, float | str]:
        """Return a JSON-ready dictionary."""
        if self.linear:
            return {'model': 'linear T = c_T C_r^2 sigma (000 eq. 3-30)', 'c_T_C_r2': self.k1,
                    'c_T_C_r2_stderr': self.k1_se, 'th2s': self.th2s, 'r2': self.r2,
                    'condition_quadratic': self.condition, 'hover_throttle': self.hover_throttle,
                    'thrust_lag_s': self.lag}
        return {'model': 'quadratic T = c_T (C_r sigma + w_b)^2',
                'c_T_C_r2': self.k2, 'c_T_C_r2_stderr': self.k2_se,
                'two_c_T_C_r_w_b': self.k1, 'two_c_T_C_r_w_b_stderr': self.k1_se,
                'c_T_w_b2': self.k0, 'c_T_w_b2_stderr': self.k0_se,
                'w_b_over_C_r': self.k1 / (2 * self.k2) if self.k2 else float('nan'),
                'th2s': self.th2s, 'r2': self.r2, 'condition': self.condition,
                'hover_throttle': self.hover_throttle, 'thrust_lag_s': self.lag}


def fit_throttle_map(sig: FlightSignals, use: np.ndarray, hover: np.ndarray,
                     mass: float) -> ThrottleMap | None:
    """Fit the combined map on in-air, unsaturated samples; None without enough data."""
    if sig.sigma is None or use.sum() < 3 * sig.fs:
        return None
    fc = min(5.0, 0.3 * sig.rates.get('motor', sig.fs))
    sigma = fill_commands(sig.sigma)
    y = -mass * lowpass(np.nan_to_num(sig.accel[:, 2]), sig.fs, fc)[use]
    n_rot = float(sigma.shape[1])

    def design(T_m: float) -> np.ndarray:
        # rotor speed follows the command through the first-order lag, so the quadratic map
        # in the lagged command is exact (000 eq. 3-27)
        s = response(sigma, T_m, 1.0 / sig.fs)
        cols = [lowpass(np.sum(s**2, axis=1), sig.fs, fc), lowpass(np.sum(s, axis=1), sig.fs, fc),
                np.full(sig.n, n_rot)]
        return np.column_stack(cols)[use]

    def sse(log_tm: float) -> float:
        A = design(float(np.exp(log_tm)))
        theta, *_ = np.linalg.lstsq(A, y, rcond=None)
        r = y - A @ theta
        return float(r @ r)

    opt = minimize_bounded(sse, tuple(np.log(TM_BOUNDS)), xatol=1e-3)
    lag = float(np.exp(opt.x))
    A = design(lag)
    res = least_squares.fit(A, y, ('k2', 'k1', 'k0'))
    k2, k1, k0 = res.theta
    if res.quality.condition > 1e4 or res['k2'][1] > 0.3 * abs(k2) or min(k2, k1, k0) < 0:
        # sigma^2, sigma and 1 are collinear near one operating point, or the quadratic is not
        # a physical c_T (C_r sigma + w_b)^2 with w_b >= 0: fall back to eq. 3-30
        lin = least_squares.fit(A[:, 1:2], y, ('k1',))
        k1, k1e = lin['k1']
        res_k = (0.0, float('inf'), k1, k1e, 0.0, 0.0)
        r2, cond = lin.quality.r2, res.quality.condition
    else:
        res_k = (*res['k2'], *res['k1'], *res['k0'])
        r2, cond = res.quality.r2, res.quality.condition
    hov = finite_median(row_mean(sig.sigma[hover] if hover.any() else sig.sigma[use]))
    return ThrottleMap(*res_k, r2=r2, condition=cond, hover_throttle=hov, lag=lag)
