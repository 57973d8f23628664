"""Tracking of one flight, computed once: setpoint against response per loop (rate, attitude,
velocity, position) and axis, over the in-air time both are logged: RMS and peak error, step
metrics from detected setpoint steps (10-90 % rise, 5 % settling band) and, for the rate and
attitude loops without clean steps, the step response by Wiener deconvolution (model_steps).

The report's tracking section renders `LoopTracking`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from logtool.analysis.model_steps import (
    StepEstimate,
    deconvolved_step,
    detect_steps,
    step_metrics,
    tracking_errors,
)
from logtool.model import FlightLog, align, median_rate

# loop -> (setpoint channel, response channel, columns, axis names, unit scale, unit,
#          minimum step size [SI], hold [s], angle-wrapped)
LOOPS = {
    'rate': ('rate_setpoint', 'gyro', ('x', 'y', 'z'), ('roll', 'pitch', 'yaw'),
             180 / np.pi, 'deg/s', np.radians(40.0), 0.25, False),
    'attitude': ('euler_setpoint', 'euler', ('roll', 'pitch', 'yaw'), ('roll', 'pitch', 'yaw'),
                 180 / np.pi, 'deg', np.radians(8.0), 0.6, True),
    'velocity': ('velocity_setpoint', 'velocity', ('x', 'y', 'z'), ('north', 'east', 'down'),
                 1.0, 'm/s', 0.8, 1.5, False),
    'position': ('position_setpoint', 'position', ('x', 'y', 'z'), ('north', 'east', 'down'),
                 1.0, 'm', 1.0, 3.0, False),
}
MAX_GRID_HZ = 250.0
DECONVOLVED_LOOPS = ('rate', 'attitude')
DECONVOLUTION_MIN_HZ = 50.0


@dataclass(frozen=True)
class LoopTracking:
    """One loop's tracking.

    Attributes:
        loop: 'rate', 'attitude', 'velocity' or 'position'.
        grid: Setpoint ('sp.<col>') and response ('y.<col>') on one uniform grid, whole log.
        entries: Axis -> {rms_error, max_error, unit, steps[, rise_time_s, overshoot,
            settling_time_s][, deconvolved]} (errors in the loop's unit, in the air).
        windows: Axis -> deconvolution windows used, where the step response was deconvolved.
    """

    loop: str
    grid: pd.DataFrame
    entries: dict[str, dict[str, Any]] = field(default_factory=dict)
    windows: dict[str, int] = field(default_factory=dict)

    @property
    def spec(self) -> tuple:
        """The loop's LOOPS row."""
        return LOOPS[self.loop]


@dataclass(frozen=True)
class Tracking:
    """Every loop the log has a setpoint and a response for; `missing` says why others are not."""

    loops: dict[str, LoopTracking] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)


def grid_rate(log: FlightLog, sp_name: str, y_name: str) -> float:
    """The rate [Hz] of a loop's grid: the faster of setpoint and response, at most 250 Hz."""
    rates = [median_rate(log.channel(n).index.to_numpy()) for n in (sp_name, y_name)]
    return float(min(MAX_GRID_HZ, max(np.nan_to_num(rates, nan=1.0))))


def loop_grid(log: FlightLog, sp_name: str, y_name: str) -> pd.DataFrame:
    """Setpoint and response of one loop on one uniform grid (at most 250 Hz)."""
    return align({'sp': log.channel(sp_name), 'y': log.channel(y_name)},
                 rate_hz=grid_rate(log, sp_name, y_name))


def unwrap(angle: np.ndarray) -> np.ndarray:
    """Unwrap an angle series [rad] over its finite samples; NaN stays NaN."""
    out = angle.copy()
    ok = np.isfinite(angle)
    out[ok] = np.unwrap(angle[ok])
    return out


def nan_median(values: list[float]) -> float:
    """Median ignoring NaN; NaN where nothing is (no warning)."""
    arr = np.asarray(values, dtype=np.float64)
    arr = arr[~np.isnan(arr)]
    return float(np.median(arr)) if len(arr) else float('nan')


def summarise(est: StepEstimate) -> dict[str, float]:
    """Rise time, overshoot, settling time, steady state and mean spread of a deconvolved step."""
    t, r = est.t, est.response
    final = float(np.mean(r[-len(r) // 5:]))
    def first(level: float) -> float:
        idx = np.flatnonzero(r >= level * final)
        return float(t[idx[0]]) if len(idx) else float('nan')
    outside = np.flatnonzero(np.abs(r - final) > 0.05 * abs(final))
    return {'rise_time_s': first(0.9) - first(0.1),
            'overshoot': float(max(r.max() / final - 1.0, 0.0)) if final > 0 else float('nan'),
            'settling_time_s': float(t[min(outside[-1] + 1, len(t) - 1)]) if len(outside) else 0.0,
            'steady_state': final, 'spread': float(np.mean(est.spread))}


def _loop(log: FlightLog, loop: str, full: pd.DataFrame) -> LoopTracking | None:
    _, _, cols, axes, scale, unit, min_step, hold, wrap = LOOPS[loop]
    grid = full.copy()
    grid.loc[~log.phases.analysis_mask(grid.index.to_numpy())] = np.nan  # ground time
    if len(grid) < 10 or grid.notna().all(axis=1).sum() < 10:
        return None
    t = grid.index.to_numpy()
    rate = median_rate(t)
    out = LoopTracking(loop, full)
    for col, axis in zip(cols, axes, strict=True):
        sp, y = grid[f'sp.{col}'].to_numpy(), grid[f'y.{col}'].to_numpy()
        if not np.isfinite(sp).any():
            continue
        if wrap:  # yaw crossing +-180 deg is not a step
            sp, y = unwrap(sp), unwrap(y)
        err = tracking_errors(sp, y, wrap=wrap)
        steps = [step_metrics(t, sp, y, a, b) for a, b in
                 detect_steps(t, sp, min_size=min_step, hold=hold)]
        entry = {'rms_error': err['rms_error'] * scale, 'max_error': err['max_error'] * scale,
                 'unit': unit, 'steps': len(steps)}
        if steps:
            entry |= {'rise_time_s': nan_median([s.rise_time for s in steps]),
                      'overshoot': nan_median([s.overshoot for s in steps]),
                      'settling_time_s': nan_median([s.settling_time for s in steps])}
        elif loop in DECONVOLVED_LOOPS and rate >= DECONVOLUTION_MIN_HZ:
            est = deconvolved_step(sp, y, rate)
            if est is not None:
                entry['deconvolved'] = summarise(est)
                out.windows[axis] = est.windows
        out.entries[axis] = entry
    return out


def tracking_loops(log: FlightLog, *,
                   grid: Callable[[str, str], pd.DataFrame] | None = None) -> Tracking:
    """The tracking of every loop the log has a setpoint and a response for (in the air).

    `grid(setpoint, response)` gives a loop's grid (`loop_grid`; the analysis passes the
    one its detectors already built, `Flight.loop_grid`)."""
    grid = grid or (lambda sp_name, y_name: loop_grid(log, sp_name, y_name))
    out = Tracking()
    for loop, (sp_name, y_name, *_) in LOOPS.items():
        if not (log.has(sp_name) and log.has(y_name)):
            out.missing.append(f'{loop} ({sp_name if not log.has(sp_name) else y_name} absent)')
            continue
        found = _loop(log, loop, grid(sp_name, y_name))
        if found is None:
            out.missing.append(f'{loop} (setpoint and response do not overlap in the air)')
            continue
        out.loops[loop] = found
    return out
