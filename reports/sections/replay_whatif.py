"""Replay section parts: the unexplained torque (observers on what was applied) and the what-if
table of every stack on the identified rate-loop plant (logtool.replay.whatif)."""

from __future__ import annotations

from typing import Any

import numpy as np

from logtool.replay import WhatIf
from logtool.replay.plant import AXES
from logtool.replay.whatif_results import whatif_data
from reports.figures import COLORS, decimate, figure, to_svg
from reports.model import Figure, Table

MC_LADRC_REASON = ('MC-LADRC differs from LADRC because it is given the known part of the '
                   'disturbance as w0 (the reconstructed unexplained torque low-passed at '
                   '0.5 Hz: trim, CG offset, slow wind) and cancels it in the law and in its '
                   'observer at once; LADRC\'s LESO must first estimate it, with a lag of about '
                   '3 / omega_o.')


def _cell(v: float | None, scale: float = 1.0, spec: str = '.2f') -> str:
    return '-' if v is None else format(v * scale, spec)


def what_if_parts(w: WhatIf) -> tuple[list[Table], list[Figure], list[str], dict[str, Any]]:
    """Tables, figures, paragraphs and JSON data of the what-if flights."""
    deg = float(np.degrees(1.0))
    rows = []
    for name, m in w.rows():
        cells = [name]
        cells.extend(f'{_cell(m[a]["rms_error"], deg)} / {_cell(m[a]["max_error"], deg)}'
                     for a in AXES)
        cells.append(' / '.join(_cell(m[a]['effort_rms'], 1.0, '.3f') for a in AXES))
        cells.append(' / '.join(_cell(m[a]['saturation_s'], 1.0, '.1f') for a in AXES))
        cells.append(' / '.join(_cell(m[a].get('rate_r2'), 1.0, '.2f') for a in AXES))
        rows.append(tuple(cells))
    table = Table(('stack', 'roll RMS / peak [deg/s]', 'pitch', 'yaw',
                   'effort RMS r/p/y [norm. torque]', 'saturated r/p/y [s]',
                   'rate R² vs logged r/p/y'), tuple(rows),
                  'What-if flights: each stack closed loop on the rate-loop plant identified '
                  'from this log, tracking the logged rate setpoint with the reconstructed '
                  'disturbance injected; "as flown" is the logged tracking. The autopilot row '
                  '(its own gains) validates the model through its rate R².')
    p = w.plant.as_table()
    plant_rows = tuple((a, f'{p[a]["b"]:.1f}', f'{p[a]["delay_s"] * 1e3:.0f}',
                        f'{p[a]["tau_s"] * 1e3:.0f}', _cell(p[a]['r2'])) for a in AXES)
    plant_table = Table(('axis', 'b [rad/s² per unit]', 'delay [ms]', 'lag tau [ms]', 'fit R²'),
                        plant_rows, f'Identified rate-loop plant ({w.plant.source}).')
    trim = w.disturbance.trim()
    peaks = []
    for j in range(len(AXES)):
        f, psd = w.disturbance.spectrum(j)
        peaks.append(float(f[1 + int(np.argmax(psd[1:]))]) if len(f) > 2 else None)
    spikes = w.disturbance.spikes()
    u_rows = tuple((a, f'{trim[a]["accel_rad_s2"]:.3f}', f'{trim[a]["command"]:.4f}',
                    _cell(trim[a]['torque_nm'], 1.0, '.4f'), _cell(peaks[j], 1.0, '.1f'),
                    str(sum(1 for s in spikes if s[1] == a))) for j, a in enumerate(AXES))
    u_table = Table(('axis', 'trim [rad/s²]', 'trim [norm. torque]', 'trim [N m]',
                     'spectral peak [Hz]', 'spikes'), u_rows,
                    'Unexplained torque: CFO (000) and LESO (001) run open loop on the logged '
                    'rates and the applied command; in-air mean = trim (roll/pitch: CG offset, '
                    'yaw: torque imbalance), spectrum = wind and vibration, spikes = impacts.')
    paragraphs = [f'What-if gains, {k}: {f.rule}.' for k, f in w.flights.items()]
    if 'mc-ladrc' in w.flights:
        paragraphs.append(MC_LADRC_REASON)
    paragraphs += [f'What-if note: {n}.' for n in w.notes]
    if spikes:
        paragraphs.append('Unexplained-torque spikes (possible impacts) at '
                          + ', '.join(f'{t:.1f} s ({a})' for t, a, _ in spikes[:8]) + '.')
    figures = [_torque_plot(w), _whatif_plot(w)]
    data = {'what_if': whatif_data(w)}
    return [plant_table, table, u_table], figures, paragraphs, data


def _torque_plot(w: WhatIf) -> Figure:
    d = w.disturbance
    with figure(3) as (fig, ax):
        for j, a in enumerate(AXES):
            t, y, yl = decimate(d.t, d.accel[:, j], d.accel_leso[:, j])
            ax[j].plot(t, y, color=COLORS[0], label='CFO')
            ax[j].plot(t, yl, color=COLORS[1], label='LESO', alpha=0.7)
            ax[j].set_ylabel(f'{a} [rad/s²]')
        ax[0].legend(loc='upper right', ncol=2)
        ax[-1].set_xlabel('time [s]')
        return Figure(to_svg(fig), 'Unexplained angular acceleration per axis (divide by b for '
                      'the normalised torque, multiply by J for N m).')


def _whatif_plot(w: WhatIf) -> Figure:
    with figure(3) as (fig, ax):
        for j, a in enumerate(AXES):
            t, sp, g = decimate(w.t, w.setpoint[:, j], w.gyro[:, j])
            ax[j].plot(t, sp, color='#000000', label='setpoint', lw=0.8)
            ax[j].plot(t, g, color=COLORS[7], label='as flown', lw=0.8)
            for k, (name, f) in enumerate(w.flights.items()):
                tt, om = decimate(w.t, f.omega[:, j])
                ax[j].plot(tt, om, color=COLORS[k % 7], label=name, lw=0.8, alpha=0.8)
            ax[j].set_ylabel(f'{a} rate [rad/s]')
        ax[0].legend(loc='upper right', ncol=4)
        ax[-1].set_xlabel('time [s]')
        return Figure(to_svg(fig), 'What-if flights: body rates of each stack on the model.')
