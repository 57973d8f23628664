"""Outputs: derived controller constants, the identified airframe TOML and a Markdown table.

Derived constants (000 eq. 3-37, table 1): th2s = 1/(4 C_r^2 c_T) [1/N],
tx2s = ty2s = sqrt(2)/(4 C_r^2 l_r c_T) [1/(N m)], tz2s = 1/(4 C_r^2 c_M) [1/(N m)];
MCC input gains b = 1/J_xx, 1/J_yy, 1/J_zz, 1/m, 1/m, -1/m; hover speed and throttle
w_h = sqrt(m g / (N c_T)), sigma_h = (w_h - w_b)/C_r; thrust-to-weight N c_T (C_r + w_b)^2 / (m g).
Each derived value uses the identified parameter where identifiable, else the airframe file's.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from identification.estimate import PARAMETERS, ParameterEstimate
from logtool.airframe import Airframe, dump_airframe
from logtool.control.mixer import tau_sigma_gains
from logtool.geodesy import STANDARD_GRAVITY

G = STANDARD_GRAVITY
AIRFRAME_KEYS = ('c_T', 'c_M', 'C_r', 'w_b', 'T_m', 'J_r', 'J_xx', 'J_yy', 'J_zz', 'C_d_x', 'C_d_y',
                 'C_d_z')


def _pick(name: str, params: Mapping[str, ParameterEstimate], frame: Airframe,
          sources: dict[str, str]) -> float | None:
    est = params.get(name)
    if est is not None and est.identifiable:
        sources[name] = est.method + (' (combined with the airframe file)'
                                      if provenance(est) == 'combined' else '')
        return float(est.value)  # type: ignore[arg-type]
    value = getattr(frame, name, None)
    if value is not None:
        sources[name] = 'airframe file'
    return value


def provenance(est: ParameterEstimate | None) -> str | None:
    """Return 'identified', 'combined' (identified ratio x airframe-file value) or None."""
    if est is None or not est.identifiable:
        return None
    return str(est.extra.get('provenance', 'identified'))


def derived_constants(params: Mapping[str, ParameterEstimate], frame: Airframe,
                      *, hover_throttle_logged: float | None = None,
                      gravity: float = G) -> dict[str, Any]:
    """Return th2s, tx2s, ty2s, tz2s, b per channel, hover, thrust-to-weight (SI; None: unknown)
    at the local `gravity` [m/s^2] (the flight's, from its logged position)."""
    src: dict[str, str] = {}
    c_T, c_M = _pick('c_T', params, frame, src), _pick('c_M', params, frame, src)
    C_r, w_b = _pick('C_r', params, frame, src), _pick('w_b', params, frame, src)
    J = [_pick(k, params, frame, src) for k in ('J_xx', 'J_yy', 'J_zz')]
    m, n, l_r = frame.mass, frame.n_rotors, frame.arm_length
    out: dict[str, Any] = {'mass': m, 'n_rotors': n, 'l_r': l_r, 'gravity': gravity}
    ts = tau_sigma_gains(c_T, c_M or math.inf, C_r, l_r) if C_r and c_T and l_r else None
    out['th2s'] = ts.th2s if ts else None
    out['tx2s'] = out['ty2s'] = ts.tx2s if ts else None
    out['tz2s'] = ts.tz2s if ts and c_M else None
    out['b'] = {'roll': 1 / J[0] if J[0] else None, 'pitch': 1 / J[1] if J[1] else None,
                'yaw': 1 / J[2] if J[2] else None, 'x': 1 / m, 'y': 1 / m, 'z': -1 / m}
    w_h = math.sqrt(m * gravity / (n * c_T)) if c_T else None
    out['hover_rotor_speed'] = w_h
    out['hover_throttle'] = (w_h - w_b) / C_r if w_h and C_r and w_b is not None else None
    out['hover_throttle_logged'] = hover_throttle_logged
    out['thrust_to_weight'] = (n * c_T * (C_r + w_b) ** 2 / (m * gravity)
                               if c_T and C_r and w_b is not None else None)
    out['c_M_over_c_T'] = c_M / c_T if c_M and c_T else None
    out['sources'] = src
    return out


def identified_airframe(frame: Airframe, params: Mapping[str, ParameterEstimate],
                        derived: Mapping[str, Any]) -> Airframe:
    """Return the airframe with identified values filled in and provenance in extra sections."""
    values: dict[str, float] = {}
    prov: dict[str, Any] = {}
    for name, est in params.items():
        if name in AIRFRAME_KEYS and est.identifiable:
            values[name] = float(est.value)  # type: ignore[arg-type]
        prov[f'{name}_identifiable'] = est.identifiable
        prov[f'{name}_method'] = est.method
        if est.identifiable:
            prov[f'{name}_provenance'] = provenance(est)
            prov[f'{name}_value'] = float(est.value)  # type: ignore[arg-type]
            prov[f'{name}_stderr'] = float(est.stderr)  # type: ignore[arg-type]
        if est.reason:
            prov[f'{name}_reason'] = est.reason
        if est.note:
            prov[f'{name}_note'] = est.note
        if est.segments:
            prov[f'{name}_segments'] = list(est.segments)
    der = {k: v for k, v in derived.items() if isinstance(v, int | float) and v is not None}
    der.update({f'b_{k}': v for k, v in derived.get('b', {}).items() if v is not None})
    extra = {**frame.extra, 'identification': prov, 'identification_derived': der}
    return dataclasses.replace(frame, **values, extra=extra)


def airframe_toml(frame: Airframe, params: Mapping[str, ParameterEstimate],
                  derived: Mapping[str, Any]) -> str:
    """Return the identified airframe as TOML (stable schema plus [identification] sections)."""
    return dump_airframe(identified_airframe(frame, params, derived))


def _source(*ests: ParameterEstimate | None) -> str:
    """Return the Source cell: identified / combined with the airframe file / not identified."""
    labels = []
    for est in ests:
        pv = provenance(est)
        labels.append('–' if est is None else 'not identified' if pv is None else
                      f'{est.method}: combined (× airframe file)' if pv == 'combined' else
                      f'{est.method}: identified')
    return ' / '.join(labels)


def _cell(est: ParameterEstimate | None) -> str:
    if est is None:
        return '–'
    if not est.identifiable:
        return 'not identifiable'
    return f'{est.value:.4g} ± {est.stderr:.2g}'


def markdown_table(frame: Airframe, params: Mapping[str, ParameterEstimate],
                   derived: Mapping[str, Any], *, title: str = 'Identified airframe') -> str:
    """Return a Markdown table laid out like manual 000 tables 3-6, then the derived constants."""
    p = params.get
    rows = [
        ('Mass $m$', f'{frame.mass:.4g}', 'kg', 'airframe file'),
        ('Inertia $[I_x\\ I_y\\ I_z]^T$',
         ' / '.join(_cell(p(k)) for k in ('J_xx', 'J_yy', 'J_zz')), 'kg·m²',
         _source(p('J_xx'), p('J_yy'), p('J_zz'))),
        ('Body radius $l_r$', f'{frame.arm_length:.4g}', 'm', 'rotor geometry'),
        ('Thrust coefficient $c_T$', _cell(p('c_T')), PARAMETERS['c_T'].unit, _source(p('c_T'))),
        ('Torque coefficient $c_M$', _cell(p('c_M')), PARAMETERS['c_M'].unit, _source(p('c_M'))),
        ('$c_M/J_{zz}$', _cell(p('c_M_over_J_zz')), PARAMETERS['c_M_over_J_zz'].unit,
         _source(p('c_M_over_J_zz'))),
        ('Rotor inertia $J_r$ / $J_r/J_{zz}$', f"{_cell(p('J_r'))} / {_cell(p('J_r_over_J_zz'))}",
         'kg·m² / –', _source(p('J_r'), p('J_r_over_J_zz'))),
        ('Motor gain $c_R$', _cell(p('C_r')), 'rad/s per unit throttle', _source(p('C_r'))),
        ('Motor bias $\\varpi_b$', _cell(p('w_b')), 'rad/s', _source(p('w_b'))),
        ('Motor time constant $T_m$', _cell(p('T_m')), 's', _source(p('T_m'))),
        ('Drag coefficient $C_d$', ' / '.join(_cell(p(k)) for k in ('C_d_x', 'C_d_y', 'C_d_z')),
         'N/(m/s)²', ''),
    ]
    notes = []
    for name, est in params.items():
        if not est.identifiable and est.reason:
            notes.append(f'* {name}: not identifiable — {est.reason}')
        elif est.note:
            notes.append(f'* {name} ({est.method}): {est.note}')
    lines = [f'### {title}: {frame.name}', '', '| Parameter | Value ± stderr | Unit | Source |',
             '|---|---|---|---|', *(f'| {a} | {b} | {c} | {d} |' for a, b, c, d in rows), '']

    def fmt(v: Any) -> str:
        return '–' if v is None else f'{v:.5g}'

    b = derived.get('b', {})
    lines += ['| Derived (000 eq. 3-37, table 1) | Value | Unit |', '|---|---|---|',
              f'| th2s | {fmt(derived.get("th2s"))} | 1/N |',
              f'| τx2s = τy2s | {fmt(derived.get("tx2s"))} | 1/(N·m) |',
              f'| τz2s | {fmt(derived.get("tz2s"))} | 1/(N·m) |',
              *(f'| b {k} | {fmt(b.get(k))} | {u} |' for k, u in
                (('roll', '1/(kg·m²)'), ('pitch', '1/(kg·m²)'), ('yaw', '1/(kg·m²)'),
                 ('x', '1/kg'), ('y', '1/kg'), ('z', '1/kg'))),
              f'| hover throttle (model) | {fmt(derived.get("hover_throttle"))} | – |',
              f'| hover throttle (logged) | {fmt(derived.get("hover_throttle_logged"))} | – |',
              f'| thrust-to-weight | {fmt(derived.get("thrust_to_weight"))} | – |', '']
    from identification.advice import markdown as advice_lines
    return '\n'.join(lines + notes + advice_lines(params)) + '\n'


def jsonable(value: Any) -> Any:
    """Return `value` with numpy scalars as Python numbers and non-finite floats as None."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, bool | str) or value is None:
        return value
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    try:
        x = float(value)
    except (TypeError, ValueError):
        return str(value)
    return x if math.isfinite(x) else None
