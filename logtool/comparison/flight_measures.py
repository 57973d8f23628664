"""Differences of what each flight's analysis measured on its own: vibration level, rate-loop
step response, identified airframe parameters (with their standard errors)."""

from __future__ import annotations

import math

from logtool.analysis import FlightAnalysis
from logtool.comparison.change import Change, excludes_zero, pct, ranking

VIBE_FACTOR = 1.5      # vibration level change named beyond x1.5 (no per-flight uncertainty)
VIBE_FLOOR = 3.0       # ... and beyond this absolute change [m/s^2]
MIN_PARAM = 0.05       # identified parameter change named from 5 % (and beyond 1.96 se)


def vibration(a: FlightAnalysis, b: FlightAnalysis) -> tuple[list[Change], list[dict]]:
    va, vb = (x.noise.get('vibration') or {} for x in (a, b))
    la, lb = va.get('level_m_s2'), vb.get('level_m_s2')
    if la is None or lb is None or not (math.isfinite(la) and math.isfinite(lb)):
        return [], [{'quantity': 'vibration', 'why': 'not determinable: a flight has no '
                     'vibration level'}]
    ratio = lb / la if la > 0 else float('inf')
    clip_a, clip_b = int(va.get('clips') or 0), int(vb.get('clips') or 0)
    ev = (f'vibration {la:.1f} -> {lb:.1f} m/s^2 ({va.get("source")}), accelerometer clips '
          f'{clip_a} -> {clip_b}; no per-flight uncertainty: named beyond x{VIBE_FACTOR:g} and '
          f'{VIBE_FLOOR:g} m/s^2')
    worse = max(ratio, 1 / ratio if ratio > 0 else float('inf'))
    item = Change('vibration', 'worth_a_look', f'Vibration {"rose" if lb > la else "fell"} '
                  f'x{worse:.1f}' if worse < 100 else 'Vibration changed', ev, 'vibration_m_s2',
                  float(la), float(lb), float(lb - la), None, score=worse)
    if (worse >= VIBE_FACTOR and abs(lb - la) >= VIBE_FLOOR) or (clip_b > 0) != (clip_a > 0):
        return [item], []
    return [], [{'quantity': 'vibration', 'why': ev}]


def tracking(a: FlightAnalysis, b: FlightAnalysis) -> tuple[list[Change], list[dict]]:
    ra, rb = ((x.tracking.get('rate') or {}) for x in (a, b))
    changes, same = [], []
    for axis in ('roll', 'pitch', 'yaw'):
        ea, eb = ra.get(axis) or {}, rb.get(axis) or {}
        if not (ea.get('plausible') and eb.get('plausible')):
            same.append({'quantity': f'tracking_{axis}', 'why': 'not determinable: no plausible '
                         'step estimate in both flights'})
            continue
        oa, ob = float(ea['overshoot']), float(eb['overshoot'])
        u = math.hypot(float(ea.get('spread', 0.0)), float(eb.get('spread', 0.0)))
        d = ob - oa
        ci = (d - 1.96 * u, d + 1.96 * u)
        item = Change('tracking', 'worth_a_look', f'{axis.capitalize()} rate-loop overshoot '
                      f'{"rose" if d > 0 else "fell"} {abs(pct(d)):.0f} points',
                      f'overshoot {pct(oa):.0f} -> {pct(ob):.0f} % (spreads '
                      f'{pct(ea.get("spread", 0)):.0f}, {pct(eb.get("spread", 0)):.0f} %), rise '
                      f'time {1000 * ea["rise_time_s"]:.0f} -> {1000 * eb["rise_time_s"]:.0f} ms',
                      f'overshoot_{axis}', oa, ob, d, ci, score=ranking(d, ci))
        (changes if excludes_zero(ci) else same).append(item)
    return changes, [s if isinstance(s, dict) else {'quantity': s.quantity, 'why': s.evidence}
                     for s in same]


def identified(a: FlightAnalysis, b: FlightAnalysis) -> tuple[list[Change], list[dict]]:
    """Identified parameters both flights determined: change beyond 1.96 combined standard
    errors and MIN_PARAM of the baseline value."""
    pa, pb = (getattr(x.identification, 'parameters', None) for x in (a, b))
    if not (isinstance(pa, dict) and isinstance(pb, dict)):
        return [], []
    changes, same = [], []
    for name in sorted(set(pa) & set(pb)):
        ea, eb = pa[name], pb[name]
        if not (ea.identifiable and eb.identifiable):
            continue
        va, vb = float(ea.value), float(eb.value)
        se = math.hypot(float(ea.stderr or 0.0), float(eb.stderr or 0.0))
        d = vb - va
        ci = (d - 1.96 * se, d + 1.96 * se)
        item = Change('identified_parameter', 'worth_a_look', f'Identified {name} changed '
                      f'{pct(d / va) if va else float("nan"):+.0f} %',
                      f'{name} {va:.4g} ± {ea.stderr or 0:.2g} -> {vb:.4g} ± {eb.stderr or 0:.2g}',
                      name, va, vb, d, ci, score=ranking(d, ci))
        big = abs(d) >= MIN_PARAM * abs(va) if va else True
        (changes if excludes_zero(ci) and big else same).append(item)
    return changes, [{'quantity': s.quantity, 'why': s.evidence} for s in same]
