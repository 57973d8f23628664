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

Onset: a rotor damaged in flight steps up its share of the collective (command / mean command)
at the damage. A single change-point in the steady-hover share (0.5 s means; the split with
the least squared error, a step up of at least WEAK_MIN_EXTRA and STEP_SIGMA times the scatter)
marks it; the onset time is where the in-air share first crosses half-way up the step, and the
deficit is sized from the hover after it only (a mean across the onset would dilute it).

Which samples: the steady hover of the flight phases when there are MIN_HOVER_S of it, else the
steady level flight (in the air, LEVEL_EDGE_S after take-off and before landing left out,
|vertical speed| < LEVEL_VZ and horizontal speed < LEVEL_VH where a velocity is logged, every
rotor lifting and the collective within LEVEL_COLLECTIVE of its in-air median): at a
constant slow velocity the torques balance as in hover (rotor drag moments grow with airspeed).

A cut or different propeller also changes the rotor's torque/thrust ratio, so its yaw trim is
not the pure one-rotor pattern: the rotor is named from the roll/pitch trim (cosine >=
WEAK_COSINE with its roll/pitch signature) with the yaw trim toward it at YAW_RATIO of its
pattern (a CG offset moves no yaw; a pure thrust loss moves it 1x). On a quad X four commands
carry four unknowns (collective, roll, pitch, yaw), so one flight cannot tell a weak rotor from
a CG offset plus a yaw trim that happen to point at it; the cg_offset / yaw_trim evidence then
names the best rotor and points to a comparison with an earlier flight.

Thrust deficit: the weak rotor gives the same thrust as the others at its higher command, so
1 - deficit = F(s_h) / F(s_h + d) with F the thrust curve of logtool.analysis.thrust_curve (the
motor map when known, else the autopilot's thrust curve parameters, else rotor speed affine in
command with an assumed offset), with the range its uncertainty gives.
"""

from __future__ import annotations

import numpy as np

from logtool.analysis.context import Flight, sustained
from logtool.analysis.findings import Finding, span
from logtool.analysis.thrust_curve import thrust_curve

MIN_HOVER_S = 5.0      # steady hover needed for a trim [s]
WEAK_COSINE = 0.9      # trim direction must match one rotor's signature this closely
WEAK_MIN_EXTRA = 0.025  # extra command of the weak rotor, fraction of the hover command
TRIM_NOTE = 0.03       # a CG or yaw trim above 3 % of the collective is worth a look
TRIM_CHANGE = 0.15     # a roll/pitch trim above 15 % of the collective should change: the
                       # controller flies with that share of its authority used up
BIN_S = 0.5            # share averaged over bins of this length [s] for the change-point
MIN_SIDE_S = 2.5       # steady hover needed on each side of a change-point [s]
STEP_SIGMA = 4.0       # a share step must exceed this many bin scatters
YAW_RATIO = (0.4, 3.0)  # weak rotor's yaw trim over its one-rotor pattern (cut propeller: > 1)
NEAR_COSINE = 0.8      # a best rotor this close is named in the cg/yaw evidence
LEVEL_EDGE_S = 1.5     # level flight: left out after take-off / before landing [s]
LEVEL_VZ = 0.3         # level flight: |vertical speed| below this [m/s]
LEVEL_VH = 1.0         # level flight: horizontal speed below this [m/s]
LEVEL_SPIN = 0.05      # level flight: every command above this share of its range
LEVEL_COLLECTIVE = 0.15  # level flight: collective within 15 % of its in-air median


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


def steady(fl: Flight, until: float | None = None) -> tuple[np.ndarray, str]:
    """Mask on the motor times of the samples the trim is measured on, and its name: the
    steady hover when there are MIN_HOVER_S of it, else steady level flight (module docstring);
    finite commands only; up to LEVEL_EDGE_S before `until` [s] (a loss of control), if given."""
    key = ('steady', until)
    if key in fl.cache:
        return fl.cache[key]
    t = fl.motor_t
    finite = np.all(np.isfinite(fl.motor), axis=1)
    if until is not None:
        finite &= t < until - LEVEL_EDGE_S
    hover = fl.phases.hover_mask(t) & finite
    got = hover, 'steady hover'
    if sum(b - a for a, b in sustained(t, hover, 1.0)) < MIN_HOVER_S and fl.log.has('velocity'):
        ok = np.zeros(len(t), bool)
        for a, b in fl.phases.in_air:
            ok |= (t >= a + LEVEL_EDGE_S) & (t <= b - LEVEL_EDGE_S)
        vel = fl.log.channel('velocity')
        tv = vel.index.to_numpy(np.float64)
        v = {k: np.interp(t, tv, vel[k].to_numpy(np.float64)) for k in ('x', 'y', 'z')}
        ok &= (np.abs(v['z']) < LEVEL_VZ) & (np.hypot(v['x'], v['y']) < LEVEL_VH) & finite
        ok |= hover
        ok &= np.all(fl.unit > LEVEL_SPIN, axis=1)   # every rotor lifting (not at rest)
        # thrust balancing the weight: the collective near its in-air level (not a spool-up
        # on the ground, a climb or a flare the velocity misses)
        collective = np.mean(fl.motor, axis=1)
        air = fl.motor_in_air & finite
        level = float(np.median(collective[air])) if air.any() else np.nan
        ok &= np.abs(collective / level - 1.0) < LEVEL_COLLECTIVE
        got = ok, (f'steady level flight (under {MIN_HOVER_S:g} s of hover; '
                           f'|vertical speed| < {LEVEL_VZ:g} m/s, horizontal < {LEVEL_VH:g} m/s)')
    fl.cache[key] = got
    return got


def share_onset(fl: Flight, until: float | None = None) -> tuple[int, float] | None:
    """(motor index 0-based, onset time [s]) of the largest step up in one rotor's share of
    the collective over the steady hover (before `until`), or None when no share steps."""
    if not fl.has_motors or fl.motor.shape[1] < 4:
        return None
    t, m = fl.motor_t, fl.motor
    hover, _ = steady(fl, until)
    if hover.sum() < 10:
        return None
    collective = np.mean(m, axis=1)
    share = m / np.where(collective > 0.05, collective, np.nan)[:, None]
    ok = hover & np.all(np.isfinite(share), axis=1)
    bins = np.floor(t[ok] / BIN_S).astype(np.int64)
    keys, inv, counts = np.unique(bins, return_inverse=True, return_counts=True)
    if len(keys) < 2 * MIN_SIDE_S / BIN_S:
        return None
    means = np.stack([np.bincount(inv, share[ok][:, j]) / counts for j in range(m.shape[1])], 1)
    bt = (keys + 0.5) * BIN_S
    n = len(keys)
    side = round(MIN_SIDE_S / BIN_S)
    c1, c2 = np.cumsum(means, 0), np.cumsum(means**2, 0)
    k = np.arange(side, n - side + 1)          # split before bin k
    if not len(k):
        return None
    mu1, mu2 = c1[k - 1] / k[:, None], (c1[-1] - c1[k - 1]) / (n - k)[:, None]
    sse = (c2[k - 1] - k[:, None] * mu1**2) + (c2[-1] - c2[k - 1] - (n - k)[:, None] * mu2**2)
    best = np.argmin(sse, axis=0)             # per motor
    step = mu2[best, np.arange(m.shape[1])] - mu1[best, np.arange(m.shape[1])]
    scatter = np.sqrt(np.maximum(sse[best, np.arange(m.shape[1])], 0.0) / max(n - 2, 1))
    score = np.where((step >= WEAK_MIN_EXTRA) & (step >= STEP_SIGMA * scatter), step, -np.inf)
    i = int(np.argmax(score))
    if not np.isfinite(score[i]):
        return None
    j = int(k[best[i]])
    last_before, first_after = bt[j - 1], bt[j]
    half = mu1[best[i], i] + 0.5 * step[i]
    inside = (t >= last_before - BIN_S) & (t <= first_after) & np.isfinite(share[:, i])
    smooth = np.convolve(np.nan_to_num(share[:, i], nan=half), np.ones(5) / 5, mode='same')
    up = np.flatnonzero(inside & (smooth >= half))
    onset = float(t[up[0]]) if len(up) else float(first_after - 0.5 * BIN_S)
    return i, onset


def hover_trim(fl: Flight, since: float | None = None, until: float | None = None,
               ) -> tuple[np.ndarray, np.ndarray, float, tuple[float, float]] | None:
    """(mean commands, trim coefficients, seconds, span) over the steady hover, or the steady
    level flight without enough hover (`steady`), from `since` [s] on, if given (then
    MIN_SIDE_S is enough), and before a loss of control at `until` [s], if given."""
    if not fl.has_motors or fl.rotors is None or not fl.live.all():
        return None
    t = fl.motor_t
    hover = steady(fl, until)[0].copy()
    if since is not None:
        hover &= t >= since
    spans = sustained(t, hover, 1.0)
    seconds = sum(b - a for a, b in spans)
    if seconds < (MIN_HOVER_S if since is None else MIN_SIDE_S):
        return None
    mean = np.mean(fl.motor[hover], axis=0)
    coef = split_trim(fl.rotors, mean)
    if coef is None or not coef[0] > 0.05:
        return None   # no collective to trim against (rotors at rest)
    return mean, coef, seconds, (spans[0][0], spans[-1][1])


def weak_rotor(fl: Flight, until: float | None = None) -> list[Finding]:
    """weak_rotor, or else cg_offset / yaw_trim findings from the steady trim (before a loss
    of control or failure at `until` [s], if given: the trim the vehicle flew with up to it)."""
    got = hover_trim(fl, until=until)
    if got is None:
        return []
    onset = share_onset(fl, until)
    after = hover_trim(fl, since=onset[1], until=until) if onset is not None else None
    if after is not None:
        got = after
    else:
        onset = None
    mean, coef, seconds, where = got
    c, trim = float(coef[0]), coef[1:]
    if c <= 0.05:
        return []
    g = rotor_signatures(fl.rotors)
    rp = g[:, 1:3]
    norms = np.linalg.norm(rp, axis=1)
    size = float(np.linalg.norm(trim[:2]))
    cos = (rp @ trim[:2]) / np.maximum(norms * size, 1e-12)
    i = int(np.argmax(cos))
    d = float(rp[i] @ trim[:2] / norms[i] ** 2)        # extra command from roll/pitch
    yaw_ratio = float(trim[2] / (d * g[i, 3])) if d > 0 and g[i, 3] != 0 else np.nan
    s_h = c - d * g[i, 0]
    share = ', '.join(f'{k} {100 * v / c:+.1f} %' for k, v in zip(('roll', 'pitch', 'yaw'), trim,
                                                                  strict=True))
    basis = steady(fl, until)[1]
    base = (f'{seconds:.0f} s of {basis}: mean commands '
            + ', '.join(f'm{k + 1} {m:.3f}' for k, m in enumerate(mean))
            + f'; trim over the rotor layout {share} of the collective {c:.3f}')
    yaw_ok = bool(YAW_RATIO[0] <= yaw_ratio <= YAW_RATIO[1])
    if cos[i] >= WEAK_COSINE and yaw_ok and d > 0 and d / s_h >= WEAK_MIN_EXTRA:
        curve = thrust_curve(fl.airframe, fl.log, fl.limits)
        deficit = 1.0 - float(curve.ratio(s_h, s_h + d))
        lo, hi = curve.deficit_range(s_h, s_h + d)
        conf = float(np.clip((cos[i] - 0.8) / 0.2, 0.3, 0.95)) * (1.0 if curve.known else 0.8)
        since = onset is not None and onset[0] == i
        head = f' from {onset[1]:.1f} s' if since else ''
        when = (f' from {onset[1]:.1f} s (its share of the collective steps up there; '
                'sized on the hover after it)' if since else '')
        spread = '' if curve.known else f' ({100 * lo:.0f}-{100 * hi:.0f} % over its uncertainty)'
        yaw = (f'; the yaw trim is {yaw_ratio:.1f}x its one-rotor pattern (a cut or different '
               "propeller changes the rotor's torque/thrust ratio)" if abs(yaw_ratio - 1) > 0.5
               else '')
        return [Finding(
            'weak_rotor', 'should_change', f'Rotor {i + 1} is weak{head}: '
            f'about {100 * deficit:.0f} % less thrust than its command should give (check its '
            'propeller and motor)',
            f'{base}; the roll/pitch trim points at rotor {i + 1} (cosine {cos[i]:.2f}) with '
            f'the yaw trim toward it{yaw}: it needs {100 * d / s_h:.1f} % more command than '
            f'the others, thrust -{100 * deficit:.1f} %{spread} ({curve.text}){when}',
            span(onset[1], where[1]) if since else span(*where),
            motor=i + 1, confidence=conf, section='actuators', plot='motor')]
    near = ''
    compare = 'compare with an earlier flight of this vehicle (logtool compare)'
    if cos[i] >= WEAK_COSINE and d > 0 and yaw_ratio < YAW_RATIO[0]:
        near = (f'; the roll/pitch trim points at rotor {i + 1} (cosine {cos[i]:.2f}) but the '
                f'yaw trim does not follow ({yaw_ratio:.1f}x its one-rotor pattern, a weak '
                f'rotor moves it {YAW_RATIO[0]:g}-{YAW_RATIO[1]:g}x): a CG offset toward it')
    elif cos[i] >= WEAK_COSINE and d > 0:
        near = (f'; the roll/pitch trim points at rotor {i + 1} (cosine {cos[i]:.2f}) with the '
                f'yaw trim at {yaw_ratio:.1f}x its one-rotor pattern, more than a cut propeller '
                f'adds: a yaw trim (motor tilt, frame twist) plus a CG offset or a weak rotor '
                f'{i + 1}; {compare}')
    elif cos[i] >= NEAR_COSINE and d > 0:
        near = (f'; the best single rotor, {i + 1}, matches the roll/pitch trim with cosine '
                f'{cos[i]:.2f} (a weak rotor needs {WEAK_COSINE:g}): one flight cannot tell a '
                f'weak rotor {i + 1} from a CG offset plus a yaw trim; {compare}')
    findings = []
    rp_trim = size / c
    if rp_trim >= TRIM_NOTE:
        axis = 'roll' if abs(trim[0]) >= abs(trim[1]) else 'pitch'
        side = {('roll', True): 'left', ('roll', False): 'right',
                ('pitch', True): 'forward', ('pitch', False): 'aft'}[(axis, trim[0 if axis ==
                                                                         'roll' else 1] > 0)]
        large = rp_trim >= TRIM_CHANGE
        more = (f'; a trim of {100 * TRIM_CHANGE:.0f} % or more leaves the {axis} loop that '
                'much less authority, and is more than a CG offset usually makes: check also '
                'the ESC calibration and the propellers of the rotors on the other side'
                if large else '')
        findings.append(Finding(
            'cg_offset', 'should_change' if large else 'worth_a_look',
            f'Move the centre of gravity: it sits {side} of the rotor centre',
            f'{base}; the roll/pitch trim is {100 * rp_trim:.1f} % of the collective and no '
            f'single rotor explains it{near}{more}', span(*where), axis=axis,
            confidence=0.7, section='actuators', plot='motor'))
        near = ''
    if abs(trim[2]) / c >= TRIM_NOTE:
        spin, other = ('counter-clockwise', 'clockwise')[::1 if trim[2] > 0 else -1]
        findings.append(Finding(
            'yaw_trim', 'worth_a_look', 'The airframe needs a steady yaw torque: check motor '
            f'alignment (tilt), frame twist, or the {other} propellers',
            f'{base}; the {spin} motors work {100 * abs(trim[2]) / c:.1f} % harder{near}',
            span(*where), axis='yaw', confidence=0.7, section='actuators', plot='motor'))
    return findings
