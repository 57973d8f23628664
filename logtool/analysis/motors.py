"""Motor detectors: motor failure, thrust loss and saturation against the real output range.

Physics: a multirotor holds attitude by differential thrust. When one motor's output is cut
(failure injection, removed output function, dead ESC reported as a zero output) its command sits
at the floor while the controller drives the others up; when the motor or propeller itself dies
the controller drives that motor's command to its ceiling and the opposite one to the floor, and
the vehicle still tilts toward the dead rotor. When several motors on one side sit at their
ceiling while the attitude error grows toward that side, that side has lost thrust.

Commands are measured in units of the autopilot's real range (0 at the floor, 1 at the ceiling:
ArduPilot MOT_SPIN_MIN/MAX, PX4 PWM_MAIN_MINn/MAXn, see logtool.model.limits).
"""

from __future__ import annotations

import numpy as np

from logtool.analysis.context import Flight, deg, sustained
from logtool.analysis.findings import Finding, span
from logtool.model import resample

AT_FLOOR = 0.04        # command within 4 % of the range above the floor
AT_CEILING = 0.97      # ... within 3 % of the range below the ceiling
MIN_FAIL_S = 0.5       # a failure pattern must hold this long [s]
WORKED_S = 1.0         # the motor must have worked in the air this long before [s]
OTHERS_HIGH = 0.75     # the highest of the other motors rises to 75 % of the range
OTHERS_RISE = 0.08     # ... or at least this much above its level before
STOPPED_RATIO = 0.3    # rotor speed below 30 % of the others' median
SPINNING_RATIO = 0.9   # a rotor at its ceiling still spinning this fast is not a dead motor
FROZEN_OTHERS_MOVE = 0.05   # the others move over 5 % of the command range meanwhile
ERROR_GROWS = np.radians(10.0)   # attitude error toward the weak side [rad]
FAST_MIN_S = 0.1       # a thrust loss that throws the vehicle out of control: this long [s]
FAST_LOST = np.radians(60.0)     # ... with the error toward that side past this (tipped) [rad]
ONSET_S = 0.2          # motors reaching the ceiling within this of each other: together [s]
SAT_WORTH, SAT_SHOULD = 0.02, 0.10   # fraction of in-air time at the ceiling


def _cumulative_air(fl: Flight) -> np.ndarray:
    """In-air time [s] before each motor sample."""
    dt = np.diff(fl.motor_t, prepend=fl.motor_t[0])
    return np.cumsum(np.where(fl.motor_in_air, dt, 0.0))


def _unit_dir(rotors, i: int) -> np.ndarray:
    r = np.array([rotors[i].x, rotors[i].y])
    n = np.linalg.norm(r)
    return r / n if n > 0 else r


def drop_side(fl: Flight, t: np.ndarray) -> np.ndarray | None:
    """Body-horizontal direction (x fwd, y right) [rad] of the side that sags below its setpoint,
    on times t: (pitch_sp - pitch, roll - roll_sp). None without attitude setpoints."""
    err = fl.attitude_error
    if err is None or len(fl.attitude_t) < 2:
        return None
    idx = np.clip(np.searchsorted(fl.attitude_t, t) - 1, 0, len(fl.attitude_t) - 1)
    return np.column_stack([err[idx, 1], -err[idx, 0]])


def _onset_back(x: np.ndarray, i0: int, rising: bool, lookback: int) -> int:
    """Walk back from index i0 while x keeps moving the same way (start of the change)."""
    i = i0
    lo = max(0, i0 - lookback)
    while i > lo and np.isfinite(x[i - 1]) and ((x[i - 1] < x[i]) if not rising
                                                 else (x[i - 1] > x[i])):
        i -= 1
    return i


def motor_failure(fl: Flight) -> list[Finding]:
    """Per motor, the earliest of: its output cut to the floor (or removed) while the others
    rise; its output frozen while the others move; its command pinned at the ceiling while the
    vehicle sags toward it and goes out of control (or its rotor speed collapses)."""
    if not fl.has_motors or fl.motor.shape[1] < 3 or not fl.motor_in_air.any():
        return []
    live = np.flatnonzero(fl.live)
    if len(live) < 3:
        return []
    worked = _cumulative_air(fl)
    side = drop_side(fl, fl.motor_t)
    findings = []
    for i in live:
        others = [j for j in live if j != i]
        got = [f for f in (_cut(fl, i, others, worked, side), _stuck(fl, i, others, worked),
                           _dead(fl, i, others, worked, side), _stopped(fl, i, others, worked))
               if f is not None]
        if got:
            findings.append(min(got, key=lambda f: f.t[0]))
    return findings


def _cut(fl: Flight, i: int, others: list[int], worked: np.ndarray,
         side: np.ndarray | None) -> Finding | None:
    """Output at its floor or removed (NaN / below the armed range) while the others rise."""
    t, u = fl.motor_t, fl.unit
    ui = u[:, i]
    removed = ~np.isfinite(ui) | (ui < -0.05)
    for a, b in sustained(t, removed | (ui <= AT_FLOOR), MIN_FAIL_S, 0.05):
        k = int(np.searchsorted(t, a))
        if not (fl.motor_in_air[k] and worked[k] >= WORKED_S):
            continue
        pre = (t >= a - 1.0) & (t < a)
        post = (t >= a) & (t <= a + 1.0)
        oth = u[:, others]
        if not (pre.any() and post.any()):
            continue
        before = float(np.nanmean(oth[pre]))
        peak = float(np.nanmax(oth[post]))
        if peak < max(before + OTHERS_RISE, OTHERS_HIGH * 0.8):
            continue
        if np.any(np.mean(oth[post] <= AT_FLOOR, axis=0) >= 0.5):
            continue   # a pair at the floor: the controller's answer to an attitude error
        if side is not None:
            toward = side[post] @ _unit_dir(fl.rotors, i) if fl.rotors is not None else None
            if toward is not None and not np.nanmax(toward, initial=-np.inf) >= ERROR_GROWS:
                continue   # a cut motor's corner drops; this one did not
        start = t[_onset_back(ui, k, rising=False, lookback=50)]
        kb = int(np.searchsorted(t, b))
        what = 'output removed' if removed[k:kb + 1].any() else 'command at its floor'
        return Finding(
            'motor_failure', 'critical', f'Motor {i + 1} failed: its output went to the floor '
            'while the others rose', f'motor {i + 1} {what} from {start:.2f} s (held '
            f'{b - a:.1f} s) while the other motors rose from {100 * before:.0f} % to '
            f'{100 * peak:.0f} % of their range ({fl.limits.source})', span(start, b),
            motor=int(i + 1), confidence=0.9, section='actuators', plot='motor')
    return None


def _stuck(fl: Flight, i: int, others: list[int], worked: np.ndarray) -> Finding | None:
    """Output frozen at one value while the others move over 5 % of their range."""
    t = fl.motor_t
    frozen = _frozen(fl.motor[:, i], fl.motor[:, others], fl.unit[:, i])
    for a, b in sustained(t, frozen, max(MIN_FAIL_S, 5.0 / _rate(t))):
        k0, k1 = int(np.searchsorted(t, a)), int(np.searchsorted(t, b)) + 1
        if not (fl.motor_in_air[k0] and worked[k0] >= WORKED_S):
            continue
        if np.nanmax(np.ptp(fl.motor[k0:k1][:, others], axis=0)) < FROZEN_OTHERS_MOVE:
            continue   # a calm hover: nothing moved, a repeated value means nothing
        start = t[max(k0 - 1, 0)]
        return Finding(
            'motor_failure', 'critical', f'Motor {i + 1} failed: its output stopped following '
            'the controller', f'motor {i + 1} output frozen at {fl.motor[k0, i]:.3f} from '
            f'{start:.2f} s to {b:.2f} s (output function removed or overridden) while the '
            'other motors kept moving', span(start, b), motor=int(i + 1), confidence=0.85,
            section='actuators', plot='motor')
    return None


def _dead(fl: Flight, i: int, others: list[int], worked: np.ndarray,
          side: np.ndarray | None) -> Finding | None:
    """Command pinned at the ceiling alone while the vehicle sags toward the motor, then loses
    control (a quadrotor cannot hold attitude on the others) or the rotor speed collapses."""
    if fl.rotors is None:
        return None
    from logtool.analysis.flight import first_loss

    t, u = fl.motor_t, fl.unit
    ui = u[:, i]
    lost = first_loss(fl)
    for a, b in sustained(t, fl.motor_in_air & (ui >= AT_CEILING), MIN_FAIL_S, 0.05):
        k0, k1 = int(np.searchsorted(t, a)), int(np.searchsorted(t, b)) + 1
        kf = max(int(np.searchsorted(t, a + ONSET_S)), k0 + 3)
        if worked[k0] < WORKED_S or any(
                np.any(np.mean(u[x:y][:, others] >= AT_CEILING, axis=0) >= 0.5)
                for x, y in ((k0, k1), (k0, kf))):
            continue   # several motors at the ceiling (at once or most of the time): one side
            # lost thrust, thrust_loss's case
        k = _onset_back(ui, k0, rising=True, lookback=50)
        start = float(t[k])
        early = (t >= start) & (t <= a + 0.1)
        toward = None if side is None else float(np.nanmax(side[early] @ _unit_dir(fl.rotors, i)))
        if toward is not None and toward < ERROR_GROWS:
            continue
        if _speed_ratio(fl, i, others, a, b) >= SPINNING_RATIO:
            continue   # its rotor kept spinning at full speed: the propeller lost its thrust,
            # not the motor (thrust_loss names it)
        slow = _rotor_collapsed(fl, i, others, a, b)
        if not (slow or (lost is not None and start - 0.5 <= lost <= start + 2.0)):
            continue
        how = 'its rotor speed collapsed' if slow else \
            f'the vehicle went out of control at {lost:.2f} s'
        sag = '' if toward is None else f'; the vehicle sagged {deg(toward):.0f} deg toward it'
        return Finding(
            'motor_failure', 'critical', f'Motor {i + 1} failed: commanded to its ceiling '
            'without holding its corner', f'motor {i + 1} at its ceiling from {a:.2f} s '
            f'(rising from {start:.2f} s), no other motor there{sag}; {how}', span(start, b),
            motor=int(i + 1), confidence=0.9 if slow else 0.75, section='actuators',
            plot='motor')
    return None


def _stopped(fl: Flight, i: int, others: list[int], worked: np.ndarray) -> Finding | None:
    """Measured rotor speed (ESC telemetry) below 30 % of the others' while its command stays
    at or above its level before: the motor, ESC or propeller stopped, whatever the command."""
    if not fl.log.has('rotor_speed'):
        return None
    rpm = fl.log.channel('rotor_speed')
    if rpm.shape[1] != fl.motor.shape[1]:
        return None
    if 'stopped' not in fl.cache:   # the same for every motor: once per flight
        tr = rpm.index.to_numpy()
        fl.cache['stopped'] = (
            tr, np.abs(rpm.to_numpy(dtype=float)),
            resample(fl.log.channel('motor'), tr, method='previous').to_numpy(),
            fl.phases.in_air_mask(tr), np.interp(tr, fl.motor_t, worked))
    tr, w, cmd_all, air, done = fl.cache['stopped']
    cmd = cmd_all[:, i]
    ref = _row_median(w[:, others])
    low = air & (ref > 0) & (w[:, i] < STOPPED_RATIO * ref)
    min_s = max(0.3, 2.0 / _rate(tr))
    for a, b in sustained(tr, low, min_s):
        k = int(np.searchsorted(tr, a))
        before = (fl.motor_t >= a - 1.0) & (fl.motor_t < a - 0.1)
        if done[k] < WORKED_S or not before.any():
            continue
        level = float(np.nanmedian(fl.motor[before, i]))
        if not np.nanmedian(cmd[(tr >= a) & (tr <= b)]) >= level - 0.02:
            continue   # commanded down: the controller's choice, not a dead motor
        falling = np.flatnonzero((tr < a) & (w[:, i] >= 0.9 * ref))
        start = float(tr[falling[-1]]) if len(falling) else a
        return Finding(
            'motor_failure', 'critical', f'Motor {i + 1} failed: its rotor stopped while '
            'commanded', f'motor {i + 1} rotor speed fell from {start:.2f} s to '
            f'{100 * np.nanmedian(w[low, i] / ref[low]):.0f} % of the others\' (ESC telemetry) '
            f'while its command stayed at {np.nanmedian(cmd[(tr >= a) & (tr <= b)]):.2f} '
            f'(before: {level:.2f})', span(start, b), motor=int(i + 1), confidence=0.95,
            section='actuators', plot='motor')
    return None


def _speed_ratio(fl: Flight, i: int, others: list[int], a: float, b: float) -> float:
    """Measured rotor speed of motor i over the others' median in [a, b] (ESC telemetry), or
    NaN where it is not logged or the others read zero (telemetry present but empty)."""
    if not fl.log.has('rotor_speed'):
        return np.nan
    rpm = fl.log.channel('rotor_speed')
    if rpm.shape[1] != fl.motor.shape[1]:
        return np.nan
    tr = rpm.index.to_numpy()
    sel = (tr >= a) & (tr <= b)
    if sel.sum() < 2:
        return np.nan
    w = np.abs(rpm.to_numpy(dtype=float)[sel])
    ref = float(np.nanmedian(w[:, others]))
    return float(np.nanmedian(w[:, i]) / ref) if ref > 0 else np.nan


def _rotor_collapsed(fl: Flight, i: int, others: list[int], a: float, b: float) -> bool:
    """True if the measured rotor speed of motor i is below 30 % of the others' in [a, b]."""
    return bool(_speed_ratio(fl, i, others, a, b) < STOPPED_RATIO)


def _row_median(x: np.ndarray) -> np.ndarray:
    """np.nanmedian along rows, by np.median where every value is finite (much faster)."""
    return np.median(x, axis=1) if np.isfinite(x).all() else np.nanmedian(x, axis=1)


def _rate(t: np.ndarray) -> float:
    return (len(t) - 1) / max(float(t[-1] - t[0]), 1e-9) if len(t) > 1 else 1.0


def _frozen(mi: np.ndarray, others: np.ndarray, ui: np.ndarray) -> np.ndarray:
    """Samples where motor i repeats its previous value exactly, above its floor and below its
    ceiling, while another motor changes: its output no longer follows the controller."""
    same = np.r_[False, mi[1:] == mi[:-1]]
    moving = np.r_[False, np.any(np.abs(np.diff(others, axis=0)) > 0, axis=1)]
    return same & moving & (ui > AT_FLOOR) & (ui < AT_CEILING)


def thrust_loss(fl: Flight, *, exclude: list[Finding] | None = None) -> list[Finding]:
    """Motors on one side at their real ceiling while the attitude error grows toward that side,
    for MIN_FAIL_S, or for FAST_MIN_S where the error passes FAST_LOST within it (a loss large
    enough to flip the vehicle before MIN_FAIL_S)."""
    if not fl.has_motors or fl.rotors is None or not fl.motor_in_air.any():
        return []
    side = drop_side(fl, fl.motor_t)
    if side is None:
        return []
    u, t, air = fl.unit, fl.motor_t, fl.motor_in_air
    at_top = (u >= AT_CEILING) & fl.live[None, :]
    dirs = np.array([_unit_dir(fl.rotors, i) for i in range(u.shape[1])])
    sag = np.linalg.norm(side, axis=1)
    # each saturated motor must sit on the sagging side (its arm within 90 deg of it)
    on_side = (side @ dirs.T) > 0.0
    cand = air & at_top.any(axis=1) & np.all(~at_top | on_side, axis=1) & (sag >= ERROR_GROWS)
    taken = [f.t for f in exclude or () if f.t is not None]
    worked = _cumulative_air(fl)
    for a, b in sustained(t, cand, FAST_MIN_S):
        if worked[np.searchsorted(t, a)] < WORKED_S or any(x0 - 1 <= b and a <= x1 + 1
                                                           for x0, x1 in taken):
            continue
        k0, k1 = int(np.searchsorted(t, a)), int(np.searchsorted(t, b)) + 1
        if b - a < MIN_FAIL_S and not (k1 - k0 >= 3 and np.nanmax(sag[k0:k1]) >= FAST_LOST):
            continue   # short: only where the vehicle went out of control within it
        # the side is the motors at the ceiling until control is lost (MIN_FAIL_S at most):
        # a tumbling vehicle's commands say nothing about which side failed
        lost = np.flatnonzero(sag[k0:k1] >= FAST_LOST)
        k_on = min(int(np.searchsorted(t, a + MIN_FAIL_S)), k0 + (int(lost[0]) if len(lost)
                                                                  else k1 - k0))
        k_on = max(k_on, k0 + 3)
        share = at_top[k0:min(k_on, k1)].mean(axis=0)
        motors = [int(i + 1) for i in np.flatnonzero(share >= 0.5)] or \
            [int(np.argmax(share)) + 1]
        grew = sag[k1 - 1] >= sag[k0] or np.nanmax(sag[k0:k1]) > sag[k0] + np.radians(5)
        if not grew:
            continue
        names = ', '.join(str(m) for m in motors)
        many = len(motors) > 1
        their = 'their' if many else 'its'
        spin = [(m, _speed_ratio(fl, m - 1, [j for j in range(u.shape[1]) if j != m - 1 and
                                             fl.live[j]], a, b)) for m in motors]
        spinning = '; '.join(f'rotor {m} spinning at {100 * r:.0f} % of the others\' speed '
                             '(ESC telemetry): its propeller, not its motor' for m, r in spin
                             if r >= SPINNING_RATIO)
        axis = _side_axis(dirs[[m - 1 for m in motors]].mean(axis=0),
                          np.nanmean(side[k0:min(k0 + 3, k1)], axis=0))
        return [Finding(
            'thrust_loss', 'critical', f'Thrust lost on the side of motor{"s" * many} {names}: '
            f'at {their} ceiling, the vehicle still sagged', f'motor{"s" * many} {names} at '
            f'{their} real ceiling ({fl.limits.source}) from {a:.2f} s to {b:.2f} s while the '
            f'attitude error toward {"them" if many else "it"} grew from '
            f'{deg(sag[k0]):.0f} to {deg(np.nanmax(sag[k0:k1])):.0f} deg'
            + (f'; {spinning}' if spinning else ''),
            span(a, b), motor=motors[0] if len(motors) == 1 else None, axis=axis,
            confidence=0.85, section='actuators', plot='motor')]
    return []


def _side_axis(centre: np.ndarray, sag: np.ndarray) -> str:
    """The axis of the side that lost thrust: where the saturated motors sit (their mean arm
    direction, x forward, y right), or the first sag where they sit on a diagonal."""
    x, y = np.abs(centre)
    if max(x, y) > 1.2 * min(x, y):
        return 'pitch' if x > y else 'roll'
    return 'pitch' if abs(sag[0]) >= abs(sag[1]) else 'roll'


def saturation(fl: Flight, *, until: float | None = None) -> list[Finding]:
    """Per-motor share of in-air time at the real ceiling (and floor), before `until` [s]."""
    if not fl.has_motors:
        return []
    air = fl.motor_in_air & fl.live.any()
    if until is not None:
        air &= fl.motor_t < until
    if air.sum() < 10:
        return []
    u = fl.unit[air][:, fl.live]
    motors = np.flatnonzero(fl.live) + 1
    hi = np.mean(u >= AT_CEILING + 0.02, axis=0)
    lo = np.mean(u <= 0.01, axis=0)
    findings = []
    worst = int(np.argmax(hi))
    if hi[worst] >= SAT_WORTH:
        t_air = fl.motor_t[air]
        at = t_air[u[:, worst] >= AT_CEILING + 0.02]
        per = ', '.join(f'm{m} {100 * h:.1f} %' for m, h in zip(motors, hi, strict=True))
        findings.append(Finding(
            'saturation', 'should_change' if hi[worst] >= SAT_SHOULD else 'worth_a_look',
            'Motors reach their output ceiling in the air: lower the gains or the manoeuvre '
            'aggressiveness, or add thrust', f'share of in-air time at the ceiling '
            f'({fl.limits.source}): {per}', span(at[0], at[-1]), motor=int(motors[worst]),
            confidence=0.9, section='actuators', plot='motor'))
    worst_lo = int(np.argmax(lo))
    if lo[worst_lo] >= 0.05:
        findings.append(Finding(
            'saturation', 'worth_a_look', f'Motor {motors[worst_lo]} sits at its output floor in '
            'the air: the controller runs out of authority downward (yaw or descent)',
            f'motor {motors[worst_lo]} at its floor {100 * lo[worst_lo]:.1f} % of in-air time',
            None, motor=int(motors[worst_lo]), confidence=0.8, section='actuators', plot='motor'))
    return findings
