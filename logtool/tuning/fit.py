"""Fit of one rate-loop axis: dw/dt = b * lag(u)(t - delay) + bias (equation error).

The command u (dimensionless torque) is taken as continuous (linear between its samples) on a
1 kHz grid, passed through the first-order lag tau [s] and delayed by `delay` [s]; the regressor
of each gyro interval [t_k, t_k+1] is its mean over the interval, so the regression
(w_k+1 - w_k) / dt_k = b x_k + bias is exact for the model at any gyro rate. A grid over
(tau, delay) with linear least squares for (b, bias) finds the start; nonlinear least squares
refines all four, with Newey-West (HAC) standard errors because the residuals are correlated.

Both sides are band-passed (zero-phase 2nd-order Butterworth, HIGHPASS_HZ to LOWPASS_HZ, the
same linear filter on each side, so the model is unchanged): below the band the command mostly
answers slow disturbances (wind, trim drift, battery sag) that the model does not hold, and an
unweighted fit there drives b towards zero; above it the differentiated gyro is mostly noise.
The bias is then the mean of dw/dt - b x over the flight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal

from logtool._typing import Float1D

FINE_HZ = 1000.0
DELAYS_S = np.arange(0.0, 0.1501, 0.0025)
TAUS_S = np.concatenate([[0.0], np.geomspace(0.004, 0.25, 24)])
MIN_TAU_S = 2.0 / FINE_HZ      # below this the lag is not separable from the delay
HIGHPASS_HZ = 2.0              # design choice: disturbances taken to lie below this
LOWPASS_HZ = 20.0              # design choice: the rate-loop band ends here (or at 0.4 fs)
EDGE_S = 0.5                   # samples this close to an unused interval are left out


@dataclass(frozen=True, slots=True)
class AxisFit:
    """Result of `fit_axis`; se are None where a parameter is not separately determined."""

    b: float
    b_se: float
    delay_s: float
    delay_se: float | None
    tau_s: float
    tau_se: float | None
    bias: float
    bias_se: float
    r2: float
    n: int
    u_std: float


class _Regressor:
    """Interval means of lag(u)(t - d) at the gyro times, for any (tau, d)."""

    def __init__(self, t: Float1D, u: Float1D) -> None:
        self.t = t
        self.dtf = 1.0 / FINE_HZ
        self.tf = np.arange(t[0] - DELAYS_S[-1] - 0.25, t[-1] + self.dtf, self.dtf)
        self.uf = np.interp(self.tf, t, u)
        self.dt = np.diff(t)
        self._cache: dict[float, np.ndarray] = {}

    def cumulative(self, tau: float) -> np.ndarray:
        key = round(tau, 6)
        if key not in self._cache:
            if tau < 1e-6:
                lag = self.uf
            else:
                a = np.exp(-self.dtf / tau)
                lag, _ = signal.lfilter([1.0 - a], [1.0, -a], self.uf, zi=[a * self.uf[0]])
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = np.concatenate([[0.0], np.cumsum(0.5 * (lag[1:] + lag[:-1]))
                                               * self.dtf])
        return self._cache[key]

    def x(self, tau: float, delays: np.ndarray, m: int = 1) -> np.ndarray:
        """Regressor (n - m, len(delays)): means over the windows [t_k, t_k+m]."""
        c = self.cumulative(tau)
        q = np.interp((self.t[:, None] - delays[None, :]).ravel(), self.tf, c)
        q = q.reshape(len(self.t), len(delays))
        with np.errstate(invalid='ignore', divide='ignore'):  # repeated stamps: NaN, not fitted
            return (q[m:] - q[:-m]) / (self.t[m:] - self.t[:-m])[:, None]


def newey_west(jac: np.ndarray, resid: np.ndarray, lags: int) -> np.ndarray:
    """HAC covariance of least-squares parameters: (J'J)^-1 S (J'J)^-1, Bartlett kernel."""
    g = jac * resid[:, None]
    s = g.T @ g
    for lag in range(1, lags + 1):
        w = 1.0 - lag / (lags + 1.0)
        c = g[lag:].T @ g[:-lag]
        s += w * (c + c.T)
    inv = np.linalg.pinv(jac.T @ jac)
    return inv @ s @ inv


def fit_band(rate_hz: float) -> tuple[float, float, bool]:
    """The band [Hz] the fit uses at gyro rate `rate_hz`: (low, high, low_pass_applied).

    Low = min(HIGHPASS_HZ, 0.2 fs); the low-pass at LOWPASS_HZ applies only below 0.4 fs,
    otherwise the band runs to the Nyquist frequency fs / 2.
    """
    lo = min(HIGHPASS_HZ, 0.2 * rate_hz)
    hi = min(LOWPASS_HZ, 0.4 * rate_hz)
    if hi >= 0.4 * rate_hz - 1e-9:
        return lo, 0.5 * rate_hz, False
    return lo, hi, True


def _highpass(x: np.ndarray, rate_hz: float) -> np.ndarray:
    """The fit band (see fit_band), zero phase, along axis 0."""
    lo, hi, low_pass = fit_band(rate_hz)
    if not low_pass:
        sos = signal.butter(2, lo, 'highpass', fs=rate_hz, output='sos')
    else:
        sos = signal.butter(2, [lo, hi], 'bandpass', fs=rate_hz, output='sos')
    return signal.sosfiltfilt(sos, x, axis=0)


def fit_axis(t: Float1D, w: Float1D, u: Float1D, ok: np.ndarray) -> AxisFit | None:
    """Fit one axis on gyro times t [s], rate w [rad/s], command u; ok (n-1,) intervals to use.

    Returns None when fewer than 50 usable intervals remain.
    """
    t = np.asarray(t, np.float64)
    dt = np.diff(t)
    ok = np.asarray(ok, bool) & (dt > 0)
    rate = 1.0 / float(np.median(dt[dt > 0])) if np.any(dt > 0) else 0.0
    edge = max(1, int(EDGE_S * rate))
    bad = np.concatenate([np.zeros(edge, int), np.cumsum(~ok), np.full(edge, (~ok).sum())])
    ok = ok & ((bad[2 * edge:] - bad[:-2 * edge]) == 0)
    if ok.sum() < 50:
        return None
    w = np.asarray(w, np.float64)
    y_raw = np.diff(w) / np.where(dt > 0, dt, 1.0)
    y = _highpass(y_raw, rate)[ok]
    reg = _Regressor(t, np.asarray(u, np.float64))
    best = (np.inf, 0.0, 0.0)
    for tau in TAUS_S:
        x = _highpass(reg.x(float(tau), DELAYS_S), rate)[ok]
        sxx = np.einsum('ij,ij->j', x, x)
        sxy = x.T @ y
        sse = np.sum(y**2) - sxy**2 / np.where(sxx > 0, sxx, np.inf)
        j = int(np.argmin(sse))
        if sse[j] < best[0]:
            best = (float(sse[j]), float(tau), float(DELAYS_S[j]))
    _, tau0, d0 = best
    with_tau = tau0 >= MIN_TAU_S

    def regressor(p: np.ndarray) -> np.ndarray:
        tau = float(max(p[2], 0.0)) if with_tau else 0.0
        return reg.x(tau, np.array([max(p[1], 0.0)]))[:, 0]

    def resid(p: np.ndarray) -> np.ndarray:
        return p[0] * _highpass(regressor(p), rate)[ok] - y

    x0 = _highpass(reg.x(tau0, np.array([d0])), rate)[ok, 0]
    b0 = float(x0 @ y / max(x0 @ x0, 1e-300))
    p0 = np.array([b0, d0, tau0]) if with_tau else np.array([b0, d0])
    if not np.all(np.isfinite(p0)):  # damaged data (NaN/inf regressors): nothing to fit
        return None
    lo = [-np.inf, 0.0] + ([MIN_TAU_S] if with_tau else [])
    hi = [np.inf, DELAYS_S[-1] + 0.05] + ([0.3] if with_tau else [])
    p0 = np.clip(p0, np.array(lo) + 1e-9, np.array(hi) - 1e-9)
    res = optimize.least_squares(resid, p0, bounds=(lo, hi),
                                 diff_step=[1e-4, 1e-3] + ([1e-2] if with_tau else []),
                                 x_scale='jac', max_nfev=60)
    p = res.x
    r = res.fun
    n = len(r)
    lags = max(int(4 * (n / 100.0) ** (2.0 / 9.0)), int(0.1 * rate))
    cov = newey_west(res.jac, r, lags)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    ss_tot = float(np.sum(y**2))
    r2 = 1.0 - float(np.sum(r**2)) / ss_tot if ss_tot > 0 else float('nan')
    # the bias: mean unexplained acceleration over the used intervals (unfiltered)
    e = y_raw[ok] - p[0] * regressor(p)[ok]
    bias_se = float(np.std(e) * np.sqrt(lags / max(n, 1)))
    at_bound = (p[1] <= 1e-6) or (p[1] >= hi[1] - 1e-6)
    return AxisFit(b=float(p[0]), b_se=float(se[0]), delay_s=float(p[1]),
                   delay_se=None if at_bound else float(se[1]),
                   tau_s=float(p[2]) if with_tau else 0.0,
                   tau_se=float(se[2]) if with_tau else None,
                   bias=float(np.mean(e)), bias_se=bias_se, r2=r2, n=n,
                   u_std=float(np.std(_highpass(np.asarray(u, np.float64), rate))))
