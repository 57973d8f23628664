"""Flight phases from physics, for logs without the autopilot's own land detector.

In the air = collective thrust well above its ground level, confirmed (where the log has a
position) by a height change: a vehicle on the ground with spinning motors does not climb.
Steady hover = in the air with low body rates, low speed and near-constant thrust.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Final

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from logtool.model import intervals as iv
from logtool.model.intervals import Intervals
from logtool.model.timebase import GridTooLargeError, interp_linear, percentile, uniform_grid

if TYPE_CHECKING:
    from logtool.model.flightlog import FlightLog

GRID_HZ: Final = 10.0           # phase decisions need no finer time resolution [Hz]
THRUST_SPAN_MIN: Final = 0.05   # thrust range [1] below which thrust tells nothing
CLIMB_MIN_M: Final = 0.5        # height change [m] that confirms a thrust-high span as flight
MIN_FLIGHT_S: Final = 1.0       # shorter thrust-high spans are not flights [s]
RUNNING_MIN: Final = 0.02       # mean motor command [1] above which motors run
HOVER_RATE_MAX: Final = 0.15    # body-rate norm [rad/s], 1 s mean
HOVER_SPEED_MAX: Final = 0.5    # speed [m/s], 1 s mean
HOVER_THRUST_STD_MAX: Final = 0.03  # thrust standard deviation [1] over 1 s
HOVER_MIN_S: Final = 2.0        # shortest steady-hover segment [s]
HOVER_THRUST_LEVEL: Final = 0.15  # thrust (1 s mean) within 15 % of the steady samples' median
WINGED: Final = frozenset({'vtol', 'fixed_wing'})
AIRBORNE_THRUST: Final = 0.2    # steady thrust [1] at or above this is hover, below: ground idle


def _grid(t0: float, t1: float) -> np.ndarray | None:
    try:
        return uniform_grid(t0, t1, GRID_HZ)
    except GridTooLargeError:
        return None


def _row_mean(values: np.ndarray) -> np.ndarray:
    """Mean |value| per row over finite columns; NaN where a row has none."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)  # all-NaN rows: NaN is the answer
        return np.nanmean(np.abs(values), axis=1)


def _on_grid(log: FlightLog, name: str, grid: np.ndarray) -> np.ndarray | None:
    """A channel's columns on the grid, (n, k), NaN outside its span; None if absent."""
    if not log.has(name):
        return None
    t, values = log.channels.times(name), log.channels.array(name)
    if np.all(t[1:] >= t[:-1]):  # a repeated time keeps its first sample
        first = np.r_[True, t[1:] != t[:-1]]
    else:
        first = np.zeros(len(t), dtype=bool)
        first[np.unique(t, return_index=True)[1]] = True
    if first.sum() < 2:
        return None
    t, values = t[first].astype(np.float64), values[first].astype(np.float64)
    out = np.empty((len(grid), values.shape[1]))
    for i in range(values.shape[1]):
        out[:, i] = interp_linear(t, values[:, i], grid)
    return out


def thrust_proxy(log: FlightLog, grid: np.ndarray) -> tuple[np.ndarray, str] | None:
    """Collective thrust on the grid in [0, 1] (setpoint, else mean motor, else rotor speed)."""
    sp = _on_grid(log, 'thrust_setpoint', grid)
    if sp is not None and np.isfinite(sp[:, 2]).any():
        return -sp[:, 2], 'thrust_setpoint'
    for name in ('motor', 'rotor_speed'):
        values = _on_grid(log, name, grid)
        if values is not None and np.isfinite(values).any():
            if not values.shape[1]:
                continue
            mean = _row_mean(values)
            top = np.nanmax(mean)
            return (mean / top if name == 'rotor_speed' and top > 0 else mean), name
    return None


def motors_running(log: FlightLog, end: float) -> Intervals | None:
    """When the motors ran (mean motor command or rotor speed above zero), or None if unknown."""
    grid = _grid(0.0, end)
    for name in ('motor', 'rotor_speed'):
        values = None if grid is None else _on_grid(log, name, grid)
        if values is None or not values.shape[1]:
            continue
        mean = _row_mean(values)
        level = RUNNING_MIN if name == 'motor' else RUNNING_MIN * np.nanmax(mean)
        return iv.runs(grid, np.nan_to_num(mean) > level, end)
    return None


def in_air_from_physics(log: FlightLog, end: float,
                        guard: Intervals | None) -> tuple[Intervals, str] | None:
    """In-air intervals from thrust and height, inside `guard` (armed/motors-running) if given."""
    grid = _grid(0.0, end)
    if grid is None or len(grid) < 2:
        return None
    thrust = thrust_proxy(log, grid)
    pos = _on_grid(log, 'position', grid)
    height = -pos[:, 2] if pos is not None and np.isfinite(pos[:, 2]).any() else None
    spans: Intervals | None = None
    what = ''
    if log.source.vehicle in WINGED:  # lift motors stop in forward flight: height decides
        thrust = None
    if thrust is not None:
        spans, what = _thrust_spans(grid, thrust, height, end)
    if spans is None and height is not None:
        ground = percentile(height, 2)
        aloft = np.nan_to_num(height, nan=ground) > ground + CLIMB_MIN_M
        spans = iv.drop_short(iv.runs(grid, aloft, end), MIN_FLIGHT_S)
        what = f'physics: height > {CLIMB_MIN_M} m above its lowest level'
    if spans is None:
        return None
    if guard is not None:
        spans = iv.intersect(spans, guard)
    return spans, what


def _thrust_spans(grid: np.ndarray, thrust: tuple[np.ndarray, str], height: np.ndarray | None,
                  end: float) -> tuple[Intervals, str]:
    """In-air spans from collective thrust, each confirmed by a height change where the log
    has one (a span already in the air at the log's start needs none).

    Thrust that varies switches at half its range; thrust that hardly varies is hover all
    through at AIRBORNE_THRUST or more, ground idle below it.
    """
    values, name = thrust
    lo, hi = percentile(values, [5, 90])
    if hi - lo >= THRUST_SPAN_MIN:
        level, what = lo + 0.5 * (hi - lo), f'physics: {name} above half its range'
    elif hi >= AIRBORNE_THRUST:
        level, what = 0.5 * hi, f'physics: {name} steady at a hover level ({hi:.2f})'
    else:
        return (), f'physics: {name} steady at ground level ({hi:.2f})'
    high = np.nan_to_num(values, nan=lo) > level
    spans = iv.drop_short(iv.bridge(iv.runs(grid, high, end), 0.5), MIN_FLIGHT_S)
    if height is not None:
        first = grid[np.isfinite(values)][0]
        spans = tuple(s for s in spans if s[0] <= first + 0.5
                      or _height_range(grid, height, s) >= CLIMB_MIN_M)
        what += f', height change >= {CLIMB_MIN_M} m'
    return spans, what


def _height_range(grid: np.ndarray, height: np.ndarray, span: tuple[float, float]) -> float:
    inside = (grid >= span[0]) & (grid <= span[1]) & np.isfinite(height)
    return float(np.ptp(height[inside])) if inside.any() else 0.0


def _rolling(x: np.ndarray, stat: str) -> np.ndarray:
    """Centred 1 s mean or standard deviation (ddof 1) over the finite samples of a window of
    GRID_HZ samples [i - 5, i + 4]; NaN where the window holds fewer than half finite ones
    (as pandas' rolling(10, center=True, min_periods=5))."""
    w = int(GRID_HZ)
    win = sliding_window_view(np.r_[np.full(w // 2, np.nan), x, np.full((w - 1) // 2, np.nan)],
                              w)
    n = np.isfinite(win).sum(axis=1)
    with np.errstate(invalid='ignore', divide='ignore'):
        mean = np.nansum(win, axis=1) / n
        out = mean if stat == 'mean' else np.sqrt(
            np.nansum((win - mean[:, None]) ** 2, axis=1) / (n - 1))
    return np.where(n >= w // 2, out, np.nan)


def hover_segments(log: FlightLog, in_air: Intervals) -> Intervals:
    """Steady-hover segments inside `in_air`: low rates, low speed, near-constant thrust."""
    if not in_air:
        return ()
    grid = _grid(in_air[0][0], in_air[-1][1])
    if grid is None or len(grid) < 2:
        return ()
    ok = iv.mask(in_air, grid)
    tests = 0
    gyro = _on_grid(log, 'gyro', grid)
    if gyro is not None:
        ok &= _rolling(np.linalg.norm(gyro, axis=1), 'mean') < HOVER_RATE_MAX
        tests += 1
    vel = _on_grid(log, 'velocity', grid)
    if vel is not None and np.isfinite(vel).any():
        # the components the estimator marked valid at some time (the importer NaNs the rest):
        # without a horizontal velocity estimate (no GPS or flow) the vertical speed alone
        used = np.isfinite(vel).any(axis=0)
        ok &= _rolling(np.linalg.norm(vel[:, used], axis=1), 'mean') < HOVER_SPEED_MAX
        tests += 1
    thrust = thrust_proxy(log, grid)
    if thrust is not None:
        ok &= _rolling(thrust[0], 'std') < HOVER_THRUST_STD_MAX
        # the thrust balancing the weight: near the median of the samples steady so far, not a
        # slow spool-up before lift-off (steady over 1 s, but at half the hover thrust); the
        # median of the steady samples, not of the whole flight, which a fault's saturated
        # commands would pull
        mean = _rolling(thrust[0], 'mean')
        cand = ok & np.isfinite(mean)
        if cand.any():
            level = float(np.median(mean[cand]))
            with np.errstate(invalid='ignore'):
                ok &= np.abs(mean - level) < HOVER_THRUST_LEVEL * level
    if not tests:
        return ()
    steady = iv.intersect(iv.runs(grid, ok, in_air[-1][1]), in_air)
    return iv.drop_short(steady, HOVER_MIN_S)
