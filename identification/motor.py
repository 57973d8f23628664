"""Motor map C_r, w_b and time constant T_m (000 eq. 3-27): w = (C_r sigma + w_b) / (T_m s + 1).

Output-error fit pooled over rotors: for a trial T_m (and a trial command-to-RPM delay of whole
grid samples) the first-order response is linear in (C_r, w_b), so C_r, w_b come from least
squares and T_m from a 1-D search of the residual; standard errors come from the Gauss-Newton
linearisation at the optimum. Without dynamic data (RPM or commands too slow) only the steady map
is fitted, on samples where the command has been constant for a while. The response, search and
Gauss-Newton machinery is in identification.motor_response; this module decides what is claimed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from identification import least_squares
from identification.estimate import (
    ParameterEstimate,
    estimated,
    not_identifiable,
    range_stderr,
)
from identification.motor_integral import (
    BLOCK_S,
    CHI2_1_95,
    WINDOW_S,
    IntegralFit,
    fit_integral,
)
from identification.motor_response import (
    TM_BOUNDS,
    Samples,
    fill_commands,
    gauss_newton,
    gauss_newton_n_eff,
    material_curve,
    profile_curve,
    search,
    sse,
    thrust_curve,
)
from identification.segments import labels_for
from identification.signals import FlightSignals, commands_complete
from identification.telemetry import MIN_DYNAMIC_RATE_HZ
from logtool.model import resample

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
        return fill_commands(resample(mot, sig.t + 1e-6, method='previous').to_numpy(np.float64))
    return fill_commands(resample(mot, sig.t, method='linear').to_numpy(np.float64))



W_B_MAX_REL_SE = 0.1     # w_b beyond this relative standard error is not determined
T_M_RESOLVE = 0.75       # T_m is resolved where the samples lie at most this x T_m apart
# relative error floor of (C_r, w_b) from complete command logs, measured on the simulated sweep
# (250 Hz logs: C_r 0.02-0.06 %, w_b 0.1-0.7 % off at stated errors of 0.01 % / 0.1 %)
COMPLETE_LOG_FLOOR = np.array([0.0005, 0.005])
MIN_MAP_RATE_HZ = 120.0  # Hz: slower snapshots of a faster loop give no motor map (sweep)
# relative error floor of T_m: the first-order motor model's own error, and its trade with
# the command-to-RPM delay fitted beside it. Simulated sweep: fits stating 0.01-0.05 % missed
# by 0.04-1.1 % (2 of 19 ULog cases outside 1.96 stated errors); on the take-off-to-landing
# flight (40 + 40) two complete 250 Hz DataFlash logs fitted the delay 1.5 / 2.5 ms off and
# T_m +1.3 / +1.8 % (z 2.2 / 3.0 at a 0.5 % floor); coverage 95 / 85 % at 0.5 %, 97.5 / 92.5 %
# at 1 %. A real motor's lag also changes with speed (aerodynamic load ~ w^2), so a constant
# T_m stated better than 1 % claims more than the model holds.
T_M_REL_FLOOR = 0.01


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
        else fill_commands(sig.sigma)
    smp = Samples(w_raw[good], (t_ok - sig.t[0]) * sig.fs, sigma, 1.0 / sig.fs)
    # the residual delay left after the RPM-to-IMU alignment is estimated with T_m and the
    # curve, not absorbed into T_m
    T_m, d, f = search(smp, sig.fs)
    (C_r, w_b, T_m, d, f), n_eff = gauss_newton_n_eff(smp, T_m, d, f)
    f, f_se, curve_se = profile_curve(smp, T_m, d, f, n_eff)
    f, unmodelled = material_curve(smp, T_m, d, f)
    (C_r, w_b, T_m, d, f), lin = gauss_newton(smp, T_m, d, f, steps=0)
    sampling = _command_sampling_error(sig, smp, np.array([C_r, w_b, T_m]), (T_m, d, f))
    se = np.r_[np.hypot(lin.stderr[:3], sampling), lin.stderr[3], f_se]
    se[2] = max(se[2], T_M_REL_FLOOR * T_m)
    se[:2] = np.hypot(np.hypot(se[:2], curve_se), unmodelled)
    segs = labels_for(use, sig, 'armed+rpm')
    spread = float(np.std(smp.sigma[use]))
    curve = {'thrust_curve_factor': f, 'thrust_curve_factor_stderr': float(se[4]),
             'thrust_curve_model': 'w = C_r sqrt(f s^2 + (1 - f) s) + w_b (PX4 THR_MDL_FAC / '
                                   'ArduPilot MOT_THST_EXPO form; f = 1 affine)',
             'motor_map_method': 'output_error'}
    if T_m <= TM_BOUNDS[0] * 1.01 or se[2] > 0.3 * T_m:
        est_t = not_identifiable(
            'T_m', f'fitted T_m = {T_m * 1e3:.1f} ms (stderr {se[2] * 1e3:.1f} ms) is not '
            'resolved: '
            f'RPM at {r_rpm:.0f} Hz and commands at {r_mot:.0f} Hz resolve time constants down to '
            f'about {resolution / T_M_RESOLVE * 1e3:.0f} ms', fit=lin.quality, segments=segs)
    else:
        est_t = estimated('T_m', T_m, se[2], fit=lin.quality, segments=segs,
                          note=(f'output-error first-order fit; stderr includes '
                                f'{sampling[2] * 1e3:.2g} ms for the command log rate; '
                                f'command-to-RPM delay '
                                f'{d * 1e3:.1f} +- {se[3] * 1e3:.1f} ms fitted with it; '
                                f'sample-rate limit '
                                f'~{resolution / T_M_RESOLVE * 1e3:.0f} ms'))
    snapshots = 'motor' in sig.raw and not commands_complete(sig.raw['motor'], sig)
    oe_ok = not (snapshots and r_mot < MIN_MAP_RATE_HZ)
    integral = _integral_map(sig, use if unsaturated is None else use & unsaturated, d)
    if snapshots and integral is not None and est_t.identifiable:
        est_t = _integral_lag(integral, est_t, segs)
    if est_t.identifiable and resolution > T_M_RESOLVE * float(est_t.value):
        # the one sample-rate rule for both fits' T_m. Sweep flights with 25 Hz RPM (40 ms
        # apart, T_m 30-80 ms): T_m 32-52 % short at z -4 to -7.4 in 9 of 12; with 50 Hz RPM
        # (up to 0.67 T_m apart) within 10 % in all
        est_t = not_identifiable(
            'T_m', f'RPM at {r_rpm:.0f} Hz and commands at {r_mot:.0f} Hz are '
            f'{resolution * 1e3:.0f} ms apart, more than {T_M_RESOLVE:g} of the fitted T_m '
            f'({float(est_t.value) * 1e3:.1f} ms): a lag that short is not resolved; log the '
            f'RPM and the motor outputs at >= {2.0 / (T_M_RESOLVE * float(est_t.value)):.0f} Hz',
            fit=lin.quality, segments=segs)
    spread = float(np.std(smp.sigma[use]))
    if integral is not None:
        # the output-error covariance assumes white residuals at the RPM samples. From
        # snapshots of a faster loop it holds neither the command sampling nor the thrust-curve
        # trade-off the window fit measures: their difference is a measured part of its error.
        # From a complete log its stderr grows by the ratio of their difference to their
        # combined error, and a floor. Either way the map with the smaller stated relative
        # variance is given: on the complete (250 Hz) sweep logs the window fit's w_b was
        # 0.003-0.03 % off where the output-error fit's was 0.1-0.6 %.
        diff = np.abs(np.array([C_r - integral.C_r, w_b - integral.w_b]))
        if snapshots:
            se[:2] = np.hypot(se[:2], diff)
        else:   # Birge ratio: the two disagree by more than their errors allow
            se[:2] *= np.maximum(1.0, diff / np.hypot(se[:2], integral.se[:2]))
            se[:2] = np.hypot(se[:2], COMPLETE_LOG_FLOOR * np.abs([C_r, w_b]))
        if integral.held_rpm is not None:
            # readings held on one step bias both fits alike (so their difference misses it):
            # the window fit's measure of it joins this fit's error (.bin 2037, 250 Hz: C_r
            # +0.32 % at z 6.0, w_b -1.9 % at z -3.8 without it)
            se[:2] = np.hypot(se[:2], integral.held_rpm[2][:2])
    if integral is not None and (not oe_ok or (_rel_var(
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
    if integral is not None and integral.held_rpm is not None:
        note += _held_note(integral.held_rpm)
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
        t_cmd, sigma, held = sig.t, fill_commands(sig.sigma), True  # type: ignore[arg-type]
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
    test = fit.curve
    affine = test is not None and not test.significant
    shape = (f'affine map, w = C_r s + w_b: the thrust curve\'s bend is not significant (the '
             f'best factor f = {test.f_free:.3f} lowers the residual by {test.delta_sse:.3g} '
             f'against a 95 % threshold of {test.threshold:.3g}); C_r and w_b are the affine '
             f'map\'s. A bend down to f = {test.f_low:.2f} is not excluded: with it C_r '
             f'would lie in {test.c_r_range[0]:.5g}-{test.c_r_range[1]:.5g} and w_b in '
             f'{test.w_b_range[0]:.4g}-{test.w_b_range[1]:.4g} rad/s, and the stderr covers '
             'that' if affine and test is not None else
             f'thrust-curve factor f = {fit.f:.3f} +- {se[2]:.3f}')
    held = '' if fit.held_rpm is None else _held_note(fit.held_rpm)
    note = (f'window-integral fit ({fit.n_windows} window-rotor rows of {WINDOW_S:g} s, '
            f'{"command means regressed on speed means" if fit.reverse else "least squares"}, '
            f'cluster-robust stderr over {BLOCK_S:g} s blocks), {shape}, '
            f'effective lag {fit.lag * 1e3:.1f} ms' + held + other)
    curve = {'thrust_curve_factor': fit.f, 'thrust_curve_factor_stderr': float(se[2]),
             'thrust_curve_model': 'w = C_r sqrt(f s^2 + (1 - f) s) + w_b (PX4 THR_MDL_FAC / '
                                   'ArduPilot MOT_THST_EXPO form; f = 1 affine)',
             'motor_map_method': 'window_integral',
             'motor_map_model': 'affine' if affine else 'thrust_curve'}
    if affine and test is not None:
        curve.update(thrust_curve_factor_lowest=test.f_low,
                     C_r_range_with_bend=list(test.c_r_range),
                     w_b_range_with_bend=list(test.w_b_range))
    est_c = estimated('C_r', fit.C_r, float(se[0]), segments=segs, note=note)
    est_w = estimated('w_b', fit.w_b, float(se[1]), segments=segs, note=note)
    est_c.extra.update(curve)
    est_w.extra.update(curve)
    if se[1] > W_B_MAX_REL_SE * abs(fit.w_b) and affine and test is not None:
        est_w = not_identifiable(
            'w_b', f'the affine map gives w_b = {fit.w_b:.4g} rad/s, but a thrust-curve bend '
            f'down to f = {test.f_low:.2f} is not excluded by the data (commands spanning '
            f'{fit.span[0]:.2f}-{fit.span[1]:.2f}, 5-95 %), and with it the speed extrapolated '
            f'to zero command would be {test.w_b_range[0]:.4g}-{test.w_b_range[1]:.4g} rad/s '
            f'(+- {se[1]:.2g}, need <= {W_B_MAX_REL_SE:.0%}); fly collective steps down to '
            'low throttle (quick descents) so the commands reach where the bend shows',
            excitation=spread)
        est_w.extra.update(curve)
    elif se[1] > W_B_MAX_REL_SE * abs(fit.w_b):
        est_w = _w_b_undetermined(fit.w_b, float(se[1]), np.array(fit.span), fit.f,
                                  float(se[2]), r_mot, spread, None)
    return MotorFit(est_c, est_w, est_t, d, resolution, fit.f, float(se[2]))


def _held_note(held: tuple[int, float, np.ndarray]) -> str:
    """What the stated error holds for RPM readings held on one step (IntegralFit.held_rpm)."""
    groups, step, hse = held
    return (f'; the stderr includes +-{hse[1]:.2g} rad/s on w_b and +-{hse[0]:.2g} on C_r for '
            f'{groups} stretch{"es" if groups > 1 else ""} where the RPM reading held one value '
            f'(telemetry steps of {step * 60 / (2 * np.pi):.3g} rpm: a steady speed, the armed '
            'idle above all, is known only to within a step)')


def _integral_lag(fit: IntegralFit, oe: ParameterEstimate,
                  segs: tuple[str, ...]) -> ParameterEstimate:
    """T_m from the window-integral fit (its <w>' coefficient) for commands logged as snapshots.

    The output-error fit reads the interpolated snapshots as the exact input; their sampling
    error then shows in the modelled speed and not in the measured one, and a longer lag smooths
    it away (errors in variables). LS sweep, 20 + 20 airframes: at 50 Hz command logs T_m came
    out +3.9 % on average from the output-error fit, +0.35 % from the window fit, whose reverse
    regression puts that error in the regressand; at 100 Hz +0.8 % against +0.3 %. The OE fit
    stays the estimate of complete logs (exact there). The stderr is the window fit's
    (cluster-robust) with the motor model's floor T_M_REL_FLOOR.
    """
    lag = float(fit.lag)
    se = float(np.hypot(fit.se[3], T_M_REL_FLOOR * lag))
    if not (np.isfinite(se) and lag > 0.0 and se <= 0.3 * lag):
        return oe
    return estimated('T_m', lag, se, segments=segs,
                     note=(f'window-integral fit (the <w>\' coefficient, command means '
                           f'regressed on speed means): commands logged as snapshots bias the '
                           f'output-error '
                           f'fit, {float(oe.value) * 1e3:.1f} +- {float(oe.stderr) * 1e3:.1f} ms, '
                           f'up (errors in variables); stderr cluster-robust with a '
                           f'{T_M_REL_FLOOR:.1%} model floor'))


def _command_sampling_error(sig: FlightSignals, smp: Samples, fitted: np.ndarray,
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
    smp_h = Samples(smp.omega, smp.pos, grid_commands(mot.iloc[::2], sig), smp.dt)
    got, n_eff = gauss_newton_n_eff(smp_h, *z0, steps=1)
    f_h = profile_curve(smp_h, got[2], got[3], got[4], n_eff)[0]
    got[:2] = sse(smp_h, got[2], got[3], f_h)[1]
    return np.abs(got[:3] - fitted)


def _steady(sig: FlightSignals, use: np.ndarray, resolution: float) -> MotorFit:
    """Steady map only: samples whose command stayed within 0.01 over the last 0.5 s.

    w = C_r u(s) + w_b through the thrust curve u(s) = sqrt(f s^2 + (1 - f) s), f profiled
    over [0, 1]: steady samples usually sit at two commands (the armed idle and hover), which
    an affine map joins exactly whatever the motor's curve, and w_b, the speed extrapolated to
    zero command, then follows the curve assumed (sweep flight .bin 2000 with its RPM at 10 Hz,
    f 0.66: the affine map's w_b +97 % at z 1469, C_r +3.1 % at z 28). Each steady operating
    point counts once (`_steady_points`); the best f is given, and C_r and w_b over the factors
    the data do not exclude are in their stated errors (there: C_r +3.3 % at z 0.4, w_b
    refused; auterion_esc_status: C_r 441 +- 75, w_b refused, where the affine map said
    9 +- 2 rad/s).
    """
    k = max(2, int(0.5 * sig.fs))
    sigma = fill_commands(sig.sigma)  # type: ignore[arg-type]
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
    s, w = _steady_points(sigma[ok], sig.omega[ok])  # type: ignore[index]
    if len(s) < 3:
        why = (f'{rates}: steady RPM at {len(s)} command level{"s" if len(s) != 1 else ""} '
               f'only ({", ".join(f"{x:.2f}" for x in s)}); with the thrust curve unknown that '
               'does not fix the motor map')
        return MotorFit(not_identifiable('C_r', why), not_identifiable('w_b', why), tm, 0.0,
                        resolution)
    f, (c_lo, c_hi), (b_lo, b_hi), f_low = _steady_curve(s, w)
    res = least_squares.fit(np.c_[thrust_curve(s, f), np.ones_like(s)], w, ('C_r', 'w_b'))
    (c, ce), (b, be) = res['C_r'], res['w_b']
    ce, be = range_stderr(ce, c, c_lo, c_hi), range_stderr(be, b, b_lo, b_hi)
    segs = labels_for(ok.any(axis=1), sig, 'steady')
    curve = (f'thrust-curve factor f = {f:.2f}, the factors {f_low:.2f}-1 not excluded: C_r '
             f'{c_lo:.4g}-{c_hi:.4g}, w_b {b_lo:.4g}-{b_hi:.4g} rad/s over them, in the stderr')
    note = f'steady-segment fit only ({rates}); {curve}'
    extra = {'thrust_curve_factor': f, 'thrust_curve_factor_lowest': f_low,
             'motor_map_method': 'steady', 'w_b_at_thrust_curve_factor': b,
             'C_r_range_with_bend': [c_lo, c_hi], 'w_b_range_with_bend': [b_lo, b_hi]}
    if np.ptp(s) < 0.05 or res.quality.r2 < 0.5 or ce > 0.2 * abs(c):
        why = (f'{rates}: steady commands span {np.ptp(s):.3f} (R^2 {res.quality.r2:.2f}); '
               f'the motor map is not determined ({curve})')
        return MotorFit(not_identifiable('C_r', why, condition=res.quality.condition),
                        not_identifiable('w_b', why, condition=res.quality.condition), tm, 0.0,
                        resolution)
    est_c = estimated('C_r', c, ce, fit=res.quality, segments=segs, note=note)
    est_w = estimated('w_b', b, be, fit=res.quality, segments=segs, note=note)
    est_c.extra.update(extra)
    est_w.extra.update(extra)
    if be > W_B_MAX_REL_SE * abs(b):
        est_w = not_identifiable(
            'w_b', f'{rates}: w_b = {b:.4g} +- {be:.2g} rad/s (need <= {W_B_MAX_REL_SE:.0%}): '
            f'the speed extrapolated to zero command follows the thrust curve, which the steady '
            f'commands ({np.min(s):.2f}-{np.max(s):.2f}) do not fix ({curve}); log the RPM and '
            'the motor outputs faster (>= 20 Hz) so the map comes from the flight\'s dynamics',
            condition=res.quality.condition)
    return MotorFit(est_c, est_w, tm, 0.0, resolution, f)


STEADY_BIN = 0.01   # command bin [0, 1] of one steady operating point
STEADY_MIN = 5      # samples a steady operating point needs


def _steady_points(s: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean command and rotor speed [rad/s] of each steady operating point (STEADY_BIN of
    command, >= STEADY_MIN samples over the rotors): a held command is one point however long
    it is held (the armed idle, thousands of samples at one value, held RPM readings)."""
    key = np.round(s / STEADY_BIN).astype(np.int64)
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    keep = cnt >= STEADY_MIN
    return (np.bincount(inv, s)[keep] / cnt[keep], np.bincount(inv, w)[keep] / cnt[keep])


def _steady_curve(s: np.ndarray, w: np.ndarray, n: int = 51
                  ) -> tuple[float, tuple[float, float], tuple[float, float], float]:
    """Profile the thrust-curve factor over the steady operating points (s, w): (best f, C_r
    range, w_b range over the factors within the 95 % likelihood-ratio threshold of the best,
    the lowest of them). The points' scatter about the curve is the noise; with three points
    there is none left to measure, and every factor in [0, 1] is kept."""
    grid = np.linspace(0.0, 1.0, n)
    ones = np.ones_like(s)
    theta, sse_f = np.zeros((n, 2)), np.zeros(n)
    for i, f in enumerate(grid):
        A = np.c_[thrust_curve(s, f), ones]
        theta[i] = np.linalg.lstsq(A, w, rcond=None)[0]
        r = w - A @ theta[i]
        sse_f[i] = float(r @ r)
    best = int(np.argmin(sse_f))
    dof = len(s) - 3
    near = (sse_f - sse_f[best] <= CHI2_1_95 * sse_f[best] / dof if dof > 0
            else np.ones(n, dtype=bool))
    return (float(grid[best]), (float(theta[near, 0].min()), float(theta[near, 0].max())),
            (float(theta[near, 1].min()), float(theta[near, 1].max())), float(grid[near][0]))
