"""Motor map C_r, w_b and time constant T_m (000 eq. 3-27): w = (C_r sigma + w_b) / (T_m s + 1).

Output-error fit pooled over rotors: for a trial T_m (and a trial command-to-RPM delay of whole
grid samples) the first-order response is linear in (C_r, w_b), so C_r, w_b come from least
squares and T_m from a 1-D search of the residual; standard errors come from the Gauss-Newton
linearisation at the optimum. Without dynamic data (RPM or commands too slow) only the steady map
is fitted, on samples where the command has been constant for a while.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import optimize

from identification import least_squares
from identification.estimate import ParameterEstimate, estimated, not_identifiable
from identification.motor_integral import WINDOW_S, IntegralFit, fit_integral
from identification.motor_kernel import interpolate_rows, lag_response
from identification.segments import labels_for
from identification.signals import FlightSignals
from identification.telemetry import MIN_DYNAMIC_RATE_HZ
from logtool.model import resample
from logtool.model.timebase import sample_rate

TM_BOUNDS = (0.003, 0.5)  # s
MAX_DELAY_S = 0.06
MIN_SAMPLES_S = 5.0  # s of usable data


@dataclass(frozen=True)
class MotorFit:
    """Motor-map results and the delay of the RPM behind the command that was removed.

    `curve` is the fitted thrust-curve factor f of w = C_r sqrt(f s^2 + (1 - f) s) + w_b
    (1: affine), `curve_se` its standard error (NaN when not fitted).
    """

    C_r: ParameterEstimate
    w_b: ParameterEstimate
    T_m: ParameterEstimate
    delay: float
    resolution: float
    curve: float = 1.0
    curve_se: float = float('nan')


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


def _response(sigma: np.ndarray, T_m: float, dt: float, f: float = 1.0) -> np.ndarray:
    """First-order response (ZOH-exact) of each column of thrust_curve(sigma, f), starting in
    steady state (motor_kernel.lag_response: one compiled pass)."""
    return lag_response(np.ascontiguousarray(sigma, dtype=np.float64), float(f),
                        float(np.exp(-dt / T_m)))


MEMO_RESPONSES = 4   # grid responses kept per _Samples


@dataclass(frozen=True)
class _Samples:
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

    def window(self, i0: int, i1: int, settle: int) -> _Samples:
        """Grid rows i0..i1 only (RPM samples from i0 + settle on, so the filter's start has
        died out): the search then costs the same for any log length."""
        keep = (self.pos >= i0 + settle) & (self.pos < i1 - 1)
        return _Samples(self.omega[keep], self.pos[keep] - i0, self.sigma[i0:i1], self.dt)

    def subset(self, every: int) -> _Samples:
        """Every `every`-th RPM sample (the search runs on it; the final fit on all)."""
        return _Samples(self.omega[::every], self.pos[::every], self.sigma, self.dt, self.memo)

    def response(self, T_m: float, f: float = 1.0) -> np.ndarray:
        """First-order response to the commands through the thrust curve f, on the grid
        (read-only: it may be memoised)."""
        key = (float(T_m), float(f))
        g = self.memo.get(key)
        if g is None:
            if len(self.memo) >= MEMO_RESPONSES:
                del self.memo[next(iter(self.memo))]
            g = self.memo[key] = _response(self.sigma, T_m, self.dt, f)
        return g

    def at(self, g: np.ndarray, delay: float) -> np.ndarray:
        """Grid signal g delayed by `delay` [s], interpolated to the RPM times, flattened.

        A delay of the command is a shift of the (smooth, linear) response, so fractional
        delays cost one interpolation.
        """
        return interpolate_rows(g, self.pos, delay / self.dt)

    def design(self, T_m: float, delay: float, f: float = 1.0) -> np.ndarray:
        return self.at(self.response(T_m, f), delay)


def _sse_of(smp: _Samples, g: np.ndarray) -> tuple[float, np.ndarray]:
    """Residual sum of squares of y ~ C_r g + w_b and (C_r, w_b), by the 2x2 normal equations
    in centred form (well conditioned; a fast inner loop of the T_m search)."""
    ym, yc, syy = smp.y_centred()
    gm = float(g.mean())
    gc = g - gm
    # elementwise sums, not BLAS dots: no thread spin-up per call in this inner loop
    sxx, sxy = float(np.sum(gc * gc)), float(np.sum(gc * yc))
    slope = sxy / sxx if sxx > 0 else 0.0
    return syy - slope * sxy, np.array([slope, ym - slope * gm])


def _sse(smp: _Samples, T_m: float, delay: float, f: float = 1.0) -> tuple[float, np.ndarray]:
    return _sse_of(smp, smp.design(T_m, delay, f))


def _fill(sigma: np.ndarray) -> np.ndarray:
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


def commands_complete(mot: pd.DataFrame, sig: FlightSignals) -> bool:
    """True when the command log runs at the controller's loop rate (or, that rate unknown,
    at the grid rate): every command the ESC held is in the log."""
    rate = sample_rate(mot.index.to_numpy(dtype=np.float64))
    return bool(rate >= 0.9 * (sig.loop_rate_hz or sig.fs))


def grid_commands(mot: pd.DataFrame, sig: FlightSignals) -> np.ndarray:
    """Logged motor commands on the grid, NaN filled.

    A complete log holds each command until the next (the ESC does); a slower log holds
    snapshots of a faster command, and holding them adds a varying lag of up to one log period
    whose error the motor map reads as input noise (errors in variables: C_r low, w_b high).
    Between such snapshots the commands are interpolated linearly, which removes the lag error;
    what the controller did between snapshots stays unknown and enters the stated error through
    `_command_sampling_error`.
    """
    if commands_complete(mot, sig):
        return _fill(resample(mot, sig.t + 1e-6, method='previous').to_numpy(np.float64))
    return _fill(resample(mot, sig.t, method='linear').to_numpy(np.float64))


SEARCH_VALUES = 20_000   # RPM values (samples x rotors) the nonlinear search runs on
GRID_VALUES = 4_000      # ... and its coarse grid
W_B_MAX_REL_SE = 0.1     # w_b beyond this relative standard error is not determined
# relative error floor of (C_r, w_b) from complete command logs, measured on the simulated sweep
# (250 Hz logs: C_r 0.02-0.06 %, w_b 0.1-0.7 % off at stated errors of 0.01 % / 0.1 %)
COMPLETE_LOG_FLOOR = np.array([0.0005, 0.005])
MIN_MAP_RATE_HZ = 120.0  # Hz: slower snapshots of a faster loop give no motor map (sweep)
CURVE_GRID = (0.3, 0.6, 1.0)
# the fitted factor may leave [0, 1] (PX4's range) so that its error is not cut at a bound
CURVE_BOUNDS = (0.0, 2.0)


SEARCH_WINDOW_S = 120.0   # s of flight the nonlinear search runs on (longer logs: the most
                          # excited window); the final Gauss-Newton fit uses every sample


def _search_window(smp: _Samples, fs: float) -> _Samples:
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


def _search(smp: _Samples, fs: float) -> tuple[float, float, float]:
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
        return _sse(sub, float(np.exp(z[0])), float(z[1]) * dt, f)[0] / best[0] + pen

    x0 = np.array([np.log(best[1]), best[2] / dt, best[3]])
    simplex = x0 + np.array([[0, 0, 0], [0.2, 0, 0], [0, 1.0, 0], [0, 0, -0.1]])
    res = optimize.minimize(cost, x0=x0, method='Nelder-Mead',
                            options={'initial_simplex': simplex, 'xatol': 2e-3, 'fatol': 1e-7,
                                     'maxfev': 300})
    return (float(np.clip(np.exp(res.x[0]), *TM_BOUNDS)), float(res.x[1]) * dt,
            float(np.clip(res.x[2], *CURVE_BOUNDS)))


def _gauss_newton(smp: _Samples, T_m: float, d: float, f: float, *, steps: int = 2
                  ) -> tuple[np.ndarray, least_squares.LsResult]:
    """Refine (C_r, w_b, T_m, delay) at the curve f on every sample; return (C_r, w_b, T_m,
    delay, f) and the linearised fit (HAC covariance) at the optimum. Each step is halved until
    the residual falls, so it never ends worse than it started."""
    z, lin = _gauss_newton_steps(smp, T_m, d, f, steps=steps, covariance=True)
    return z, lin  # type: ignore[return-value]


def _gauss_newton_n_eff(smp: _Samples, T_m: float, d: float, f: float, *, steps: int = 2
                        ) -> tuple[np.ndarray, float]:
    """_gauss_newton with only the effective sample count of the linearised residual (what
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


def _gauss_newton_steps(smp: _Samples, T_m: float, d: float, f: float, *, steps: int,
                        covariance: bool) -> tuple[np.ndarray, least_squares.LsResult | float]:
    """The Gauss-Newton iterations of _gauss_newton; at the optimum the covariance fit, or
    (covariance False) the effective sample count of the linearised residual."""
    names = ('C_r', 'w_b', 'T_m', 'delay')
    _, (C_r, w_b) = _sse(smp, T_m, d, f)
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
            sse1, (c1, w1) = _sse(smp, *trial, f)
            if sse1 < sse0:
                (T_m, d), C_r, w_b = trial, float(c1), float(w1)
                break
            step = 0.5 * step
    return np.array([C_r, w_b, T_m, d, f]), lin  # type: ignore[return-value]


def _profile_curve(smp: _Samples, T_m: float, d: float, f: float, n_eff: float
                   ) -> tuple[float, float, np.ndarray]:
    """Profile the residual over the thrust-curve factor f at fixed (T_m, delay).

    Near f = 1 the curve's first-order change is affine in the command, so a linearised
    covariance is singular there; the profile is not. Returns the minimising f, its standard
    error (half the width where the residual rises by 1.96^2 sigma^2 n / n_eff, over 1.96) and
    the standard error it puts on (C_r, w_b) (their change across that interval, over 2 x 1.96).
    """
    span = CURVE_BOUNDS[1] - CURVE_BOUNDS[0]
    fs_ = np.clip(f + 0.05 * np.arange(-4, 5), *CURVE_BOUNDS)
    fs_ = np.unique(fs_)
    costs = np.array([_sse(smp, T_m, d, float(x))[0] for x in fs_])
    k = int(np.argmin(costs))
    sel = slice(max(k - 2, 0), min(k + 3, len(fs_)))
    a, b, _ = np.polyfit(fs_[sel] - fs_[k], costs[sel], 2) if len(fs_[sel]) >= 3 else (0, 0, 0)
    f_opt = float(np.clip(fs_[k] - b / (2 * a), *CURVE_BOUNDS)) if a > 0 else float(fs_[k])
    sse_opt = _sse(smp, T_m, d, f_opt)[0]
    crit = 1.96**2 * sse_opt / max(n_eff, 1.0)
    half = float(np.sqrt(crit / a)) if a > 0 else span
    half = min(half, span)
    lo = float(np.clip(f_opt - half, *CURVE_BOUNDS))
    hi = float(np.clip(f_opt + half, *CURVE_BOUNDS))
    th_lo, th_hi = _sse(smp, T_m, d, lo)[1], _sse(smp, T_m, d, hi)[1]
    return f_opt, half / 1.96, np.abs(th_hi - th_lo) / (2 * 1.96)


CURVE_MATERIAL = 0.02   # relative residual reduction a thrust curve must bring to be used


def _material_curve(smp: _Samples, T_m: float, d: float, f: float) -> tuple[float, np.ndarray]:
    """Keep the affine map (f = 1) unless the curve lowers the residual by CURVE_MATERIAL.

    A curvature the data hint at but do not support (a residual 0.5 % lower) is not used; the
    shift of (C_r, w_b) it would bring is kept as a stated uncertainty instead.
    """
    sse_f, th_f = _sse(smp, T_m, d, f)
    sse_1, th_1 = _sse(smp, T_m, d, 1.0)
    if f == 1.0 or sse_1 > (1.0 + CURVE_MATERIAL) * sse_f:
        return f, np.zeros(2)
    return 1.0, np.abs(th_f - th_1)


def fit_motor(sig: FlightSignals, use: np.ndarray,
              unsaturated: np.ndarray | None = None) -> MotorFit:
    """Fit C_r, w_b, T_m and the thrust curve on the samples `use` (in air, RPM present).

    Args:
        sig: Signals with `sigma` and `omega`.
        use: Boolean mask of usable samples.
        unsaturated: Samples with every command inside the autopilot's output range; the
            window-integral map uses only those (at a limit the logged command and what the
            motor got part: saturated windows put a 10-min fx450 log's C_r +0.5 %, w_b -2.2 %
            off).
    """
    if sig.sigma is None or sig.omega is None:
        why = 'the log has no rotor-speed (RPM) telemetry' if sig.omega is None else \
            'the log has no motor commands'
        return MotorFit(*(not_identifiable(k, why) for k in ('C_r', 'w_b', 'T_m')), 0.0,
                        float('nan'))
    r_rpm, r_mot = sig.rates.get('rotor_speed', 0.0), sig.rates.get('motor', 0.0)
    resolution = 1.0 / max(min(r_rpm, r_mot), 1e-9)
    if use.sum() < MIN_SAMPLES_S * sig.fs:
        why = f'only {use.sum() / sig.fs:.1f} s of in-air data with RPM (need {MIN_SAMPLES_S} s)'
        return MotorFit(*(not_identifiable(k, why) for k in ('C_r', 'w_b', 'T_m')), 0.0,
                        resolution)
    if min(r_rpm, r_mot) < MIN_DYNAMIC_RATE_HZ:
        return _steady(sig, use, resolution)
    raw = sig.raw['rotor_speed']
    t_raw = raw.index.to_numpy(dtype=np.float64) - sig.rpm_delay
    keep = (t_raw >= sig.t[0]) & (t_raw <= sig.t[-1])
    keep[keep] &= use[np.clip(np.round((t_raw[keep] - sig.t[0]) * sig.fs).astype(int), 0,
                              sig.n - 1)]
    w_raw = raw.to_numpy(dtype=np.float64)[keep]
    good = np.all(np.isfinite(w_raw), axis=1)
    t_ok = t_raw[keep][good]
    sigma = grid_commands(sig.raw['motor'], sig) if 'motor' in sig.raw \
        else _fill(sig.sigma)
    smp = _Samples(w_raw[good], (t_ok - sig.t[0]) * sig.fs, sigma, 1.0 / sig.fs)
    # the residual delay left after the RPM-to-IMU alignment is estimated with T_m and the
    # curve, not absorbed into T_m
    T_m, d, f = _search(smp, sig.fs)
    (C_r, w_b, T_m, d, f), n_eff = _gauss_newton_n_eff(smp, T_m, d, f)
    f, f_se, curve_se = _profile_curve(smp, T_m, d, f, n_eff)
    f, unmodelled = _material_curve(smp, T_m, d, f)
    (C_r, w_b, T_m, d, f), lin = _gauss_newton(smp, T_m, d, f, steps=0)
    sampling = _command_sampling_error(sig, smp, np.array([C_r, w_b, T_m]), (T_m, d, f))
    se = np.r_[np.hypot(lin.stderr[:3], sampling), lin.stderr[3], f_se]
    se[:2] = np.hypot(np.hypot(se[:2], curve_se), unmodelled)
    segs = labels_for(use, sig, 'in_air+rpm')
    spread = float(np.std(smp.sigma[use]))
    curve = {'thrust_curve_factor': f, 'thrust_curve_factor_stderr': float(se[4]),
             'thrust_curve_model': 'w = C_r sqrt(f s^2 + (1 - f) s) + w_b (PX4 THR_MDL_FAC / '
                                   'ArduPilot MOT_THST_EXPO form; f = 1 affine)',
             'motor_map_method': 'output_error'}
    if T_m < 0.5 * resolution or T_m <= TM_BOUNDS[0] * 1.01 or se[2] > 0.3 * T_m:
        est_t = not_identifiable(
            'T_m', f'fitted T_m = {T_m * 1e3:.1f} ms (stderr {se[2] * 1e3:.1f} ms) is not '
            'resolved: '
            f'RPM at {r_rpm:.0f} Hz and commands at {r_mot:.0f} Hz resolve time constants down to '
            f'about {0.5 * resolution * 1e3:.0f} ms', fit=lin.quality, segments=segs)
    else:
        est_t = estimated('T_m', T_m, se[2], fit=lin.quality, segments=segs,
                          note=(f'output-error first-order fit; stderr includes '
                                f'{sampling[2] * 1e3:.2g} ms for the command log rate; '
                                f'command-to-RPM delay '
                                f'{d * 1e3:.1f} +- {se[3] * 1e3:.1f} ms fitted with it; '
                                f'sample-rate limit '
                                f'~{0.5 * resolution * 1e3:.0f} ms'))
    snapshots = 'motor' in sig.raw and not commands_complete(sig.raw['motor'], sig)
    oe_ok = not (snapshots and r_mot < MIN_MAP_RATE_HZ)
    integral = _integral_map(sig, use if unsaturated is None else use & unsaturated, d)
    spread = float(np.std(smp.sigma[use]))
    if integral is not None:
        # the output-error covariance assumes white residuals at the RPM samples. From
        # snapshots of a faster loop it holds neither the command sampling nor the thrust-curve
        # trade-off the window fit measures: their difference is a measured part of its error.
        # From a complete log it is the reference (every sample's dynamics, exact response);
        # its stderr grows by the ratio of their difference to their combined error.
        diff = np.abs(np.array([C_r - integral.C_r, w_b - integral.w_b]))
        if snapshots:
            se[:2] = np.hypot(se[:2], diff)
        else:   # Birge ratio: the two disagree by more than their errors allow
            se[:2] *= np.maximum(1.0, diff / np.hypot(se[:2], integral.se[:2]))
            se[:2] = np.hypot(se[:2], COMPLETE_LOG_FLOOR * np.abs([C_r, w_b]))
    if integral is not None and (not oe_ok or (snapshots and _rel_var(
            integral.C_r, integral.w_b, integral.se) < _rel_var(C_r, w_b, se))):
        return _integral_result(integral, est_t, d, resolution, segs, spread, r_mot, oe_ok,
                                (C_r, w_b, se[:2]))
    if not oe_ok:
        why = (f'motor commands logged at {r_mot:.0f} Hz are snapshots of a '
               f'{sig.loop_rate_hz or sig.fs:.0f} Hz loop (the output-error fit is biased by '
               'them) and the window-integral fit had too few usable windows; log the motor '
               f'outputs at >= {MIN_MAP_RATE_HZ:.0f} Hz or fly longer (T_m stays identified)')
        return MotorFit(not_identifiable('C_r', why, excitation=spread),
                        not_identifiable('w_b', why, excitation=spread),
                        est_t, d, resolution, f, float(se[4]))
    if spread < 0.01 or se[0] > 0.05 * abs(C_r) or lin.quality.condition > 1e6:
        return _barely_varies(spread, se[0] / abs(C_r), f, float(se[4]), lin.quality.condition,
                              est_t, d, resolution)
    note = (f'output-error fit through the thrust curve, factor f = {f:.3f} +- {se[4]:.3f}; '
            f'stderr includes the command log rate ({sampling[0]:.3g} rad/s on C_r)')
    if integral is not None:
        note += (f'; the window-integral fit gave C_r {integral.C_r:.5g} +- {integral.se[0]:.2g}, '
                 f'w_b {integral.w_b:.4g} +- {integral.se[1]:.2g} ('
                 + ('larger stated uncertainty)' if snapshots else
                    'a check: with every command logged the output-error fit is the '
                    'reference, their excess difference is in its stderr)'))
    est_c = estimated('C_r', C_r, se[0], fit=lin.quality, segments=segs,
                      condition=lin.quality.condition, note=note)
    est_w = estimated('w_b', w_b, se[1], fit=lin.quality, segments=segs,
                      condition=lin.quality.condition, note=note)
    est_c.extra.update(curve)
    est_w.extra.update(curve)
    if se[1] > W_B_MAX_REL_SE * abs(w_b):
        est_w = _w_b_undetermined(w_b, se[1], np.percentile(smp.sigma[use], [5, 95]), f,
                                  float(se[4]), r_mot, spread, lin.quality)
    return MotorFit(est_c, est_w, est_t, d, resolution, f, float(se[4]))


def _rel_var(c_r: float, w_b: float, se: np.ndarray) -> float:
    """Sum of the squared relative standard errors of (C_r, w_b): the selection score."""
    return float((se[0] / abs(c_r)) ** 2 + (se[1] / max(abs(w_b), 1e-9)) ** 2) \
        if np.all(np.isfinite(se)) else np.inf


def _barely_varies(spread: float, rel_c: float, f: float, f_se: float, condition: float,
                   est_t: ParameterEstimate, d: float, resolution: float) -> MotorFit:
    why = (f'motor commands barely vary (std {spread:.4f}); the speed-throttle curve is not '
           f'determined (relative stderr of C_r {rel_c:.2g} with the thrust-curve '
           f'factor {f:.2f} +- {f_se:.2f} fitted, condition {condition:.3g}); '
           'fly vertical climbs and descents (or steps of the collective) so the commands '
           'span more of their range')
    return MotorFit(not_identifiable('C_r', why, condition=condition, excitation=spread),
                    not_identifiable('w_b', why, condition=condition, excitation=spread),
                    est_t, d, resolution, f, f_se)


def _w_b_undetermined(w_b: float, se: float, span: np.ndarray, f: float, f_se: float,
                      r_mot: float, spread: float, fit: object) -> ParameterEstimate:
    return not_identifiable(
        'w_b', f'w_b = {w_b:.4g} +- {se:.2g} rad/s (relative {se / abs(w_b):.0%}, need '
        f'<= {W_B_MAX_REL_SE:.0%}): w_b is the speed extrapolated to zero command, and with '
        f'commands (through the curve) spanning {span[0]:.2f}-{span[1]:.2f} (5-95 %) it '
        'trades off against the '
        f'thrust-curve factor ({f:.2f} +- {f_se:.2f}) and the command log rate ({r_mot:.0f} '
        'Hz); fly collective steps (quick climbs and descents) so the commands span more of '
        'their range', excitation=spread, fit=fit)  # type: ignore[arg-type]


def _integral_map(sig: FlightSignals, use: np.ndarray, delay: float) -> IntegralFit | None:
    """The window-integral motor map on the raw RPM and command samples (motor_integral)."""
    raw = sig.raw['rotor_speed']
    t = raw.index.to_numpy(dtype=np.float64) - sig.rpm_delay
    idx = np.clip(np.round((t - sig.t[0]) * sig.fs).astype(int), 0, sig.n - 1)
    ok = (t >= sig.t[0]) & (t <= sig.t[-1]) & use[idx]
    mot = sig.raw.get('motor')
    if mot is not None and len(mot) > 10:
        t_cmd, sigma = mot.index.to_numpy(dtype=np.float64), mot.to_numpy(dtype=np.float64)
        held = commands_complete(mot, sig)
        fin = np.all(np.isfinite(sigma), axis=1)
        t_cmd, sigma = t_cmd[fin], sigma[fin]
    else:
        t_cmd, sigma, held = sig.t, _fill(sig.sigma), True  # type: ignore[arg-type]
    if len(t_cmd) < 10 or sigma.shape[1] != raw.shape[1]:
        return None
    return fit_integral(t, raw.to_numpy(dtype=np.float64), ok, t_cmd, sigma, delay=delay,
                        held=held, reverse=not held, hold_s=1.0 / (sig.loop_rate_hz or sig.fs))


def _integral_result(fit: IntegralFit, est_t: ParameterEstimate, d: float, resolution: float,
                     segs: tuple[str, ...], spread: float, r_mot: float, oe_ok: bool,
                     oe: tuple[float, float, np.ndarray]) -> MotorFit:
    """MotorFit from the window-integral map, with its gates and provenance."""
    se = fit.se
    if not np.all(np.isfinite(se[:3])) or se[0] > 0.05 * abs(fit.C_r):
        return _barely_varies(spread, float(se[0] / abs(fit.C_r)), fit.f, float(se[2]),
                              float('nan'), est_t, d, resolution)
    other = (f'; the output-error fit gave C_r {oe[0]:.5g} +- {oe[2][0]:.2g}, w_b '
             f'{oe[1]:.4g} +- {oe[2][1]:.2g} (larger stated uncertainty)' if oe_ok else
             f'; commands logged at {r_mot:.0f} Hz are snapshots of a faster loop, which '
             'biases the output-error fit')
    note = (f'window-integral fit ({fit.n_windows} window-rotor rows of {WINDOW_S:g} s, '
            f'{"command means regressed on speed means" if fit.reverse else "least squares"}, '
            f'block-bootstrap stderr), thrust-curve factor f = {fit.f:.3f} +- {se[2]:.3f}, '
            f'effective lag {fit.lag * 1e3:.1f} ms' + other)
    curve = {'thrust_curve_factor': fit.f, 'thrust_curve_factor_stderr': float(se[2]),
             'thrust_curve_model': 'w = C_r sqrt(f s^2 + (1 - f) s) + w_b (PX4 THR_MDL_FAC / '
                                   'ArduPilot MOT_THST_EXPO form; f = 1 affine)',
             'motor_map_method': 'window_integral'}
    est_c = estimated('C_r', fit.C_r, float(se[0]), segments=segs, note=note)
    est_w = estimated('w_b', fit.w_b, float(se[1]), segments=segs, note=note)
    est_c.extra.update(curve)
    est_w.extra.update(curve)
    if se[1] > W_B_MAX_REL_SE * abs(fit.w_b):
        est_w = _w_b_undetermined(fit.w_b, float(se[1]), np.array(fit.span), fit.f,
                                  float(se[2]), r_mot, spread, None)
    return MotorFit(est_c, est_w, est_t, d, resolution, fit.f, float(se[2]))


def _command_sampling_error(sig: FlightSignals, smp: _Samples, fitted: np.ndarray,
                            z0: tuple[float, float, float]) -> np.ndarray:
    """Systematic error [C_r, w_b, T_m] from logging the commands at a finite rate.

    A command log that misses what the controller did between samples acts as input noise and
    biases the map's slope towards zero (errors in variables); the residual covariance does not
    see that. Refitting with every other logged command shows how much the estimates move when
    the sampling error doubles (the thrust curve refitted too: it trades off against C_r and
    w_b); that shift is taken as the size of the error at the logged rate.
    """
    mot = sig.raw.get('motor')
    if mot is None or len(mot) < 20 or commands_complete(mot, sig):
        return np.zeros(3)   # every command the ESC held is in the log
    smp_h = _Samples(smp.omega, smp.pos, grid_commands(mot.iloc[::2], sig), smp.dt)
    got, n_eff = _gauss_newton_n_eff(smp_h, *z0, steps=1)
    f_h = _profile_curve(smp_h, got[2], got[3], got[4], n_eff)[0]
    got[:2] = _sse(smp_h, got[2], got[3], f_h)[1]
    return np.abs(got[:3] - fitted)


def _steady(sig: FlightSignals, use: np.ndarray, resolution: float) -> MotorFit:
    """Steady map only: samples whose command stayed within 0.01 over the last 0.5 s."""
    k = max(2, int(0.5 * sig.fs))
    sigma = _fill(sig.sigma)  # type: ignore[arg-type]
    win = np.lib.stride_tricks.sliding_window_view(sigma, k, axis=0)
    spread = np.ptp(win, axis=-1)
    steady = np.zeros(sigma.shape, dtype=bool)
    steady[k - 1:] = spread < 0.01
    ok = steady & use[:, None] & np.isfinite(sig.omega)  # type: ignore[arg-type]
    rates = f"RPM at {sig.rates.get('rotor_speed', 0):.1f} Hz, commands at " \
            f"{sig.rates.get('motor', 0):.1f} Hz"
    tm = not_identifiable('T_m', f'{rates}: too slow to resolve a motor time constant '
                          f'(need >= {MIN_DYNAMIC_RATE_HZ:.0f} Hz for both)')
    if ok.sum() < 20:
        why = f'{rates}: too few steady samples ({ok.sum()}) for the motor map'
        return MotorFit(not_identifiable('C_r', why), not_identifiable('w_b', why), tm, 0.0,
                        resolution)
    s, w = sigma[ok], sig.omega[ok]  # type: ignore[index]
    res = least_squares.fit(np.c_[s, np.ones_like(s)], w, ('C_r', 'w_b'))
    (c, ce), (b, be) = res['C_r'], res['w_b']
    segs = labels_for(ok.any(axis=1), sig, 'steady')
    note = f'steady-segment fit only ({rates})'
    if np.ptp(s) < 0.05 or res.quality.r2 < 0.5 or ce > 0.2 * abs(c):
        why = (f'{rates}: steady commands span only {np.ptp(s):.3f} (R^2 {res.quality.r2:.2f}); '
               'the motor map is not determined')
        return MotorFit(not_identifiable('C_r', why, condition=res.quality.condition),
                        not_identifiable('w_b', why, condition=res.quality.condition), tm, 0.0,
                        resolution)
    return MotorFit(estimated('C_r', c, ce, fit=res.quality, segments=segs, note=note),
                    estimated('w_b', b, be, fit=res.quality, segments=segs, note=note), tm, 0.0,
                    resolution)
