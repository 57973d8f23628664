"""Weak rotor, centre-of-gravity offset and yaw trim from the steady-hover motor commands.

Physics: in steady hover every torque balances. The mean commands split over the rotor layout
into a collective and a roll, pitch and yaw trim (the actuators section's trim split):
mean_i = c + a_r r_i + a_p p_i + a_y s_i with r_i = -y_i / max|y|, p_i = x_i / max|x| and s_i the
spin (+1 CCW). A CG offset moves only the roll/pitch trim; a steady yaw torque (tilted motors,
frame twist) only the yaw trim. A rotor that makes less thrust for its command needs more
command alone: a one-rotor pattern d e_i, which projects onto the trims as d g_i with
g_i = [(A^T A)^-1 a_i] (roll, pitch, yaw), i.e. toward that rotor on all three trims at once
(on a quad X: |a_r| = |a_p| = |a_y| = d / 4). The rotor whose signature g_i points along the
measured trims with a cosine >= 0.9 is the weak one, with d the extra command it needs.

Thrust deficit: the weak rotor gives the same thrust as the others at its higher command, so
1 - deficit = f(s_h) / f(s_h + d) with f = (C_r s + w_b)^2 when the motor map is known
(airframe file or identification), else f = s^2 (rotor speed proportional to command).
"""

from __future__ import annotations

import numpy as np

from logtool.analysis.context import Flight, sustained
from logtool.analysis.findings import Finding, span

MIN_HOVER_S = 5.0      # steady hover needed for a trim [s]
WEAK_COSINE = 0.9      # trim direction must match one rotor's signature this closely
WEAK_MIN_EXTRA = 0.025  # extra command of the weak rotor, fraction of the hover command
TRIM_NOTE = 0.03       # a CG or yaw trim above 3 % of the collective is worth a look


def layout_matrix(rotors) -> np.ndarray:
    """Regressors [1, -y/max|y|, x/max|x|, spin] per rotor, shape (n, 4)."""
    x = np.array([r.x for r in rotors], dtype=float)
    y = np.array([r.y for r in rotors], dtype=float)
    return np.column_stack([np.ones(len(rotors)), -y / np.abs(y).max(), x / np.abs(x).max(),
                            [r.spin for r in rotors]])


def split_trim(rotors, mean: np.ndarray) -> np.ndarray | None:
    """(collective, roll, pitch, yaw) coefficients of the mean commands [command units]."""
    if rotors is None or len(rotors) != len(mean) or len(mean) < 4:
        return None
    x = np.array([r.x for r in rotors])
    y = np.array([r.y for r in rotors])
    if not (np.abs(x).max() > 0 and np.abs(y).max() > 0):
        return None
    A = layout_matrix(rotors)
    ok = np.isfinite(mean)
    if ok.sum() < 4 or np.linalg.matrix_rank(A[ok]) < 4:
        return None
    coef, *_ = np.linalg.lstsq(A[ok], mean[ok], rcond=None)
    return coef


def rotor_signatures(rotors) -> np.ndarray:
    """g_i: the (collective, roll, pitch, yaw) coefficients of a unit extra command on rotor i,
    shape (n, 4)."""
    A = layout_matrix(rotors)
    return np.linalg.solve(A.T @ A, A.T).T


def thrust_ratio(s_h: float, s_w: float, airframe) -> tuple[float, str]:
    """f(s_h) / f(s_w) and the motor model used."""
    C_r = getattr(airframe, 'C_r', None)
    w_b = getattr(airframe, 'w_b', None)
    if C_r and w_b is not None:
        return ((C_r * s_h + w_b) / (C_r * s_w + w_b)) ** 2, \
            f'motor map w = {C_r:.0f} s + {w_b:.0f} rad/s'
    return (s_h / s_w) ** 2, 'rotor speed taken proportional to command'


def hover_trim(fl: Flight) -> tuple[np.ndarray, np.ndarray, float, tuple[float, float]] | None:
    """(mean commands, trim coefficients, hover seconds, span) over the steady hover."""
    if not fl.has_motors or fl.rotors is None or not fl.live.all():
        return None
    t = fl.motor_t
    hover = fl.phases.hover_mask(t) & np.all(np.isfinite(fl.motor), axis=1)
    spans = sustained(t, hover, 1.0)
    seconds = sum(b - a for a, b in spans)
    if seconds < MIN_HOVER_S:
        return None
    mean = np.mean(fl.motor[hover], axis=0)
    coef = split_trim(fl.rotors, mean)
    if coef is None:
        return None
    return mean, coef, seconds, (spans[0][0], spans[-1][1])


def weak_rotor(fl: Flight) -> list[Finding]:
    """weak_rotor, or else cg_offset / yaw_trim findings from the steady-hover trim."""
    got = hover_trim(fl)
    if got is None:
        return []
    mean, coef, seconds, where = got
    c, trim = float(coef[0]), coef[1:]
    if c <= 0.05:
        return []
    g = rotor_signatures(fl.rotors)
    norms = np.linalg.norm(g[:, 1:], axis=1)
    size = float(np.linalg.norm(trim))
    cos = (g[:, 1:] @ trim) / np.maximum(norms * size, 1e-12)
    i = int(np.argmax(cos))
    d = float(g[i, 1:] @ trim / norms[i] ** 2)
    s_h = c - d * g[i, 0]
    share = ', '.join(f'{k} {100 * v / c:+.1f} %' for k, v in zip(('roll', 'pitch', 'yaw'), trim,
                                                                  strict=True))
    base = (f'{seconds:.0f} s of steady hover: mean commands '
            + ', '.join(f'm{k + 1} {m:.3f}' for k, m in enumerate(mean))
            + f'; trim over the rotor layout {share} of the collective {c:.3f}')
    if cos[i] >= WEAK_COSINE and d > 0 and d / s_h >= WEAK_MIN_EXTRA:
        ratio, model = thrust_ratio(s_h, s_h + d, fl.airframe)
        deficit = 1.0 - ratio
        conf = float(np.clip((cos[i] - 0.8) / 0.2, 0.3, 0.95)) * (1.0 if 'map' in model else 0.8)
        return [Finding(
            'weak_rotor', 'should_change', f'Rotor {i + 1} is weak: about {100 * deficit:.0f} % '
            'less thrust than its command should give (check its propeller and motor)',
            f'{base}; all three trims point at rotor {i + 1} (cosine {cos[i]:.2f}): it needs '
            f'{100 * d / s_h:.1f} % more command than the others ({model})', span(*where),
            motor=i + 1, confidence=conf, section='actuators', plot='motor')]
    findings = []
    rp = float(np.linalg.norm(trim[:2])) / c
    if rp >= TRIM_NOTE:
        axis = 'roll' if abs(trim[0]) >= abs(trim[1]) else 'pitch'
        side = {('roll', True): 'left', ('roll', False): 'right',
                ('pitch', True): 'forward', ('pitch', False): 'aft'}[(axis, trim[0 if axis ==
                                                                         'roll' else 1] > 0)]
        findings.append(Finding(
            'cg_offset', 'worth_a_look', f'Move the centre of gravity: it sits {side} of the '
            'rotor centre', f'{base}; the roll/pitch trim is {100 * rp:.1f} % of the collective '
            'and no single rotor explains it', span(*where), axis=axis, confidence=0.7,
            section='actuators', plot='motor'))
    if abs(trim[2]) / c >= TRIM_NOTE:
        spin, other = ('counter-clockwise', 'clockwise')[::1 if trim[2] > 0 else -1]
        findings.append(Finding(
            'yaw_trim', 'worth_a_look', 'The airframe needs a steady yaw torque: check motor '
            f'alignment (tilt), frame twist, or the {other} propellers',
            f'{base}; the {spin} motors work {100 * abs(trim[2]) / c:.1f} % harder',
            span(*where), axis='yaw', confidence=0.7, section='actuators', plot='motor'))
    return findings
