"""Fit of one rate-loop axis: dw/dt = b * lag(u)(t - delay) + bias, in the rate domain.

The command u (dimensionless torque) is taken as continuous (linear between its samples),
passed through the first-order lag tau [s] (solved exactly, piece by piece) and delayed by
`delay` [s]; its running integral C(t) = int lag(u)(s - delay) ds at the gyro times is exact
for the model at any gyro rate. The fit is an output-error fit of the rate: w = b C + a
constant + bias t, both sides band-passed (the constant and the ramp vanish in the band).

Why the rate and not the differenced rate (equation error): in closed loop the gyro noise the
controller sees drives the command, so the regressor is correlated with the differenced noise
of the gyro; the relative equation-error bias of b is -int Re(T) w^2 S_n / int |b X|^2 over the band
(T the complementary sensitivity, S_n the gyro noise spectrum), large on a low-authority axis
(yaw: FX450 simulator, b 20, 11-15 fitted with 0.004 rad/s gyro noise, 19.9 without). In the
rate domain the weight w^2 is gone and the noise is white, uncorrelated with the strictly
causal model output: the same flight gives 19.5-21. Unused intervals (ground, saturation) are
left out of both running sums (stitched across them), so no gap leaves a step in either.

Start: the (tau, delay) grid minimising the band-weighted output error. On more than
GRID_MAX_SAMPLES samples it is searched in the frequency domain: Welch sums S_uu, S_uy,
S_yy over whole in-use windows (uniform grid at the gyro rate) and the regressor's exact
discrete transfer function from its impulse response, so no column is filtered per grid
point; on fewer samples the time-domain grid (every column filtered) is cheap and is used.
Then bounded Gauss-Newton refines (b, delay, tau) in the time domain, with Newey-West (HAC)
standard errors because the residuals are correlated (lags over one period of the band's low
edge).

Both sides are band-passed (zero-phase 2nd-order Butterworth, HIGHPASS_HZ to LOWPASS_HZ, the
same linear filter on each side, so the model is unchanged): below the band the command mostly
answers slow disturbances (wind, trim drift, battery sag) that the model does not hold, and an
unweighted fit there drives b towards zero; above it the gyro is mostly noise.
The bias is then the mean of dw/dt - b x over the flight.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit
from scipy import signal

from logtool._typing import Float1D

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


@dataclass(frozen=True, slots=True)
class AxisFit:
    """Result of `fit_axis`; se are None where a parameter is not separately determined.

    domain: 'acceleration' (equation error: the residual is white in dw/dt, disturbance
    torques dominate) or 'rate' (output error: white in w, gyro noise dominates), whichever
    the band's residual spectrum supports; r2 is the band-passed R^2 in that domain.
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
        from scipy.fft import irfft, next_fast_len, rfft

        nfft = next_fast_len(n + lags + 1, real=True)
        f = rfft(g, nfft, axis=0)
        # c[l, i, j] = sum_k g[k + l, i] g[k, j]
        c = irfft(f[:, :, None] * np.conj(f[:, None, :]), nfft, axis=0)[:lags + 1]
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
        return signal.butter(2, lo, 'highpass', fs=rate_hz, output='sos')
    return signal.butter(2, [lo, hi], 'bandpass', fs=rate_hz, output='sos')


@lru_cache(maxsize=16)
def _band_zi(rate_hz: float) -> np.ndarray:
    return signal.sosfilt_zi(_band_sos(rate_hz))


@njit(cache=True)
def _sos_pass(sos: np.ndarray, zi: np.ndarray, x: np.ndarray) -> np.ndarray:
    """One causal pass of the biquad cascade (direct form II transposed, as scipy's sosfilt),
    its state started at zi * x[0]."""
    y = x.copy()
    x0 = x[0]
    for s in range(sos.shape[0]):
        b0, b1, b2, a1, a2 = sos[s, 0], sos[s, 1], sos[s, 2], sos[s, 4], sos[s, 5]
        z0, z1 = zi[s, 0] * x0, zi[s, 1] * x0
        for k in range(y.shape[0]):
            xk = y[k]
            yk = b0 * xk + z0
            z0 = b1 * xk - a1 * yk + z1
            z1 = b2 * xk - a2 * yk
            y[k] = yk
    return y


@njit(cache=True)
def _sosfiltfilt(sos: np.ndarray, zi: np.ndarray, x: np.ndarray, pad: int) -> np.ndarray:
    """scipy.signal.sosfiltfilt of a 1-D x (odd extension by pad samples, sosfilt_zi states)."""
    n = x.shape[0]
    ext = np.empty(n + 2 * pad)
    for k in range(pad):
        ext[k] = 2.0 * x[0] - x[pad - k]
        ext[n + pad + k] = 2.0 * x[n - 1] - x[n - 2 - k]
    ext[pad:pad + n] = x
    y = _sos_pass(sos, zi, ext)[::-1].copy()
    y = _sos_pass(sos, zi, y)[::-1]
    return y[pad:pad + n].copy()


def _highpass(x: np.ndarray, rate_hz: float) -> np.ndarray:
    """The fit band (see fit_band), zero phase, along axis 0 (scipy's sosfiltfilt)."""
    sos = _band_sos(rate_hz)
    pad = 3 * (2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum())))
    if x.ndim == 1 and len(x) > pad:
        return _sosfiltfilt(sos, _band_zi(rate_hz), np.ascontiguousarray(x, np.float64), pad)
    return signal.sosfiltfilt(sos, x, axis=0)


def _impulse_spectra(taus: np.ndarray, delays: np.ndarray, rate: float, nper: int,
                     bins: np.ndarray) -> np.ndarray:
    """K (len(taus), len(delays), len(bins)): the regressor's discrete transfer from u_k to
    x_k on a uniform grid at `rate` (linear interpolation, lag, delay, interval mean), at the
    Welch bins of an nper-sample window, from its impulse response."""
    pre = 2
    phase = np.exp(2j * np.pi * bins * pre / nper)        # the impulse sits at index `pre`
    out = np.empty((len(taus), len(delays), len(bins)), complex)
    for i, tau in enumerate(taus):
        n_imp = int(np.ceil((delays.max() + 8.0 * max(float(tau), 0.0)) * rate)) + 2 * pre + 2
        t_imp = (np.arange(n_imp) - pre) / rate
        u_imp = np.zeros(n_imp)
        u_imp[pre] = 1.0
        h = _Regressor(t_imp, u_imp).x(float(tau), delays)      # (n_imp - 1, n_d)
        q = -(-n_imp // nper)
        out[i] = (np.fft.rfft(h, q * nper, axis=0)[q * bins] * phase[:, None]).T
    return out


def _spectra(t: Float1D, w: Float1D, u: Float1D, ok: np.ndarray, rate: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, np.ndarray, np.ndarray,
                        np.ndarray] | None:
    """Welch sums over whole in-use windows on a uniform grid at `rate`: S_uu, S_uy, S_yy
    of the command and the differenced rate, the window length, its bins, |H|^4 (H the fit
    band, twice: filtfilt) and |D|^2 (D the differencing: rate = acceleration / D) there;
    None when no window of MIN_WINDOW samples fits in the used intervals."""
    n = int(np.floor((t[-1] - t[0]) * rate)) + 1
    tg = t[0] + np.arange(n) / rate
    okg = ok[np.clip(np.searchsorted(t, tg[:-1] + 0.5 / rate, 'right') - 1, 0, len(ok) - 1)]
    edges = np.flatnonzero(np.diff(np.r_[0, okg.astype(np.int8), 0]))
    runs = list(zip(edges[::2], edges[1::2], strict=True))
    longest = max((e - s for s, e in runs), default=0)
    nper = 1 << int(np.floor(np.log2(max(min(max(SPECTRUM_S * rate, 128), longest), 1))))
    if nper < MIN_WINDOW:
        return None
    starts = np.concatenate([np.arange(s, e - nper + 1, nper // 2) for s, e in runs
                             if e - s >= nper])
    idx = starts[:, None] + np.arange(nper)[None, :]
    yg = np.diff(np.interp(tg, t, w)) * rate
    ug = np.interp(tg[:-1], t, u)
    win = np.hanning(nper)
    yw = yg[idx] - yg[idx].mean(axis=1, keepdims=True)
    uw = ug[idx] - ug[idx].mean(axis=1, keepdims=True)
    fy = np.fft.rfft(yw * win, axis=1)
    fu = np.fft.rfft(uw * win, axis=1)
    f = np.fft.rfftfreq(nper, 1.0 / rate)
    _, hw = signal.sosfreqz(_band_sos(rate), worN=f, fs=rate)
    h4 = np.abs(hw) ** 4
    bins = np.flatnonzero((h4 > 1e-4 * h4.max()) & (f > 0))
    d2 = np.abs((np.exp(2j * np.pi * f[bins] / rate) - 1.0) * rate) ** 2
    return (np.sum(np.abs(fu[:, bins]) ** 2, axis=0),
            np.sum(np.conj(fu[:, bins]) * fy[:, bins], axis=0),
            np.sum(np.abs(fy[:, bins]) ** 2, axis=0), nper, bins, h4[bins], d2)


def _spectral_start(t: Float1D, w: Float1D, u: Float1D, ok: np.ndarray,
                    rate: float) -> tuple[float, float, str] | None:
    """(tau, delay, domain) minimising the band-weighted error in the frequency domain: the
    (TAUS_S, DELAYS_S) grid, then a finer grid around its best point, for the acceleration
    error and for the rate error; the domain whose residual is the whiter one in the band
    (the larger Whittle likelihood of a white residual in that domain) is chosen."""
    sp = _spectra(t, w, u, ok, rate)
    if sp is None:
        return None
    suu, suy, syy, nper, bins, h4, d2 = sp

    def best(k: np.ndarray, taus: np.ndarray, delays: np.ndarray, wt: np.ndarray
             ) -> tuple[float, float, float]:
        sxy = (wt * np.real(np.conj(k) * suy)).sum(axis=2)
        sxx = (wt * np.abs(k) ** 2 * suu).sum(axis=2)
        sse = (wt * syy).sum() - sxy**2 / np.where(sxx > 0, sxx, np.inf)
        i, j = np.unravel_index(int(np.argmin(sse)), sse.shape)
        b = float(sxy[i, j] / sxx[i, j]) if sxx[i, j] > 0 else 0.0
        return b, float(taus[i]), float(delays[j])

    k_grid = _impulse_spectra(TAUS_S, DELAYS_S, rate, nper, bins)
    band = h4 >= 0.25 * h4.max()                       # |H|^2 >= 1/2: the band itself
    out = []
    for domain, wt in (('acceleration', h4), ('rate', h4 / d2)):
        _, tau0, d0 = best(k_grid, TAUS_S, DELAYS_S, wt)
        step = float(DELAYS_S[1] - DELAYS_S[0])
        delays = np.unique(np.clip(d0 + np.linspace(-step, step, 21), 0.0, DELAYS_S[-1]))
        if tau0 > 0:
            ratio = float(TAUS_S[2] / TAUS_S[1])
            taus = tau0 * np.geomspace(1.0 / ratio, ratio, 11)
            taus = taus[taus >= MIN_TAU_S] if tau0 >= MIN_TAU_S else np.array([tau0])
        else:
            taus = np.array([0.0, MIN_TAU_S, float(TAUS_S[1])])
        taus = np.unique(taus)
        b1, tau1, d1 = best(_impulse_spectra(taus, delays, rate, nper, bins), taus, delays, wt)
        k = _impulse_spectra(np.array([tau1]), np.array([d1]), rate, nper, bins)[0, 0]
        res = (syy - 2.0 * b1 * np.real(np.conj(k) * suy) + b1**2 * np.abs(k) ** 2 * suu)[band]
        scale = np.ones(band.sum()) if domain == 'acceleration' else d2[band]
        # -log-likelihood of a residual white in this domain (Whittle, variance profiled)
        nll = band.sum() * np.log(max(float(np.mean(res / scale)), 1e-300)) \
            + float(np.sum(np.log(scale)))
        out.append((nll, tau1, d1, domain))
    _, tau, d, domain = min(out)
    return tau, d, domain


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
                  ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Bounded Gauss-Newton on (delay[, tau]) with b profiled out (linear: b = x'y / x'x),
    forward-difference Jacobian and step halving. xf(q) is the fitted regressor.

    Returns b, q, the residual b x - y and the Jacobian in (b, delay[, tau]) at the result.
    """
    def solve(q: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        x = xf(q)
        b = float(x @ y) / max(float(x @ x), 1e-300)
        return b, x, b * x - y

    def jacobian(q: np.ndarray, b: float, x: np.ndarray) -> np.ndarray:
        cols = [x]
        for i in range(len(q)):
            h = (2.5e-4, max(0.01 * q[-1], 1e-4))[i]
            qq = q.copy()
            qq[i] = q[i] + h if q[i] + h <= hi[i] else q[i] - h
            cols.append(b * (xf(qq) - x) / (qq[i] - q[i]))
        return np.column_stack(cols)

    b, x, r = solve(q)
    sse = float(r @ r)
    jac = jacobian(q, b, x)
    for _ in range(GN_STEPS):
        dq = (np.linalg.pinv(jac.T @ jac) @ (-(jac.T @ r)))[1:]
        for lam in (1.0, 0.5, 0.25):
            qn = np.clip(q + lam * dq, lo, hi)
            bn, xn, rn = solve(qn)
            if float(rn @ rn) < sse:
                break
        else:
            break
        small = np.all(np.abs(qn - q) < GN_TOL[:len(q)])
        q, b, x, r, sse = qn, bn, xn, rn, float(rn @ rn)
        jac = jacobian(q, b, x)
        if small:
            break
    return b, q, r, jac


def fit_axis(t: Float1D, w: Float1D, u: Float1D, ok: np.ndarray) -> AxisFit | None:
    """Fit one axis on gyro times t [s], rate w [rad/s], command u; ok (n-1,) intervals to use.

    Returns None when fewer than 50 usable intervals remain or the data are not finite.
    """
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
    use = np.zeros(len(t), bool)                   # rate samples: both intervals in ok
    use[1:-1] = ok[1:] & ok[:-1]
    u_std = float(np.std(_highpass(u, rate)))
    start = _spectral_start(t, w, u, ok, rate) if len(t) > GRID_MAX_SAMPLES else None
    tau, d, domain = start if start is not None else (0.0, 0.0, 'acceleration')
    reg = _Regressor(t, u)
    y_raw = np.diff(w) / np.where(dt > 0, dt, 1.0)
    if domain == 'rate':        # w = b C + const + bias t: running sums, stitched
        y = _highpass(np.r_[0.0, np.cumsum(np.where(keep, np.diff(w), 0.0))], rate)[use]

        def columns(tau: float, delays: np.ndarray = DELAYS_S) -> np.ndarray:
            return _highpass(reg.c(tau, delays, keep), rate)[use]
    else:                       # dw/dt = b x + bias: interval means
        y = _highpass(y_raw, rate)[ok]

        def columns(tau: float, delays: np.ndarray = DELAYS_S) -> np.ndarray:
            return _highpass(reg.x(tau, delays), rate)[ok]
    if start is None:
        tau, d = _time_grid_start(y, columns)
    with_tau = tau >= MIN_TAU_S
    tau = tau if with_tau else 0.0

    def xf(q: np.ndarray) -> np.ndarray:
        x = columns(float(q[1]) if with_tau else 0.0, np.array([max(q[0], 0.0)]))
        return x[:, 0] if x.ndim == 2 else x

    q0 = np.array([d, tau]) if with_tau else np.array([d])
    x0 = xf(q0)
    if not (np.isfinite(float(x0 @ x0)) and float(x0 @ x0) > 0):   # damaged data
        return None
    lo = np.array([0.0] + ([MIN_TAU_S] if with_tau else []))
    hi = np.array([DELAYS_S[-1] + 0.05] + ([0.3] if with_tau else []))
    b, q, r, jac = _gauss_newton(xf, y, np.clip(q0, lo, hi), lo, hi)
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
    x_raw = reg.x(tau, np.array([d]))[:, 0]
    e = (y_raw - b * x_raw)[ok]
    bias_se = float(np.std(e) * np.sqrt(lags / max(n, 1)))
    at_bound = d <= 1e-6 or d >= hi[0] - 1e-6
    return AxisFit(b=b, b_se=float(se[0]), delay_s=d,
                   delay_se=None if at_bound else float(se[1]),
                   tau_s=tau, tau_se=float(se[2]) if with_tau else None,
                   bias=float(np.mean(e)), bias_se=bias_se, r2=r2, n=n,
                   u_std=u_std, domain=domain)
