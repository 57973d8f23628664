"""Rotational parameters: c_M/J_zz (and c_M or J_zz given the other), J_xx and J_yy.

Euler's equations in body FRD with rotor thrusts T_i = c_T w_i^2 along -z at (x_i, y_i):
    J_xx p' = -c_T sum y_i w_i^2 - (J_zz - J_yy) q r
    J_yy q' =  c_T sum x_i w_i^2 - (J_xx - J_zz) r p
    J_zz r' =  c_M sum s_i w_i^2 - (J_yy - J_xx) p q - damping      (s_i = +1 CCW)
Each axis is a regression of the angular acceleration (zero-phase low-pass, then differentiated)
on the modelled torque (same low-pass), the gyroscopic cross term and a constant. The filter lag
is accounted for by construction: the filter is zero-phase (no lag) and both sides pass the
same filter, and the fast gyro side also passes the RPM stream's sample-and-interpolate
operator (`FlightSignals.match_rpm`), so neither side is attenuated more than the other.
Yaw determines only c_M/J_zz; roll and pitch give 1/J with the identified c_T.
"""

from __future__ import annotations

import math

import numpy as np

from identification import least_squares
from identification.estimate import (
    ParameterEstimate,
    estimated,
    not_identifiable,
    relative_stderr,
)
from identification.segments import labels_for
from identification.signals import FlightSignals, derivative, lowpass
from identification.thrust import analysis_cutoff

MIN_ACCEL_RMS = 0.5   # rad/s^2 of angular acceleration needed on an axis
MIN_R2 = 0.5
MAX_REL_SE = 0.15
MIN_SAMPLES_S = 3.0


def _axis_fit(sig: FlightSignals, use: np.ndarray, axis: int, torque: np.ndarray,
              cross: np.ndarray, label: str) -> tuple[least_squares.LsResult | None, str | None,
                                                      float]:
    """Regress angular acceleration of `axis` on [torque, cross, 1]; return (fit, why_not, rms)."""
    fc = analysis_cutoff(sig, 'rotor_speed', 'gyro')
    acc = sig.match_rpm(derivative(np.nan_to_num(sig.gyro[:, axis]), sig.fs, fc))
    tq = lowpass(torque, sig.fs, fc)
    cr = lowpass(sig.match_rpm(cross), sig.fs, fc)
    if use.sum() < MIN_SAMPLES_S * sig.fs:
        return None, f'only {use.sum() / sig.fs:.1f} s of usable in-air data with RPM', 0.0
    rms = float(np.std(acc[use]))
    if rms < MIN_ACCEL_RMS:
        return None, (f'{label} axis not excited: angular-acceleration RMS {rms:.2f} rad/s^2 '
                      f'(need >= {MIN_ACCEL_RMS} rad/s^2; fly doublets or chirps)'), rms
    A = np.c_[tq[use], cr[use], np.ones(use.sum())]
    res = least_squares.fit(A, acc[use], ('k', 'cross', 'bias'))
    k, ke = res['k']
    if res.quality.r2 < MIN_R2 or k <= 0 or ke > MAX_REL_SE * abs(k):
        return None, (f'{label} regression does not determine the effectiveness: '
                      f'R^2 {res.quality.r2:.2f}, {k:.3g} +- {ke:.2g}, condition '
                      f'{res.quality.condition:.1f}'), rms
    return res, None, rms


def fit_yaw(sig: FlightSignals, use: np.ndarray, spin: np.ndarray, J_zz: float | None,
            c_M: float | None) -> dict[str, ParameterEstimate]:
    """Fit c_M/J_zz; give c_M (J_zz) only when the airframe file supplies J_zz (c_M)."""
    if sig.omega is None:
        why = 'the log has no usable rotor-speed (RPM) telemetry'
        return {k: not_identifiable(k, why) for k in ('c_M_over_J_zz', 'c_M', 'J_zz')}
    w2 = np.nan_to_num(sig.omega2)
    g = np.nan_to_num(sig.gyro)
    res, why, rms = _axis_fit(sig, use, 2, w2 @ spin, g[:, 0] * g[:, 1], 'yaw')
    if res is None:
        out = {'c_M_over_J_zz': not_identifiable('c_M_over_J_zz', why, excitation=rms)}
        out['c_M'] = not_identifiable('c_M', f'c_M/J_zz not identified: {why}')
        out['J_zz'] = not_identifiable('J_zz', f'c_M/J_zz not identified: {why}')
        return out
    k, ke = res['k']
    segs = labels_for(use, sig, 'yaw')
    ratio = estimated('c_M_over_J_zz', k, ke, fit=res.quality, segments=segs,
                      condition=res.quality.condition, excitation=rms)
    out = {'c_M_over_J_zz': ratio}
    if J_zz is not None:
        out['c_M'] = estimated('c_M', k * J_zz, ke * J_zz, fit=res.quality, segments=segs,
                               note='c_M = (c_M/J_zz) x J_zz with J_zz from the airframe file')
    else:
        out['c_M'] = not_identifiable('c_M', 'yaw dynamics determine only c_M/J_zz; give J_zz '
                                      'in the airframe file to get c_M')
    if c_M is not None:
        out['J_zz'] = estimated('J_zz', c_M / k, c_M * ke / k**2, fit=res.quality, segments=segs,
                                note='J_zz = c_M / (c_M/J_zz) with c_M from the airframe file')
    else:
        out['J_zz'] = not_identifiable('J_zz', 'yaw dynamics determine only c_M/J_zz; give c_M '
                                       'in the airframe file to get J_zz')
    return out


def fit_roll_pitch(sig: FlightSignals, use: np.ndarray, pos: np.ndarray,
                   c_T: ParameterEstimate) -> dict[str, ParameterEstimate]:
    """Fit J_xx, J_yy with the rotor geometry `pos` (N, 3) [m, FRD] and the identified c_T."""
    names = ('J_xx', 'J_yy')
    if sig.omega is None:
        why = 'the log has no usable rotor-speed (RPM) telemetry'
        return {k: not_identifiable(k, why) for k in names}
    if not c_T.identifiable:
        return {k: not_identifiable(k, f'needs c_T, which is not identifiable: {c_T.reason}')
                for k in names}
    w2 = np.nan_to_num(sig.omega2) * float(c_T.value)  # type: ignore[arg-type]
    g = np.nan_to_num(sig.gyro)
    torques = (-(w2 @ pos[:, 1]), w2 @ pos[:, 0])
    crosses = (g[:, 1] * g[:, 2], g[:, 2] * g[:, 0])
    out = {}
    for axis, (name, label) in enumerate(zip(names, ('roll', 'pitch'), strict=True)):
        res, why, rms = _axis_fit(sig, use, axis, torques[axis], crosses[axis], label)
        if res is None:
            out[name] = not_identifiable(name, why, excitation=rms)
            continue
        b, be = res['k']
        rel = math.hypot(be / b, relative_stderr(c_T))
        out[name] = estimated(name, 1.0 / b, rel / b, fit=res.quality,
                              segments=labels_for(use, sig, label),
                              condition=res.quality.condition, excitation=rms,
                              note=f'{label} dynamics with the identified c_T; '
                                   f'b = 1/{name} = {b:.4g} 1/(kg m^2)')
    return out
