"""Tracking section: setpoint vs response per loop and axis, errors, step metrics."""

from __future__ import annotations

import numpy as np
import pandas as pd

from logtool.model import FlightLog, align, median_rate
from reports.airborne import in_air, missing_channels, scope, shade
from reports.figures import COLORS, decimate, figure, to_svg
from reports.model import Figure, Finding, Section, Table
from reports.stats import nan_median
from reports.tracking import deconvolved_step, detect_steps, step_metrics, tracking_errors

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


def loop_grid(log: FlightLog, sp_name: str, y_name: str) -> pd.DataFrame:
    """Setpoint and response of one loop on one uniform grid (at most 250 Hz)."""
    sp, y = log.channel(sp_name), log.channel(y_name)
    rates = [median_rate(f.index.to_numpy()) for f in (sp, y)]
    rate = min(MAX_GRID_HZ, max(np.nan_to_num(rates, nan=1.0)))
    return align({'sp': sp, 'y': y}, rate_hz=rate)


def unwrap(angle: np.ndarray) -> np.ndarray:
    """Unwrap an angle series [rad] over its finite samples; NaN stays NaN."""
    out = angle.copy()
    ok = np.isfinite(angle)
    out[ok] = np.unwrap(angle[ok])
    return out


def build(log: FlightLog) -> tuple[Section, list[Finding]]:
    """Build the tracking section from whichever loops the log has setpoints for."""
    rows, figures, data, missing, findings = [], [], {}, [], []
    step_rows = []
    where = scope(log)
    if not where.usable:
        return Section('tracking', 'Tracking', missing=where.note), findings
    for loop, (sp_name, y_name, cols, axes, scale, unit, min_step, hold, wrap) in LOOPS.items():
        if not (log.has(sp_name) and log.has(y_name)):
            missing.append(f'{loop} ({sp_name if not log.has(sp_name) else y_name} absent)')
            continue
        full = loop_grid(log, sp_name, y_name)
        grid = full.copy()
        grid.loc[~in_air(log, grid.index.to_numpy())] = np.nan  # ground time is not tracking
        if len(grid) < 10 or grid.notna().all(axis=1).sum() < 10:
            missing.append(f'{loop} (setpoint and response do not overlap in the air)')
            continue
        t = grid.index.to_numpy()
        rate = median_rate(t)
        data[loop] = {}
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
                entry |= {'rise_time_s': float(nan_median([s.rise_time for s in steps])),
                          'overshoot': float(nan_median([s.overshoot for s in steps])),
                          'settling_time_s': float(nan_median([s.settling_time for s in steps]))}
                step_rows.append((loop, axis, str(len(steps)), _cell(entry['rise_time_s'], '.3f'),
                                  _cell(100 * entry['overshoot'], '.0f', ' %'),
                                  _cell(entry['settling_time_s'], '.2f'), 'detected steps'))
            elif loop in {'rate', 'attitude'} and rate >= 50:
                est = deconvolved_step(sp, y, rate)
                if est is not None:
                    entry['deconvolved'] = _summarise(est)
                    d = entry['deconvolved']
                    step_rows.append((loop, axis, f'{est.windows} windows',
                                      _cell(d['rise_time_s'], '.3f'),
                                      _cell(100 * d['overshoot'], '.0f', ' %'),
                                      _cell(d['settling_time_s'], '.2f'),
                                      f'deconvolution, spread ±{d["spread"]:.2f}'))
            data[loop][axis] = entry
            rows.append((loop, axis, f'{entry["rms_error"]:.3g} {unit}',
                         f'{entry["max_error"]:.3g} {unit}', str(len(steps))))
            overshoot = entry.get('overshoot', entry.get('deconvolved', {}).get('overshoot'))
            if loop == 'rate' and overshoot is not None and overshoot > 0.25:
                findings.append(Finding(2, f'Reduce {axis} rate P or raise D: the rate loop '
                                        'overshoots', f'{axis} rate overshoot '
                                        f'{100 * overshoot:.0f} % (target < 20 %)', 'tracking'))
        figures.append(_plot(log, loop, full, cols, axes, scale, unit, wrap))
    paragraphs = [where.note,
                  'Errors are setpoint minus response over the in-air time both are logged. Step '
                  'metrics come from detected setpoint steps (10-90 % rise, 5 % settling band); '
                  'where the log has no clean steps the rate and attitude step responses are '
                  'estimated by Wiener deconvolution of the response against the setpoint over '
                  '2 s windows, with the spread across windows as the confidence.']
    if not rows:
        return Section('tracking', 'Tracking', missing=missing_channels(
            log, 'no loop has both a setpoint and a response: ' + '; '.join(missing))), findings
    if missing:
        paragraphs.append('Not analysed: ' + '; '.join(missing) + '.')
    tables = [Table(('loop', 'axis', 'RMS error', 'peak error', 'steps'), tuple(rows))]
    if step_rows:
        tables.append(Table(('loop', 'axis', 'from', 'rise time [s]', 'overshoot',
                             'settling [s]', 'method'), tuple(step_rows)))
    return Section('tracking', 'Tracking', tuple(paragraphs), tuple(tables), tuple(figures),
                   data=data), findings


def _cell(value: float, spec: str, unit: str = '') -> str:
    """Table cell of a step metric: '-' where the steps do not determine it (NaN)."""
    return format(value, spec) + unit if np.isfinite(value) else '-'


def _summarise(est: object) -> dict[str, float]:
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


def _plot(log: FlightLog, loop: str, grid: pd.DataFrame, cols, axes, scale: float, unit: str,
          wrap: bool) -> Figure:
    with figure(len(cols)) as (fig, ax):
        for i, (col, axis) in enumerate(zip(cols, axes, strict=True)):
            sp, y = grid[f'sp.{col}'].to_numpy(), grid[f'y.{col}'].to_numpy()
            if wrap:
                sp, y = unwrap(sp), unwrap(y)
            t, sp, y = decimate(grid.index.to_numpy(), sp * scale, y * scale)
            a = ax[i][0]
            shade(a, log)
            a.plot(t, sp, color=COLORS[1], label='setpoint')
            a.plot(t, y, color=COLORS[0], label='response', alpha=0.8)
            a.set_ylabel(f'{axis} [{unit}]')
        ax[0][0].legend(loc='upper right', ncol=2)
        ax[-1][0].set_xlabel('time [s]')
        return Figure(to_svg(fig), f'{loop.capitalize()} loop: setpoint and response '
                      '(in the air: shaded; only that time is analysed).')
