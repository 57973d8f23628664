"""Drift of a vehicle's quantities over its flights: a trend test and the change point.

Per vehicle (flights ordered by start time, then file name) and per quantity (hover command, each
motor's share of the mean command), a straight line over the flight index is fitted by weighted
least squares with weights 1 / (se_i^2 + s^2), s^2 the flight-to-flight scatter beyond the
per-flight standard errors (method of moments). Drift is flagged when the slope's two-sided
p-value is below P_DRIFT and the fitted change over the series exceeds the quantity's floor
(hover command 3 % relative, motor share 2 points). The change point is the split of the series
into two means with the largest t statistic (where a sudden change happened).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

MIN_FLIGHTS = 5
P_DRIFT = 0.01
FLOORS = {'hover_command': 0.03, 'motor_share': 0.02}   # relative / share points


def trend(y: np.ndarray, se: np.ndarray) -> dict[str, float]:
    """Weighted straight line over the index: slope [per flight], its SE, p-value, change."""
    from scipy import stats

    n = len(y)
    x = np.arange(n, dtype=float)
    se = np.where(np.isfinite(se) & (se > 0), se, np.nanmedian(se[se > 0]) if (se > 0).any()
                  else 1e-6)
    beta = np.polyfit(x, y, 1)
    resid = y - np.polyval(beta, x)
    extra = max(float(np.mean(resid**2) * n / max(n - 2, 1) - np.mean(se**2)), 0.0)
    w = 1.0 / (se**2 + extra)
    xm = np.sum(w * x) / w.sum()
    ym = np.sum(w * y) / w.sum()
    sxx = np.sum(w * (x - xm) ** 2)
    slope = float(np.sum(w * (x - xm) * (y - ym)) / sxx)
    r = y - (ym + slope * (x - xm))
    chi2 = float(np.sum(w * r**2) / max(n - 2, 1))
    slope_se = float(np.sqrt(max(chi2, 1.0) / sxx))
    tstat = slope / slope_se if slope_se > 0 else float('inf')
    p = float(2 * stats.t.sf(abs(tstat), max(n - 2, 1)))
    return {'slope': slope, 'slope_se': slope_se, 'p': p, 'change': slope * (n - 1),
            'start': float(ym + slope * (0 - xm))}


def change_point(y: np.ndarray) -> tuple[int, float]:
    """(index of the first flight after the split, t statistic) of the best two-mean split."""
    best, k_best = 0.0, 0
    for k in range(2, len(y) - 1):
        a, b = y[:k], y[k:]
        s = np.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
        t = abs(b.mean() - a.mean()) / s if s > 0 else 0.0
        if t > best:
            best, k_best = float(t), k
    return k_best, best


def _series(rows: pd.DataFrame) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    out = {}
    ok = rows['hover_command'].notna()
    if ok.sum() >= MIN_FLIGHTS:
        out['hover_command'] = (rows.loc[ok, 'hover_command'].to_numpy(float),
                                rows.loc[ok, 'hover_command_se'].fillna(0).to_numpy(float))
    shares = [s for s in rows['motor_share'] if s is not None and len(s)]
    n = max((len(s) for s in shares), default=0)
    for i in range(n):
        y = np.array([s[i] if s is not None and len(s) == n else np.nan
                      for s in rows['motor_share']], float)
        se = np.array([s[i] if s is not None and len(s) == n else np.nan
                       for s in rows['motor_share_se']], float)
        keep = np.isfinite(y)
        if keep.sum() >= MIN_FLIGHTS:
            out[f'motor_share_m{i + 1}'] = (y[keep], np.nan_to_num(se[keep]))
    return out


def vehicle_drift(table: pd.DataFrame) -> pd.DataFrame:
    """One row per (vehicle, quantity) with its trend, change point and whether it drifts."""
    rows: list[dict[str, Any]] = []
    ok = table[table['error'].isna() & table['vehicle'].notna()]
    for vehicle, group in ok.groupby('vehicle', sort=True):
        group = group.sort_values(['start_time', 'file'], na_position='last')
        for name, (y, se) in _series(group).items():
            t = trend(y, se)
            k, tk = change_point(y)
            if name == 'hover_command':
                size = t['change'] / t['start'] if t['start'] else float('nan')
                floor = FLOORS['hover_command']
            else:
                size, floor = t['change'], FLOORS['motor_share']
            drift = bool(t['p'] < P_DRIFT and abs(size) >= floor)
            rows.append({'vehicle': vehicle, 'quantity': name, 'flights': len(y),
                         'first': float(y[0]), 'last': float(y[-1]), 'slope': t['slope'],
                         'slope_se': t['slope_se'], 'p_value': t['p'], 'change': t['change'],
                         'relative_change': size, 'change_point': k, 'change_point_t': tk,
                         'drift': drift, 'motor': int(name[-1]) if name.startswith('motor')
                         else None})
    return pd.DataFrame(rows, columns=['vehicle', 'quantity', 'flights', 'first', 'last', 'slope',
                                       'slope_se', 'p_value', 'change', 'relative_change',
                                       'change_point', 'change_point_t', 'drift', 'motor'])


def drift_findings(drift: pd.DataFrame) -> list[dict[str, Any]]:
    """Findings of the drifting quantities: a motor whose share rises (a weakening rotor needs
    more command; the others' shares fall with it) and a hover command that creeps."""
    out = []
    for vehicle, group in drift[drift['drift']].groupby('vehicle', sort=True):
        motors = group[group['motor'].notna() & (group['change'] > 0)]
        if len(motors):
            m = motors.loc[motors['change'].idxmax()]
            out.append({'code': 'motor_drift', 'severity': 'should_change', 'vehicle': vehicle,
                        'motor': int(m['motor']),
                        'title': f'{vehicle}: motor {int(m["motor"])} needs more command flight by '
                                 'flight (a weakening rotor: check its propeller and motor)',
                        'evidence': f'share {100 * m["first"]:+.1f} -> {100 * m["last"]:+.1f} % '
                                    f'over {int(m["flights"])} flights, trend '
                                    f'{100 * m["slope"]:+.2f} ± {100 * m["slope_se"]:.2f} points '
                                    f'per flight (p = {m["p_value"]:.1g})'})
        hover = group[group['quantity'] == 'hover_command']
        for _, h in hover.iterrows():
            out.append({'code': 'hover_drift', 'severity': 'worth_a_look', 'vehicle': vehicle,
                        'motor': None,
                        'title': f'{vehicle}: the hover command '
                                 f'{"creeps up" if h["change"] > 0 else "falls"} '
                                 f'{100 * abs(h["relative_change"]):.0f} % over its flights',
                        'evidence': f'{h["first"]:.3f} -> {h["last"]:.3f} over '
                                    f'{int(h["flights"])} flights (p = {h["p_value"]:.1g}; '
                                    'battery-normalised)'})
    return out
