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

AT_FLOOR = 0.04        # command within 4 % of the range above the floor
AT_CEILING = 0.97      # ... within 3 % of the range below the ceiling
MIN_FAIL_S = 0.5       # a failure pattern must hold this long [s]
WORKED_S = 1.0         # the motor must have worked in the air this long before [s]
OTHERS_HIGH = 0.75     # the highest of the other motors rises to 75 % of the range
FROZEN_OTHERS_MOVE = 0.05   # the others move over 5 % of the command range meanwhile
ERROR_GROWS = np.radians(10.0)   # attitude error toward the weak side [rad]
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
    """One motor at its floor (or removed) while the others rise, or one motor pinned at its
    ceiling with the opposite one at its floor while the vehicle sags toward it."""
    if not fl.has_motors or fl.motor.shape[1] < 3 or not fl.motor_in_air.any():
        return []
    u, t, air = fl.unit, fl.motor_t, fl.motor_in_air
    live = np.flatnonzero(fl.live)
    if len(live) < 3:
        return []
    worked = _cumulative_air(fl)
    findings: list[Finding] = []
    side = drop_side(fl, t)
    for i in live:
        others = [j for j in live if j != i]
        ui = u[:, i]
        removed = ~np.isfinite(ui) | (ui < -0.05)
        at_floor = removed | (ui <= AT_FLOOR)
        oth = u[:, others]
        with np.errstate(invalid='ignore'):
            high = np.nanmax(np.where(np.isfinite(oth), oth, -np.inf), axis=1) >= OTHERS_HIGH
        # 1. output cut: i at its floor, the others rising; the onset in the air, i worked before
        found = _first_span(t, at_floor & high, worked, air)
        frozen = _frozen(fl.motor[:, i], fl.motor[:, others], ui)
        stuck = _first_span(t, frozen, worked, air, min_s=max(MIN_FAIL_S, 5.0 / _rate(t)))
        if stuck is not None:
            k0, k1 = np.searchsorted(t, stuck[0]), np.searchsorted(t, stuck[1]) + 1
            if np.nanmax(np.ptp(fl.motor[k0:k1][:, others], axis=0)) < FROZEN_OTHERS_MOVE:
                stuck = None   # a calm hover: nothing moved, a repeated value means nothing
        if stuck is not None and (found is None or stuck[0] < found[0]):
            a, b = stuck
            k = int(np.searchsorted(t, a))
            findings.append(Finding(
                'motor_failure', 'critical', f'Motor {i + 1} failed: its output stopped '
                'following the controller', f'motor {i + 1} output frozen at '
                f'{fl.motor[k, i]:.3f} from {t[max(k - 1, 0)]:.2f} s to {b:.2f} s (output '
                'function removed or overridden) while the other motors kept moving',
                span(t[max(k - 1, 0)], b), motor=int(i + 1), confidence=0.85,
                section='actuators', plot='motor'))
            continue
        if found is not None:
            a, b = found
            k = int(np.searchsorted(t, a))
            start = t[_onset_back(ui, k, rising=False, lookback=50)]
            what = 'output removed' if removed[k:np.searchsorted(t, b) + 1].any() else \
                'command at its floor'
            peak = float(np.nanmax(oth[k:np.searchsorted(t, b) + 1]))
            findings.append(Finding(
                'motor_failure', 'critical', f'Motor {i + 1} failed: its output went to the '
                'floor while the others rose', f'motor {i + 1} {what} from {start:.2f} s '
                f'(held {b - a:.1f} s in the air from {a:.2f} s) while the other motors rose to '
                f'{100 * peak:.0f} % of their range ({fl.limits.source})', span(start, b),
                motor=int(i + 1), confidence=0.9, section='actuators', plot='motor'))
            continue
        # 2. motor or propeller dead: i pinned at its ceiling, its opposite at its floor
        if fl.rotors is None:
            continue
        opposite = _opposite(fl.rotors, i, others)
        cand = air & (ui >= AT_CEILING) & (u[:, opposite] <= AT_FLOOR)
        if side is not None:
            toward = side @ _unit_dir(fl.rotors, i)
            cand &= toward >= ERROR_GROWS
        found = _first_span(t, cand, worked, air,
                            min_s=MIN_FAIL_S if side is not None else 1.0)
        if found is not None:
            a, b = found
            k = int(np.searchsorted(t, a))
            start = t[_onset_back(ui, k, rising=True, lookback=50)]
            sag = '' if side is None else (
                f'; the vehicle sagged {deg(np.nanmax(toward[k:np.searchsorted(t, b) + 1])):.0f}'
                f' deg toward it')
            findings.append(Finding(
                'motor_failure', 'critical', f'Motor {i + 1} failed: commanded to its ceiling '
                'without holding its corner', f'motor {i + 1} at its ceiling from {a:.2f} s '
                f'(rising from {start:.2f} s) while the opposite motor {opposite + 1} sat at its '
                f'floor{sag}', span(start, b), motor=int(i + 1),
                confidence=0.8 if side is not None else 0.6, section='actuators', plot='motor'))
    return findings


def _rate(t: np.ndarray) -> float:
    return (len(t) - 1) / max(float(t[-1] - t[0]), 1e-9) if len(t) > 1 else 1.0


def _frozen(mi: np.ndarray, others: np.ndarray, ui: np.ndarray) -> np.ndarray:
    """Samples where motor i repeats its previous value exactly, above its floor and below its
    ceiling, while another motor changes: its output no longer follows the controller."""
    same = np.r_[False, mi[1:] == mi[:-1]]
    moving = np.r_[False, np.any(np.abs(np.diff(others, axis=0)) > 0, axis=1)]
    return same & moving & (ui > AT_FLOOR) & (ui < AT_CEILING)


def _opposite(rotors, i: int, others: list[int]) -> int:
    """The motor whose arm points most nearly away from motor i."""
    d = _unit_dir(rotors, i)
    return min(others, key=lambda j: float(_unit_dir(rotors, j) @ d))


def _first_span(t: np.ndarray, cand: np.ndarray, worked: np.ndarray, air: np.ndarray, *,
                min_s: float = MIN_FAIL_S) -> tuple[float, float] | None:
    """The first sustained span of `cand` that starts in the air after the motor worked."""
    for a, b in sustained(t, cand, min_s):
        k = int(np.searchsorted(t, a))
        if air[k] and worked[k] >= WORKED_S:
            return a, b
    return None


def thrust_loss(fl: Flight, *, exclude: list[Finding] | None = None) -> list[Finding]:
    """Motors on one side at their real ceiling while the attitude error grows toward that side."""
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
    for a, b in sustained(t, cand, MIN_FAIL_S):
        if worked[np.searchsorted(t, a)] < WORKED_S or any(x0 - 1 <= b and a <= x1 + 1
                                                           for x0, x1 in taken):
            continue
        k0, k1 = int(np.searchsorted(t, a)), int(np.searchsorted(t, b)) + 1
        share = at_top[k0:k1].mean(axis=0)
        motors = [int(i + 1) for i in np.flatnonzero(share >= 0.5)] or \
            [int(np.argmax(share)) + 1]
        grew = sag[k1 - 1] >= sag[k0] or np.nanmax(sag[k0:k1]) > sag[k0] + np.radians(5)
        if not grew:
            continue
        names = ', '.join(str(m) for m in motors)
        peak = k0 + int(np.nanargmax(sag[k0:k1]))
        axis = 'pitch' if abs(side[peak, 0]) >= abs(side[peak, 1]) else 'roll'
        return [Finding(
            'thrust_loss', 'critical', f'Thrust lost on the side of motor{"s" * (len(motors) > 1)}'
            f' {names}: at their ceiling, the vehicle still sagged', f'motor'
            f'{"s" * (len(motors) > 1)} {names} at their real ceiling ({fl.limits.source}) from '
            f'{a:.2f} s to {b:.2f} s while the attitude error toward them grew from '
            f'{deg(sag[k0]):.0f} to {deg(np.nanmax(sag[k0:k1])):.0f} deg',
            span(a, b), motor=motors[0] if len(motors) == 1 else None, axis=axis,
            confidence=0.85, section='actuators', plot='motor')]
    return []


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
