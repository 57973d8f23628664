"""Tracking section: setpoint vs response per loop and axis, errors, step metrics.

The numbers are computed once per flight (logtool.analysis.model_tracking.tracking_loops, in
`analyse`); this section renders them.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from logtool.analysis.model_tracking import (
    LOOPS,
    MAX_GRID_HZ,
    Tracking,
    loop_grid,
    tracking_loops,
    unwrap,
)
from logtool.model import FlightLog
from reports.airborne import missing_channels, scope, shade
from reports.figures import COLORS, decimate, figure, to_svg
from reports.model import Figure, Finding, Section, Table

__all__ = ['LOOPS', 'MAX_GRID_HZ', 'build', 'loop_grid', 'unwrap']


def build(log: FlightLog, found: Tracking | None = None) -> tuple[Section, list[Finding]]:
    """Build the tracking section from the flight's loop tracking (computed here when not
    given) for whichever loops the log has setpoints for."""
    rows, figures, data, findings, step_rows = [], [], {}, [], []
    where = scope(log)
    if not where.usable:
        return Section('tracking', 'Tracking', missing=where.note), findings
    found = found if found is not None else tracking_loops(log)
    for loop, lt in found.loops.items():
        _, _, cols, axes, scale, unit, _, _, wrap = lt.spec
        data[loop] = {}
        for axis, entry in lt.entries.items():
            if 'rise_time_s' in entry:
                step_rows.append((loop, axis, str(entry['steps']),
                                  _cell(entry['rise_time_s'], '.3f'),
                                  _cell(100 * entry['overshoot'], '.0f', ' %'),
                                  _cell(entry['settling_time_s'], '.2f'), 'detected steps'))
            elif 'deconvolved' in entry:
                d = entry['deconvolved']
                step_rows.append((loop, axis, f'{lt.windows[axis]} windows',
                                  _cell(d['rise_time_s'], '.3f'),
                                  _cell(100 * d['overshoot'], '.0f', ' %'),
                                  _cell(d['settling_time_s'], '.2f'),
                                  f'deconvolution, spread ±{d["spread"]:.2f}'))
            data[loop][axis] = entry
            rows.append((loop, axis, f'{entry["rms_error"]:.3g} {unit}',
                         f'{entry["max_error"]:.3g} {unit}', str(entry['steps'])))
            overshoot = entry.get('overshoot', entry.get('deconvolved', {}).get('overshoot'))
            if loop == 'rate' and overshoot is not None and overshoot > 0.25:
                findings.append(Finding(2, f'Reduce {axis} rate P or raise D: the rate loop '
                                        'overshoots', f'{axis} rate overshoot '
                                        f'{100 * overshoot:.0f} % (target < 20 %)', 'tracking'))
        figures.append(_plot(log, loop, lt.grid, cols, axes, scale, unit, wrap))
    missing = found.missing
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


def _plot(log: FlightLog, loop: str, grid: pd.DataFrame, cols, axes, scale: float, unit: str,
          wrap: bool) -> Figure:
    with figure(len(cols)) as (fig, ax):
        for i, (col, axis) in enumerate(zip(cols, axes, strict=True)):
            sp, y = grid[f'sp.{col}'].to_numpy(), grid[f'y.{col}'].to_numpy()
            if wrap:
                sp, y = unwrap(sp), unwrap(y)
            t, sp, y = decimate(grid.index.to_numpy(), sp * scale, y * scale)
            a = ax[i]
            shade(a, log)
            a.plot(t, sp, color=COLORS[1], label='setpoint')
            a.plot(t, y, color=COLORS[0], label='response', alpha=0.8)
            a.set_ylabel(f'{axis} [{unit}]')
        ax[0].legend(loc='upper right', ncol=2)
        ax[-1].set_xlabel('time [s]')
        return Figure(to_svg(fig), f'{loop.capitalize()} loop: setpoint and response '
                      '(in the air: shaded; only that time is analysed).')
