"""Thrust coefficient c_T from the vertical dynamics (000 eq. 3-26, digest P4).

Body-z specific force: m f_z = -c_T sum_i w_i^2 - C_d_z w|w| (FRD; w the body-z velocity),
fitted by least squares on in-air samples with RPM whose |w| is below the thrust gate (fast
climbs and descents change the rotor inflow and thrust), with hover (m g = c_T sum w^2
cos(tilt)) reported as a check. Two routes, the more precise one kept:
- the accelerometer's f_z per sample, both sides through the same zero-phase low-pass;
- the navigation velocity: f_z = w' - q u + p v - g R_33 integrated over windows of WINDOW_S,
  so each row holds the change of w between its ends rather than its noisy derivative (the
  velocity error is bounded, its derivative's sum over a window is not noise that averages).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from identification import least_squares
from identification.estimate import (
    ParameterEstimate,
    estimated,
    fit_rejection,
    more_precise,
    not_identifiable,
)
from identification.segments import THRUST_GATE_SPEED, labels_for
from identification.signals import FlightSignals, lowpass

MIN_SAMPLES_S = 3.0
ACCEL_BIAS_ALLOWANCE = 0.05  # m/s^2, typical residual accelerometer bias after calibration
WINDOW_S = 1.0               # s, the navigation route's integration windows


def analysis_cutoff(sig: FlightSignals, *streams: str, cap: float = 15.0) -> float:
    """Return the low-pass cutoff [Hz] for a regression: 0.3 x the slowest stream's rate, capped."""
    rates = [sig.rates[s] for s in streams if sig.rates.get(s)]
    return float(min(cap, 0.3 * min(rates, default=sig.fs), 0.45 * sig.fs))


def fit_thrust(sig: FlightSignals, use: np.ndarray, mass: float,
               spin_axis_z: np.ndarray) -> tuple[ParameterEstimate, dict[str, float]]:
    """Fit c_T; return the estimate and hover-check numbers.

    The body-z specific force comes from the accelerometer and, in a second fit, from the
    navigation velocity (window integrals, `_nav_rows`); the one with the smaller relative
    stderr is kept (`specific_force_source` in extra): a blade-pass vibration aliased into the
    band by the IMU's sampling is an accelerometer error that no filter removes.

    Args:
        sig: Signals with `omega`.
        use: Usable samples (in air, unsaturated, RPM present).
        mass: Vehicle mass [kg].
        spin_axis_z: -(body z component of each rotor's thrust axis), shape (N,) (1 for flat).
    """
    if sig.omega is None:
        return not_identifiable('c_T', 'the log has no usable rotor-speed (RPM) telemetry; '
                                'only the combined throttle-to-thrust map is identifiable'), {}
    gate = use.copy()
    if sig.v_body is not None:
        gate &= np.abs(np.nan_to_num(sig.v_body[:, 2])) < THRUST_GATE_SPEED
    s2_raw = np.nan_to_num(sig.omega2) @ spin_axis_z
    check = {}
    if gate.any():
        check = {'c_T_hover': mass * sig.gravity / float(np.median(s2_raw[gate])),
                 'hover_sum_w2': float(np.median(s2_raw[gate]))}
    acc = _fit_thrust(sig, gate & np.isfinite(sig.accel[:, 2]), mass,
                      *_accel_rows(sig, gate, mass, s2_raw),
                      'the accelerometer', (ACCEL_BIAS_ALLOWANCE, 'accelerometer bias'), check)
    if sig.vel_ned is None or sig.R is None or sig.v_body is None:
        return acc, check
    nav_gate = gate & np.all(np.isfinite(sig.v_body), axis=1) & np.isfinite(sig.R[:, 2, 2])
    *rows, covered = _nav_rows(sig, nav_gate, mass, s2_raw)
    nav = _fit_thrust(sig, covered, mass, *rows,
                      "the navigation velocity (window integrals)",
                      (sig.gravity_note[0], f'error of the local gravity taken, '
                                            f'{sig.gravity:.4f} m/s^2: {sig.gravity_note[1]}'),
                      check, shared_ends=True)
    return (nav if more_precise(acc, nav) is nav else acc), check


Rows = tuple[np.ndarray, np.ndarray, np.ndarray, float]   # A, y, span, mean |f_z|


def _accel_rows(sig: FlightSignals, gate: np.ndarray, mass: float, s2_raw: np.ndarray) -> Rows:
    """(A = [sum w^2, w|w|], y = -m f_z, span 1, mean |f_z|) per gated sample, low-passed for
    the rates of the RPM and accelerometer streams."""
    fc = analysis_cutoff(sig, 'rotor_speed', 'accel')
    fz_all = np.nan_to_num(sig.accel[:, 2])
    fz = lowpass(sig.match_rpm(fz_all), sig.fs, fc)
    cols = [lowpass(s2_raw, sig.fs, fc)]
    if sig.v_body is not None:
        w = np.nan_to_num(sig.v_body[:, 2])
        cols.append(lowpass(sig.match_rpm(w * np.abs(w)), sig.fs, fc))
    ok = gate & np.isfinite(sig.accel[:, 2])
    A = np.column_stack(cols)[ok]
    mean_fz = float(np.mean(np.abs(fz[ok]))) if ok.any() else 1.0
    return A, -mass * fz[ok], np.ones(int(ok.sum())), mean_fz


def _nav_rows(sig: FlightSignals, gate: np.ndarray, mass: float, s2_raw: np.ndarray,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
    """The same rows as window integrals [N s] over WINDOW_S pieces of the runs of `gate`:
    -m (w(b) - w(a) - int (q u - p v + g R_33) dt) = c_T int sum w^2 dt + C_d_z int w|w| dt
    (trapezoids; u, v, w body velocity, p, q body rates), the span (b - a) dt [s]; and the
    samples the windows cover."""
    dt = 1.0 / sig.fs
    vb, pq = sig.v_body, np.nan_to_num(sig.gyro)
    w = vb[:, 2]
    kin = pq[:, 1] * vb[:, 0] - pq[:, 0] * vb[:, 1] + sig.gravity * sig.R[:, 2, 2]
    ints = np.nan_to_num(np.column_stack([s2_raw, w * np.abs(w), kin]))  # gated rows finite
    cum = np.r_[np.zeros((1, 3)), np.cumsum(0.5 * (ints[1:] + ints[:-1]) * dt, axis=0)]
    n = max(round(WINDOW_S * sig.fs), 2)
    a_idx, b_idx = _windows(gate, n)
    covered = np.zeros(len(gate), dtype=bool)
    if not len(a_idx):
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0), 1.0, covered
    covered[(a_idx[:, None] + np.arange(n)).ravel()] = True
    over = cum[b_idx] - cum[a_idx]   # each window's integrals
    y = -mass * (w[b_idx] - w[a_idx] - over[:, 2])
    length = (b_idx - a_idx) * dt
    mean_fz = float(np.mean(np.abs(y))) / mass / float(np.mean(length))
    return over[:, :2], y, length, mean_fz, covered


def _windows(gate: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(start, end) sample indices of consecutive n-sample windows inside the runs of `gate`."""
    edge = np.diff(np.r_[0, gate.astype(np.int8), 0])
    starts, ends = np.flatnonzero(edge == 1), np.flatnonzero(edge == -1) - 1
    a = [np.arange(s0, e0 - n + 1, n) for s0, e0 in zip(starts, ends, strict=True)
         if e0 - s0 >= n]
    if not a:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    a_idx = np.concatenate(a)
    return a_idx, a_idx + n


def _fit_thrust(sig: FlightSignals, gate: np.ndarray, mass: float, A: np.ndarray,
                y: np.ndarray, span: np.ndarray, mean_fz: float, source: str,
                allowance: tuple[float, str], check: dict[str, float], *,
                shared_ends: bool = False) -> ParameterEstimate:
    """c_T from the rows (A = [sum w^2, w|w|], y = -m f_z, each row's span: 1 for a sample,
    its length [s] for a window integral; the mean |f_z| [m/s^2]) of `source`, over the gated
    samples `gate`; `allowance`: the constant error [m/s^2] of that force, and what it is, in
    the error where it cannot be fitted. `shared_ends`: consecutive rows share an end point
    (window integrals), so the velocity's error cancels between them and the covariance is the
    HAC's alone (least_squares.fit `floor`): with the classic floor the stated errors were
    2.3x / 3.5x the errors (median |z| 0.29 / 0.19, ULog / DataFlash, 100 + 100 sweep
    flights)."""
    if gate.sum() < MIN_SAMPLES_S * sig.fs or len(y) < 3:
        return not_identifiable('c_T', f'only {gate.sum() / sig.fs:.1f} s of usable in-air data '
                                f'with RPM and |v_z| < {THRUST_GATE_SPEED} m/s')
    names = ['c_T', 'C_d_z'][:A.shape[1]]
    # the mean w|w| of each row [m^2/s^2] (a window's integral over its length)
    if A.shape[1] > 1 and np.ptp(A[:, 1] / span) < 0.5:
        A, names = A[:, :1], names[:1]  # no vertical-speed excitation: drag term not determined
    # a constant force error b adds m b to the regressand: fit it where the thrust varies
    # enough to separate it from c_T and the data determine it better than its allowance,
    # else fall back to none and widen the error by the allowance
    with_bias = least_squares.fit(np.c_[A, mass * span], y, [*names, 'accel_bias'],
                                  floor=not shared_ends)
    c_b, ce_b = with_bias['c_T']
    if ce_b < 0.01 * abs(c_b) and with_bias['accel_bias'][1] < allowance[0]:
        res, c, ce = with_bias, c_b, ce_b
        bias_note = (f'constant z force error fitted: {-with_bias["accel_bias"][0]:+.4f} m/s^2 '
                     f'({allowance[1]})')
    else:
        res = least_squares.fit(A, y, names, floor=not shared_ends)
        c, ce = res['c_T']
        rel_bias = allowance[0] / max(mean_fz, 1e-6)
        ce = float(np.hypot(ce, rel_bias * c))
        bias_note = (f'a constant force error is not fitted (the data do not determine it '
                     f'better than its allowance): +-{allowance[0]} m/s^2 ({allowance[1]}) '
                     'allowed in the error')
    segs = labels_for(gate, sig, 'thrust')
    # the samples used (a window-integral row holds several)
    quality = dataclasses.replace(res.quality, n=int(gate.sum()))
    bad_fit = fit_rejection(quality, r2_applies=res is with_bias)  # R^2 only if T varies
    if bad_fit is not None:
        return not_identifiable('c_T', f'thrust regression c_T = {c:.3g}: {bad_fit}',
                                condition=quality.condition, fit=quality)
    if c <= 0 or ce > 0.1 * abs(c):
        return not_identifiable('c_T', f'thrust regression gives c_T = {c:.3g} +- {ce:.2g}',
                                condition=quality.condition, fit=quality)
    hover = check.get('c_T_hover', float('nan'))
    est = estimated('c_T', c, ce, fit=quality, segments=segs, condition=quality.condition,
                    note=f'vertical dynamics, |v_z| < {THRUST_GATE_SPEED} m/s, specific force '
                         f'from {source}; {bias_note}; hover check m g / sum w^2 = {hover:.4g}')
    est.extra['specific_force_source'] = source
    return est
