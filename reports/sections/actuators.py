"""Actuators: motor commands, saturation, imbalance, hover throttle."""

from __future__ import annotations

from typing import Any

import numpy as np

from logtool.model import FlightLog, output_limits, resample, saturated
from reports.airborne import in_air, missing_channels, scope, shade
from reports.figures import COLORS, decimate, figure, to_svg
from reports.model import Figure, Finding, Section, Table
from reports.stats import nan_mean, nan_median

SAT_TOL = 0.01         # a command within this of the autopilot's limit is at it
HOVER_VZ = 0.3         # m/s: |vertical speed| below this is hover


def build(log: FlightLog, measured: dict[str, Any] | None = None
          ) -> tuple[Section, list[Finding]]:
    """Build the actuators section from the canonical 'motor' channel.

    `measured` is the flight analysis's actuator data (FlightAnalysis.actuators): where it
    holds the steady trim (its 'hover': the steady hover, else the steady level flight), the
    load split and the trim are those the findings state; else the whole in-air mean.
    """
    where = scope(log)
    if not log.has('motor'):  # a log with no flight says that first (its outputs may be idle)
        return Section('actuators', 'Actuators', missing=where.note if not where.usable else
                       missing_channels(log, 'no motor commands logged (actuator_motors/'
                                        'actuator_outputs, RCOUT, SERVO_OUTPUT_RAW)')), []
    motor_frame = log.channel('motor')
    motor = motor_frame.to_numpy()
    t = motor_frame.index.to_numpy()
    fly = in_air(log, t)
    findings: list[Finding] = []
    paragraphs: list[str] = []
    data: dict[str, object] = {'motors': motor.shape[1], 'flying_s': 0.0}
    if not where.usable or fly.sum() < 5:
        return Section('actuators', 'Actuators', missing=where.note if not where.usable else
                       'fewer than 5 motor samples in the air', figures=(_plot(log, t, motor),)), []
    dt = np.diff(t, append=t[-1])
    flying_s = float(dt[fly].sum()) if where.whole_log else log.phases.in_air_s
    m = motor[fly]
    limits = output_limits(log)
    sat = saturated(motor_frame, limits, tol=SAT_TOL)
    sat_high = sat['ceiling'].to_numpy()[fly].mean(axis=0)
    sat_low = sat['floor'].to_numpy()[fly].mean(axis=0)
    data['limits'] = {'floor': limits.floor.tolist(), 'ceiling': limits.ceiling.tolist(),
                      'idle': limits.idle.tolist(), 'thr_mdl_fac': limits.thr_mdl_fac,
                      'source': limits.source}
    mean = nan_mean(m, axis=0)
    rows = tuple((c, f'{mu:.3f}', f'{100 * hi:.1f} %', f'{100 * lo:.1f} %')
                 for c, mu, hi, lo in zip(motor_frame.columns, mean, sat_high, sat_low,
                                          strict=True))
    data |= {'flying_s': flying_s, 'mean_command': mean.tolist(),
             'saturated_high': sat_high.tolist(), 'saturated_low': sat_low.tolist()}
    until = (measured or {}).get('until_s')   # a critical event's time (failure, crash)
    before = fly & (t < until) if until is not None else fly
    hover = _hover_throttle(log, t, motor, before) if before.sum() >= 5 else None
    if hover is not None:
        data['hover_throttle'] = hover
        upto = '' if until is None else f' before {until:.1f} s'
        paragraphs.append(f'Hover throttle (mean command in steady hover, else while '
                          f'|v_z| < {HOVER_VZ} m/s, in the air{upto}): {hover:.3f}.')
        if hover > 0.7:
            findings.append(Finding(3, 'Reduce take-off weight or fit more thrust: hover '
                                    'throttle leaves too little control margin',
                                    f'hover throttle {hover:.2f} (> 0.7)', 'actuators'))
    active = np.isfinite(mean)
    if not active.any():
        return Section('actuators', 'Actuators', missing='no motor command is finite while '
                       'flying', figures=(_plot(log, t, motor),)), []
    # the trim the analysis measured (the findings' steady window, else where every rotor
    # lifts before a critical event); the whole in-air mean only without it
    steady = (measured or {}).get('hover')
    lifting = (measured or {}).get('lifting')
    got = steady or lifting
    if got is not None:
        load = np.asarray(got['mean_command'], dtype=np.float64)
        trim = dict(got['trim'], collective=got['collective']) if 'trim' in got else None
    else:
        load, trim = mean, trim_components(log, mean)
    if steady is not None:
        basis = f'{steady["seconds"]:.0f} s of {steady["basis"]}'
    else:
        basis = (('the time in the air' if until is None else
                  f'the time in the air before the critical event at {until:.1f} s')
                 + (f' with every rotor above {lifting["rotor_floor_share"]:.0%} of its range'
                    if lifting is not None else '')
                 + ' (no steady hover or level flight to trim on)')
    live = np.isfinite(load)
    if not live.any():
        load, live = mean, active
    spread = float((load[live].max() - load[live].min()) / load[live].mean())
    hardest = int(np.nanargmax(load))
    data['imbalance'] = float(spread)
    data['trim_basis'] = basis
    paragraphs.append(f'Over {basis}: motor {hardest + 1} works hardest ({load[hardest]:.3f} vs '
                      f'mean {nan_mean(load):.3f}; spread {100 * spread:.0f} %). '
                      + _imbalance_meaning(spread, trim is not None))
    if trim is not None:
        data['trim'] = trim
        paragraphs.append(_trim_meaning(trim))
    if spread > 0.1:
        evidence = (f'motor {hardest + 1} mean command {100 * spread:.0f} % above the '
                    'least-loaded motor in flight')
        axis = max(('roll', 'pitch', 'yaw'), key=lambda k: abs(trim[k])) if trim else None
        if axis == 'yaw':
            title = ('Check motor alignment (tilt) and the propellers of one spin direction: '
                     'the airframe holds a steady yaw torque')
        elif axis is not None:
            title = f'Move the centre of gravity: the {axis} trim carries the imbalance'
        else:
            title = f'Check motor {hardest + 1} and its propeller, and the centre of gravity'
        if axis is not None:
            evidence += f'; {axis} trim {100 * trim[axis]:+.1f} % of the collective'
        findings.append(Finding(2, title, evidence, 'actuators'))
    worst = float(sat_high.max())
    if worst > 0.02:
        k = int(np.argmax(sat_high))
        findings.append(Finding(3 if worst > 0.1 else 2, 'Lower the gains or the manoeuvre '
                                'aggressiveness: motors saturate', f'motor {k + 1} at its '
                                f'ceiling ({limits.ceiling[k]:.2f}) {100 * worst:.1f} % of the '
                                'time in the air', 'actuators'))
    ceiling = ', '.join(sorted({f'{c:.3g}' for c in limits.ceiling}))
    floor = ', '.join(sorted({f'{c:.3g}' for c in limits.floor}))
    paragraphs.insert(0, f'{motor.shape[1]} motors, {flying_s:.1f} s in the air. Saturation '
                      f'counts commands within {SAT_TOL} of the autopilot\'s own output range '
                      f'(ceiling {ceiling}, floor {floor}: {limits.source}) while in the air.')
    paragraphs.insert(0, where.note)
    return Section('actuators', 'Actuators', tuple(paragraphs),
                   (Table(('motor', 'mean command in the air', 'at ceiling', 'at floor'), rows),),
                   (_plot(log, t, motor),), data=data), findings


def _hover_throttle(log: FlightLog, t: np.ndarray, motor: np.ndarray,
                    fly: np.ndarray) -> float | None:
    """Median mean command in steady hover (phases.hover), else while |v_z| < HOVER_VZ."""
    steady = fly & log.phases.hover_mask(t)
    if steady.sum() >= 5:
        return float(nan_median(nan_mean(motor[steady], axis=1)))
    if not log.has('velocity'):
        return float(nan_median(nan_mean(motor[fly], axis=1)))
    vz = resample(log.channel('velocity')[['z']], t)['z'].to_numpy()
    hover = fly & (np.abs(vz) < HOVER_VZ)
    if hover.sum() < 5:
        return None
    return float(nan_median(nan_mean(motor[hover], axis=1)))


def trim_components(log: FlightLog, mean: np.ndarray) -> dict[str, float] | None:
    """Split the mean motor commands into collective, roll, pitch and yaw trim.

    mean_i = c + a_roll (-y_i / max|y|) + a_pitch (x_i / max|x|) + a_yaw s_i (s = +1 CCW) by
    least squares over the rotor layout the log's parameters give; each trim is a fraction of c
    (0.1: the outermost motors on that side command 10 % more than the collective).
    A positive roll trim means the left motors work harder (centre of gravity left), positive
    pitch the front ones (CG forward), positive yaw the CCW ones (yaw torque needed: tilted
    motors, frame twist, or weaker CW propellers). None when the layout is unknown.
    """
    from logtool.analysis.context import rotor_layout
    from logtool.analysis.rotor import split_trim

    coef = split_trim(rotor_layout(log, None, len(mean)), np.asarray(mean, dtype=float))
    if coef is None:
        return None
    c, roll, pitch, yaw = (float(v) for v in coef)
    return {'collective': c, 'roll': roll / c, 'pitch': pitch / c, 'yaw': yaw / c}


def _trim_meaning(trim: dict[str, float]) -> str:
    parts = []
    for axis, pos, neg in (('roll', 'left', 'right'), ('pitch', 'front', 'rear'),
                           ('yaw', 'counter-clockwise', 'clockwise')):
        share = trim[axis]
        side = pos if share > 0 else neg
        parts.append(f'{axis} {100 * share:+.1f} % ({side} motors harder)')
    worst = max(('roll', 'pitch', 'yaw'), key=lambda k: abs(trim[k]))
    meaning = {'roll': 'the centre of gravity is off to one side',
               'pitch': 'the centre of gravity is off fore or aft',
               'yaw': 'the airframe needs a steady yaw torque: tilted motors, a twisted frame, '
                      'or propellers of one spin direction weaker'}[worst]
    verdict = (f'the largest is {worst}: {meaning}.' if abs(trim[worst]) >= 0.03 else
               'all below 3 %: well trimmed.')
    return 'Trim split over the rotor layout: ' + ', '.join(parts) + f'; {verdict}'


def _imbalance_meaning(spread: float, split: bool) -> str:
    """What a load spread means; with the trim split known (`split`) that split says it."""
    if spread < 0.05:
        return 'The motors share the load evenly.'
    if split:
        return 'The trim split below says which axis carries it.'
    if spread < 0.1:
        return 'A mild imbalance: centre of gravity slightly off, or a yaw trim.'
    return ('A strong imbalance: the centre of gravity is off towards that motor, or its motor '
            'or propeller is weaker, or a motor is tilted (yaw trim).')


def _plot(log: FlightLog, t: np.ndarray, motor: np.ndarray) -> Figure:
    with figure() as (fig, ax):
        shade(ax[0], log)
        for i in range(motor.shape[1]):
            tt, y = decimate(t, motor[:, i])
            ax[0].plot(tt, y, color=COLORS[i % len(COLORS)], label=f'm{i + 1}')
        ax[0].set_ylabel('command [0-1]')
        ax[0].set_xlabel('time [s]')
        ax[0].legend(loc='upper right', ncol=min(motor.shape[1], 8))
        return Figure(to_svg(fig), 'Normalised motor commands (in the air: shaded).')
