"""Verdicts of the independent EKF (identification.ekf): SI values, standard errors and whether
the posterior, not the prior, decided each parameter.

A parameter is identified when its posterior standard deviation is at most REL_MAX of its value
and at most SHRINK of its prior standard deviation, and its state stayed inside its bounds;
otherwise it is not identifiable with the numbers that decided and what to fly. Drag and
J_r/J_zz are estimated but not claimed (NOT_CLAIMED says why). c_M, J_zz and J_r
combine an identified ratio with the airframe file's value (uncertainties combined).
"""

from __future__ import annotations

import math

import numpy as np

from identification.ekf_kernel import (
    P_A,
    P_BX,
    P_BY,
    P_CDX,
    P_CDY,
    P_CDZ,
    P_CT,
    P_F,
    P_JZ,
    P_KH,
    P_KZ,
    P_WB,
    hover_curve,
)
from identification.ekf_setup import BOUNDS, ISLOG, Priors
from identification.estimate import ParameterEstimate, estimated, not_identifiable
from logtool.airframe import Airframe

# drag: least squares' bar (identification.drag.MAX_REL_SE); at 0.3 two of 80 sweep flights
# claimed C_d_y ~89 % low at a stated 22-29 % (the state run towards zero, where its
# sensitivity vanishes)
REL_MAX = {P_KH: 0.05, P_WB: 0.10, P_A: 0.3, P_CT: 0.05, P_BX: 0.1, P_BY: 0.1, P_KZ: 0.1,
           P_JZ: 0.4, P_CDX: 0.2, P_CDY: 0.2, P_CDZ: 0.2}
SHRINK = 0.3
# States the EKF estimates but does not claim: their posteriors are overconfident on simulated
# truth (20 random airframes, ULog and DataFlash, realism and wind on, December 2026). w_b is
# claimed since the simulated armed idle is steady (as the autopilots hold it): its 95 %
# coverage went from 84 % on the old ramping idle to 97 / 97 % (40 + 40, the take-off-to-
# landing flight), errors median 0.9 / 1.4 %, p90 3.9 / 5.9 %: honest, but wide.
# C_d_x and C_d_y are claimed: with the specific force's x / y as 10 Hz block means, the gusts
# as process noise (`ekf._force_walk`, never zero) and the wind and force walks' effects in the
# stated errors, the 100 + 100 sweep (bench/sweep_identify.py --method ekf, ULog / DataFlash)
# claimed C_d_x on every flight, within 22.5 % on 100 / 99 % (95 % coverage 96 / 93 %), C_d_y
# 99 / 100 % (96 / 96 %); before, 3 of 20 ULog flights were 10-15x off.
NOT_CLAIMED = {
    'drag': ('not claimed by the EKF: its z drag is biased on simulated truth (median +40 %, '
             '12 % of 80 flights within 22.5 %, 95 % coverage 59-72 %): the filter has no '
             'vertical wind, and the thrust beside it is 100-500 times the z drag; the '
             'least-squares fit with the wind unknown per segment is the estimate of it'),
    'rotor_inertia': ('not claimed by the EKF: its J_r/J_zz is biased on simulated truth '
                      '(median +1.6 % ULog, +1.2 % DataFlash, 95 % coverage 63-68 %); the '
                      'least-squares yaw fit is the estimate of J_r/J_zz'),
}
ADVICE = {P_KH: 'vary the throttle (climbs and descents)', P_WB: 'vary the throttle',
          P_A: 'fly fast throttle or attitude steps', P_CT: 'hover and climb',
          P_BX: 'fly roll doublets or chirps', P_BY: 'fly pitch doublets or chirps',
          P_KZ: 'fly yaw doublets', P_JZ: 'fly fast yaw doublets (rotor speeds must change fast)',
          P_CDX: 'fly forward and back at >= 3 m/s', P_CDY: 'fly sideways at >= 3 m/s',
          P_CDZ: 'climb and descend at >= 2 m/s'}



def jacobian(mult: np.ndarray, pri: Priors) -> tuple[np.ndarray, np.ndarray]:
    """Parameter values in SI and their Jacobian with respect to the states (`physical`)."""
    nom = pri.nominal
    val = np.where(ISLOG, nom * np.exp(mult), nom * mult)
    Jac = np.diag(np.where(ISLOG, val, nom))
    s_h, f = pri.hover['sigma_h'], mult[P_F]
    u_h, du_h, up_h, dup_h = hover_curve(s_h, f)
    k_h, w_c = val[P_KH], val[P_WB]
    out = val.copy()
    out[P_KH] = c_r = k_h / up_h
    out[P_WB] = w_c - c_r * u_h
    Jac[P_KH] = 0.0
    Jac[P_KH, P_KH] = c_r
    Jac[P_KH, P_F] = -c_r * dup_h / up_h
    Jac[P_WB] = 0.0
    Jac[P_WB, P_WB] = w_c
    Jac[P_WB, P_KH] = -c_r * u_h
    Jac[P_WB, P_F] = -k_h * (du_h * up_h - u_h * dup_h) / up_h**2
    for j in (P_A, P_BX, P_BY):
        out[j] = 1.0 / val[j]
        Jac[j, j] = -1.0 / val[j]   # d(1/v)/dx = -1/v for v = nom exp(x)
    return out, Jac


def physical(mult: np.ndarray, cov: np.ndarray, pri: Priors, widen: np.ndarray | None = None,
             sens: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Parameter values and standard errors in SI from the multipliers and their covariance.

    Order: C_r, w_b, T_m, c_T, J_xx, J_yy, c_M/J_zz, J_r/J_zz, C_d_x, C_d_y, C_d_z, f; C_r =
    k_h / u'(s_h) and w_b = w_c - C_r u(s_h) from the hover slope and speed states, the inverses
    (T_m, J) through the first-order Jacobian. `widen` scales each standard error (model error,
    per SI parameter); `sens` (states, one row per source: the delay's, the wind walk's, the
    force walk's) adds fully correlated errors after it.
    """
    out, Jac = jacobian(mult, pri)
    var = np.clip(np.diag(Jac @ cov @ Jac.T), 0.0, None)
    if widen is not None:
        var = var * widen**2
    if sens is not None:
        var = var + np.sum((np.atleast_2d(sens) @ Jac.T) ** 2, axis=0)
    return out, np.sqrt(var)


def verdicts(mult: np.ndarray, cov: np.ndarray, pri: Priors, frame: Airframe,
             segs: tuple[str, ...], note: str, widen: np.ndarray | None = None,
             sens: np.ndarray | None = None) -> dict[str, ParameterEstimate]:
    """Estimates from the posterior states; identified when the posterior decides (`widen`,
    `sens` as in `physical`; the prior-shrink test reads the widened state std)."""
    val, se = physical(mult, cov, pri, widen, sens)
    sd_m = np.sqrt(np.clip(np.diag(cov), 0.0, None)) * (1.0 if widen is None else widen)
    ok: dict[int, str | None] = {}
    for j, rel_max in REL_MAX.items():
        rel = se[j] / abs(val[j]) if val[j] else math.inf
        # w_b is derived (w_c - C_r u_h): its state w_c is always measured, so only rel counts
        shrink = 0.0 if j == P_WB else sd_m[j] / pri.sd[j] if pri.sd[j] else math.inf
        lo, hi = BOUNDS[j]
        if not (math.isfinite(val[j]) and math.isfinite(se[j])):
            ok[j] = 'the EKF diverged (non-finite estimate or covariance)'
        elif not lo + 1e-6 < mult[j] < hi - 1e-6:
            ok[j] = (f'the EKF ran to its bound (state {mult[j]:.3g}, bounds {lo:.3g}, {hi:.3g}):'
                     ' model and data disagree')
        elif rel > rel_max or shrink > SHRINK:
            ok[j] = (f'posterior std {rel:.1%} of the value (need <= {rel_max:.0%}) and '
                     f'{shrink:.0%} of the prior std (need <= {SHRINK:.0%}): the flight does '
                     f'not determine it; {ADVICE[j]}')
        else:
            ok[j] = None
    for j in (P_CDZ, P_JZ):
        if ok[j] is None:
            ok[j] = NOT_CLAIMED['rotor_inertia' if j == P_JZ else 'drag']
    out: dict[str, ParameterEstimate] = {}
    names = {P_KH: 'C_r', P_WB: 'w_b', P_A: 'T_m', P_CT: 'c_T', P_BX: 'J_xx', P_BY: 'J_yy',
             P_KZ: 'c_M_over_J_zz', P_JZ: 'J_r_over_J_zz', P_CDX: 'C_d_x', P_CDY: 'C_d_y',
             P_CDZ: 'C_d_z'}
    for j, name in names.items():
        if ok[j] is not None:
            out[name] = not_identifiable(name, ok[j], method='ekf')  # type: ignore[arg-type]
            continue
        extra = '; drag on the air-relative velocity (wind estimated)' if j >= P_CDX else ''
        est = estimated(name, val[j], se[j], method='ekf', segments=segs, note=note + extra)
        est.extra['provenance'] = 'identified'
        out[name] = est
    _combined(out, frame)
    return out


def _combined(out: dict[str, ParameterEstimate], frame: Airframe) -> None:
    """c_M, J_zz, J_r: an identified ratio combined with the airframe file's value."""
    from identification.torque import file_stderr

    k, jr = out['c_M_over_J_zz'], out['J_r_over_J_zz']
    for name, ratio, file_name, file_value, inverse in (
            ('c_M', k, 'J_zz', frame.J_zz, False), ('J_zz', k, 'c_M', frame.c_M, True),
            ('J_r', jr, 'J_zz', frame.J_zz, False)):
        if not ratio.identifiable:
            out[name] = not_identifiable(name, f'{ratio.name} not identified by the EKF',
                                         method='ekf')
            continue
        if file_value is None:
            out[name] = not_identifiable(name, f'the EKF determines {ratio.name}; give '
                                         f'{file_name} in the airframe file to get {name}',
                                         method='ekf')
            continue
        fse, src = file_stderr(frame.extra, file_name, float(file_value))
        v, e = float(ratio.value), float(ratio.stderr)  # type: ignore[arg-type]
        value = file_value / v if inverse else v * file_value
        rel = math.hypot(e / v, fse / file_value)
        est = estimated(name, value, abs(value) * rel, method='ekf', segments=ratio.segments,
                        note=f'combined: {ratio.name} (EKF) and {file_name} from the airframe '
                             f'file (stderr from {src})')
        est.extra['provenance'] = 'combined'
        out[name] = est
