"""Tuning findings that survive plausibility gates: rate-loop step estimates from the in-air data.

A step estimate is plausible when the rate setpoint moves (std >= 5 deg/s in the air), the rise
time is positive, the overshoot below 100 %, the spread (standard error over steps or
deconvolution windows) below the value it qualifies, and there are at least MIN_STEPS detected
steps or MIN_WINDOWS deconvolution windows. Otherwise the loop gets "not enough excitation",
never a gain change. A gain change is advised only when the overshoot minus its spread is above
the 25 % limit.
"""

from __future__ import annotations

import numpy as np

from logtool.analysis.context import Flight
from logtool.analysis.findings import Finding

MIN_STEPS = 3
MIN_WINDOWS = 5
OVERSHOOT_LIMIT = 0.25     # rate-loop overshoot above this calls for less P or more D
RATE_STEP = np.radians(40.0)
HOLD_S = 0.25
AXES = (('x', 'roll'), ('y', 'pitch'), ('z', 'yaw'))
MIN_SETPOINT_STD = np.radians(5.0)   # the rate setpoint must move at least this (std) [rad/s]


def step_summary(t: np.ndarray, r: np.ndarray, spread: np.ndarray) -> dict[str, float]:
    """Rise time (10-90 %), overshoot, steady state and the spread at the peak of a step
    response r(t) (unit setpoint step)."""
    final = float(np.mean(r[-max(len(r) // 5, 1):]))
    def first(level: float) -> float:
        idx = np.flatnonzero(r >= level * final)
        return float(t[idx[0]]) if len(idx) else float('nan')
    peak = int(np.argmax(r))
    return {'rise_time_s': first(0.9) - first(0.1),
            'overshoot': float(max(r[peak] / final - 1.0, 0.0)) if final > 0 else float('nan'),
            'steady_state': final,
            'spread': float(spread[peak] / final) if final > 0 else float('nan')}


def plausible(est: dict[str, float]) -> str | None:
    """None when the estimate passes the gates, else the reason it does not."""
    rise, over, spread, n = (est.get(k, float('nan')) for k in
                             ('rise_time_s', 'overshoot', 'spread', 'count'))
    need = MIN_STEPS if est.get('method') == 'steps' else MIN_WINDOWS
    if 'setpoint_std_deg_s' in est:
        return (f'the rate setpoint barely moves in the air (std '
                f'{est["setpoint_std_deg_s"]:.1f} deg/s < {np.degrees(MIN_SETPOINT_STD):.0f})')
    if est.get('method') == 'none':
        return 'no setpoint step and too few excited windows for a deconvolution'
    if not n >= need:
        return f'{int(np.nan_to_num(n))} {est.get("method", "steps")} (< {need})'
    if not (np.isfinite(rise) and rise > 0):
        return 'no positive rise time'
    if not (np.isfinite(over) and over < 1.0):
        return f'overshoot {100 * over:.0f} % (>= 100 %: not a step response)'
    if not (np.isfinite(spread) and spread < max(over, 0.05)):
        return (f'step-response estimate too uncertain: spread {spread:.2f} exceeds the '
                f'value {max(over, 0.05):.2f}')
    steady = est.get('steady_state', 1.0)
    if not 0.5 <= steady <= 1.5:
        return f'steady state {steady:.2f} of the setpoint (a loop tracks near 1)'
    return None


def rate_steps(fl: Flight, *, until: float | None = None) -> dict[str, dict[str, float | str]]:
    """Per-axis rate-loop step estimate on the in-air data: detected steps, else deconvolution."""
    log = fl.log
    if not (log.has('rate_setpoint') and log.has('gyro')):
        return {}
    from logtool.analysis.model_steps import deconvolved_step, detect_steps, step_metrics
    from logtool.analysis.model_tracking import grid_rate

    rate = grid_rate(log, 'rate_setpoint', 'gyro')
    grid = fl.loop_grid('rate_setpoint', 'gyro')
    t = grid.index.to_numpy()
    keep = fl.phases.in_air_mask(t)
    if until is not None:
        keep &= t < until
    out: dict[str, dict[str, float | str]] = {}
    if keep.sum() < 20:
        return out
    for col, axis in AXES:
        s = np.where(keep, grid[f'sp.{col}'].to_numpy(), np.nan)
        r = np.where(keep, grid[f'y.{col}'].to_numpy(), np.nan)
        if not np.nanstd(s) >= MIN_SETPOINT_STD:
            out[axis] = {'method': 'none', 'count': 0,
                         'setpoint_std_deg_s': float(np.degrees(np.nanstd(s)))}
            continue
        steps = [step_metrics(t, s, r, a, b) for a, b in
                 detect_steps(t, s, min_size=RATE_STEP, hold=HOLD_S)]
        good = [m for m in steps if np.isfinite(m.rise_time) and m.rise_time > 0]
        if len(good) >= MIN_STEPS:
            over = np.array([m.overshoot for m in good])
            out[axis] = {'method': 'steps', 'count': len(good),
                         'rise_time_s': float(np.median([m.rise_time for m in good])),
                         'overshoot': float(np.median(over)),
                         'spread': float(np.std(over) / np.sqrt(len(over))),
                         'steady_state': 1.0}
            continue
        est = deconvolved_step(s, r, rate) if rate >= 50 else None
        if est is None:
            out[axis] = {'method': 'none', 'count': 0}
            continue
        out[axis] = {'method': 'deconvolution', 'count': est.windows,
                     **step_summary(est.t, est.response, est.spread)}
    return out


def tracking(fl: Flight, *, until: float | None = None) -> tuple[list[Finding], dict]:
    """Tracking findings from plausible rate-loop step estimates, and the estimates."""
    est = rate_steps(fl, until=until)
    findings, rejected = [], []
    for axis, e in est.items():
        why = plausible(e)
        e['plausible'] = why is None
        e['rejected'] = why
        if why is not None:
            rejected.append(f'{axis}: {why}')
            continue
        if e['overshoot'] - e['spread'] > OVERSHOOT_LIMIT:   # above the limit beyond its spread
            findings.append(Finding(
                'tracking_overshoot', 'should_change', f'Reduce {axis} rate P or raise D: the '
                'rate loop overshoots', f'{axis} rate overshoot {100 * e["overshoot"]:.0f} % '
                f'± {100 * e["spread"]:.0f} % (target < 20 %), rise time '
                f'{1000 * e["rise_time_s"]:.0f} ms, from {e["count"]} {e["method"]} in the air',
                None, axis=axis, confidence=float(np.clip(1 - e['spread'] / e['overshoot'],
                                                          0.3, 0.9)), section='tracking'))
    if est and len(rejected) == len(est):
        findings.append(Finding(
            'tracking_excitation', 'info', 'Not enough excitation for a rate-loop step '
            'response: fly stick steps (or a system-identification manoeuvre) to judge the '
            'tuning', '; '.join(rejected), None, confidence=0.9, section='tracking'))
    return findings, est
