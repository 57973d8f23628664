"""Controller settings: the rate-loop model of the flight, the autopilot's next parameters
(the `logtool tune` table), their predicted effect, and the design documents' controllers
(HOD/CFO/MCC, LADRC, INDI) set from the same per-axis model.

Everything is computed once per flight in logtool.analysis.model_control (the tuning plan of
logtool.tuning: rate_model -> validate_closed_loop -> recommend; the seed rule; the airframe
constants), in `analyse`; this section renders it.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from logtool.airframe import Airframe
from logtool.analysis.model_control import (
    AirframeConstants,
    ControllerSettings,
    controller_settings,
    seed_crossover,
    seed_settings,
)
from logtool.jsonutil import json_safe
from logtool.model import FlightLog
from logtool.tuning.plan import TuningPlan
from logtool.tuning.ranges import RANGES
from logtool.tuning.recommend import ATT_RATIO
from logtool.tuning.validate import highlighted_notes
from reports.airborne import missing_channels
from reports.model import Section, Table

__all__ = ['build', 'seed_crossover', 'seed_settings']


def _fmt(x: float | None, scale: float = 1.0, spec: str = '.3g') -> str:
    return '–' if x is None or not np.isfinite(x) else format(x * scale, spec)


def _model_table(plan: TuningPlan) -> Table:
    val = (plan.validation or {}).get('axes', {})
    rows = []
    for axis, a in plan.model.axes.items():  # type: ignore[union-attr]
        v = val.get(axis) or {}
        rows.append((axis, f'{_fmt(a.b)} ± {_fmt(a.b_se, spec=".2g")}',
                     f'{_fmt(a.delay_s, 1e3, ".1f")} ± {_fmt(a.delay_se, 1e3, ".1f")}',
                     f'{_fmt(a.tau_s, 1e3, ".1f")} ± {_fmt(a.tau_se, 1e3, ".1f")}',
                     _fmt(a.r2, spec='.2f'), _fmt(v.get('r2'), spec='.2f'),
                     _fmt(v.get('r2_setpoint_only'), spec='.2f'),
                     _fmt(v.get('aliased_share'), 100.0, '.0f'),
                     'yes' if a.identifiable else 'no', a.reason or ''))
    return Table(('axis', 'b [rad/s² per unit]', 'delay [ms]', 'lag [ms]', 'fit R²',
                  'closed-loop R²', 'R² setpoint only', 'aliased vibration [%]', 'identified',
                  'note'), tuple(rows),
                 'Rate-loop model dω/dt = b·lag(u)(t − delay) + bias, from '
                 f'{plan.model.command_source}.')  # type: ignore[union-attr]


def _proposal_table(plan: TuningPlan) -> Table:
    rows = []
    for p in plan.recommendation.proposals:  # type: ignore[union-attr]
        lo, hi, unit, _ = RANGES.get(p.name, (None, None, '', ''))
        rng = f'{_fmt(lo, spec="g")} … {_fmt(hi, spec="g") if hi is not None else "∞"}'
        rows.append((p.name, f'{p.current:.4g}', f'{p.proposed:.4g}' + (' *' if p.changed else ''),
                     f'{rng} {unit}', p.rule))
    return Table(('parameter', 'current', 'proposed', 'documented range', 'rule'), tuple(rows),
                 'Next parameters to fly (* = changed); `logtool tune LOG -o next.params|.parm` '
                 'writes the same values.')


def _predicted_table(plan: TuningPlan) -> Table:
    rows = []
    for axis, d in plan.recommendation.predicted.items():  # type: ignore[union-attr]
        for which in ('current', 'proposed'):
            f = d.get(which)
            if f is None:
                continue
            rows.append((axis, which, _fmt(f.crossover_rad_s, spec='.1f'),
                         _fmt(f.phase_margin_deg, spec='.0f'), _fmt(f.gain_margin_db, spec='.1f'),
                         _fmt(f.noise_gain, spec='.3g'), _fmt(f.rise_s, 1e3, '.0f'),
                         _fmt(f.overshoot, 100, '.0f')))
    return Table(('axis', 'gains', 'crossover [rad/s]', 'phase margin [deg]', 'gain margin [dB]',
                  'noise gain [1 per rad/s]', 'rise 10–90 % [ms]', 'overshoot [%]'), tuple(rows),
                 'Predicted on the identified plant (frequency response with the autopilot\'s '
                 'filters; step of 0.5 rad/s flown by the closed-loop kernel).')


def _seed_table(seeds: Mapping[str, Mapping[str, float]]) -> Table:
    rows = []
    for axis, s in seeds.items():
        rows.append((axis, f'b = {s["b"]:.4g}, d = {1e3 * s["delay_s"]:.1f} ms, '
                     f'τ = {1e3 * s["tau_s"]:.1f} ms → ω_c = {s["w_c"]:.1f} rad/s',
                     f'a_h = ω_c/2 = {s["hod_a_h"]:.1f}', f'a_c = min(ω_c/4, 0.15/τ) = '
                     f'{s["cfo_a_c"]:.2f}', f'c = ω_c/{ATT_RATIO:g} = {s["mcc_c"]:.2f} '
                     f'(k_p = {s["mcc_c"] ** 2:.1f}, k_d = {2 * s["mcc_c"]:.2f}), b = {s["b"]:.4g}',
                     f'b0 = {s["b"]:.4g}, ω_c = {s["ladrc_w_c"]:.2f}, ω_o = '
                     f'min(3ω_c, ω_c,rate) = {s["ladrc_w_o"]:.2f}',
                     f'G = {s["b"]:.4g} rad/s² per unit, actuator τ = {1e3 * s["tau_s"]:.1f} ms '
                     f'+ {1e3 * s["delay_s"]:.1f} ms, K_ω = ω_c/2 = {s["indi_gain"]:.1f}'))
    return Table(('axis', 'model used', 'HOD', 'CFO', 'MCC', 'LADRC / MC-LADRC', 'INDI'),
                 tuple(rows), 'Design documents\' controllers set from the per-axis model '
                 '(normalised command units; no airframe constants).')


def _airframe_part(frame: Airframe | None, sources: Mapping[str, str],
                   c: AirframeConstants | None) -> tuple[list[Table], list[str], dict]:
    if frame is None or c is None:
        return [], [], {}
    ts = c.data['tau_sigma']
    src = ', '.join(f'{k} ({sources.get(k, "airframe file")})' for k in ('c_T', 'c_M', 'C_r'))
    rows = (('th2s [1/N]', f'{ts["th2s"]:.4g}', f'{ts["th2s"] / c.k_lin:.4g}'),
            ('τx2s = τy2s [1/(N m)]', f'{ts["tx2s"]:.4g}', f'{ts["tx2s"] / c.k_lin:.4g}'),
            ('τz2s [1/(N m)]', f'{ts["tz2s"]:.4g}', f'{ts["tz2s"] / c.k_lin:.4g}'))
    effect = c.effectiveness
    rows_indi = tuple((f'm{j + 1}', *(f'{effect[i, j]:.4g}' for i in range(3)))
                      for j in range(effect.shape[1]))
    tables = [Table(('constant', 'eq. 3-37', 'at hover'), rows,
                    f'τ–Σ conversion gains of the identified airframe ({src}).'),
              Table(('motor', 'roll [rad/s² per unit]', 'pitch', 'yaw'), rows_indi,
                    'INDI per-motor effectiveness at hover from the identified airframe.')]
    text = [f'Identified airframe: hover rotor speed {c.hover_speed:.0f} rad/s; linearised at '
            f'hover the torque per unit Σ is k = 2ω_h/C_r = {c.k_lin:.2f} times the eq. 3-37 '
            'value.']
    return tables, text, c.data


def build(log: FlightLog, frame: Airframe | None = None,
          sources: Mapping[str, str] | None = None,
          settings: ControllerSettings | None = None) -> Section:
    """Build the controller-settings section of a flight from its controller analysis
    (computed here when not given, with the gyro noise peaks as `logtool tune` uses them)."""
    title = 'Controller settings'
    if settings is None:
        from logtool.analysis.model_noise import noise_spectra

        settings = controller_settings(log, noise_spectra(log).gyro_peaks(), frame, sources)
    plan = settings.plan
    air_tables, air_text, air_data = _airframe_part(frame, settings.sources, settings.airframe)
    if plan.model is None or plan.recommendation is None:
        if not air_tables:
            return Section('controller', title, missing=missing_channels(
                log, f'no rate-loop model: {plan.error}'))
        return Section('controller', title, (f'No rate-loop model: {plan.error}.', *air_text),
                       tuple(air_tables), data=air_data)
    rec = plan.recommendation
    seeds = settings.seeds
    paragraphs = [
        f'Rate-loop model from {plan.model.in_air_s:.0f} s in the air at '
        f'{plan.model.rate_hz:.0f} Hz; closed-loop validation: the {rec.autopilot} rate '
        'controller with the log\'s gains flown on the model along the logged setpoints '
        f'(R² target {(plan.validation or {}).get("target_r2", 0.8):g} on roll and pitch before '
        'any gain is changed).',
        'Design rules (choices): ' + ' '.join(f'({i + 1}) {r}' for i, r in enumerate(rec.rules)),
        *rec.notes,
        *highlighted_notes(plan.validation),
        *air_text]
    if seeds:
        paragraphs.append('Seed controllers: ω_c from atan(ω_c τ) + ω_c d = 45° on each axis\'s '
                          f'identified delay and lag; angle loops at ω_c/{ATT_RATIO:g}.')
    tables = [_model_table(plan), _proposal_table(plan), _predicted_table(plan)]
    if seeds:
        tables.append(_seed_table(seeds))
    tables.extend(air_tables)
    data = {**air_data, 'tuning': json_safe(plan.to_dict()), 'seed_controllers': seeds}
    return Section('controller', title, tuple(paragraphs), tuple(tables), data=data)
