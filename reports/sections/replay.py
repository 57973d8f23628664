"""Replay section: the autopilot's own rate controller replayed open loop (fidelity); the torque
the logged command does not explain (observers on what was applied); what-if flights of every
stack on the rate-loop plant identified from this log, with that disturbance injected, next to
the flight as flown; and the 6-DOF closed loop on the airframe model when there is one."""

from __future__ import annotations

import numpy as np

from logtool.airframe import Airframe
from logtool.analysis.runs import CLOSED_LOOP_MAX_S, ReplayRuns, run_replays
from logtool.model import FlightLog
from logtool.replay import ReplayResult
from reports.airborne import missing_channels, scope
from reports.figures import COLORS, decimate, figure, to_svg
from reports.model import Figure, Finding, Section, Table


def _fmt(value: float | None, spec: str = '.3f') -> str:
    return '-' if value is None else format(value, spec)


def build(log: FlightLog, airframe: Airframe | None,
          runs: ReplayRuns | None = None) -> tuple[Section, list[Finding]]:
    """Build the replay section from the analysis' replay runs (run here when None:
    logtool.analysis.runs.run_replays).

    A log that holds no flight (never armed, never left the ground) has no tracking to replay:
    the section says so instead of reporting ground-time numbers as flight metrics.
    """
    where = scope(log)
    if not where.usable:
        return Section('replay', 'Replay', missing=where.note), []
    runs = runs if runs is not None else run_replays(log, airframe)
    paragraphs, tables, figures, data, findings = [], [], [], {}, []
    result, why = runs.open_loop, runs.open_why
    if result is not None:
        metrics = result.metrics()
        data['open_loop'] = {'controller': result.controller, 'axes': metrics,
                             'notes': list(result.notes)}
        rows = tuple((axis, _fmt(m['fidelity_r2']), _fmt(m['fidelity_nrmse']),
                      _fmt(m['rms_error'], '.4g')) for axis, m in metrics.items())
        tables.append(Table(('axis', 'fidelity R²', 'NRMSE', 'RMS rate error [rad/s]'), rows,
                            f'{result.controller} rate controller replayed open loop with the '
                            "log's own gains and filters against its logged output."))
        paragraphs += [f'Open-loop note: {n}' for n in result.notes]
        if any(ax.logged is not None for ax in result.axes.values()):
            figures.append(_fidelity_plot(result))
        low = [a for a, m in metrics.items()
               if m['fidelity_r2'] is not None and m['fidelity_r2'] < 0.9]
        if low:
            paragraphs.append(f'Fidelity below R² 0.9 on {", ".join(low)}: the replayed '
                              'controller does not fully explain the logged output (unlogged '
                              'filter state, low logging rate or a firmware difference).')
    else:
        paragraphs.append(f'Open-loop replay not possible: {why}.')
    w = runs.what_if
    if w is None and runs.what_if_why:
        paragraphs.append(f'What-if flights not run: {runs.what_if_why}.')
    if w is not None:
        from reports.sections.replay_whatif import what_if_parts

        w_tables, w_figures, w_paragraphs, w_data = what_if_parts(w)
        tables += w_tables
        figures += w_figures
        paragraphs += w_paragraphs
        data.update(w_data)
    paragraphs += list(runs.notes)
    closed = _distinct(dict(runs.closed), paragraphs)
    if closed:
        data['closed_loop'] = {k: r.metrics() for k, r in closed.items()}
        rows = []
        for name, r in closed.items():
            m = r.metrics()
            rows.append((name, *(f'{np.degrees(m[a]["rms_error"]):.2f} / '
                                 f'{np.degrees(m[a]["max_error"]):.2f}'
                                 for a in ('roll', 'pitch', 'yaw'))))
        tables.append(Table(('stack', 'roll RMS / peak [deg]', 'pitch', 'yaw'), tuple(rows),
                            'Closed loop on the 6-DOF airframe model, following the flight\'s '
                            f'attitude setpoints (first {CLOSED_LOOP_MAX_S:.0f} s).'))
        figures.append(_closed_plot(closed))
        best = min(closed, key=lambda k: closed[k].metrics()['roll']['rms_error'] or np.inf)
        data['closed_loop_best'] = best
    if result is None and not closed and w is None:
        return Section('replay', 'Replay', tuple(paragraphs), missing=missing_channels(
            log, 'neither an open-loop nor a closed-loop replay could run')), []
    return Section('replay', 'Replay', tuple(paragraphs), tuple(tables), tuple(figures),
                   data=data), findings


def _distinct(closed: dict[str, ReplayResult], paragraphs: list[str]) -> dict[str, ReplayResult]:
    """Drop MC-LADRC where it is LADRC exactly (no known disturbance in that simulation)."""
    a, b = closed.get('ladrc'), closed.get('mc-ladrc')
    if a is not None and b is not None and np.array_equal(a.axes['roll'].error,
                                                          b.axes['roll'].error):
        paragraphs.append('6-DOF closed loop: MC-LADRC equals LADRC there (the simulation '
                          'injects no known disturbance for its w0), so only LADRC is listed.')
        return {k: v for k, v in closed.items() if k != 'mc-ladrc'}
    return closed


def _fidelity_plot(result: ReplayResult) -> Figure:
    axes = [a for a, ax in result.axes.items() if ax.logged is not None]
    with figure(max(len(axes), 1)) as (fig, ax):
        for i, axis in enumerate(axes):
            a = result.axes[axis]
            t, logged, replayed = decimate(result.t, a.logged, result.outputs[a.output])
            ax[i].plot(t, logged, color=COLORS[0], label='logged')
            ax[i].plot(t, replayed, color=COLORS[1], label='replayed', alpha=0.8)
            ax[i].set_ylabel(f'{axis} output [-]')
        ax[0].legend(loc='upper right', ncol=2)
        ax[-1].set_xlabel('time [s]')
        return Figure(to_svg(fig), 'Rate-controller output: logged vs replayed open loop.')


def _closed_plot(closed: dict[str, ReplayResult]) -> Figure:
    with figure(3) as (fig, ax):
        for j, axis in enumerate(('roll', 'pitch', 'yaw')):
            for k, (name, r) in enumerate(closed.items()):
                t, err = decimate(r.t, np.degrees(r.axes[axis].error))
                ax[j].plot(t, err, color=COLORS[k], label=name)
            ax[j].set_ylabel(f'{axis} error [deg]')
        ax[0].legend(loc='upper right', ncol=len(closed))
        ax[-1].set_xlabel('time [s]')
        return Figure(to_svg(fig), 'Closed-loop attitude tracking error per stack.')
