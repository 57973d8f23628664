"""The fleet HTML page: drift findings, per-vehicle series (inline SVG), every row, error rows."""

from __future__ import annotations

from html import escape
from typing import Any

import numpy as np
import pandas as pd

from logtool.comparison.html import page, table

SHOWN = ('file', 'vehicle', 'start_time', 'duration_s', 'in_air_s', 'autopilot', 'hover_command',
         'hover_command_se', 'motor_share', 'vibration_m_s2', 'findings', 'error')


def sparkline(y: np.ndarray, se: np.ndarray, width: int = 240, height: int = 60) -> str:
    """An inline SVG of a series with +-1.96 se bars."""
    y = np.asarray(y, float)
    se = np.nan_to_num(np.asarray(se, float))
    if len(y) < 2:
        return ''
    lo, hi = float(np.nanmin(y - 1.96 * se)), float(np.nanmax(y + 1.96 * se))
    span = hi - lo if hi > lo else 1.0
    xs = np.linspace(5, width - 5, len(y))

    def sy(v: float) -> float:
        return height - 5 - (v - lo) / span * (height - 10)

    bars = ''.join(f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{sy(v - 1.96 * s):.1f}" '
                   f'y2="{sy(v + 1.96 * s):.1f}" stroke="#aaa"/>' for x, v, s in zip(xs, y, se,
                                                                                  strict=True))
    pts = ' '.join(f'{x:.1f},{sy(v):.1f}' for x, v in zip(xs, y, strict=True))
    return (f'<svg width="{width}" height="{height}" xmlns="http://www.w3.org/2000/svg">{bars}'
            f'<polyline fill="none" stroke="#06c" points="{pts}"/></svg>')


def _series(rows: pd.DataFrame, quantity: str) -> tuple[np.ndarray, np.ndarray]:
    if quantity == 'hover_command':
        return rows['hover_command'].to_numpy(float), rows['hover_command_se'].to_numpy(float)
    i = int(quantity.rsplit('m', 1)[1]) - 1
    pick = [(s[i], e[i]) if s is not None and len(s) > i else (np.nan, np.nan)
            for s, e in zip(rows['motor_share'], rows['motor_share_se'], strict=True)]
    arr = np.array(pick, float).reshape(-1, 2)
    return arr[:, 0], arr[:, 1]


def render(fleet: pd.DataFrame, drift: pd.DataFrame, findings: list[dict[str, Any]]) -> str:
    """The page for a fleet table, its drift table and drift findings."""
    errors = fleet[fleet['error'].notna()] if len(fleet) else fleet
    parts = [f'<h1>Fleet</h1><p>{len(fleet)} logs, {len(errors)} not analysed, '
             f'{fleet["vehicle"].nunique() if len(fleet) else 0} vehicles.</p><h2>Drift</h2>']
    if findings:
        parts.append('<ol>' + ''.join(
            f'<li><b class="{escape(f["severity"])}">{escape(f["title"])}</b><br>'
            f'{escape(f["evidence"])}</li>' for f in findings) + '</ol>')
    else:
        parts.append('<p>No vehicle drifts beyond its uncertainty.</p>')
    ok = fleet[fleet['error'].isna() & fleet['vehicle'].notna()] if len(fleet) else fleet
    for vehicle, group in drift.groupby('vehicle', sort=True) if len(drift) else ():
        rows = ok[ok['vehicle'] == vehicle].sort_values(['start_time', 'file'],
                                                        na_position='last')
        parts.append(f'<h3>{escape(str(vehicle))}</h3>')
        head = ''.join(f'<th>{h}</th>' for h in ('quantity', 'drift', 'p', 'fitted change',
                                                  'series (±1.96 se)'))
        body = ''
        for _, d in group.iterrows():
            y, se = _series(rows, d['quantity'])
            keep = np.isfinite(y)
            body += (f'<tr><td>{escape(str(d["quantity"]))}</td>'
                     f'<td>{"drift" if d["drift"] else "—"}</td><td>{d["p_value"]:.2g}</td>'
                     f'<td>{d["change"]:+.4f}</td><td>{sparkline(y[keep], se[keep])}</td></tr>')
        parts.append(f'<table><tr>{head}</tr>{body}</table>')
    parts.append('<h2>Flights</h2>' + table(list(SHOWN), [[r.get(k) for k in SHOWN]
                                                          for r in fleet.to_dict('records')]))
    return page('logtool fleet', ''.join(parts))
