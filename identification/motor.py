"""Motor map C_r, w_b and time constant T_m (000 eq. 3-27): w = (C_r sigma + w_b) / (T_m s + 1).

Output-error fit pooled over rotors: for a trial T_m (and a trial command-to-RPM delay of whole
grid samples) the first-order response is linear in (C_r, w_b), so C_r, w_b come from least
squares and T_m from a 1-D search of the residual; standard errors come from the Gauss-Newton
linearisation at the optimum. Without dynamic data (RPM or commands too slow) only the steady map
is fitted, on samples where the command has been constant for a while.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal

from identification import least_squares
from identification.estimate import ParameterEstimate, estimated, not_identifiable
from identification.segments import labels_for
from identification.signals import FlightSignals
from identification.telemetry import MIN_DYNAMIC_RATE_HZ
from logtool.model import resample

TM_BOUNDS = (0.003, 0.5)  # s
MAX_DELAY_S = 0.06
MIN_SAMPLES_S = 5.0  # s of usable data


@dataclass(frozen=True)
class MotorFit:
    """Motor-map results and the delay of the RPM behind the command that was removed."""

    C_r: ParameterEstimate
    w_b: ParameterEstimate
    T_m: ParameterEstimate
    delay: float
    resolution: float


def _response(sigma: np.ndarray, T_m: float, dt: float) -> np.ndarray:
    """First-order response (ZOH-exact) of each column to `sigma`, starting in steady state."""
    a = np.exp(-dt / T_m)
    zi = signal.lfilter_zi([0.0, 1.0 - a], [1.0, -a])
    return signal.lfilter([0.0, 1.0 - a], [1.0, -a], sigma, axis=0,
                          zi=zi[:, None] * sigma[:1])[0]


@dataclass(frozen=True)
class _Samples:
    """RPM at its own timestamps (no interpolation error), restricted to usable samples."""

    omega: np.ndarray   # RPM samples, shape (k, N)
    pos: np.ndarray     # fractional grid position of each RPM time, shape (k,)
    sigma: np.ndarray   # commands on the grid, NaN filled, shape (n, N)
    dt: float

    @property
    def y(self) -> np.ndarray:
        """RPM samples flattened (rotor-major per sample), as `at` lays out the model."""
        return self.omega.ravel()

    def response(self, T_m: float) -> np.ndarray:
        """First-order response to the commands on the grid."""
        return _response(self.sigma, T_m, self.dt)

    def at(self, g: np.ndarray, delay: float) -> np.ndarray:
        """Grid signal g delayed by `delay` [s], interpolated to the RPM times, flattened.

        A delay of the command is a shift of the (smooth, linear) response, so fractional
        delays cost one interpolation.
        """
        pos = np.clip(self.pos - delay / self.dt, 0.0, len(g) - 1.000001)
        i0 = pos.astype(int)
        f = (pos - i0)[:, None]
        return ((1 - f) * g[i0] + f * g[i0 + 1]).ravel()

    def design(self, T_m: float, delay: float) -> np.ndarray:
        return self.at(self.response(T_m), delay)


def _sse_of(smp: _Samples, g: np.ndarray) -> tuple[float, np.ndarray]:
    """Residual sum of squares of y ~ C_r g + w_b and (C_r, w_b), by the 2x2 normal equations
    in centred form (well conditioned; a fast inner loop of the T_m search)."""
    y = smp.y
    gm, ym = float(g.mean()), float(y.mean())
    gc, yc = g - gm, y - ym
    # elementwise sums, not BLAS dots: no thread spin-up per call in this inner loop
    sxx, sxy, syy = float(np.sum(gc * gc)), float(np.sum(gc * yc)), float(np.sum(yc * yc))
    slope = sxy / sxx if sxx > 0 else 0.0
    return syy - slope * sxy, np.array([slope, ym - slope * gm])


def _sse(smp: _Samples, T_m: float, delay: float) -> tuple[float, np.ndarray]:
    return _sse_of(smp, smp.design(T_m, delay))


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


def fit_motor(sig: FlightSignals, use: np.ndarray) -> MotorFit:
    """Fit C_r, w_b and T_m on the samples `use` (in air, RPM present).

    Args:
        sig: Signals with `sigma` and `omega`.
        use: Boolean mask of usable samples.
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
    smp = _Samples(w_raw[good], (t_ok - sig.t[0]) * sig.fs, _fill(sig.sigma), 1.0 / sig.fs)
    dt = smp.dt
    # coarse grid over T_m x delay (a delay of the input is a shift of the response), then a
    # joint continuous refinement of (log T_m, delay): the residual delay left after the
    # RPM-to-IMU alignment is estimated, not absorbed into T_m
    delays = np.arange(-2, int(MAX_DELAY_S * sig.fs) + 1) * dt
    grid = np.geomspace(*TM_BOUNDS, 24)
    costs = np.array([[_sse_of(smp, smp.at(g, d))[0] for d in delays]
                      for g in (smp.response(tm) for tm in grid)])
    k, j = np.unravel_index(int(np.argmin(costs)), costs.shape)
    res = optimize.minimize(lambda z: _sse(smp, float(np.exp(z[0])), float(z[1]) * dt)[0],
                            x0=[np.log(grid[k]), delays[j] / dt], method='Nelder-Mead',
                            options={'xatol': 1e-4, 'fatol': 1e-9, 'maxiter': 400})
    T_m = float(np.clip(np.exp(res.x[0]), *TM_BOUNDS))
    d = float(res.x[1]) * dt
    _, (C_r, w_b) = _sse(smp, T_m, d)
    h, hd = 1e-3 * T_m, 0.05 * dt
    g = smp.design(T_m, d)
    dg = (smp.design(T_m + h, d) - smp.design(T_m - h, d)) / (2 * h)
    gd = (smp.design(T_m, d + hd) - smp.design(T_m, d - hd)) / (2 * hd)
    J = np.c_[g, np.ones_like(g), C_r * dg, C_r * gd]
    y = smp.omega.ravel()
    resid = y - (C_r * g + w_b)
    lin = least_squares.fit(J, resid + J @ np.array([C_r, w_b, T_m, d]),
                            ('C_r', 'w_b', 'T_m', 'delay'))
    se = lin.stderr
    sampling = _command_sampling_error(sig, smp, np.array([C_r, w_b, T_m]), res.x)
    se = np.r_[np.hypot(se[:3], sampling), se[3:]]
    segs = labels_for(use, sig, 'in_air+rpm')
    spread = float(np.std(smp.sigma[use]))
    if spread < 0.01 or se[0] > 0.05 * abs(C_r) or lin.quality.condition > 1e5:
        why = (f'motor commands barely vary (std {spread:.4f}); the speed-throttle line is not '
               f'determined (relative stderr of C_r {se[0] / abs(C_r):.2g}, condition '
               f'{lin.quality.condition:.3g})')
        return MotorFit(not_identifiable('C_r', why, condition=lin.quality.condition,
                                         excitation=spread),
                        not_identifiable('w_b', why, condition=lin.quality.condition,
                                         excitation=spread),
                        not_identifiable('T_m', why, excitation=spread), 0.0, resolution)
    est_c = estimated('C_r', C_r, se[0], fit=lin.quality, segments=segs,
                      condition=lin.quality.condition)
    est_w = estimated('w_b', w_b, se[1], fit=lin.quality, segments=segs,
                      condition=lin.quality.condition)
    delay = d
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
                                f'{delay * 1e3:.1f} +- {se[3] * 1e3:.1f} ms fitted with it; '
                                f'sample-rate limit '
                                f'~{0.5 * resolution * 1e3:.0f} ms'))
    return MotorFit(est_c, est_w, est_t, delay, resolution)


def _command_sampling_error(sig: FlightSignals, smp: _Samples, fitted: np.ndarray,
                            z0: np.ndarray) -> np.ndarray:
    """Systematic error [C_r, w_b, T_m] from logging the commands at a finite rate.

    A command log that misses what the controller did between samples acts as input noise and
    biases the map's slope towards zero (errors in variables); the residual covariance does not
    see that. Refitting with every other logged command shows how much the estimates move when
    the sampling error doubles; that shift is taken as the size of the error at the logged rate.
    """
    mot = sig.raw.get('motor')
    if mot is None or len(mot) < 20:
        return np.zeros(3)
    half = resample(mot.iloc[::2], sig.t + 1e-6, method='previous').to_numpy(np.float64)
    smp_h = _Samples(smp.omega, smp.pos, _fill(half), smp.dt)
    res = optimize.minimize(lambda z: _sse(smp_h, float(np.exp(z[0])), float(z[1]) * smp.dt)[0],
                            x0=z0, method='Nelder-Mead',
                            options={'xatol': 1e-4, 'fatol': 1e-9, 'maxiter': 400})
    T_h = float(np.clip(np.exp(res.x[0]), *TM_BOUNDS))
    _, (C_h, w_h) = _sse(smp_h, T_h, float(res.x[1]) * smp.dt)
    return np.abs(np.array([C_h, w_h, T_h]) - fitted)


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
