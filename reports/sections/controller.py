"""Controller settings: the rate-loop model of the flight, the autopilot's next parameters
(the `logtool tune` table), their predicted effect, and the design documents' controllers
(HOD/CFO/MCC, LADRC, INDI) set from the same per-axis model.

Everything comes from logtool.tuning (rate_model -> validate_closed_loop -> recommend). The seed
controllers use the identified b [rad/s^2 per unit command], delay d and lag tau of each axis
and one crossover rule (a design choice): the rate-loop crossover w_c is where the plant's delay
and lag cost 45 deg (atan(w tau) + w d = pi/4), leaving 45 deg of phase margin for an integrator-
free loop; the angle loop runs at w_c / 4. Where an identified airframe is available, the
tau-Sigma constants of 000 eq. 3-37 and the INDI per-motor effectiveness follow from it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from scipy import optimize

from logtool.airframe import Airframe
from logtool.control.mixer import tau_sigma_gains
from logtool.model import FlightLog
from logtool.sim.output import json_safe
from logtool.sim.rotors import hover_speed
from logtool.tuning.plan import TuningPlan, tuning_plan
from logtool.tuning.ranges import RANGES
from logtool.tuning.recommend import ATT_RATIO
from reports.model import Section, Table

NEEDED = ('J_xx', 'J_yy', 'J_zz', 'c_T', 'c_M', 'C_r', 'w_b', 'T_m')
PHASE_BUDGET = math.pi / 4     # plant phase (delay + lag) allowed at the seed crossover


def seed_crossover(delay: float, tau: float) -> float:
    """w [rad/s] where atan(w tau) + w delay = pi/4 (the seed controllers' rule)."""
    f = lambda w: math.atan(w * tau) + w * delay - PHASE_BUDGET  # noqa: E731
    hi = 1.0
    while f(hi) < 0 and hi < 1e4:
        hi *= 2
    return float(optimize.brentq(f, 1e-6, hi)) if f(hi) > 0 else hi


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
                     'yes' if a.identifiable else 'no', a.reason or ''))
    return Table(('axis', 'b [rad/s² per unit]', 'delay [ms]', 'lag [ms]', 'fit R²',
                  'closed-loop R²', 'R² setpoint only', 'identified', 'note'), tuple(rows),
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


def seed_settings(plan: TuningPlan) -> dict[str, dict[str, float]]:
    """MCC (HOD/CFO), LADRC and INDI settings per identified axis, with the numbers used."""
    out = {}
    for axis, a in plan.model.axes.items():  # type: ignore[union-attr]
        if not a.identifiable or a.b is None:
            continue
        d, tau, b = float(a.delay_s or 0.0), float(a.tau_s or 0.0), float(a.b)
        wc = seed_crossover(d, tau)
        watt = wc / ATT_RATIO
        a_c = min(wc / 4.0, 0.15 / tau) if tau > 0 else wc / 4.0
        out[axis] = {'b': b, 'delay_s': d, 'tau_s': tau, 'w_c': wc, 'w_att': watt,
                     'mcc_c': watt, 'hod_a_h': wc / 2.0, 'cfo_a_c': a_c,
                     'ladrc_w_c': watt, 'ladrc_w_o': min(3.0 * watt, wc),
                     'indi_gain': wc / 2.0}
    return out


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
                   ) -> tuple[list[Table], list[str], dict]:
    if frame is None or frame.missing(NEEDED):
        return [], [], {}
    J = np.array([frame.J_xx, frame.J_yy, frame.J_zz], dtype=float)
    c_T, c_M, C_r, T_m = (float(v) for v in (frame.c_T, frame.c_M, frame.C_r, frame.T_m))
    w_h = hover_speed(frame)
    k_lin = 2.0 * w_h / C_r
    ts = tau_sigma_gains(c_T, c_M, C_r, frame.arm_length)
    src = ', '.join(f'{k} ({sources.get(k, "airframe file")})' for k in ('c_T', 'c_M', 'C_r'))
    rows = (('th2s [1/N]', f'{ts.th2s:.4g}', f'{ts.th2s / k_lin:.4g}'),
            ('τx2s = τy2s [1/(N m)]', f'{ts.tx2s:.4g}', f'{ts.tx2s / k_lin:.4g}'),
            ('τz2s [1/(N m)]', f'{ts.tz2s:.4g}', f'{ts.tz2s / k_lin:.4g}'))
    effect = _indi_effectiveness(frame, J, w_h)
    rows_indi = tuple((f'm{j + 1}', *(f'{effect[i, j]:.4g}' for i in range(3)))
                      for j in range(effect.shape[1]))
    tables = [Table(('constant', 'eq. 3-37', 'at hover'), rows,
                    f'τ–Σ conversion gains of the identified airframe ({src}).'),
              Table(('motor', 'roll [rad/s² per unit]', 'pitch', 'yaw'), rows_indi,
                    'INDI per-motor effectiveness at hover from the identified airframe.')]
    text = [f'Identified airframe: hover rotor speed {w_h:.0f} rad/s; linearised at hover the '
            f'torque per unit Σ is k = 2ω_h/C_r = {k_lin:.2f} times the eq. 3-37 value.']
    wc = min(15.0, 0.6 / T_m)
    data = {'tau_sigma': {'th2s': ts.th2s, 'tx2s': ts.tx2s, 'ty2s': ts.ty2s, 'tz2s': ts.tz2s,
                          'hover_linearisation_factor': k_lin},
            'b': {'roll': 1 / J[0], 'pitch': 1 / J[1], 'yaw': 1 / J[2], 'x': 1 / frame.mass,
                  'y': 1 / frame.mass, 'z': -1 / frame.mass},
            'bandwidth_rad_s': wc, 'indi_effectiveness': effect.tolist(),
            'sources': dict(sources)}
    return tables, text, data


def build(log: FlightLog, frame: Airframe | None = None,
          sources: Mapping[str, str] | None = None) -> Section:
    """Build the controller-settings section of a flight."""
    title = 'Controller settings'
    plan = tuning_plan(log)
    air_tables, air_text, air_data = _airframe_part(frame, sources or {})
    if plan.model is None or plan.recommendation is None:
        if not air_tables:
            return Section('controller', title, missing=f'no rate-loop model: {plan.error}')
        return Section('controller', title, (f'No rate-loop model: {plan.error}.', *air_text),
                       tuple(air_tables), data=air_data)
    rec = plan.recommendation
    seeds = seed_settings(plan)
    paragraphs = [
        f'Rate-loop model from {plan.model.in_air_s:.0f} s in the air at '
        f'{plan.model.rate_hz:.0f} Hz; closed-loop validation: the {rec.autopilot} rate '
        'controller with the log\'s gains flown on the model along the logged setpoints '
        f'(R² target {(plan.validation or {}).get("target_r2", 0.8):g} on roll and pitch before '
        'any gain is changed).',
        'Design rules (choices): ' + ' '.join(f'({i + 1}) {r}' for i, r in enumerate(rec.rules)),
        *rec.notes, *air_text]
    if seeds:
        paragraphs.append('Seed controllers: ω_c from atan(ω_c τ) + ω_c d = 45° on each axis\'s '
                          f'identified delay and lag; angle loops at ω_c/{ATT_RATIO:g}.')
    tables = [_model_table(plan), _proposal_table(plan), _predicted_table(plan)]
    if seeds:
        tables.append(_seed_table(seeds))
    tables.extend(air_tables)
    data = {**air_data, 'tuning': json_safe(plan.to_dict()), 'seed_controllers': seeds}
    return Section('controller', title, tuple(paragraphs), tuple(tables), data=data)


def _indi_effectiveness(frame: Airframe, J: np.ndarray, w_h: float) -> np.ndarray:
    """d(angular acceleration)/d(sigma_j) at hover [rad/s² per unit throttle], shape (3, n)."""
    dT = 2.0 * float(frame.c_T) * w_h * float(frame.C_r)   # thrust per unit throttle [N]
    dQ = 2.0 * float(frame.c_M) * w_h * float(frame.C_r)   # reaction torque per unit [N m]
    # thrust along -z at (x, y): torque (-y T, x T); CCW rotors yaw the body clockwise (+)
    cols = [(-r.y * dT * math.cos(r.tilt), r.x * dT * math.cos(r.tilt), r.spin * dQ)
            for r in frame.rotors]
    return np.array(cols).T / J[:, None]
