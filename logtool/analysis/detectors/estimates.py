"""Estimate disagreement: least squares and the independent EKF give different airframe values.

The two estimators share no settings (identification.ekf starts from physical priors with its
own noise model and delay), so where both identify a parameter they should agree within their
combined uncertainty. |EKF - LS| > DISAGREE_SIGMAS sqrt(se_LS^2 + se_EKF^2) means at least one
of them rests on a model the flight does not follow (wind, thrust curve, rotor inertia, slow
logging, a damaged rotor): the finding names the parameter, both values and the gap in sigmas.
Without identification run in analyse() (no airframe, identify=False, or it failed) there is
nothing to compare and the detector returns nothing.
"""

from __future__ import annotations

import math
from typing import Any, Final

from logtool.analysis.findings import Finding

DISAGREE_SIGMAS: Final = 2.0
LOOK_REL: Final = 0.1   # a gap above 10 % of the value is worth a look; below, information
AXIS: Final = {'J_xx': 'roll', 'J_yy': 'pitch', 'c_M_over_J_zz': 'yaw', 'J_r_over_J_zz': 'yaw'}
COMPARED: Final = ('c_T', 'c_M_over_J_zz', 'J_r_over_J_zz', 'C_r', 'w_b', 'T_m', 'J_xx', 'J_yy',
                   'C_d_x', 'C_d_y', 'C_d_z')


def _pair(result: Any, name: str) -> tuple[float, float, float, float] | None:
    """(LS value, LS stderr, EKF value, EKF stderr) when both identify `name`, else None."""
    ls, ekf = result.parameters.get(name), result.ekf.get(name)
    if ls is None or ekf is None or not (ls.identifiable and ekf.identifiable):
        return None
    got = (float(ls.value), float(ls.stderr or 0.0), float(ekf.value), float(ekf.stderr or 0.0))
    return got if all(math.isfinite(v) for v in got) else None


def estimate_disagreement(result: Any) -> list[Finding]:
    """One finding per parameter whose LS and EKF values differ beyond their uncertainties.

    Args:
        result: The flight's IdentificationResult (with `ekf`), the reason identification
            failed (str), or None when it did not run.
    """
    if result is None or isinstance(result, str) or getattr(result, 'ekf', None) is None:
        return []
    out = []
    for name in COMPARED:
        got = _pair(result, name)
        if got is None:
            continue
        v_ls, se_ls, v_ekf, se_ekf = got
        comb = math.hypot(se_ls, se_ekf)
        gap = abs(v_ekf - v_ls)
        if comb <= 0.0 or gap <= DISAGREE_SIGMAS * comb:
            continue
        sigmas = gap / comb
        rel = gap / max(abs(v_ls), abs(v_ekf), 1e-300)
        unit = result.parameters[name].unit
        out.append(Finding(
            'estimate_disagreement', 'worth_a_look' if rel > LOOK_REL else 'info',
            f'Least squares and the EKF disagree on {name}: check the flight against the '
            'model before using either value',
            f'{name}: least squares {v_ls:.4g} +- {se_ls:.2g}, EKF {v_ekf:.4g} +- {se_ekf:.2g} '
            f'{unit}; gap {gap:.3g} ({100 * rel:.1f} %) is {sigmas:.1f} x the combined '
            f'standard error (limit {DISAGREE_SIGMAS:g} x)',
            axis=AXIS.get(name), confidence=round(min(0.95, 0.5 + 0.1 * (sigmas - 2.0)), 3),
            section='identification'))
    return out
