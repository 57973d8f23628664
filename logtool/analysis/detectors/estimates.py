"""Estimate disagreement: least squares and the independent EKF give different airframe values.

The two estimators share no settings (identification.ekf starts from physical priors with its
own noise model and delay), so where both identify a parameter they should agree within their
combined uncertainty. |EKF - LS| > limit x sqrt(se_LS^2 + se_EKF^2) means at least one of them
rests on a model the flight does not follow (wind, thrust curve, rotor inertia, slow logging, a
damaged rotor): the finding names the parameter, both values and the gap in sigmas.

The limit holds the chance that errors alone raise a finding on a flight to FAMILY_ALPHA over
all the parameters compared (Bonferroni: for k of them, the two-sided normal quantile of
FAMILY_ALPHA / k, 2.8 for 9). A fixed 2 sigma per parameter, with 8-10 compared, would flag a
third of flights where nothing is wrong even with exact errors; on 80 clean simulated flights
(bench/sweep_identify.py's airframes, --method both) it flagged 6, at 2.3-3.5 sigma.
Without identification run in analyse() (no airframe, identify=False, or it failed) there is
nothing to compare and the detector returns nothing.
"""

from __future__ import annotations

import math
from statistics import NormalDist
from typing import Any, Final

from logtool.analysis.findings import Finding

FAMILY_ALPHA: Final = 0.05   # chance per flight that the errors alone raise a finding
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


def sigma_limit(compared: int) -> float:
    """Gap limit [combined standard errors] when `compared` parameters are compared: the
    two-sided normal quantile of FAMILY_ALPHA / compared (1.96 for one)."""
    return NormalDist().inv_cdf(1.0 - FAMILY_ALPHA / (2 * max(compared, 1)))


def estimate_disagreement(result: Any) -> list[Finding]:
    """One finding per parameter whose LS and EKF values differ beyond their uncertainties.

    Args:
        result: The flight's IdentificationResult (with `ekf`), the reason identification
            failed (str), or None when it did not run.
    """
    if result is None or isinstance(result, str) or getattr(result, 'ekf', None) is None:
        return []
    out = []
    pairs = {name: got for name in COMPARED if (got := _pair(result, name)) is not None}
    limit = sigma_limit(len(pairs))
    for name, (v_ls, se_ls, v_ekf, se_ekf) in pairs.items():
        comb = math.hypot(se_ls, se_ekf)
        gap = abs(v_ekf - v_ls)
        if comb <= 0.0 or gap <= limit * comb:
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
            f'standard error (limit {limit:.2f} x, {len(pairs)} parameters compared at a '
            f'{FAMILY_ALPHA:.0%} chance per flight)',
            axis=AXIS.get(name), confidence=round(min(0.95, 0.5 + 0.1 * (sigmas - limit)), 3),
            section='identification'))
    return out
