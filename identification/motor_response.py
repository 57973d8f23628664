"""Output-error machinery of the motor map (identification.motor): the thrust curve, the
first-order rotor response to the commands on the grid, its residual against the RPM samples, the
(T_m, delay, f) search and the Gauss-Newton refinement with its linearised covariance.

Rotor speeds w [rad/s], commands sigma in [0, 1], times [s] on the identification grid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from identification import least_squares
from identification.motor_kernel import interpolate_rows, lag_response
from logtool.optim import minimize_bounded, nelder_mead

TM_BOUNDS = (0.003, 0.5)  # s
MAX_DELAY_S = 0.06

def thrust_curve(sigma: np.ndarray, f: float) -> np.ndarray:
    """Return sqrt(f s^2 + (1 - f) s): the speed shape of PX4 THR_MDL_FAC / ArduPilot
    MOT_THST_EXPO f (thrust (f s^2 + (1 - f) s) c_T C_r^2 with w_b = 0); s itself at f = 1."""
    if f == 1.0:
        return sigma
    return np.sqrt(np.maximum(f * sigma * sigma + (1.0 - f) * sigma, 0.0))


def _curve_slope(sigma: np.ndarray, f: float) -> np.ndarray:
    """d thrust_curve / d f = (s^2 - s) / (2 sqrt(f s^2 + (1 - f) s)) (0 where s <= 0)."""
    h = thrust_curve(sigma, f)
    return np.where(h > 1e-9, (sigma * sigma - sigma) / (2.0 * np.maximum(h, 1e-9)), 0.0)


def response(sigma: np.ndarray, T_m: float, dt: float, f: float = 1.0) -> np.ndarray:
    """First-order response (ZOH-exact) of each column of thrust_curve(sigma, f), starting in
    steady state (motor_kernel.lag_response: one compiled pass)."""
    return lag_response(np.ascontiguousarray(sigma, dtype=np.float64), float(f),
                        float(np.exp(-dt / T_m)))


MEMO_RESPONSES = 4   # grid responses kept per Samples


@dataclass(frozen=True)
class Samples:
    """RPM at its own timestamps (no interpolation error), restricted to usable samples."""

    omega: np.ndarray   # RPM samples, shape (k, N)
    pos: np.ndarray     # fractional grid position of each RPM time, shape (k,)
    sigma: np.ndarray   # commands on the grid, NaN filled, shape (n, N)
    dt: float
    # the last few grid responses by (T_m, f), shared by subsets of the same grid (a delay
    # and a subset only change the interpolation; the search revisits its points)
    memo: dict = field(default_factory=dict, compare=False, repr=False)
    centred: list = field(default_factory=list, compare=False, repr=False)  # (ym, yc, syy)

    @property
    def y(self) -> np.ndarray:
        """RPM samples flattened (rotor-major per sample), as `at` lays out the model."""
        return self.omega.ravel()

    def y_centred(self) -> tuple[float, np.ndarray, float]:
        """(mean of y, y - mean, sum of its squares), computed once."""
        if not self.centred:
            y = self.y
            ym = float(y.mean())
            yc = y - ym
            self.centred.append((ym, yc, float(np.sum(yc * yc))))
        return self.centred[0]

    def window(self, i0: int, i1: int, settle: int) -> Samples:
        """Grid rows i0..i1 only (RPM samples from i0 + settle on, so the filter's start has
        died out): the search then costs the same for any log length."""
        keep = (self.pos >= i0 + settle) & (self.pos < i1 - 1)
        return Samples(self.omega[keep], self.pos[keep] - i0, self.sigma[i0:i1], self.dt)

    def subset(self, every: int) -> Samples:
        """Every `every`-th RPM sample (the search runs on it; the final fit on all)."""
        return Samples(self.omega[::every], self.pos[::every], self.sigma, self.dt, self.memo)

    def response(self, T_m: float, f: float = 1.0) -> np.ndarray:
        """First-order response to the commands through the thrust curve f, on the grid
        (read-only: it may be memoised)."""
        key = (float(T_m), float(f))
        g = self.memo.get(key)
        if g is None:
            if len(self.memo) >= MEMO_RESPONSES:
                del self.memo[next(iter(self.memo))]
            g = self.memo[key] = response(self.sigma, T_m, self.dt, f)
        return g

    def at(self, g: np.ndarray, delay: float) -> np.ndarray:
        """Grid signal g delayed by `delay` [s], interpolated to the RPM times, flattened.

        A delay of the command is a shift of the (smooth, linear) response, so fractional
        delays cost one interpolation.
        """
        return interpolate_rows(g, self.pos, delay / self.dt)

    def design(self, T_m: float, delay: float, f: float = 1.0) -> np.ndarray:
        return self.at(self.response(T_m, f), delay)


def _sse_of(smp: Samples, g: np.ndarray) -> tuple[float, np.ndarray]:
    """Residual sum of squares of y ~ C_r g + w_b and (C_r, w_b), by the 2x2 normal equations
    in centred form (well conditioned; a fast inner loop of the T_m search)."""
    ym, yc, syy = smp.y_centred()
    gm = float(g.mean())
    gc = g - gm
    # elementwise sums, not BLAS dots: no thread spin-up per call in this inner loop
    sxx, sxy = float(np.sum(gc * gc)), float(np.sum(gc * yc))
    slope = sxy / sxx if sxx > 0 else 0.0
    return syy - slope * sxy, np.array([slope, ym - slope * gm])


def sse(smp: Samples, T_m: float, delay: float, f: float = 1.0) -> tuple[float, np.ndarray]:
    return _sse_of(smp, smp.design(T_m, delay, f))


def fill_commands(sigma: np.ndarray) -> np.ndarray:
    """Forward-fill NaN commands (then back-fill the head) so the filter can run."""
    out = sigma.copy()
    for j in range(out.shape[1]):
        col = out[:, j]
        bad = ~np.isfinite(col)
        if bad.all():
            col[:] = 0.0
            continue
        idx = np.where(~bad, np.arange(len(col)), 0)
        np.maximum.accumulate(idx, out=idx)
        col[:] = col[idx]
        first = int(np.argmax(~bad))
        col[:first] = col[first]
    return out


SEARCH_VALUES = 20_000   # RPM values (samples x rotors) the nonlinear search runs on
GRID_VALUES = 4_000      # ... and its coarse grid
CURVE_GRID = (0.3, 0.6, 1.0)
# the fitted factor may leave [0, 1] (PX4's range) so that its error is not cut at a bound
CURVE_BOUNDS = (0.0, 2.0)


SEARCH_WINDOW_S = 120.0   # s of flight the nonlinear search runs on (longer logs: the most
                          # excited window); the final Gauss-Newton fit uses every sample


def _search_window(smp: Samples, fs: float) -> Samples:
    """The SEARCH_WINDOW_S span whose used RPM samples vary most (the whole log if shorter)."""
    n = len(smp.sigma)
    width = int(SEARCH_WINDOW_S * fs)
    if n <= 1.25 * width or len(smp.pos) < 10:
        return smp
    starts = np.arange(0, n - width + 1, max(1, width // 4))
    speed = smp.omega.mean(axis=1)
    best, i_best = -1.0, 0
    for i0 in starts:
        inside = (smp.pos >= i0) & (smp.pos < i0 + width)
        if inside.sum() > 10:
            v = float(np.var(speed[inside])) * inside.sum()
            if v > best:
                best, i_best = v, int(i0)
    return smp.window(i_best, i_best + width, int(5 * TM_BOUNDS[1] * fs / 2))


def search(smp: Samples, fs: float) -> tuple[float, float, float]:
    """(T_m [s], delay [s], curve f) minimising the output error on a subset of the samples.

    A coarse grid over T_m x f x delay, then Nelder-Mead in (log T_m, delay, f); its cost does
    not grow with the log's length beyond the filter pass (the subset is capped).
    """
    dt = smp.dt
    smp = _search_window(smp, fs)
    sub = smp.subset(max(1, int(np.ceil(smp.omega.size / SEARCH_VALUES))))
    coarse = smp.subset(max(1, int(np.ceil(smp.omega.size / GRID_VALUES))))
    delays = np.arange(-2, int(MAX_DELAY_S * fs) + 1) * dt
    best = (np.inf, 0.05, 0.0, 1.0)
    for f in CURVE_GRID:
        for tm in np.geomspace(*TM_BOUNDS, 12):
            g = coarse.response(tm, f)
            for d in delays:
                c = _sse_of(coarse, coarse.at(g, d))[0]
                if c < best[0]:
                    best = (c, tm, d, f)

    def cost(z: np.ndarray) -> float:
        f = float(np.clip(z[2], *CURVE_BOUNDS))
        pen = 1e3 * (z[2] - f) ** 2
        return sse(sub, float(np.exp(z[0])), float(z[1]) * dt, f)[0] / best[0] + pen

    x0 = np.array([np.log(best[1]), best[2] / dt, best[3]])
    simplex = x0 + np.array([[0, 0, 0], [0.2, 0, 0], [0, 1.0, 0], [0, 0, -0.1]])
    res = nelder_mead(cost, x0, initial_simplex=simplex, xatol=2e-3, fatol=1e-7, maxfev=300)
    return (float(np.clip(np.exp(res.x[0]), *TM_BOUNDS)), float(res.x[1]) * dt,
            float(np.clip(res.x[2], *CURVE_BOUNDS)))


def gauss_newton(smp: Samples, T_m: float, d: float, f: float, *, steps: int = 2
                  ) -> tuple[np.ndarray, least_squares.LsResult]:
    """Refine (C_r, w_b, T_m, delay) at the curve f on every sample; return (C_r, w_b, T_m,
    delay, f) and the linearised fit (HAC covariance) at the optimum. Each step is halved until
    the residual falls, so it never ends worse than it started."""
    z, lin = _gauss_newton_steps(smp, T_m, d, f, steps=steps, covariance=True)
    return z, lin  # type: ignore[return-value]


def gauss_newton_n_eff(smp: Samples, T_m: float, d: float, f: float, *, steps: int = 2
                        ) -> tuple[np.ndarray, float]:
    """gauss_newton with only the effective sample count of the linearised residual (what
    the curve profile needs) instead of the whole covariance fit."""
    z, n_eff = _gauss_newton_steps(smp, T_m, d, f, steps=steps, covariance=False)
    return z, float(n_eff)  # type: ignore[arg-type]


def _step(J: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Least-squares step J delta ~ r by the normal equations of the column-scaled J (4 x 4,
    well enough conditioned for a step whose residual is then checked; lstsq: 10x the time)."""
    scale = np.linalg.norm(J, axis=0)
    scale[scale == 0] = 1.0
    Js = J / scale
    return np.linalg.solve(Js.T @ Js, Js.T @ r) / scale


def _gauss_newton_steps(smp: Samples, T_m: float, d: float, f: float, *, steps: int,
                        covariance: bool) -> tuple[np.ndarray, least_squares.LsResult | float]:
    """The Gauss-Newton iterations of gauss_newton; at the optimum the covariance fit, or
    (covariance False) the effective sample count of the linearised residual."""
    names = ('C_r', 'w_b', 'T_m', 'delay')
    _, (C_r, w_b) = sse(smp, T_m, d, f)
    y = smp.y
    lin = None
    for it in range(steps + 1):
        h, hd = 1e-3 * T_m, 0.05 * smp.dt
        g = smp.design(T_m, d, f)
        dg = (smp.design(T_m + h, d, f) - smp.design(T_m - h, d, f)) / (2 * h)
        gd = (smp.design(T_m, d + hd, f) - smp.design(T_m, d - hd, f)) / (2 * hd)
        J = np.c_[g, np.ones_like(g), C_r * dg, C_r * gd]
        theta = np.array([C_r, w_b, T_m, d])
        if it == steps and not covariance:
            r = y - (C_r * g + w_b)
            lin = least_squares.effective_samples(r - J @ _step(J, r))
            break
        if it == steps:   # the HAC covariance only at the optimum
            lin = least_squares.fit(J, y - (C_r * g + w_b) + J @ theta, names)
            break
        delta = _step(J, y - (C_r * g + w_b))
        step = delta[2:]
        sse0 = float(np.sum((y - (C_r * g + w_b)) ** 2))
        for _ in range(6):
            trial = (float(np.clip(T_m + step[0], *TM_BOUNDS)),
                     float(np.clip(d + step[1], -3 * smp.dt, MAX_DELAY_S)))
            sse1, (c1, w1) = sse(smp, *trial, f)
            if sse1 < sse0:
                (T_m, d), C_r, w_b = trial, float(c1), float(w1)
                break
            step = 0.5 * step
    return np.array([C_r, w_b, T_m, d, f]), lin  # type: ignore[return-value]


PROFILE_STEP = 0.05     # coarse grid of the thrust-curve profile
PROFILE_XTOL = 2e-4     # its refined minimum's tolerance in f


def profile_curve(smp: Samples, T_m: float, d: float, f: float, n_eff: float
                   ) -> tuple[float, float, np.ndarray]:
    """Profile the residual over the thrust-curve factor f at fixed (T_m, delay).

    Near f = 1 the curve's first-order change is affine in the command, so a linearised
    covariance is singular there; the profile is not. Returns the minimising f, its standard
    error (half the width where the residual rises by 1.96^2 sigma^2 n / n_eff, over 1.96) and
    the standard error it puts on (C_r, w_b) (their change across that interval, over 2 x 1.96).
    """
    span = CURVE_BOUNDS[1] - CURVE_BOUNDS[0]
    fs_ = np.clip(f + PROFILE_STEP * np.arange(-4, 5), *CURVE_BOUNDS)
    fs_ = np.unique(fs_)
    costs = np.array([sse(smp, T_m, d, float(x))[0] for x in fs_])
    k = int(np.argmin(costs))
    sel = slice(max(k - 2, 0), min(k + 3, len(fs_)))
    a, _, _ = np.polyfit(fs_[sel] - fs_[k], costs[sel], 2) if len(fs_[sel]) >= 3 else (0, 0, 0)
    # the residual is not quadratic in f over the coarse grid (on a 250 Hz DataFlash sweep
    # flight the grid's parabola put f 0.01 past the minimum, 20 stated errors, and w_b
    # +6.7 %): the minimum by a bounded search between the grid's neighbours, the curvature
    # from a parabola across the interval's own width
    best = minimize_bounded(lambda x: sse(smp, T_m, d, x)[0],
                            (float(fs_[max(k - 1, 0)]), float(fs_[min(k + 1, len(fs_) - 1)])),
                            xatol=PROFILE_XTOL)
    f_opt, sse_opt = float(best.x), float(best.fun)
    crit = 1.96**2 * sse_opt / max(n_eff, 1.0)
    if a > 0:
        h = float(np.clip(np.sqrt(crit / a), PROFILE_XTOL * 10, PROFILE_STEP))
        pts = np.unique(np.clip(f_opt + h * np.arange(-1, 2), *CURVE_BOUNDS))
        if len(pts) == 3:
            c3 = np.array([sse(smp, T_m, d, float(x))[0] for x in pts])
            a_loc = float(np.polyfit(pts - f_opt, c3, 2)[0])
            a = a_loc if a_loc > 0 else a
    half = float(np.sqrt(crit / a)) if a > 0 else span
    half = min(half, span)
    lo = float(np.clip(f_opt - half, *CURVE_BOUNDS))
    hi = float(np.clip(f_opt + half, *CURVE_BOUNDS))
    th_lo, th_hi = sse(smp, T_m, d, lo)[1], sse(smp, T_m, d, hi)[1]
    return f_opt, half / 1.96, np.abs(th_hi - th_lo) / (2 * 1.96)


CURVE_MATERIAL = 0.02   # relative residual reduction a thrust curve must bring to be used


def material_curve(smp: Samples, T_m: float, d: float, f: float) -> tuple[float, np.ndarray]:
    """Keep the affine map (f = 1) unless the curve lowers the residual by CURVE_MATERIAL.

    A curvature the data hint at but do not support (a residual 0.5 % lower) is not used; the
    shift of (C_r, w_b) it would bring is kept as a stated uncertainty instead.
    """
    sse_f, th_f = sse(smp, T_m, d, f)
    sse_1, th_1 = sse(smp, T_m, d, 1.0)
    if f == 1.0 or sse_1 > (1.0 + CURVE_MATERIAL) * sse_f:
        return f, np.zeros(2)
    return 1.0, np.abs(th_f - th_1)
