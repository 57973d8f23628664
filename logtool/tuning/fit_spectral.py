"""Frequency-domain start of the rate-loop fit (logtool.tuning.fit): the (tau, delay) grid and
the error domain, from Welch sums over whole in-use windows on a uniform grid at the gyro rate
and the regressors' exact discrete transfer functions (from their impulse responses), so no
column is filtered per grid point.

With `lead` (yaw) the model holds a second regressor, d/dt lag(u)(t - delay): the rotors'
reaction torque J_r dw_i/dt (see logtool.tuning.fit). Its transfer is (K(0) - K(tau)) / tau,
K the lagged regressor's (exact: tau v' = u - v).
"""

from __future__ import annotations

import numpy as np

from logtool._typing import Float1D
from logtool.dsp import sosfreqz
from logtool.tuning.fit import (
    DELAYS_S,
    MIN_LEAD_S,
    MIN_TAU_S,
    MIN_WINDOW,
    SPECTRUM_S,
    TAUS_S,
    _band_sos,
    _Regressor,
)

TAU_EPS_S = 1e-3    # lead of an unlagged command: (K(0) - K(eps)) / eps


def impulse_spectra(taus: np.ndarray, delays: np.ndarray, rate: float, nper: int,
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


def spectra(t: Float1D, w: Float1D, u: Float1D, ok: np.ndarray, rate: float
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
    _, hw = sosfreqz(_band_sos(rate), worN=f, fs=rate)
    h4 = np.abs(hw) ** 4
    bins = np.flatnonzero((h4 > 1e-4 * h4.max()) & (f > 0))
    d2 = np.abs((np.exp(2j * np.pi * f[bins] / rate) - 1.0) * rate) ** 2
    return (np.sum(np.abs(fu[:, bins]) ** 2, axis=0),
            np.sum(np.conj(fu[:, bins]) * fy[:, bins], axis=0),
            np.sum(np.abs(fy[:, bins]) ** 2, axis=0), nper, bins, h4[bins], d2)


def _lead_spectra(k: np.ndarray, taus: np.ndarray, delays: np.ndarray, rate: float, nper: int,
                  bins: np.ndarray) -> np.ndarray:
    """K2 (like k): the transfer of d/dt lag(u)(t - d), interval means, from the lagged K."""
    k0 = impulse_spectra(np.array([0.0, TAU_EPS_S]), delays, rate, nper, bins)
    out = np.empty_like(k)
    for i, tau in enumerate(taus):
        out[i] = (k0[0] - (k[i] if tau > 0 else k0[1])) / (tau if tau > 0 else TAU_EPS_S)
    return out


def spectral_start(t: Float1D, w: Float1D, u: Float1D, ok: np.ndarray, rate: float,
                   lead: bool = False) -> dict[bool, tuple[float, float, str, np.ndarray]] | None:
    """Starts {with_lead: (tau, delay, domain, coefficients)} minimising the band-weighted
    error in the frequency domain: the (TAUS_S, DELAYS_S) grid for the acceleration error and
    for the rate error, the domain whose residual is the whiter one in the band there (the
    larger Whittle likelihood of a white residual in that domain), then a finer grid around
    that domain's best point. The lead model (`lead`) only in addition. None when no Welch
    window fits in the used intervals."""
    sp = spectra(t, w, u, ok, rate)
    if sp is None:
        return None
    suu, suy, syy, nper, bins, h4, d2 = sp

    def best(ks: list[np.ndarray], taus: np.ndarray, delays: np.ndarray, wt: np.ndarray
             ) -> tuple[np.ndarray, float, float]:
        r = np.stack([(wt * np.real(np.conj(k) * suy)).sum(axis=-1) for k in ks])
        g = np.stack([np.stack([(wt * np.real(np.conj(a) * c) * suu).sum(axis=-1) for c in ks])
                      for a in ks])                                   # (p, p, n_tau, n_d)
        if len(ks) == 1:
            beta = r / np.where(g[0] > 0, g[0], np.inf)
        else:
            det = g[0, 0] * g[1, 1] - g[0, 1] ** 2
            det = np.where(det > 0, det, np.inf)
            beta = np.stack([(g[1, 1] * r[0] - g[0, 1] * r[1]) / det,
                             (g[0, 0] * r[1] - g[0, 1] * r[0]) / det])
        sse = (wt * syy).sum() - (beta * r).sum(axis=0)
        i, j = np.unravel_index(int(np.argmin(sse)), sse.shape)
        return beta[:, i, j], float(taus[i]), float(delays[j])

    def regressors(taus: np.ndarray, delays: np.ndarray, p: int) -> list[np.ndarray]:
        k = impulse_spectra(taus, delays, rate, nper, bins)
        return [k, _lead_spectra(k, taus, delays, rate, nper, bins)] if p == 2 else [k]

    k_grid = regressors(TAUS_S, DELAYS_S, 2 if lead else 1)
    band = h4 >= 0.25 * h4.max()                       # |H|^2 >= 1/2: the band itself

    def nll(beta: np.ndarray, ks: list[np.ndarray], scale: np.ndarray) -> float:
        """-log-likelihood of a residual white in the domain of `scale` (Whittle, variance
        profiled) over the band."""
        kb = sum(c * k for c, k in zip(beta, ks, strict=True))
        res = (syy - 2.0 * np.real(np.conj(kb) * suy) + np.abs(kb) ** 2 * suu)[band]
        return band.sum() * np.log(max(float(np.mean(res / scale)), 1e-300)) \
            + float(np.sum(np.log(scale)))

    starts = {}
    step = float(DELAYS_S[1] - DELAYS_S[0])
    for p in (1, 2) if lead else (1,):
        coarse = []
        for domain, wt, scale in (('acceleration', h4, np.ones(band.sum())),
                                  ('rate', h4 / d2, d2[band])):
            beta, tau0, d0 = best(k_grid[:p], TAUS_S, DELAYS_S, wt)
            i, j = int(np.searchsorted(TAUS_S, tau0)), int(np.searchsorted(DELAYS_S, d0))
            coarse.append((nll(beta, [k[i, j] for k in k_grid[:p]], scale), tau0, d0, domain,
                           wt))
        _, tau0, d0, domain, wt = min(coarse, key=lambda o: o[0])   # the whiter residual
        if p == 2:
            beta = best(k_grid, TAUS_S, DELAYS_S, wt)[0]
            if not (beta[1] > 0 and beta[1] >= MIN_LEAD_S * beta[0]):  # no lead: not refined
                starts[True] = (tau0, d0, domain, beta)
                continue
        delays = np.unique(np.clip(d0 + np.linspace(-step, step, 21), 0.0, DELAYS_S[-1]))
        if tau0 > 0:
            ratio = float(TAUS_S[2] / TAUS_S[1])
            taus = tau0 * np.geomspace(1.0 / ratio, ratio, 11)
            taus = taus[taus >= MIN_TAU_S] if tau0 >= MIN_TAU_S else np.array([tau0])
        else:
            taus = np.array([0.0, MIN_TAU_S, float(TAUS_S[1])])
        taus = np.unique(taus)
        beta, tau, d = best(regressors(taus, delays, p), taus, delays, wt)
        starts[p == 2] = (tau, d, domain, beta)
    return starts
