"""Thrust coefficient c_T from the vertical dynamics (000 eq. 3-26, digest P4).

Body-z specific force: m f_z = -c_T sum_i w_i^2 - C_d_z w|w| (f from the accelerometer, FRD; w the
body-z velocity). Fitted by least squares on in-air, unsaturated samples with RPM whose |w| is
below the thrust gate (fast climbs and descents change the rotor inflow and thrust), with hover
(m g = c_T sum w^2 cos(tilt)) reported as a check. Both sides pass the same zero-phase low-pass.
"""

from __future__ import annotations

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
from identification.signals import FlightSignals, G, lowpass, nav_specific_force

MIN_SAMPLES_S = 3.0
ACCEL_BIAS_ALLOWANCE = 0.05  # m/s^2, typical residual accelerometer bias after calibration
# m/s^2, 1 sigma: the navigation velocity's derivative has no accelerometer bias, but the fit
# takes standard gravity G for the unknown local one (9.780 at the equator to 9.832 at the
# poles, -0.003 per 1000 m of altitude): +-0.026 over the latitudes, 0.015 as a uniform spread
GRAVITY_ALLOWANCE = 0.015


def analysis_cutoff(sig: FlightSignals, *streams: str, cap: float = 15.0) -> float:
    """Return the low-pass cutoff [Hz] for a regression: 0.3 x the slowest stream's rate, capped."""
    rates = [sig.rates[s] for s in streams if sig.rates.get(s)]
    return float(min(cap, 0.3 * min(rates, default=sig.fs), 0.45 * sig.fs))


def fit_thrust(sig: FlightSignals, use: np.ndarray, mass: float,
               spin_axis_z: np.ndarray) -> tuple[ParameterEstimate, dict[str, float]]:
    """Fit c_T; return the estimate and hover-check numbers.

    The body-z specific force comes from the accelerometer and, in a second fit, from the
    navigation velocity's derivative (`nav_specific_force`); the one with the smaller relative
    stderr is kept (`specific_force_source` in extra): a blade-pass vibration aliased into the
    band by the IMU's sampling is an accelerometer error that no filter removes.

    Args:
        sig: Signals with `omega`.
        use: Usable samples (in air, unsaturated, RPM present).
        mass: Vehicle mass [kg].
        spin_axis_z: -(body z component of each rotor's thrust axis), shape (N,) (1 for flat).
    """
    acc = _fit_thrust(sig, use, mass, spin_axis_z, sig.accel[:, 2],
                      ('rotor_speed', 'accel'), 'the accelerometer',
                      (ACCEL_BIAS_ALLOWANCE, 'accelerometer bias'))
    if sig.vel_ned is None or sig.R is None:
        return acc
    nav = _fit_thrust(sig, use, mass, spin_axis_z, nav_specific_force(sig)[:, 2],
                      ('rotor_speed', 'velocity', 'attitude'),
                      "the navigation velocity's derivative",
                      (GRAVITY_ALLOWANCE, 'local gravity against the standard G (1 sigma)'))
    return nav if more_precise(acc[0], nav[0]) is nav[0] else acc


def _fit_thrust(sig: FlightSignals, use: np.ndarray, mass: float, spin_axis_z: np.ndarray,
                force_z: np.ndarray, streams: tuple[str, ...], source: str,
                allowance: tuple[float, str]) -> tuple[ParameterEstimate, dict[str, float]]:
    """fit_thrust on one body-z specific force [m/s^2] on the grid, NaN where missing (from
    `source`, low-passed for the rates of `streams`); `allowance`: the constant error [m/s^2]
    of that force, and what it is, in the error where it cannot be fitted."""
    check: dict[str, float] = {}
    if sig.omega is None:
        return not_identifiable('c_T', 'the log has no usable rotor-speed (RPM) telemetry; '
                                'only the combined throttle-to-thrust map is identifiable'), check
    fc = analysis_cutoff(sig, *streams)
    s2 = lowpass(np.nan_to_num(sig.omega2) @ spin_axis_z, sig.fs, fc)
    fz = lowpass(sig.match_rpm(np.nan_to_num(force_z)), sig.fs, fc)
    cols, names = [s2], ['c_T']
    if sig.v_body is not None:
        w = np.nan_to_num(sig.v_body[:, 2])
        cols.append(lowpass(sig.match_rpm(w * np.abs(w)), sig.fs, fc))
        names.append('C_d_z')
    gate = use & np.isfinite(force_z)
    if sig.v_body is not None:
        gate &= np.abs(np.nan_to_num(sig.v_body[:, 2])) < THRUST_GATE_SPEED
    if gate.sum() < MIN_SAMPLES_S * sig.fs:
        return not_identifiable('c_T', f'only {gate.sum() / sig.fs:.1f} s of usable in-air data '
                                f'with RPM and |v_z| < {THRUST_GATE_SPEED} m/s'), check
    A = np.column_stack(cols)[gate]
    y = -mass * fz[gate]
    if sig.v_body is not None and np.ptp(A[:, 1]) < 0.5:
        A, names = A[:, :1], names[:1]  # no vertical-speed excitation: drag term not determined
    # an accelerometer bias b adds m b to the regressand: fit it where the thrust varies enough
    # to separate it from c_T, else fall back to no bias and widen the error by the allowance
    with_bias = least_squares.fit(np.c_[A, np.ones(len(A))], y, [*names, 'accel_bias'])
    c_b, ce_b = with_bias['c_T']
    if ce_b < 0.01 * abs(c_b):
        res, c, ce = with_bias, c_b, ce_b
        bias_note = f'accelerometer z bias fitted: {-with_bias["accel_bias"][0] / mass:+.3f} m/s^2'
    else:
        res = least_squares.fit(A, y, names)
        c, ce = res['c_T']
        rel_bias = allowance[0] / max(float(np.mean(np.abs(fz[gate]))), 1e-6)
        ce = float(np.hypot(ce, rel_bias * c))
        bias_note = (f'thrust barely varies: a constant force error is not separable, '
                     f'+-{allowance[0]} m/s^2 ({allowance[1]}) allowed in the error')
    segs = labels_for(gate, sig, 'thrust')
    hover_s2 = float(np.median(s2[gate]))
    check = {'c_T_hover': mass * G / hover_s2, 'hover_sum_w2': hover_s2}
    bad_fit = fit_rejection(res.quality, r2_applies=res is with_bias)  # R^2 only if T varies
    if bad_fit is not None:
        return not_identifiable('c_T', f'thrust regression c_T = {c:.3g}: {bad_fit}',
                                condition=res.quality.condition, fit=res.quality), check
    if c <= 0 or ce > 0.1 * abs(c):
        return not_identifiable('c_T', f'thrust regression gives c_T = {c:.3g} +- {ce:.2g}',
                                condition=res.quality.condition, fit=res.quality), check
    est = estimated('c_T', c, ce, fit=res.quality, segments=segs, condition=res.quality.condition,
                    note=f'vertical dynamics, |v_z| < {THRUST_GATE_SPEED} m/s, specific force '
                         f'from {source}; {bias_note}; '
                         f'hover check m g / sum w^2 = {check["c_T_hover"]:.4g}')
    est.extra['specific_force_source'] = source
    return est, check
