"""Compare two flights: what changed between BASELINE and OTHER, with its uncertainty.

Both flights are analysed once (logtool.analysis.analyse); this module only sets the two
FlightAnalysis side by side and measures differences. Steady-flight windows
(logtool.comparison.windows) give the hover command and per-motor commands, battery-normalised to
the baseline's reference voltage, with 95 % block-bootstrap intervals. A change whose interval holds
zero, or smaller than its stated floor, is listed under "unchanged", never as a change.

Motor model for command -> thrust: the baseline's thrust curve (logtool.analysis.thrust_curve:
the airframe's motor map, else the autopilot's own curve parameters, else rotor speed affine in
the command with a stated offset). Thrust per command assumes both flights carried the same
weight unless both airframes give a mass.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from logtool.analysis import FlightAnalysis
from logtool.analysis.analysis import clean
from logtool.analysis.context import Flight
from logtool.analysis.thrust_curve import ThrustCurve, thrust_curve
from logtool.comparison import balance
from logtool.comparison.change import Change, ci_pct, excludes_zero, pct, ranking
from logtool.comparison.flight_measures import identified, tracking, vibration
from logtool.comparison.params import parameter_diff
from logtool.comparison.windows import (
    MIN_STEADY_S,
    NotDeterminable,
    Windows,
    bootstrap_means,
    hover_seconds,
    interval,
    windows,
)
from logtool.fleets.identity import vehicle_identity

SEVERITY_ORDER = ('critical', 'should_change', 'worth_a_look', 'info')
MIN_DEFICIT = 0.02     # smallest rotor thrust change named [fraction]
MIN_TRIM = 0.015       # smallest roll/pitch or yaw share change named [fraction of collective]
MIN_HOVER = 0.02       # smallest hover-command / thrust-per-command change named [fraction]


@dataclass
class Comparison:
    """What changed between two flights.

    Attributes:
        baseline, other: The two logs' paths.
        changes: Ranked changes (most severe, then most certain first).
        parameters_changed: NAME -> [old, new] (None where one log lacks it).
        unchanged: Quantities measured within their uncertainty, or not determinable (why).
        flights: Each flight's own numbers side by side ('baseline', 'other').
    """

    baseline: str
    other: str
    changes: list[Change] = field(default_factory=list)
    parameters_changed: dict[str, list[Any]] = field(default_factory=dict)
    unchanged: list[dict[str, Any]] = field(default_factory=list)
    flights: dict[str, Any] = field(default_factory=dict)

    def codes(self) -> set[str]:
        """The change codes present."""
        return {c.code for c in self.changes}

    def to_dict(self) -> dict[str, Any]:
        """The stable JSON form (plus 'unchanged' and 'flights')."""
        return clean({'baseline': self.baseline, 'other': self.other,
                      'changes': [c.to_dict() for c in self.changes],
                      'parameters_changed': self.parameters_changed,
                      'unchanged': self.unchanged, 'flights': self.flights})


def summary(a: FlightAnalysis, fl: Flight, w: Windows | None, why: str | None) -> dict[str, Any]:
    """One flight's own numbers for the side-by-side table."""
    ident, where = vehicle_identity(fl.log)
    out: dict[str, Any] = {
        'path': a.source.get('path'), 'autopilot': a.source.get('autopilot'),
        'hardware': getattr(fl.log.source, 'hardware', None), 'frame': frame_type(fl.log),
        'identity': ident, 'identity_source': where, 'duration_s': a.source.get('duration_s'),
        'in_air_s': a.phases.in_air_s if a.phases is not None else None,
        'findings': sorted(a.codes()),
        'vibration_m_s2': (a.noise.get('vibration') or {}).get('level_m_s2'),
        'clips': (a.noise.get('vibration') or {}).get('clips'),
        'steady': None if w is None else {'basis': w.basis, 'seconds': w.seconds,
                                          'windows': w.count, 'normalised': w.normalised,
                                          'voltage_v': w.voltage},
        'steady_why': why}
    if w is not None:
        m = w.means.mean(axis=0)
        out['mean_command'] = m.tolist()
        out['motor_share'] = (m / m.mean() - 1.0).tolist()
    return out


def frame_type(log: Any) -> str | None:
    """The autopilot's frame setting (ArduPilot FRAME_CLASS/FRAME_TYPE, PX4 SYS_AUTOSTART)."""
    p = log.parameters or {}
    if 'FRAME_CLASS' in p:
        return f'FRAME_CLASS {p["FRAME_CLASS"]:g} FRAME_TYPE {p.get("FRAME_TYPE", 0):g}'
    if 'SYS_AUTOSTART' in p:
        return f'SYS_AUTOSTART {p["SYS_AUTOSTART"]:g}'
    return None


class _Measure:
    """Bootstrap statistics of the two flights' windows over one rotor layout."""

    def __init__(self, wa: Windows, wb: Windows, rotors, curve: ThrustCurve) -> None:
        self.g = balance.signatures(rotors)
        self.ma, self.mb = wa.means.mean(axis=0), wb.means.mean(axis=0)
        self.ba, self.bb = bootstrap_means(wa, seed=1), bootstrap_means(wb, seed=2)
        self.ca, self.sa = balance.shares(self.g, self.ma)
        self.cb, self.sb = balance.shares(self.g, self.mb)
        self.cab, self.sab = balance.shares(self.g, self.ba)
        self.cbb, self.sbb = balance.shares(self.g, self.bb)
        self.curve = curve

    @property
    def change(self) -> np.ndarray:
        return self.sb - self.sa

    @property
    def change_boot(self) -> np.ndarray:
        return self.sbb - self.sab


def _hover_changes(m: _Measure, same_weight: float | None) -> tuple[list[Change], list[dict]]:
    changes, same = [], []
    d = float(m.cb / m.ca - 1.0)
    ci = interval(m.cbb / m.cab - 1.0)
    ev = (f'collective hover command {m.ca:.3f} -> {m.cb:.3f} ({pct(d):+.1f} %, 95 % CI '
          f'{pct(ci[0]):+.1f} .. {pct(ci[1]):+.1f} %)')
    item = Change('hover_command', 'worth_a_look', f'Hover command {"rose" if d > 0 else "fell"}'
                  f' {abs(pct(d)):.1f} %', ev, 'hover_command', float(m.ca), float(m.cb),
                  float(m.cb - m.ca), interval(m.cbb - m.cab), score=ranking(d, ci))
    (changes if excludes_zero(ci) and abs(d) >= MIN_HOVER else same).append(item)
    ratio, model = m.curve.ratio(m.ca, m.cb), m.curve.text
    boot = m.curve.ratio(m.cab, m.cbb)
    weight = same_weight if same_weight is not None else 1.0
    d = float(weight * ratio - 1.0)
    ci = interval(weight * boot - 1.0)
    basis = 'the weights of the airframes' if same_weight is not None else 'the same weight'
    item = Change('thrust_per_command', 'worth_a_look',
                  f'Thrust per unit command {"rose" if d > 0 else "fell"} {abs(pct(d)):.1f} %',
                  f'{pct(d):+.1f} % (95 % CI {pct(ci[0]):+.1f} .. {pct(ci[1]):+.1f} %) from '
                  f'the hover command, assuming {basis} ({model}, thrust ~ speed^2)',
                  'thrust_per_command_percent', 0.0, pct(d), pct(d), ci_pct(ci),
                  score=ranking(d, ci))
    (changes if excludes_zero(ci) and abs(d) >= MIN_HOVER else same).append(item)
    return changes, same


def _share_text(m: _Measure) -> str:
    sa, sb = m.ma / m.ma.mean() - 1, m.mb / m.mb.mean() - 1
    return 'motor shares of the mean command ' + ', '.join(
        f'm{k + 1} {pct(a):+.1f} -> {pct(b):+.1f} %' for k, (a, b) in enumerate(zip(sa, sb,
                                                                                     strict=True)))


def _rotor_changes(m: _Measure) -> tuple[list[Change], list[dict]]:
    change, boot = m.change, m.change_boot
    pat = balance.one_rotor(m.g, change)
    i = pat.motor
    dboot = balance.delta_for(m.g, boot, i)
    u_w = float(m.mb[i])
    deficit = 1.0 - float(m.curve.ratio(u_w - pat.delta * m.cb, u_w))
    model = m.curve.text
    ub = m.bb[:, i]
    dfb = 1.0 - m.curve.ratio(ub - dboot * m.cbb, ub)
    ci = interval(dfb)
    shares = _share_text(m)
    trims = (f'trim change over the layout roll {pct(change[0]):+.1f}, pitch '
             f'{pct(change[1]):+.1f}, yaw {pct(change[2]):+.1f} % of the collective')
    changes: list[Change] = []
    same: list[dict] = []
    rotor = (pat.cosine >= balance.ROTOR_COSINE and pat.delta > 0 and deficit >= MIN_DEFICIT
             and np.isfinite(pat.yaw_ratio) and pat.yaw_ratio >= balance.YAW_RATIO_MIN
             and ci[0] > 0)
    if rotor:
        yaw_note = ''
        if abs(pat.yaw_ratio - 1.0) > 0.5:
            yaw_note = (f'; the yaw trim moved {pat.yaw_ratio:.1f}x the pure one-rotor pattern '
                        "(that rotor's torque/thrust ratio changed too, as a cut or different "
                        'propeller does)')
        changes.append(Change(
            'weak_rotor', 'should_change', f'Rotor {i + 1} lost about {pct(deficit):.0f} % '
            'thrust for its command since the baseline (check its propeller and motor)',
            f'{shares}; {trims}: the roll/pitch change points at rotor {i + 1} (cosine '
            f'{pat.cosine:.2f}), which needs {pct(pat.delta):.1f} % of the collective more '
            f'command: thrust -{pct(deficit):.1f} % (95 % CI -{pct(ci[1]):.1f} .. '
            f'-{pct(ci[0]):.1f} %, {model}){yaw_note}', 'rotor_thrust_change_percent', 0.0,
            -pct(deficit), -pct(deficit), (-pct(ci[1]), -pct(ci[0])), motor=i + 1,
            score=ranking(deficit, ci)))
        rest = pat.residual.copy()
        rest_boot = boot - dboot[:, None] * m.g[i, 1:]
        rest[2] = 0.0 if pat.yaw_ratio > 0 else rest[2]   # yaw coupling belongs to the rotor
        rest_boot[:, 2] = 0.0 if pat.yaw_ratio > 0 else rest_boot[:, 2]
    else:
        yaw_part = (f'yaw {pat.yaw_ratio:.1f}x its pattern' if np.isfinite(pat.yaw_ratio) else
                    'yaw ratio not determinable: no roll/pitch change to scale its pattern')
        same.append({'quantity': 'weak_rotor', 'why': (
            f'no single rotor explains the change: {trims} (best rotor {i + 1}: cosine '
            f'{pat.cosine:.2f}, {yaw_part}, thrust '
            f'{-pct(deficit):+.1f} % with 95 % CI {-pct(ci[1]):+.1f} .. {-pct(ci[0]):+.1f} %)')})
        rest, rest_boot = change, boot
    rp = float(np.linalg.norm(rest[:2]))
    if rp > 0:
        proj = rest_boot[:, :2] @ (rest[:2] / rp)
        ci_rp = interval(proj)
        axis = 'roll' if abs(rest[0]) >= abs(rest[1]) else 'pitch'
        item = Change('cg_shift', 'worth_a_look', 'The centre of gravity moved (or a load sits '
                      f'off-centre): mostly {axis}', f'{shares}; {trims}; roll/pitch trim change '
                      f'{pct(rp):.1f} % of the collective (95 % CI {pct(ci_rp[0]):.1f} .. '
                      f'{pct(ci_rp[1]):.1f} %) not explained by one rotor',
                      'roll_pitch_trim_percent', None, None, pct(rp), ci_pct(ci_rp),
                      score=ranking(rp, ci_rp))
        (changes if ci_rp[0] > 0 and rp >= MIN_TRIM else same).append(item)
    y = float(rest[2])
    ci_y = interval(rest_boot[:, 2])
    if y != 0.0:
        item = Change('yaw_trim', 'worth_a_look', 'The steady yaw torque changed: check motor '
                      'alignment, frame twist, or a propeller of one spin direction',
                      f'{shares}; yaw trim change {pct(y):+.1f} % of the collective (95 % CI '
                      f'{pct(ci_y[0]):+.1f} .. {pct(ci_y[1]):+.1f} %)', 'yaw_trim_percent',
                      float(pct(m.sa[2])), float(pct(m.sb[2])), pct(y), ci_pct(ci_y),
                      score=ranking(y, ci_y))
        (changes if excludes_zero(ci_y) and abs(y) >= MIN_TRIM else same).append(item)
    return changes, [s if isinstance(s, dict) else {'quantity': s.code, 'why': s.evidence}
                     for s in same]


def different_vehicles(fa: dict[str, Any], fb: dict[str, Any], n_a: int, n_b: int,
                       params: dict[str, list[Any]], shared: int) -> str | None:
    """Why the two logs come from different vehicles, or None."""
    if fa['identity'] and fb['identity'] and fa['identity'] != fb['identity']:
        return f'identity {fa["identity"]} vs {fb["identity"]}'
    for key in ('autopilot', 'hardware', 'frame'):
        if fa.get(key) and fb.get(key) and fa[key] != fb[key]:
            return f'{key} {fa[key]} vs {fb[key]}'
    if n_a != n_b:
        return f'{n_a} vs {n_b} motors'
    changed = sum(1 for old, new in params.values() if old is not None and new is not None)
    if shared >= 20 and changed >= max(20, 0.15 * shared):
        return f'{changed} of {shared} shared parameters differ'
    return None


def compare_analyses(a: FlightAnalysis, b: FlightAnalysis, fl_a: Flight,
                     fl_b: Flight) -> Comparison:
    """Compare two analysed flights (fl_a/fl_b: their Flight views, built on their logs)."""
    params, shared = parameter_diff(fl_a.log.parameters, fl_b.log.parameters)
    out = Comparison(str(a.source.get('path')), str(b.source.get('path')),
                     parameters_changed=params)
    hover_only = min(hover_seconds(fl_a), hover_seconds(fl_b)) >= MIN_STEADY_S
    wa = wb = None
    why_a = why_b = None
    try:
        wa = windows(fl_a, hover_only=hover_only)
    except NotDeterminable as err:
        why_a = str(err)
    try:
        wb = windows(fl_b, hover_only=hover_only, v_ref=wa.v_ref if wa is not None else None)
    except NotDeterminable as err:
        why_b = str(err)
    if wa is not None and wb is not None and (wa.v_ref is None) != (wb.v_ref is None):
        wa = windows(fl_a, hover_only=hover_only, normalise=False)   # compare like with like
        wb = windows(fl_b, hover_only=hover_only, normalise=False)
    fa, fb = summary(a, fl_a, wa, why_a), summary(b, fl_b, wb, why_b)
    out.flights = {'baseline': fa, 'other': fb}
    n_a = fl_a.motor.shape[1] if fl_a.has_motors else 0
    n_b = fl_b.motor.shape[1] if fl_b.has_motors else 0
    differ = different_vehicles(fa, fb, n_a, n_b, params, shared)
    if fa['identity'] != fb['identity'] and fa['identity'] and fb['identity']:
        out.changes.append(Change(
            'vehicle_identity', 'worth_a_look', 'The logs come from different vehicles',
            f'{fa["identity"]} ({fa["identity_source"]}) vs {fb["identity"]} '
            f'({fb["identity_source"]})', 'identity', None, None, None, score=1e6))
    if differ:
        out.changes.append(Change('different_vehicle', 'worth_a_look', 'Different vehicles: '
                                  'rotor and hover differences are not a fault',
                                  f'{differ}; {len(params)} parameters differ', 'vehicle', None,
                                  None, None, score=1e5))
        out.unchanged.append({'quantity': 'hover and rotors', 'why': f'not compared: {differ}'})
    elif wa is None or wb is None:
        out.unchanged.append({'quantity': 'hover and rotors', 'why': 'not determinable: '
                              + '; '.join(f'{k} {w}' for k, w in (('baseline', why_a),
                                                                  ('other', why_b)) if w)})
    elif fl_a.rotors is None:
        out.unchanged.append({'quantity': 'hover and rotors', 'why': 'not determinable: the rotor '
                              'layout is unknown (give --airframe)'})
    else:
        weight = None
        if fl_a.airframe is not None and fl_b.airframe is not None:
            weight = float(fl_b.airframe.mass / fl_a.airframe.mass) \
                if fl_a.airframe is not fl_b.airframe else None
        m = _Measure(wa, wb, fl_a.rotors, thrust_curve(fl_a.airframe, fl_a.log, fl_a.limits))
        for part in (_hover_changes(m, weight), _rotor_changes(m)):
            out.changes += part[0]
            out.unchanged += [s if isinstance(s, dict) else {'quantity': s.code, 'why': s.evidence}
                              for s in part[1]]
    for part in (vibration(a, b), tracking(a, b), identified(a, b)):
        out.changes += part[0]
        out.unchanged += part[1]
    out.changes.sort(key=lambda c: (SEVERITY_ORDER.index(c.severity), -c.score))
    return out
