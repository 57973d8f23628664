"""Rotational parameters: c_M/J_zz, J_r/J_zz (and c_M, J_zz, J_r given the file), J_xx, J_yy.

Euler's equations in body FRD with rotor thrusts T_i = c_T w_i^2 along -z at (x_i, y_i), spin
s_i = +1 CCW seen from above, rotor inertia J_r (rotor momentum h_z = -J_r sum s_i w_i):
    J_xx p' = -c_T sum y_i w_i^2 - (J_zz - J_yy) q r + J_r q sum s_i w_i
    J_yy q' =  c_T sum x_i w_i^2 - (J_xx - J_zz) r p - J_r p sum s_i w_i
    J_zz r' =  c_M sum s_i w_i^2 + J_r sum s_i w_i' - (J_yy - J_xx) p q
The J_r terms are the rotor gyroscopic torque (roll, pitch) and the reaction torque of
accelerating rotors (yaw), which dominates yaw on real multirotors. Each axis is a regression of
the angular acceleration (zero-phase low-pass, then differentiated) on the modelled torque (same
low-pass), the rotor term, the inertia cross term and a constant (roll and pitch also on the
mixer's other modes, whose torque a thrust spread or CG offset couples in: `fit_roll_pitch`).
Both sides pass the same zero-phase filter and the fast gyro side the RPM stream's
sample-and-interpolate operator
(`FlightSignals.match_rpm`), so neither side is attenuated more than the other.
Yaw determines c_M/J_zz and J_r/J_zz; roll and pitch give 1/J with the identified c_T.
The verdict comes from the estimate itself: identifiable when its own (HAC) relative standard
error is at most MAX_REL_SE and its column is not collinear with the others (variance inflation
at most MAX_VIF); the angular-acceleration RMS is reported as the excitation, never a gate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from identification import least_squares
from identification.estimate import (
    ParameterEstimate,
    estimated,
    not_identifiable,
    relative_stderr,
)
from identification.segments import labels_for
from identification.signals import ALIGN_FLOOR_S, FlightSignals, lowpass
from identification.thrust import analysis_cutoff

# relative standard error above which an estimate is not determined (the EKF's bar for the same
# three, ekf_verdicts.REL_MAX). At 5 %, 2 of 100 ULog sweep flights (100 Hz logs, 125 Hz IMU,
# yaw-acceleration RMS 2 rad/s^2) had c_M/J_zz refused at 7.2-8.1 %, their errors 5.3 / -11.3 %
# within 1.6 stated errors
MAX_REL_SE = 0.10
MAX_REL_SE_JR = 0.4   # J_r is a small term: 40 % still informs
MAX_VIF = 1e3         # variance inflation of the effectiveness column (collinearity)
# RPM telemetry at or below this rate [Hz] (samples 17 ms or more apart, about the motor lag)
# fits yaw between its samples (_yaw_between_samples): the derivative of the interpolated speed
# misstates the rotor acceleration there. LS sweep, 20 + 20 random airframes: the 50 Hz ESC cases'
# c_M/J_zz errors went from -7.4, -3.6, +3.1, -2.3 % to +0.4, +0.6, -0.2, +0.8 %; at 100-200 Hz
# the grid fit is the more precise (0.35-0.76 % against 0.63-1.42 % stated)
SLOW_RPM_HZ = 60.0
MIN_SAMPLES_S = 3.0
# one-sigma relative uncertainty of an owner's inertia when the file gives none ([uncertainty])
DEFAULT_FILE_REL_SE = 0.05


def file_stderr(extra: Mapping[str, object] | None, name: str, value: float) -> tuple[float, str]:
    """Return (stderr, where from) of an airframe-file value: its [uncertainty] entry or 5 %."""
    unc = (extra or {}).get('uncertainty', {})
    se = unc.get(name) if isinstance(unc, Mapping) else None
    if isinstance(se, int | float) and math.isfinite(se) and se >= 0:
        return float(se), 'the airframe file [uncertainty]'
    return DEFAULT_FILE_REL_SE * abs(value), \
        f'an assumed {DEFAULT_FILE_REL_SE:.0%} (no [uncertainty])'


def _vif(A: np.ndarray, j: int) -> float:
    """Return the variance inflation factor of column j of A (1 = orthogonal to the rest)."""
    As = A / np.maximum(np.linalg.norm(A, axis=0), 1e-300)
    try:
        return float(np.linalg.inv(As.T @ As)[j, j])
    except np.linalg.LinAlgError:
        return math.inf


def _axis_fit(sig: FlightSignals, use: np.ndarray, axis: int, regressors: dict[str, np.ndarray],
              label: str, rpm_cols: tuple[str, ...] = (), *,
              realign: tuple[float, float] | None = None, gyro_matched: tuple[str, ...] = ()
              ) -> tuple[least_squares.LsResult | None, str | None, float]:
    """Regress angular acceleration of `axis` on regressors (first: 'k') and 1.

    `rpm_cols` name the regressors built from the RPM stream: the RPM-to-IMU alignment's
    uncertainty then enters their coefficients' standard errors (`_alignment_se`). `realign`
    (shift, its standard error) [s] reads those columns `shift` later, with that error.
    `gyro_matched` regressors pass the gyro stream's sample-and-interpolate operator (roll
    and pitch: LS sweep, ULog, J_xx / J_yy 95 % coverage 85 / 90 -> 95 / 100 %; on yaw it moved
    c_M/J_zz the wrong way, -3.2 -> -5.9 % on case 1012, and is not applied).
    Returns (fit, why_not, excitation RMS [rad/s^2]); each regressor is low-passed here.
    """
    fc = analysis_cutoff(sig, 'rotor_speed', 'gyro')
    # sampled at the RPM times before the low-pass, as the RPM itself is: the rotor speeds'
    # content above the RPM Nyquist rate aliases into both sides alike (a low-pass first would
    # leave it in the regressors only, an input error that biases the effectiveness down)
    acc = lowpass(sig.match_rpm(np.gradient(np.nan_to_num(sig.gyro[:, axis]), 1.0 / sig.fs)),
                  sig.fs, fc)
    if use.sum() < MIN_SAMPLES_S * sig.fs:
        return None, f'only {use.sum() / sig.fs:.1f} s of usable in-air data with RPM', 0.0
    rms = float(np.std(acc[use]))
    # the angular acceleration passed the gyro stream's own sample-and-interpolate operator
    # (a gyro logged slower than the grid): the `gyro_matched` regressors pass it too
    full = {k: lowpass(sig.match_stream('gyro', x) if k in gyro_matched else x, sig.fs, fc)
            for k, x in regressors.items()}
    shift_se = None
    if realign is not None and rpm_cols:
        shift, shift_se = realign
        full = {k: _shifted(x, shift * sig.fs) if k in rpm_cols else x for k, x in full.items()}
    A = np.column_stack([*(x[use] for x in full.values()), np.ones(use.sum())])
    res = least_squares.fit(A, acc[use], (*regressors, 'bias'))
    if rpm_cols:
        extra = _alignment_se(sig, use, acc, full, rpm_cols, shift_se)
        cov = res.cov + np.diag(extra**2)
        res = least_squares.LsResult(res.theta, cov, res.names, res.quality, res.residual)
    k, ke = res['k']
    vif = _vif(A, 0)
    rel = ke / abs(k) if k else math.inf
    if k <= 0 or rel > MAX_REL_SE or vif > MAX_VIF:
        # a fit that explains the motion but not precisely enough is not an unexcited axis
        what = (f'{label} axis not excited enough to determine the effectiveness'
                if res.quality.r2 < 0.5 else f'the {label} effectiveness is not determined '
                'precisely enough')
        return None, (f'{what}: '
                      f'{k:.3g} +- {ke:.2g} (relative standard error {rel:.1%}, need <= '
                      f'{MAX_REL_SE:.0%}), variance inflation {vif:.3g}, R^2 '
                      f'{res.quality.r2:.2f}, angular-acceleration RMS {rms:.2f} rad/s^2; '
                      'fly doublets or chirps on this axis'), rms
    return res, None, rms


def _shifted(x: np.ndarray, samples: float) -> np.ndarray:
    """x read `samples` grid samples later (x(t + d)), linear interpolation, ends held."""
    if samples == 0.0:
        return x
    i = np.arange(len(x), dtype=np.float64)
    return np.interp(i + samples, i, x)


def _lstsq_resid(A: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (coefficients, residual) of y ~ A, columns scaled for conditioning."""
    sc = np.linalg.norm(A, axis=0)
    sc[sc == 0] = 1.0
    theta = np.linalg.lstsq(A / sc, y, rcond=None)[0] / sc
    return theta, y - A @ theta


def _alignment_se(sig: FlightSignals, use: np.ndarray, acc: np.ndarray,
                  full: dict[str, np.ndarray], rpm_cols: tuple[str, ...],
                  se: float | None = None) -> np.ndarray:
    """Standard error each coefficient inherits from the RPM-to-IMU alignment's own error.

    The rotor-acceleration term makes the yaw fit sensitive to the alignment (1 ms moves
    c_M/J_zz by several per cent), and the residual covariance does not see an alignment error:
    the RPM-based columns are refitted read `rpm_delay_se` earlier and later, and half the change
    of each coefficient is its stated extra standard error.
    """
    if se is None or not math.isfinite(se):
        se = sig.rpm_delay_se if math.isfinite(sig.rpm_delay_se) else 0.5 / sig.fs
    delta = max(se, ALIGN_FLOOR_S)
    y = acc[use]

    def coef(d: float) -> np.ndarray:
        cols = [(_shifted(x, d * sig.fs) if k in rpm_cols else x)[use] for k, x in full.items()]
        return _lstsq_resid(np.column_stack([*cols, np.ones(use.sum())]), y)[0]

    return np.abs(coef(delta) - coef(-delta)) / 2.0


def _combined(name: str, value: float, rel_id: float, file_name: str, file_value: float,
              file_se: float, file_src: str, **kw: object) -> ParameterEstimate:
    """Return an identified ratio times (or over) an airframe-file value, uncertainties combined."""
    rel = math.hypot(rel_id, file_se / abs(file_value))
    est = estimated(name, value, rel * abs(value), **kw)  # type: ignore[arg-type]
    est.extra.update(provenance='combined',
                     provenance_detail={'identified_rel_stderr': rel_id, 'from_file': file_name,
                                        'file_value': file_value, 'file_stderr': file_se,
                                        'file_stderr_source': file_src})
    return est


def fit_yaw(sig: FlightSignals, use: np.ndarray, spin: np.ndarray, J_zz: float | None,
            c_M: float | None, extra: Mapping[str, object] | None = None
            ) -> dict[str, ParameterEstimate]:
    """Fit c_M/J_zz and J_r/J_zz; give c_M, J_zz, J_r only combined with the airframe file."""
    names = ('c_M_over_J_zz', 'c_M', 'J_zz', 'J_r_over_J_zz', 'J_r')
    if sig.omega is None:
        why = 'the log has no usable rotor-speed (RPM) telemetry'
        return {k: not_identifiable(k, why) for k in names}
    g = np.nan_to_num(sig.gyro)
    regs = {'k': np.nan_to_num(sig.omega2) @ spin,   # low-passed in _axis_fit, so d/dt first
            'j_r': np.gradient(np.nan_to_num(sig.omega) @ spin, 1.0 / sig.fs),
            'cross': sig.match_rpm(g[:, 0] * g[:, 1])}
    realign = sig.attitude_alignment()
    res, why, rms = _axis_fit(sig, use, 2, regs, 'yaw', rpm_cols=('k', 'j_r'), realign=realign)
    form = 'the yaw equation on the grid'
    if sig.rates.get('rotor_speed', math.inf) <= SLOW_RPM_HZ:
        between = _yaw_between_samples(sig, use, spin, realign)
        if between is not None and between['k'][0] > 0 and \
                between['k'][1] <= MAX_REL_SE * between['k'][0]:
            res, why, form = between, None, 'the yaw equation between the RPM samples'
    if res is None:
        out = {'c_M_over_J_zz': not_identifiable('c_M_over_J_zz', why, excitation=rms)}
        for n in names[1:]:
            out[n] = not_identifiable(n, f'c_M/J_zz not identified: {why}')
        return out
    k, ke = res['k']
    jr, jre = res['j_r']
    segs = labels_for(use, sig, 'yaw')
    kw = {'fit': res.quality, 'segments': segs}
    align = form + '; ' + (f'RPM read at the roll/pitch alignment, {realign[0] * 1e3:+.2f} +- '
                           f'{realign[1] * 1e3:.2f} ms from the global one'
                           if realign is not None else 'RPM at the global RPM-to-IMU alignment')
    ratio = estimated('c_M_over_J_zz', k, ke, condition=res.quality.condition, excitation=rms,
                      note=align, **kw)
    ratio.extra['provenance'] = 'identified'
    out = {'c_M_over_J_zz': ratio}
    rel_jr = jre / abs(jr) if jr else math.inf
    if jr > 0 and rel_jr <= MAX_REL_SE_JR:
        out['J_r_over_J_zz'] = estimated('J_r_over_J_zz', jr, jre,
                                         note='yaw reaction torque of accelerating rotors',
                                         **kw)
        out['J_r_over_J_zz'].extra['provenance'] = 'identified'
    else:
        out['J_r_over_J_zz'] = not_identifiable(
            'J_r_over_J_zz', f'rotor-acceleration term not determined: {jr:.3g} +- {jre:.2g} '
            '(fly yaw doublets: rotor speeds must change fast)', fit=res.quality)
    jr_ok = out['J_r_over_J_zz'].identifiable
    if J_zz is not None:
        se, src = file_stderr(extra, 'J_zz', J_zz)
        out['c_M'] = _combined('c_M', k * J_zz, ke / k, 'J_zz', J_zz, se, src,
                               note=f'combined: c_M = (c_M/J_zz identified) x J_zz from the '
                                    f'airframe file (J_zz stderr from {src})', **kw)
        out['J_r'] = (_combined('J_r', jr * J_zz, rel_jr, 'J_zz', J_zz, se, src,
                                note='combined: J_r = (J_r/J_zz identified) x J_zz from the '
                                     'airframe file', **kw)
                      if jr_ok else not_identifiable('J_r', 'J_r/J_zz not identified'))
    else:
        out['c_M'] = not_identifiable('c_M', 'yaw dynamics determine only c_M/J_zz; give J_zz '
                                      'in the airframe file to get c_M')
        out['J_r'] = not_identifiable('J_r', 'yaw dynamics determine only J_r/J_zz; give J_zz '
                                      'in the airframe file to get J_r')
    if c_M is not None:
        se, src = file_stderr(extra, 'c_M', c_M)
        out['J_zz'] = _combined('J_zz', c_M / k, ke / k, 'c_M', c_M, se, src,
                                note=f'combined: J_zz = c_M from the airframe file / (c_M/J_zz '
                                     f'identified) (c_M stderr from {src})', **kw)
    else:
        out['J_zz'] = not_identifiable('J_zz', 'yaw dynamics determine only c_M/J_zz; give c_M '
                                       'in the airframe file to get J_zz')
    return out


def _yaw_between_samples(sig: FlightSignals, use: np.ndarray, spin: np.ndarray,
                         realign: tuple[float, float] | None
                         ) -> least_squares.LsResult | None:
    """The yaw equation averaged over each interval between two RPM samples (k, k + 1):

        (r_k+1 - r_k) / dt = c_M/J_zz mean(sum s w^2) + J_r/J_zz (sum s w_k+1 - sum s w_k) / dt
                             + c mean(p q) + bias,

    the means by the trapezoid rule, r and p q from the gyro at the sample times. The rotor-
    acceleration term is exact here (no derivative of an interpolated speed), and no low-pass
    stands between the two sides. For RPM telemetry slower than the grid; None without it or
    with too few intervals in `use`. The RPM-to-IMU alignment's error enters the standard errors
    as in `_alignment_se` (refits half a standard error earlier and later)."""
    raw = sig.raw.get('rotor_speed')
    if raw is None or sig.omega is None:
        return None
    shift, shift_se = realign if realign is not None else (0.0, sig.rpm_delay_se)
    w = raw.to_numpy(dtype=np.float64)
    t_raw = raw.index.to_numpy(dtype=np.float64) - sig.rpm_delay - shift
    gz, pq = sig.gyro[:, 2], sig.gyro[:, 0] * sig.gyro[:, 1]

    def system(offset: float, every: int = 1) -> tuple[np.ndarray, np.ndarray] | None:
        tr = t_raw - offset
        ok = (tr >= sig.t[0]) & (tr <= sig.t[-1]) & np.all(np.isfinite(w), axis=1)
        tr, wk = tr[ok][::every], w[ok][::every]
        if len(tr) < 3:
            return None
        s2, s1 = (wk**2) @ spin, wk @ spin
        r, x = np.interp(tr, sig.t, gz), np.interp(tr, sig.t, pq)
        inside = np.interp(tr, sig.t, use.astype(np.float64)) > 0.999
        dt = np.diff(tr)
        good = inside[1:] & inside[:-1] & (dt > 0) & (dt < 3 * np.median(dt))
        if good.sum() < MIN_SAMPLES_S * sig.rates.get('rotor_speed', sig.fs) / every:
            return None
        y = np.diff(r)[good] / dt[good]
        A = np.column_stack([(0.5 * (s2[1:] + s2[:-1]))[good], (np.diff(s1) / dt)[good],
                             (0.5 * (x[1:] + x[:-1]))[good], np.ones(good.sum())])
        return A, y

    got = system(0.0)
    if got is None:
        return None
    res = least_squares.fit(*got, ('k', 'j_r', 'cross', 'bias'))
    if not math.isfinite(shift_se):
        shift_se = 0.5 / sig.fs
    delta = max(shift_se, ALIGN_FLOOR_S)
    early, late = system(-delta), system(delta)
    if early is None or late is None:
        return None
    extra = np.abs(_lstsq_resid(*late)[0] - _lstsq_resid(*early)[0]) / 2.0
    # the trapezoid means over an interval err as its length squared where the rotors change
    # speed within it (RPM intervals near the motor lag): `richardson_error` from every second
    # sample. Simulated 10 Hz RPM: c_M/J_zz 14-21 % off at z 3.7-4.6 without it
    coarse = system(0.0, every=2)
    if coarse is not None:
        extra = np.hypot(extra, least_squares.richardson_error(res.theta,
                                                               _lstsq_resid(*coarse)[0]))
    return least_squares.LsResult(res.theta, res.cov + np.diag(extra**2), res.names,
                                  res.quality, res.residual)


# the mixer's other modes as roll / pitch regressors: collective, the other axis, yaw (c_T w^2
# sums); see fit_roll_pitch
COUPLED = ('collective', 'other_axis', 'yaw_mode')
# relative error floor of J_xx / J_yy: the rigid-body model's own error. With the coupled modes
# the LS sweep (40 + 40 airframes) was +0.14-0.27 % off on average, spread 0.25 %, the two axes'
# errors correlated (0.5-0.9) and not in the residuals; their 95 % coverage was 80-95 %, with
# this floor 92.5-100 % (median |z| 0.69-0.77)
J_REL_FLOOR = 0.002


def fit_roll_pitch(sig: FlightSignals, use: np.ndarray, pos: np.ndarray, spin: np.ndarray,
                   c_T: ParameterEstimate) -> dict[str, ParameterEstimate]:
    """Fit J_xx, J_yy with the rotor geometry `pos` (N, 3) [m, FRD] and the identified c_T.

    Rotors differ in thrust by a few % (c_T spread) and the CG sits off the rotors' centre, so
    each of the mixer's other modes (collective, the other axis, yaw) puts a torque on this
    axis that the controller trims with this axis' own differential. Modelled with one c_T
    about the centre, that trim is regressor variation with no acceleration, which biases
    1/J down: J_xx / J_yy came out +0.8 % on average, up to 4-7 % (LS sweep, 40 + 40
    airframes). The three modes (`COUPLED`) are regressors too, and J comes from this axis'
    own mode, whose coefficient the spread leaves unchanged to first order (the thrust fit
    gives the trimmed hover's c_T, sum c_i w_i^2 / sum w_i^2): sweep mean error
    +0.14-0.27 %, max 0.94 / 1.01 % (ULog / .bin).
    """
    names = ('J_xx', 'J_yy')
    if sig.omega is None:
        why = 'the log has no usable rotor-speed (RPM) telemetry'
        return {k: not_identifiable(k, why) for k in names}
    if not c_T.identifiable:
        return {k: not_identifiable(k, f'needs c_T, which is not identifiable: {c_T.reason}')
                for k in names}
    w2 = np.nan_to_num(sig.omega2) * float(c_T.value)  # type: ignore[arg-type]
    g = np.nan_to_num(sig.gyro)
    spin_w = np.nan_to_num(sig.omega) @ spin
    torques = (-(w2 @ pos[:, 1]), w2 @ pos[:, 0])
    crosses = (g[:, 1] * g[:, 2], g[:, 2] * g[:, 0])
    gyros = (sig.match_rpm(g[:, 1]) * spin_w, -sig.match_rpm(g[:, 0]) * spin_w)
    collective, yaw_mode = w2.sum(axis=1), w2 @ spin
    out = {}
    for axis, (name, label) in enumerate(zip(names, ('roll', 'pitch'), strict=True)):
        regs = {'k': torques[axis], 'cross': sig.match_rpm(crosses[axis]),
                'gyroscopic': gyros[axis], **dict(zip(COUPLED, (
                    collective, torques[1 - axis], yaw_mode), strict=True))}
        res, why, rms = _axis_fit(sig, use, axis, regs, label,
                                  gyro_matched=('k', 'gyroscopic', *COUPLED))
        if res is None:
            out[name] = not_identifiable(name, why, excitation=rms)
            continue
        b, be = res['k']
        # the gyro stream's operator on the regressors is a model of the logging, not data:
        # the fit without it brackets the discretisation error (LS sweep .ulg 1006, 50 Hz
        # RPM and gyro: J_xx -0.75 % with it, +0.31 % without; J_xx 95 % coverage on ULog
        # 87.5 -> 97.5 %, .bin unchanged 97.5 %). Zero where the gyro is on the grid.
        plain = _axis_fit(sig, use, axis, regs, label)[0] if sig.resamples('gyro') else None
        operator = abs(plain['k'][0] - b) if plain is not None else 0.0
        rel = math.hypot(be / b, operator / b, relative_stderr(c_T), J_REL_FLOOR)
        out[name] = estimated(name, 1.0 / b, rel / b, fit=res.quality,
                              segments=labels_for(use, sig, label),
                              condition=res.quality.condition, excitation=rms,
                              note=f'{label} dynamics with the identified c_T and the rotor '
                                   f'gyroscopic term; b = 1/{name} = {b:.4g} 1/(kg m^2); the '
                                   f'stderr includes +-{operator / b:.2%} for the gyro log\'s '
                                   'sampling (the fit without its operator)')
        out[name].extra['provenance'] = 'identified'
    return out
