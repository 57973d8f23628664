"""Motor map from modulated window integrals: C_r, w_b and the thrust curve f from commands
logged at any rate.

The motor is a first-order lag, T_m w' = C_r h_f(sigma(t - d)) + w_b - w, with h_f(s) =
sqrt(f s^2 + (1 - f) s) the thrust-curve shape (motor.thrust_curve). Multiply by a smooth window
phi_j (Hann, WINDOW_S long, zero with its slope at both ends) and integrate; by parts
int phi w' = -int phi' w, so, exactly and for any logging rates,

    <w>_j = C_r <h_f(sigma(. - d))>_j + w_b + T_m <w>'_j,

with <v>_j = int phi_j v / int phi_j and <w>'_j = int phi_j' w / int phi_j. Every term is a
smooth-weighted integral: a logged series only has to be an unbiased sample of its signal, the
quadrature has no end effects, and a small error in the delay d is absorbed by the T_m term to
first order. Commands logged at the loop rate are integrated as held values (exact); slower
logs are snapshots of what the loop held for one tick, integrated as points.

Errors in variables: a snapshot log misses what the loop did between snapshots, so <h>_j carries
a sampling error, while <w>_j (a rotor speed smoothed by the motor lag, sampled by the ESC) is
accurate. The regression then runs the other way, <h>_j on (<w>_j, 1, <w>'_j, <h>'_j) (the
last for a residual delay), so that error sits in the regressand and biases nothing; windows
are weighted by the sampling variance their own snapshots show and divided by the curve's
slope at their mean command (the residual in command units at every f), with one Huber pass.
f is profiled on F_GRID ([0, 1]) and refined by exact evaluations, then tested against the
affine map (`curve_test`): where the bend is not significant the affine map is given, with
what the bend the data cannot exclude would make of C_r and w_b in their errors. Standard
errors are cluster-robust (HAC, the fit linearised in every parameter, f included, scores
summed per BLOCK_S block, `robust_cov`): the window-to-window scatter, the snapshots' sampling
error (the reverse regression's residual) and the f-w_b trade-off are in them, and so is the
error of RPM readings held at one value (a quantised telemetry at a steady speed, the armed
idle above all: `_quantisation_se`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import sparse

from identification import least_squares
from identification.estimate import range_stderr
from identification.motor_kernel import curve_shape
from logtool.optim import minimize_bounded

WINDOW_S = 0.5           # s per window
BLOCK_S = 2.0            # s per block of correlated windows (robust_cov)
# thrust-curve factors profiled: PX4 THR_MDL_FAC's range; beyond 1 the shape has a dead band
# below s = (f - 1) / f, which lets a deep descent's low commands fake a second minimum
F_GRID = np.round(np.arange(0.0, 1.001, 0.1), 3)
MIN_WINDOWS = 20
FROZEN_S = 0.2      # s: an RPM reading held this long is quantised (or held), not a speed
MAX_FROZEN_GROUPS = 8   # held-reading groups whose error is propagated one by one
MEMO_FACTORS = 64   # thrust-curve factors whose window rows are kept


@dataclass(frozen=True)
class IntegralFit:
    """Window-integral motor map.

    Attributes:
        C_r: Motor gain [rad/s per unit command]; w_b: bias [rad/s]; f: thrust-curve factor;
        lag: fitted end-point coefficient [s] (T_m plus residual delay).
        se: Cluster-robust standard errors of (C_r, w_b, f, lag) (robust_cov).
        n_windows: Window-rotor rows used; rms: weighted residual RMS [rad/s];
        span: 5th / 95th percentile of the window-mean command shapes; reverse: the command
        means were the regressand (snapshot log) rather than the regressor (complete log).
        curve: The test of the bend against the affine map; where it is not significant, f is 1,
        (C_r, w_b) are those of the affine map and their se covers, at 95 %, what the bend the
        data cannot exclude would make of them (se of f 0).
    """

    C_r: float
    w_b: float
    f: float
    lag: float
    se: np.ndarray
    n_windows: int
    rms: float
    span: tuple[float, float]
    reverse: bool
    curve: CurveTest | None = None
    held_rpm: tuple[int, float, np.ndarray] | None = None   # held RPM: groups, step, their se


def _shape(sigma: np.ndarray, f: float) -> np.ndarray:
    """sqrt(f s^2 + (1 - f) s) = sqrt(s + f (s^2 - s)), clipped at 0 (motor.thrust_curve;
    motor_kernel.curve_shape is the same arithmetic in one pass)."""
    out = sigma * sigma
    out -= sigma
    out *= f
    out += sigma
    np.maximum(out, 0.0, out=out)
    return np.sqrt(out, out=out)


def _hann_integral(u: np.ndarray) -> np.ndarray:
    """Integral of sin^2(pi v) dv from 0 to u, u clipped to [0, 1]."""
    u = np.clip(u, 0.0, 1.0)
    return 0.5 * u - np.sin(2 * np.pi * u) / (4 * np.pi)


def _weights(t: np.ndarray, starts: np.ndarray, width: float, shift: float = 0.0,
             derivative: bool = False, held: bool = False) -> sparse.csr_matrix:
    """Sparse (windows x samples) weights of the Hann modulating function
    phi_j(t) = sin^2(pi (t + shift - a_j) / W) on [a_j, a_j + W] (or of its time derivative),
    each row divided by the integral of phi_j (W / 2): row j times a sampled signal is the
    phi-weighted mean of the signal.

    held: each sample holds until the next (the integral of phi over its hold interval,
    exact); otherwise the samples are points of a smooth signal (trapezoid quadrature).
    """
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2] if len(t) > 1 else 0.0))
    if not held:
        dt = 0.5 * (dt + np.r_[dt[:1], dt[:-1]])
    lo = np.searchsorted(t + shift + (dt if held else 0.0), starts, side='left')
    hi = np.searchsorted(t + shift, starts + width, side='right')
    counts = np.maximum(hi - lo, 0)
    rows = np.repeat(np.arange(len(starts)), counts)
    cols = np.repeat(lo - np.cumsum(np.r_[0, counts[:-1]]), counts) + np.arange(counts.sum())
    u = (t[cols] + shift - starts[rows]) / width
    if held and not derivative:
        val = (_hann_integral(u + dt[cols] / width) - _hann_integral(u)) * width
    elif derivative:
        val = np.pi / width * np.sin(2 * np.pi * u) * dt[cols]
    else:
        val = np.sin(np.pi * u) ** 2 * dt[cols]
    return sparse.csr_matrix((val / (0.5 * width), (rows, cols)), shape=(len(starts), len(t)))


def window_starts(t_rpm: np.ndarray, ok: np.ndarray, width: float | None = None) -> np.ndarray:
    """Start times [s] of Hann windows of `width` s, overlapping by half, that lie inside runs
    of usable RPM samples `ok` (width: WINDOW_S)."""
    width = WINDOW_S if width is None else width
    edges = np.flatnonzero(np.diff(np.r_[0, ok.astype(np.int8), 0]))
    out = [np.arange(t_rpm[a], t_rpm[b - 1] - width, 0.5 * width)
           for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a > 2]
    return np.concatenate(out) if out else np.zeros(0)


@dataclass(frozen=True)
class _Rows:
    """Per window (and rotor) regression rows: y, d, x and xd per f, block, weight; with the
    command weights, so the rows at another f cost two sparse products (`at`)."""

    y: np.ndarray        # (m, N) phi-weighted mean rotor speed [rad/s]
    d: np.ndarray        # (m, N) phi'-weighted speed integral / int phi [rad/s^2]
    x: np.ndarray        # (nf, m, N) phi-weighted mean thrust-curve shape of the command
    xd: np.ndarray       # (nf, m, N) phi'-weighted command shape integral / int phi [1/s]
    block: np.ndarray    # (m,)
    weight: np.ndarray   # (m, N) 1 / (sampling variance of the window's command mean + floor)
    wc: sparse.csr_matrix    # command weights (windows x used command samples)
    wd: sparse.csr_matrix    # their time-derivative weights
    sigma: np.ndarray        # the used command samples
    sbar: np.ndarray | None = None   # (m, N) window-mean command (snapshot logs)
    fvals: np.ndarray | None = None  # the factors of x and xd
    # [wc; wd] stacked (one product per f) and the (x, xd) of the factors met so far: they
    # do not depend on the weights, so copies with other weights share them
    cache: dict = field(default_factory=dict, compare=False, repr=False)

    def _x_at(self, f: float) -> np.ndarray:
        """[wc; wd] @ shape(sigma, f), shape (2 m, N), memoised per f."""
        got = self.cache.get(f)
        if got is None:
            if 'wcd' not in self.cache:
                self.cache['wcd'] = sparse.vstack([self.wc, self.wd], format='csr')
            if len(self.cache) > MEMO_FACTORS:
                del self.cache[next(k for k in self.cache if k != 'wcd')]
            got = self.cache[f] = self.cache['wcd'] @ curve_shape(self.sigma, f)
        return got

    def with_speeds(self, weights: tuple[sparse.csr_matrix, sparse.csr_matrix],
                    w: np.ndarray) -> _Rows:
        """The same command rows with rotor speeds w [rad/s] through `speed_weights` (the
        command side, its products and weights, does not depend on the speeds)."""
        return replace(self, y=weights[0] @ w, d=weights[1] @ w)

    def at(self, fvals: np.ndarray, weight: np.ndarray | None = None) -> _Rows:
        """The rows at thrust-curve factors fvals (and optionally other window weights)."""
        m = self.y.shape[0]
        both = np.stack([self._x_at(float(f)) for f in fvals])
        return replace(self, x=both[:, :m], xd=both[:, m:], fvals=np.asarray(fvals, float),
                       weight=self.weight if weight is None else weight)


def _sampling_variance(wc: sparse.csr_matrix, sigma: np.ndarray) -> np.ndarray:
    """Variance of each window's command mean from snapshots, (m, N): the snapshots' local
    high-frequency variance (second differences, which a linear trend does not enter) through
    the window's quadrature weights. What a faster loop did between snapshots is not in the
    log; this is the part of it the snapshots themselves show."""
    d2 = np.zeros_like(sigma)
    d2[1:-1] = (sigma[2:] - 2 * sigma[1:-1] + sigma[:-2]) ** 2 / 6.0
    return wc.multiply(wc) @ d2


def speed_weights(t_rpm: np.ndarray, starts: np.ndarray
                  ) -> tuple[sparse.csr_matrix, sparse.csr_matrix]:
    """The windows' weights (phi, phi') of rotor-speed samples at t_rpm [s]."""
    return (_weights(t_rpm, starts, WINDOW_S),
            _weights(t_rpm, starts, WINDOW_S, derivative=True))


def _rows(t_rpm: np.ndarray, w: np.ndarray, starts: np.ndarray, t_cmd: np.ndarray,
          sigma: np.ndarray, delay: float, held: bool, hold_s: float) -> _Rows:
    """Rows on F_GRID (commands outside every window are dropped first)."""
    width = WINDOW_S
    wy, wdy = speed_weights(t_rpm, starts)
    y, d = wy @ w, wdy @ w
    # a snapshot is the command the loop held for hold_s from its time stamp: its centre
    shift = delay + (0.0 if held else 0.5 * hold_s)
    i0 = max(int(np.searchsorted(t_cmd + shift, starts[0])) - 2, 0)
    i1 = int(np.searchsorted(t_cmd + shift, starts[-1] + width)) + 2
    t_cmd, sigma = t_cmd[i0:i1], sigma[i0:i1]
    wc = _weights(t_cmd, starts, width, shift=shift, held=held)
    wd = _weights(t_cmd, starts, width, shift=shift, derivative=True)
    block = np.floor((starts - starts[0]) / BLOCK_S).astype(int)
    if held:
        weight = np.ones_like(y)
    else:
        var = _sampling_variance(wc, sigma)
        weight = 1.0 / (var + max(float(np.median(var)), 1e-12))
        weight /= weight.mean()
    empty = np.zeros((0, *y.shape))
    sigma = np.ascontiguousarray(sigma, dtype=np.float64)
    sbar = None if held else wc @ sigma
    return _Rows(y, d, empty, empty, block, weight, wc, wd, sigma, sbar).at(F_GRID)


def _slope(s: np.ndarray, f: float) -> np.ndarray:
    """d h_f / d s = (2 f s + 1 - f) / (2 h_f(s)) of the thrust-curve shape (1 at f = 1)."""
    if f == 1.0:
        return np.ones_like(s)
    h = _shape(s, f)
    return (2.0 * f * s + 1.0 - f) / (2.0 * np.maximum(h, 1e-3))


NS = 21   # per-window sums: X'X (16), X'v (4), v'v (1)


def _sums(rows: _Rows, reverse: bool) -> np.ndarray:
    """Per window the weighted cross-product sums the estimator needs, per f: (nf, m, NS).

    Forward: regressors X = (x, 1, d, xd), regressand y. Reverse: X = (y, 1, d, xd),
    regressand x. xd carries a residual command-to-speed delay delta to first order:
    <h(. - d - delta)> = <h(. - d)> + delta <h>' .

    Reverse (snapshot logs): the regressand's error is the commands' sampling error through the
    curve's slope, h_f'(s) e_s; each window is divided by that slope at its mean command, so
    the residual is in command units at every f. Unscaled, a bend that lowers the slope where
    the commands are noisiest would lower the residual without fitting better (on simulated
    affine motors the profile then found f = 0.85-0.9 and C_r 3-5 % high).
    """
    y, d = rows.y, rows.d
    nf = rows.x.shape[0]
    out = np.empty((nf, y.shape[0], NS))
    one = np.ones_like(y)
    for j in range(nf):
        x, xd = rows.x[j], rows.xd[j]
        g = rows.weight
        if reverse and rows.sbar is not None and rows.fvals is not None:
            g = g / _slope(rows.sbar, float(rows.fvals[j])) ** 2
        cols, v = ((y, one, d, xd), x) if reverse else ((x, one, d, xd), y)
        gp = [g * p for p in cols]   # g * p * q evaluates as (g * p) * q: the same numbers
        xx = [np.sum(a * q, axis=1) for a in gp for q in cols]
        xv = [np.sum(a * v, axis=1) for a in gp]
        out[j] = np.column_stack([*xx, *xv, np.sum(g * v * v, axis=1)])
    return out


def _solve(s: np.ndarray, reverse: bool) -> tuple[np.ndarray, np.ndarray]:
    """(theta = (C_r, w_b, lag, delta) (..., nf, 4), weighted residual sum of squares
    (..., nf): (rad/s)^2 forward, command units squared reverse) from summed cross products."""
    xx = s[..., 0:16].reshape(*s.shape[:-1], 4, 4)
    xv = s[..., 16:20]
    beta = np.linalg.solve(xx, xv[..., None])[..., 0]
    sse = s[..., 20] - np.einsum('...i,...i', beta, xv)
    if not reverse:   # y = C_r x + w_b + lag d + C_r delta xd
        return np.concatenate([beta[..., :3], beta[..., 3:] / beta[..., :1]], axis=-1), sse
    # x = (y - w_b - lag d) / C_r - delta xd; the residual stays in command units
    c_r = 1.0 / beta[..., 0]
    theta = np.stack([c_r, -beta[..., 1] * c_r, -beta[..., 2] * c_r, -beta[..., 3]], axis=-1)
    return theta, sse


HUBER_K = 1.5   # residuals beyond this many robust standard deviations are down-weighted


def _refine(rows: _Rows, reverse: bool, lo: float, hi: float, tol: float) -> float:
    """The f in [lo, hi] minimising the residual, rows evaluated at each trial f exactly (the
    profile is too sharp for a parabola through a 0.1 grid: 4 % off in f on a 10-min log)."""

    def cost(f: float) -> float:
        return float(_solve(_sums(rows.at(np.array([f])), reverse).sum(axis=1), reverse)[1][0])

    if hi - lo < 1e-6:
        return lo
    return minimize_bounded(cost, (lo, hi), xatol=tol).x


def _estimate(rows: _Rows, reverse: bool, f_fixed: float | None = None
              ) -> tuple[np.ndarray, _Rows]:
    """(C_r, w_b, f, lag, delay error) with f from the F_GRID profile refined exactly (or
    `f_fixed`), and the rows (final weights), from the rows `_rows` gives.

    Huber re-weighting (one pass): a window whose residual is many times the robust scatter
    holds a command excursion the snapshots missed (a derivative kick between two of them)
    that the rotor speed shows; it is down-weighted rather than allowed to bend the curve.
    """
    for it in range(2):
        if f_fixed is None:
            sse = _solve(_sums(rows, reverse).sum(axis=1), reverse)[1]
            k = int(np.argmin(sse))
            f = _refine(rows, reverse, float(F_GRID[max(k - 1, 0)]),
                        float(F_GRID[min(k + 1, len(F_GRID) - 1)]), 2e-3 if it == 0 else 2e-4)
        else:
            f = f_fixed
        at = rows.at(np.array([f]))
        theta = _solve(_sums(at, reverse).sum(axis=1), reverse)[0][0]
        if it == 1:
            break
        res = at.y - (theta[0] * (at.x[0] + theta[3] * at.xd[0]) + theta[1] + theta[2] * at.d)
        scale = 1.4826 * float(np.median(np.abs(res - np.median(res))))
        huber = np.minimum(1.0, HUBER_K * scale / np.maximum(np.abs(res), 1e-12))
        rows = replace(rows, weight=rows.weight * huber)
    return np.r_[theta[:2], f, theta[2], theta[3]], rows


def robust_cov(rows: _Rows, est: np.ndarray, reverse: bool, fit_f: bool = True) -> np.ndarray:
    """Cluster-robust covariance of (C_r, w_b, lag, delta[, f]) at the estimate `est`
    (C_r, w_b, f, lag, delta): the weighted fit linearised in every parameter (f by a central
    difference of the rows), its scores summed per BLOCK_S block (overlapping windows and slow
    model errors correlate neighbouring residuals, not blocks apart) and sandwiched between the
    inverse normal matrix. Each block's residuals are first scaled by (I - H_kk)^(-1/2), H_kk
    its leverage (Bell-McCaffrey CR2): a flight's excitation sits in a few blocks (collective
    steps, descents), whose own residuals the fit has pulled towards zero.

    It replaced a block bootstrap, whose replicates drop or repeat those blocks: that moved f
    and w_b 3-7x more than their errors (simulated sweep, 38 airframes: bootstrap median |z|
    0.08-0.13). Sweep of 40 + 40 airframes with this covariance: C_r median |z| 0.55 / 0.42,
    95 % coverage 97.5 / 95 %; w_b 0.53 / 0.61, 97.5 / 95 % (ULog / DataFlash); without the
    leverage scaling w_b covered 90 / 82.5 %.
    """
    c_r, w_b, f, lag, delta = (float(v) for v in est)
    lo, hi = max(f - 1e-4, 0.0), min(f + 1e-4, 1.0)
    at = rows.at(np.array([f, lo, hi]))
    x, xd, y, d = at.x[0], at.xd[0], at.y, at.d
    dx = (at.x[2] - at.x[1]) / (hi - lo)
    dxd = (at.xd[2] - at.xd[1]) / (hi - lo)
    g = at.weight
    if reverse:   # x = (y - w_b - lag d) / C_r - delta xd, residual in command units
        if at.sbar is not None:
            g = g / _slope(at.sbar, f) ** 2
        speed = y - w_b - lag * d
        r = x - (speed / c_r - delta * xd)
        # the residual's derivatives (forward: the model's; a column's sign changes no variance)
        cols = [speed / c_r ** 2, np.full_like(y, 1.0 / c_r), d / c_r, xd, dx + delta * dxd]
    else:         # y = C_r (x + delta xd) + w_b + lag d
        r = y - (c_r * (x + delta * xd) + w_b + lag * d)
        cols = [x + delta * xd, np.ones_like(y), d, c_r * xd, c_r * (dx + delta * dxd)]
    jac = np.stack([c.ravel() for c in cols[:5 if fit_f else 4]], axis=1)
    root = np.sqrt(g.ravel())
    jac *= root[:, None]
    res = r.ravel() * root
    inv = np.linalg.inv(jac.T @ jac)
    # rows are window-major and the windows in time order: each block is one contiguous run
    block = np.repeat(rows.block, y.shape[1])
    edges = np.flatnonzero(np.diff(block)) + 1
    scores = np.zeros((len(edges) + 1, jac.shape[1]))
    for k, (a, b) in enumerate(zip(np.r_[0, edges], np.r_[edges, len(block)], strict=True)):
        jk = jac[a:b]
        # CR2: the block's residuals scaled by (I - H_kk)^(-1/2), its leverage removed
        val, vec = np.linalg.eigh(np.eye(b - a) - jk @ inv @ jk.T)
        scores[k] = jk.T @ (vec @ ((vec.T @ res[a:b]) / np.sqrt(np.maximum(val, 1e-6))))
    return inv @ (scores.T @ scores) @ inv


CHI2_1_95 = 3.841   # 95 % point of a chi-square variable with one degree of freedom
RANGE_SPAN = 0.3    # the plausible factors are looked for down to f_free - this


@dataclass(frozen=True)
class CurveTest:
    """Does the thrust curve bend the map significantly against the affine one (f = 1)?

    Near f = 1 the curve's first-order effect, d h / d f = (s - 1) / 2, is itself affine in
    the command, so over a flight's command range f trades off against C_r and w_b; only the
    bend beyond affine tells them apart, and the residual's fall from f = 1 to the free f is
    tested against its noise (likelihood ratio, chi-square with one degree of freedom).

    Attributes:
        significant: The free f fits better than f = 1 by more than the 95 % threshold.
        f_free: The profiled f; delta_sse: residual sum of squares at f = 1 minus at f_free
        (_solve's units); threshold: CHI2_1_95 times the effective residual variance;
        inflation: cluster-robust over white-noise variance of C_r at f_free (overlapping
        windows and slow model errors make the window residuals correlated).
        f_low, c_r_range, w_b_range: the lowest f whose residual is within the threshold of the
        best, and C_r, w_b [rad/s] over the factors from there to 1 (what the bend the data
        cannot exclude would make of them).
    """

    significant: bool
    f_free: float
    delta_sse: float
    threshold: float
    inflation: float
    f_low: float = 1.0
    c_r_range: tuple[float, float] = (math.nan, math.nan)
    w_b_range: tuple[float, float] = (math.nan, math.nan)


def curve_test(rows: _Rows, reverse: bool, f: float) -> CurveTest:
    """Likelihood-ratio test of the profiled thrust-curve factor f against f = 1."""
    s = _sums(rows.at(np.array([f, 1.0])), reverse)
    total = s.sum(axis=1)
    theta, sse = _solve(total, reverse)
    dof = max(rows.y.size - 5, 1)
    c_r = theta[0, 0]
    # white-noise variance of C_r at f: the coefficients' covariance (reverse: C_r = 1 / b0)
    b0_var = sse[0] / dof \
        * np.linalg.inv(total[0, :16].reshape(4, 4))[0, 0]
    white = b0_var * c_r ** 4 if reverse else b0_var
    t0 = theta[0]
    robust = robust_cov(rows, np.r_[t0[:2], f, t0[2:]], reverse, fit_f=False)[0, 0]
    inflation = max(1.0, float(robust / white)) if white > 0 else 1.0
    threshold = CHI2_1_95 * inflation * float(sse[0]) / dof
    delta = float(sse[1] - sse[0])
    # the factors tried: the best, a coarse grid down RANGE_SPAN and a fine one near the best
    grid = np.unique(np.r_[f, np.linspace(max(f - RANGE_SPAN, 0.0), 1.0, 31),
                           np.linspace(max(f - 0.1 * RANGE_SPAN, 0.0), 1.0, 21)])
    th, sse_g = _solve(_sums(rows.at(grid), reverse).sum(axis=1), reverse)
    near = sse_g - min(float(sse[0]), float(sse_g.min())) <= threshold
    near[np.argmax(near):] = True   # from the lowest plausible factor up to 1
    return CurveTest(delta > threshold, f, delta, threshold, inflation, float(grid[near][0]),
                     (float(th[near, 0].min()), float(th[near, 0].max())),
                     (float(th[near, 1].min()), float(th[near, 1].max())))


def frozen_runs(t: np.ndarray, w: np.ndarray, min_s: float = FROZEN_S) -> np.ndarray:
    """(k, N) RPM samples where the rotor's reading stays at one value for at least min_s [s]:
    quantised telemetry (ESC RPM in steps of a few rpm) at a steady speed, or a held reading."""
    n = len(t)
    out = np.zeros(w.shape, dtype=bool)
    for j in range(w.shape[1]):
        start = np.flatnonzero(np.r_[True, w[1:, j] != w[:-1, j]])
        end = np.r_[start[1:], n]
        long = (end - start > 1) & (t[end - 1] - t[start] >= min_s)
        edge = np.zeros(n + 1, dtype=np.int64)
        np.add.at(edge, start[long], 1)
        np.add.at(edge, end[long], -1)
        out[:, j] = np.cumsum(edge[:n]) > 0
    return out


def _frozen_groups(t: np.ndarray, w: np.ndarray, used: np.ndarray
                   ) -> tuple[list[np.ndarray], np.ndarray]:
    """Held-reading runs among the `used` samples (those the windows may cover: a long held
    reading outside them, such as a stopped rotor before arming, moves nothing and must not
    take a group's place), grouped in time (every rotor held over one stretch shares its
    error: the armed idle holds all at one speed), the MAX_FROZEN_GROUPS largest one by
    one and the rest as one; with each rotor's reading step [rad/s] (its smallest change)."""
    held = frozen_runs(t, w) & used[:, None]
    anyh = held.any(axis=1)
    if not anyh.any():
        return [], np.zeros(w.shape[1])
    label = np.cumsum(np.r_[anyh[:1], anyh[1:] & ~anyh[:-1]]) * anyh
    sizes = np.bincount(label)[1:]
    order = np.argsort(sizes)[::-1] + 1
    groups = [held & (label == g)[:, None] for g in order[:MAX_FROZEN_GROUPS]]
    if len(order) > MAX_FROZEN_GROUPS:
        groups.append(held & np.isin(label, order[MAX_FROZEN_GROUPS:])[:, None])
    step = np.zeros(w.shape[1])
    for j in range(w.shape[1]):
        dw = np.abs(np.diff(w[:, j]))
        dw = dw[np.isfinite(dw) & (dw > 0)]
        step[j] = float(dw.min()) if len(dw) else 0.0
    return groups, step


def _quantisation_se(t: np.ndarray, w: np.ndarray, rows: _Rows,
                     weights: tuple[sparse.csr_matrix, sparse.csr_matrix], used: np.ndarray,
                     est: np.ndarray, reverse: bool, f_fixed: float | None
                     ) -> tuple[int, float, np.ndarray]:
    """(groups, median reading step [rad/s], error of (C_r, w_b, f, lag)) from readings held at
    one value (`_frozen_groups`).

    A held run's mean is off by a fixed part of a reading step, uniform (sd step / sqrt 12),
    that no number of samples averages out: at the armed idle (1.5 s at one command, 10 rpm
    steps) it put w_b 0.3-1 % off at 4-5 stated standard errors on simulated flights, and the
    idle is the fit's lowest command, so it cannot be left out (without it w_b was 2-3x
    further off). Each group's effect is the change of the fit when its readings move by
    that sd; groups add in variance (the command rows `rows` are reused: only the speeds
    move)."""
    groups, step = _frozen_groups(t, w, used)
    var = np.zeros(4)
    for g in groups:
        moved = w + g * (step / math.sqrt(12.0))
        other, _ = _estimate(rows.with_speeds(weights, moved), reverse, f_fixed)
        var += (other[:4] - est[:4]) ** 2
    return len(groups), float(np.median(step)), np.sqrt(var)


def fit_integral(t_rpm: np.ndarray, w: np.ndarray, ok: np.ndarray, t_cmd: np.ndarray,
                 sigma: np.ndarray, *, delay: float, held: bool, reverse: bool,
                 hold_s: float = 0.0) -> IntegralFit | None:
    """Window-integral motor map (see the module docstring).

    Args:
        t_rpm: RPM sample times [s] aligned to the command clock, shape (k,).
        w: Rotor speeds [rad/s], shape (k, N); ok: usable RPM samples, shape (k,).
        t_cmd: Command sample times [s], shape (m,); sigma: commands in [0, 1], shape (m, N).
        delay: Command-to-rotor-speed delay [s] (the commands are shifted by it).
        held: The command log holds every command the ESC got (integrated as held values);
            otherwise it holds snapshots (integrated as points).
        reverse: Regress the command means on the speed means (the snapshots' sampling error
            then sits in the regressand, where it biases nothing).
        hold_s: How long the loop holds each command [s] (1 / loop rate): a snapshot stands
            for the command over [t, t + hold_s).

    Returns:
        The fit, or None when there are fewer than MIN_WINDOWS windows.
    """
    finite = np.all(np.isfinite(w), axis=1)
    ok = ok & finite & (t_rpm - delay > t_cmd[0]) & (t_rpm - delay < t_cmd[-1])
    starts = window_starts(t_rpm, ok)
    if len(starts) < MIN_WINDOWS:
        return None
    t_ok, w_ok = t_rpm[finite], w[finite]
    try:
        base = _rows(t_ok, w_ok, starts, t_cmd, sigma, delay, held, hold_s)
        est, rows = _estimate(base, reverse)
        test = curve_test(rows, reverse, float(est[2]))
        f_fixed = None if test.significant else 1.0
        if f_fixed is not None:   # the affine map explains the windows as well: f = 1
            est, rows = _estimate(base, reverse, f_fixed)
        cov = robust_cov(rows, est, reverse, fit_f=f_fixed is None)
        quant = _quantisation_se(t_ok, w_ok, base, speed_weights(t_ok, starts), ok[finite],
                                 est, reverse, f_fixed)
        # the window integrals of the sampled speeds err as the sample interval squared where
        # the speed bends between samples (RPM intervals near T_m): `richardson_error` from
        # every second sample. Sweep flights with 25 Hz RPM: C_r -0.4 % at z -3.4 to -4.1
        # without it
        coarse, _ = _estimate(base.with_speeds(speed_weights(t_ok[::2], starts), w_ok[::2]),
                              reverse, f_fixed)
    except np.linalg.LinAlgError:
        return None
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    se = np.hypot(np.array([sd[0], sd[1], sd[4] if f_fixed is None else 0.0, sd[2]]), quant[2])
    se = np.hypot(se, least_squares.richardson_error(est[:4], coarse[:4]))
    if f_fixed is not None:   # the bend the data cannot exclude is in the stated error
        for i, (lo, hi) in enumerate((test.c_r_range, test.w_b_range)):
            se[i] = range_stderr(float(se[i]), float(est[i]), lo, hi)
    rows = rows.at(np.array([est[2]]))
    xa = rows.x[0]
    res = rows.y - (est[0] * (xa + est[4] * rows.xd[0]) + est[1] + est[3] * rows.d)
    lo, hi = np.percentile(xa, [5, 95])
    return IntegralFit(float(est[0]), float(est[1]), float(est[2]), float(est[3]), se,
                       int(rows.y.size), float(np.sqrt(np.mean(res * res))),
                       (float(lo), float(hi)), reverse, test, quant if quant[0] else None)
