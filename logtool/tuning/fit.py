"""Fit of one rate-loop axis: dw/dt = b lag(u)(t - delay) [+ lead d/dt lag(u)(t - delay)] + bias.

The command u (dimensionless torque) is taken as continuous (linear between its samples),
passed through the first-order lag tau [s] (solved exactly, piece by piece) and delayed by
`delay` [s]. Two error domains, both exact for the model at any gyro rate:
- acceleration (equation error): (w_k+1 - w_k) / dt_k = b x_k + bias, x_k the interval mean
  of lag(u)(t - d);
- rate (output error): w_k = b C_k + const + bias t_k, C the running integral of lag(u)(t - d),
  both running sums stitched across unused intervals (ground, saturation).
The residual decides (logtool.tuning.fit_spectral): the domain where it is the whiter in the
band. Where disturbance torques dominate it is white in the acceleration (the shared real logs:
every roll and pitch fit); where gyro noise dominates it is white in the rate, and there the
equation error is biased in closed loop: the noise the controller sees drives the command, so
the regressor correlates with the differenced noise (relative bias of b -int Re(T) w^2 S_n /
int |b X|^2, T the complementary sensitivity). The FX450 simulator's yaw (b 20, 0.004 rad/s
gyro noise) gave b 11-15 that way, 19.9 with a noise-free gyro, 20.5 in the rate domain.

lead (yaw only, `fit_axis(lead=True)`): the rotors' reaction torque J_r dw_i/dt, which with
the motor lag is lead d/dt lag(u), lead = n J_r C_r / J_zz on an n-rotor multirotor (spin-signed
yaw mixing). It dominates the yaw above 2 c_M w_h / J_r (0.6-1.5 Hz on the simulator's random
airframes), so a b-only model fits it as b +24..+150 % at tau 0. Kept only where the data show
it: lead > LEAD_T standard errors (it is >= 0 physically; a negative one is the controller's
own law, u ~ -K w, seen through the closed loop) and lead / b >= MIN_LEAD_S (design choice:
below that the corner b / lead lies above 4 Hz, where b + lead s ~ b e^(s lead / b) trades with
the delay; measured on J_r = 0 airframes: spurious 5-17 ms leads with delays 5-12 ms long; with
rotor inertia 100-170 ms, the shared logs' two kept yaw leads 77 and 106 ms).

Start: the (tau, delay) grid minimising the band-weighted error. On more than
GRID_MAX_SAMPLES samples it is searched in the frequency domain (fit_spectral); on fewer the
time-domain grid (every column filtered, acceleration domain) is cheap and is used. Then
bounded Gauss-Newton refines (b[, lead], delay, tau) in the time domain, with Newey-West (HAC)
standard errors because the residuals are correlated (rate domain: lags over one period of the
band's low edge).

Both sides are band-passed (zero-phase 2nd-order Butterworth, HIGHPASS_HZ to LOWPASS_HZ, the
same linear filter on each side, so the model is unchanged): below the band the command mostly
answers slow disturbances (wind, trim drift, battery sag) that the model does not hold, and an
unweighted fit there drives b towards zero; above it the gyro is mostly noise.
The bias is then the mean of dw/dt - b x [- lead x'] over the flight.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from logtool._typing import Float1D
from logtool.dsp import butter, next_fast_len, sos_padlen, sosfilt_zi, sosfiltfilt
from logtool.dsp.kernels import sosfiltfilt_cols

DELAYS_S = np.arange(0.0, 0.1501, 0.0025)
TAUS_S = np.concatenate([[0.0], np.geomspace(0.004, 0.25, 24)])
MIN_TAU_S = 0.002              # below this [s] the lag is not separable from the delay
HIGHPASS_HZ = 2.0              # design choice: disturbances taken to lie below this
LOWPASS_HZ = 20.0              # design choice: the rate-loop band ends here (or at 0.4 fs)
EDGE_S = 0.5                   # samples this close to an unused interval are left out
SPECTRUM_S = 4.0               # Welch window of the (tau, delay) search [s]
GN_STEPS = 6                   # Gauss-Newton steps from the spectral start
GN_TOL = np.array([5e-5, 2e-4])  # converged below these steps of delay, tau [s]
GRID_MAX_SAMPLES = 1000        # up to this many samples: the time-domain grid (cheap)
MIN_WINDOW = 32                # fewest samples in a window (else the time-domain grid)
LEAD_T = 2.0                   # the reaction-torque lead is kept above this many std errors
MIN_LEAD_S = 0.04              # and where lead / b [s] puts its corner below 4 Hz (see below)


@dataclass(frozen=True, slots=True)
class AxisFit:
    """Result of `fit_axis`; se are None where a parameter is not separately determined.

    domain: 'acceleration' (equation error: the residual is white in dw/dt, disturbance
    torques dominate) or 'rate' (output error: white in w, gyro noise dominates), whichever
    the band's residual spectrum supports; r2 is the band-passed R^2 in that domain.
    lead [rad/s per unit]: coefficient of d/dt lag(u)(t - delay) (the rotors' reaction torque,
    yaw), None where not fitted.
    """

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
    domain: str = 'acceleration'
    lead: float | None = None
    lead_se: float | None = None


@njit(cache=True)
def _lag_cumulative(tk: np.ndarray, uk: np.ndarray, tau: float, q: np.ndarray) -> np.ndarray:
    """Integral [unit s] from tk[0] to each q (ascending) of v = lag_tau(u), exactly.

    u is linear between its samples (tk, uk) and constant outside them; v starts at uk[0] in
    steady state and solves tau v' = u - v (tau = 0: v = u). On an interval of length h with
    slope g, v(s) = u(s) - tau g + A exp(-s / tau), A = v_0 - u_0 + tau g.
    """
    n, m = tk.shape[0], q.shape[0]
    out = np.empty(m)
    v, c, i, j = uk[0], 0.0, 0, 0
    h_last, e_last, s_last, es_last = -1.0, 0.0, -1.0, 0.0     # exp() reused on even steps
    while j < m and q[j] < tk[0]:
        out[j] = (q[j] - tk[0]) * uk[0]
        j += 1
    while j < m:
        while i < n - 1 and q[j] >= tk[i + 1]:
            h = tk[i + 1] - tk[i]
            if h > 0:
                g = (uk[i + 1] - uk[i]) / h
                if tau > 0:
                    if abs(h - h_last) > 1e-12:
                        h_last, e_last = h, np.exp(-h / tau)
                    a = v - uk[i] + tau * g
                    c += uk[i] * h + 0.5 * g * h * h - tau * g * h + a * tau * (1.0 - e_last)
                    v = uk[i + 1] - tau * g + a * e_last
                else:
                    c += 0.5 * (uk[i] + uk[i + 1]) * h
                    v = uk[i + 1]
            i += 1
        s = q[j] - tk[i]
        g = (uk[i + 1] - uk[i]) / (tk[i + 1] - tk[i]) if i < n - 1 else 0.0
        part = uk[i] * s + 0.5 * g * s * s
        if tau > 0:
            if abs(s - s_last) > 1e-12:
                s_last, es_last = s, np.exp(-s / tau)
            a = v - uk[i] + tau * g
            part += -tau * g * s + a * tau * (1.0 - es_last)
        out[j] = c + part
        j += 1
    return out


class _Regressor:
    """Interval means of lag(u)(t - d) at the gyro times, for any (tau, d) (exact)."""

    def __init__(self, t: Float1D, u: Float1D) -> None:
        self.t = np.ascontiguousarray(t, np.float64)
        self.u = np.ascontiguousarray(u, np.float64)

    def c(self, tau: float, delays: np.ndarray, keep: np.ndarray) -> np.ndarray:
        """Running integrals (n, len(delays)) of lag(u)(t - d) at the gyro times, each
        interval's increment counted only where keep (n - 1,) is True (stitched)."""
        tau = float(tau) if tau >= 1e-6 else 0.0
        out = np.zeros((len(self.t), len(delays)))
        for j, d in enumerate(np.asarray(delays, np.float64)):
            c = _lag_cumulative(self.t, self.u, tau, self.t - float(d))
            out[1:, j] = np.cumsum(np.where(keep, np.diff(c), 0.0))
        return out

    def v(self, tau: float, delays: np.ndarray, keep: np.ndarray | None = None,
          c_tau: np.ndarray | None = None) -> np.ndarray:
        """lag(u)(t - d) at the gyro times (n, len(delays)), exact (tau v' = u - v: its
        running integral is (C(0) - C(tau)) / tau); with keep, stitched like `c` (c_tau:
        that `c(tau, delays, keep)`, reused)."""
        tau = float(tau) if tau >= 1e-6 else 0.0
        if keep is not None and tau > 0:
            c_tau = self.c(tau, delays, keep) if c_tau is None else c_tau
            return (self.c(0.0, delays, keep) - c_tau) / tau
        out = np.empty((len(self.t), len(delays)))
        for j, d in enumerate(np.asarray(delays, np.float64)):
            q = self.t - float(d)
            if tau > 0:
                v = self.u[0] + (_lag_cumulative(self.t, self.u, 0.0, q)
                                 - _lag_cumulative(self.t, self.u, tau, q)) / tau
            else:
                v = np.interp(q, self.t, self.u)
            if keep is not None:
                v = np.r_[0.0, np.cumsum(np.where(keep, np.diff(v), 0.0))]
            out[:, j] = v
        return out

    def x(self, tau: float, delays: np.ndarray, m: int = 1) -> np.ndarray:
        """Regressor (n - m, len(delays)): means over the windows [t_k, t_k+m]."""
        tau = float(tau) if tau >= 1e-6 else 0.0
        out = np.empty((len(self.t) - m, len(delays)))
        span = self.t[m:] - self.t[:-m]
        for j, d in enumerate(np.asarray(delays, np.float64)):
            c = _lag_cumulative(self.t, self.u, tau, self.t - float(d))
            with np.errstate(invalid='ignore', divide='ignore'):  # repeated stamps: NaN
                out[:, j] = (c[m:] - c[:-m]) / span
        return out


def newey_west(jac: np.ndarray, resid: np.ndarray, lags: int) -> np.ndarray:
    """HAC covariance of least-squares parameters: (J'J)^-1 S (J'J)^-1, Bartlett kernel.

    Beyond 64 lags the score autocovariances come from one FFT (linear: padded).
    """
    g = jac * resid[:, None]
    n = g.shape[0]
    lags = int(min(lags, n - 1))
    w = 1.0 - np.arange(1, lags + 1) / (lags + 1.0)
    if lags <= 64:
        gt = np.ascontiguousarray(g.T)
        c = np.stack([gt[:, lag:] @ gt[:, :n - lag].T for lag in range(lags + 1)])
    else:
        nfft = next_fast_len(n + lags + 1, real=True)
        f = np.fft.rfft(g, nfft, axis=0)
        # c[l, i, j] = sum_k g[k + l, i] g[k, j]
        c = np.fft.irfft(f[:, :, None] * np.conj(f[:, None, :]), nfft, axis=0)[:lags + 1]
    s = c[0] + np.einsum('l,lij->ij', w, c[1:] + np.transpose(c[1:], (0, 2, 1)))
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


@lru_cache(maxsize=16)
def _band_sos(rate_hz: float) -> np.ndarray:
    lo, hi, low_pass = fit_band(rate_hz)
    if not low_pass:
        return butter(2, lo, 'highpass', fs=rate_hz, output='sos')
    return butter(2, [lo, hi], 'bandpass', fs=rate_hz, output='sos')


@lru_cache(maxsize=16)
def _band_zi(rate_hz: float) -> np.ndarray:
    return sosfilt_zi(_band_sos(rate_hz))


def _highpass(x: np.ndarray, rate_hz: float) -> np.ndarray:
    """The fit band (see fit_band), zero phase, along axis 0 (scipy's sosfiltfilt: the
    logtool.dsp kernel with the band's sosfilt_zi cached; C-contiguous up to 4 columns)."""
    sos = _band_sos(rate_hz)
    pad = sos_padlen(sos)
    if len(x) <= pad or (x.ndim == 2 and x.shape[1] > 4):   # too short: scipy's ValueError
        return sosfiltfilt(sos, x, axis=0)
    x2 = np.ascontiguousarray(x, np.float64)
    y = sosfiltfilt_cols(sos, _band_zi(rate_hz), x2.reshape(len(x2), -1), pad)
    return np.ascontiguousarray(y[::-1][pad:pad + len(x2)]).reshape(x2.shape)


def _time_grid_start(y: np.ndarray, columns: Callable[[float], np.ndarray]
                     ) -> tuple[float, float]:
    """(tau, delay) of the time-domain grid (columns(tau): the fitted regressor at every
    DELAYS_S): for slow logs and short, broken-up data, where the few samples make it cheap
    and the Welch windows too short."""
    best = (np.inf, 0.0, 0.0)
    for tau in TAUS_S:
        x = columns(float(tau))
        sxx = np.einsum('ij,ij->j', x, x)
        sse = np.sum(y**2) - (x.T @ y) ** 2 / np.where(sxx > 0, sxx, np.inf)
        j = int(np.argmin(sse))
        if sse[j] < best[0]:
            best = (float(sse[j]), float(tau), float(DELAYS_S[j]))
    return best[1], best[2]


def _gauss_newton(xf: Callable[[np.ndarray], np.ndarray], y: np.ndarray, q: np.ndarray,
                  lo: np.ndarray, hi: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bounded Gauss-Newton on (delay[, tau]) with the linear coefficients profiled out
    (least squares on the columns of xf(q), (n, p)), forward-difference Jacobian and step
    halving.

    Returns the coefficients (p,), q, the residual X beta - y and the Jacobian in
    (beta, delay[, tau]) at the result.
    """
    def solve(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = xf(q)
        g = x.T @ x
        beta = np.linalg.solve(g, x.T @ y) if np.linalg.cond(g) < 1e12 else \
            np.linalg.lstsq(x, y, rcond=None)[0]
        return beta, x, x @ beta - y

    def jacobian(q: np.ndarray, beta: np.ndarray, x: np.ndarray) -> np.ndarray:
        cols = [x]
        for i in range(len(q)):
            h = (2.5e-4, max(0.01 * q[-1], 1e-4))[i]
            qq = q.copy()
            qq[i] = q[i] + h if q[i] + h <= hi[i] else q[i] - h
            cols.append(((xf(qq) - x) @ beta / (qq[i] - q[i]))[:, None])
        return np.column_stack(cols)

    beta, x, r = solve(q)
    sse = float(r @ r)
    jac = jacobian(q, beta, x)
    p = x.shape[1]
    for _ in range(GN_STEPS):
        dq = (np.linalg.pinv(jac.T @ jac) @ (-(jac.T @ r)))[p:]
        for lam in (1.0, 0.5, 0.25):
            qn = np.clip(q + lam * dq, lo, hi)
            bn, xn, rn = solve(qn)
            if float(rn @ rn) < sse:
                break
        else:
            break
        small = np.all(np.abs(qn - q) < GN_TOL[:len(q)])
        q, beta, x, r, sse = qn, bn, xn, rn, float(rn @ rn)
        jac = jacobian(q, beta, x)
        if small:
            break
    return beta, q, r, jac


def _lead_shown(lead: float, lead_se: float, b: float) -> bool:
    """The reaction-torque lead is kept (see the module docstring)."""
    return bool(lead > LEAD_T * lead_se and lead >= MIN_LEAD_S * b)


def fit_axis(t: Float1D, w: Float1D, u: Float1D, ok: np.ndarray,
             lead: bool = False) -> AxisFit | None:
    """Fit one axis on gyro times t [s], rate w [rad/s], command u; ok (n-1,) intervals to use.

    lead: also fit dw/dt += lead * d/dt lag(u)(t - delay) (yaw: the rotors' reaction torque),
    kept where the data show it. Returns None when fewer than 50 usable intervals remain or
    the data are not finite.
    """
    from logtool.tuning.fit_spectral import spectral_start

    t = np.asarray(t, np.float64)
    w = np.asarray(w, np.float64)
    u = np.asarray(u, np.float64)
    dt = np.diff(t)
    keep = np.asarray(ok, bool) & (dt > 0)         # where the model holds: both running sums
    rate = 1.0 / float(np.median(dt[dt > 0])) if np.any(dt > 0) else 0.0
    edge = max(1, int(EDGE_S * rate))
    bad = np.concatenate([np.zeros(edge, int), np.cumsum(~keep), np.full(edge, (~keep).sum())])
    ok = keep & ((bad[2 * edge:] - bad[:-2 * edge]) == 0)
    if ok.sum() < 50 or not (np.all(np.isfinite(w)) and np.all(np.isfinite(u))):
        return None
    starts = spectral_start(t, w, u, ok, rate, lead) if len(t) > GRID_MAX_SAMPLES else None
    if lead and starts is not None:                 # tried in the time domain where shown
        beta = starts[True][3]
        lead = bool(beta[1] > 0 and beta[1] >= MIN_LEAD_S * beta[0])
    if lead:
        f = _fit(t, w, u, keep, ok, rate, None if starts is None else starts[True][:3], True)
        if f is None or (f.lead is not None and _lead_shown(f.lead, f.lead_se or 0.0, f.b)):
            return f
    return _fit(t, w, u, keep, ok, rate, None if starts is None else starts[False][:3], False)


def _fit(t: Float1D, w: Float1D, u: Float1D, keep: np.ndarray, ok: np.ndarray, rate: float,
         start: tuple[float, float, str] | None, lead: bool) -> AxisFit | None:
    """fit_axis on one model from one start (None: the time-domain grid)."""
    dt = np.diff(t)
    use = np.zeros(len(t), bool)                   # rate samples: both intervals in ok
    use[1:-1] = ok[1:] & ok[:-1]
    u_std = float(np.std(_highpass(u, rate)))
    tau, d, domain = start if start is not None else (0.0, 0.0, 'acceleration')
    reg = _Regressor(t, u)
    y_raw = np.diff(w) / np.where(dt > 0, dt, 1.0)
    if domain == 'rate':        # w = b C + const + bias t: running sums, stitched
        y = _highpass(np.r_[0.0, np.cumsum(np.where(keep, np.diff(w), 0.0))], rate)[use]

        def columns(tau: float, delays: np.ndarray = DELAYS_S, p: int = 1) -> np.ndarray:
            x = reg.c(tau, delays, keep)
            if p == 2:      # running integral of v' = (u - v) / tau: v itself, stitched
                x = np.column_stack([x, reg.v(tau, delays, keep, x)])
            return _highpass(x, rate)[use]
    else:                       # dw/dt = b x + bias: interval means
        y = _highpass(y_raw, rate)[ok]

        def columns(tau: float, delays: np.ndarray = DELAYS_S, p: int = 1) -> np.ndarray:
            x = reg.x(tau, delays)
            if p == 2:      # interval mean of v' = (u - v) / tau
                x = np.column_stack([x, (reg.x(0.0, delays) - x) / tau if tau >= 1e-6 else
                                     np.diff(reg.v(0.0, delays), axis=0) / dt[:, None]])
            return _highpass(x, rate)[ok]
    if start is None:
        tau, d = _time_grid_start(y, columns)
    with_tau = tau >= MIN_TAU_S
    tau = tau if with_tau else 0.0

    p = 2 if lead else 1

    def xf(q: np.ndarray) -> np.ndarray:
        x = columns(float(q[1]) if with_tau else 0.0, np.array([max(q[0], 0.0)]), p)
        return x if x.ndim == 2 else x[:, None]

    q0 = np.array([d, tau]) if with_tau else np.array([d])
    x0 = xf(q0)[:, 0]
    if not (np.isfinite(float(x0 @ x0)) and float(x0 @ x0) > 0):   # damaged data
        return None
    lo = np.array([0.0] + ([MIN_TAU_S] if with_tau else []))
    hi = np.array([DELAYS_S[-1] + 0.05] + ([0.3] if with_tau else []))
    beta, q, r, jac = _gauss_newton(xf, y, np.clip(q0, lo, hi), lo, hi)
    b = float(beta[0])
    d = float(q[0])
    tau = float(q[1]) if with_tau else 0.0
    n = len(r)
    # HAC lags: the rate residual is correlated over a period of the band's low edge
    span = 1.0 / fit_band(rate)[0] if domain == 'rate' else 0.1
    lags = max(int(4 * (n / 100.0) ** (2.0 / 9.0)), int(span * rate))
    se = np.sqrt(np.clip(np.diag(newey_west(jac, r, lags)), 0.0, None))
    ss_tot = float(np.sum(y**2))
    r2 = 1.0 - float(np.sum(r**2)) / ss_tot if ss_tot > 0 else float('nan')
    # the bias: mean unexplained acceleration over the used intervals (unfiltered)
    e = y_raw - b * reg.x(tau, np.array([d]))[:, 0]
    if lead:
        e = e - float(beta[1]) * np.diff(reg.v(tau, np.array([d]))[:, 0]) / np.where(dt > 0, dt, 1)
    e = e[ok]
    bias_se = float(np.std(e) * np.sqrt(lags / max(n, 1)))
    at_bound = d <= 1e-6 or d >= hi[0] - 1e-6
    return AxisFit(b=b, b_se=float(se[0]), delay_s=d,
                   delay_se=None if at_bound else float(se[p]),
                   tau_s=tau, tau_se=float(se[p + 1]) if with_tau else None,
                   bias=float(np.mean(e)), bias_se=bias_se, r2=r2, n=n,
                   u_std=u_std, domain=domain, lead=float(beta[1]) if lead else None,
                   lead_se=float(se[1]) if lead else None)
