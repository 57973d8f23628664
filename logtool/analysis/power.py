"""Power: voltage sag under load, cell voltage at landing, brown-out signs, current spikes.

Physics and limits (LiPo): a cell rests at 3.7-4.2 V; under load 3.5 V is the usual land-now
level (ArduPilot BATT_LOW_VOLT 10.5 V on 3S) and below 3.3 V the pack is being damaged; a sag of
more than 0.5 V per cell at the in-air peak current (pack resistance times current, the slow
discharge removed) means a tired pack (high internal resistance) or one too small for the load;
below 3.0 V per cell in the air, or a board supply below 4.5 V (ArduPilot POWR.Vcc, PX4
system_power.voltage5v_v), the electronics can brown out. Cells: PX4 BAT1_N_CELLS/BAT_N_CELLS,
else the resting voltage / 3.95 V rounded.
"""

from __future__ import annotations

import numpy as np

from logtool.analysis.context import Flight
from logtool.analysis.findings import Finding, span
from logtool.model import resample

LAND_WORTH, LAND_SHOULD = 3.5, 3.3     # V per cell under load at landing
SAG_WORTH, SAG_SHOULD = 0.5, 0.8       # V per cell, rest to in-air minimum
BROWNOUT_CELL = 3.0                    # V per cell in the air
VCC_MIN = 4.5                          # V board supply
ELASTIC_MIN_DV = 0.02                  # ln V range for the command-voltage fit
REST_S = 30.0                          # s before take-off the resting voltage is read over
ELASTIC_WINDOW_S = 5.0                 # hover averaged over windows this long [s]


def cell_count(fl: Flight, v_rest: float) -> tuple[int, str]:
    """Series cells from the parameters, else from the resting voltage."""
    for key in ('BAT1_N_CELLS', 'BAT_N_CELLS'):
        n = fl.log.parameters.get(key)
        if isinstance(n, int | float) and n >= 1:
            return int(n), key
    return max(1, round(v_rest / 3.95)), f'{v_rest:.2f} V at rest / 3.95 V'


def pack_cells(fl: Flight, t: np.ndarray, v: np.ndarray, ok: np.ndarray, air: np.ndarray
               ) -> tuple[int, str]:
    """Series cells (`cell_count`) with the resting voltage: the median over the REST_S before
    the first take-off where the pack voltage v [V] at t [s] is `ok`, else its in-air maximum
    (`air`)."""
    t0 = fl.phases.in_air[0][0]
    before = ok & (t < t0) & (t >= t0 - REST_S)
    return cell_count(fl, float(np.median(v[before])) if before.sum() >= 3 else
                      float(np.max(v[air])))


def power(fl: Flight, *, until: float | None = None) -> list[Finding]:
    """Power findings over the flight (in-air samples before `until` [s])."""
    log, ph = fl.log, fl.phases
    if not log.has('battery') or not ph.in_air:
        return []
    bat = log.channel('battery')
    t = bat.index.to_numpy()
    v = bat['voltage'].to_numpy(dtype=float)
    ok = np.isfinite(v) & (v > 0.5)
    air = ph.in_air_mask(t) & ok
    if until is not None:
        air &= t < until
    if air.sum() < 5:
        return []
    n, cells_from = pack_cells(fl, t, v, ok, air)
    cur = bat['current'].to_numpy(dtype=float)
    findings = []
    sag = _load_sag(t[air], v[air], cur[air])
    if sag is not None and sag[0] / n >= SAG_WORTH:
        drop, r_ohm, i_peak, how = sag
        findings.append(Finding(
            'power', 'should_change' if drop / n >= SAG_SHOULD else 'worth_a_look',
            'The battery sags under load: replace a tired pack or fit a larger one',
            f'{drop / n:.2f} V per cell of sag at {i_peak:.0f} A ({how}: pack resistance '
            f'{1000 * r_ohm:.0f} mOhm; {n} cells, {cells_from})',
            span(t[air][0], t[air][-1]), confidence=0.75, section='summary'))
    # only an in-air end the phases call a landing (a log that ends in the air has none)
    landings = [b for _, b in ph.in_air if (until is None or b <= until)
                and any(abs(b - land) <= 0.5 for land in ph.landings)]
    if landings:
        b = landings[-1]
        sel = ok & (t >= b - 3.0) & (t <= b) & ph.in_air_mask(t)
        if sel.sum() >= 2:
            cell = float(np.median(v[sel])) / n
            if cell < LAND_WORTH:
                findings.append(Finding(
                    'power', 'should_change' if cell < LAND_SHOULD else 'worth_a_look',
                    'Land earlier: the cells were nearly empty at landing',
                    f'{cell:.2f} V per cell under load in the last 3 s before {b:.1f} s ({n} '
                    f'cells, {cells_from}; land-now level {LAND_WORTH} V)', span(b - 3.0, b),
                    confidence=0.8, section='summary'))
    low = air & (v / n < BROWNOUT_CELL)
    if low.sum() >= 2:
        findings.append(Finding(
            'power', 'should_change', 'Brown-out risk: the pack voltage fell below 3.0 V per '
            'cell in the air', f'{low.sum()} samples below {BROWNOUT_CELL * n:.1f} V from '
            f'{t[low][0]:.1f} s (minimum {np.min(v[low]):.2f} V)', span(t[low][0], t[low][-1]),
            confidence=0.75, section='summary'))
    findings += _board_supply(fl, until)
    r_ohm = sag[1] if sag is not None else 0.0
    v_oc = v + r_ohm * np.where(np.isfinite(cur), cur, 0.0)   # the pack without its load sag
    findings += _uncompensated(fl, t, v_oc, ok, until)
    if np.isfinite(cur[air]).sum() >= 10:
        c = cur[air]
        base = float(np.nanpercentile(c, 99))
        med = float(np.nanmedian(c))
        spikes = np.flatnonzero(c > max(2.0 * base, med + 10.0))
        if len(spikes):
            findings.append(Finding(
                'power', 'worth_a_look', 'Current spikes in the air: check the ESCs and wiring',
                f'{len(spikes)} samples above {max(2 * base, med + 10):.0f} A (peak '
                f'{np.nanmax(c):.0f} A, in-air median {med:.1f} A) from {t[air][spikes[0]]:.1f} s',
                span(t[air][spikes[0]], t[air][spikes[-1]]), confidence=0.6, section='summary'))
    return findings


def _uncompensated(fl: Flight, t: np.ndarray, v: np.ndarray, ok: np.ndarray,
                   until: float | None) -> list[Finding]:
    """Hover command against the pack's open-circuit voltage (v: load sag added back, else a
    high command would lower the voltage and fake the effect), over 5 s hover windows:
    d ln(command) / d ln(V) near -1 means the thrust per command falls with the voltage (no
    battery compensation), near 0 the ESCs or the mixer compensate. Needs 10 s of hover over
    which the voltage changes by 2 % or more; a slope outside [-3, 0] is no voltage effect."""
    if not fl.has_motors:
        return []
    hover = fl.phases.hover_mask(t) & ok
    if until is not None:
        hover &= t < until
    if hover.sum() < 10:
        return []
    th = t[hover]
    m = resample(fl.log.channel('motor'), th).to_numpy()
    fin = np.all(np.isfinite(m), axis=1)
    cmd = np.where(fin, np.mean(np.where(fin[:, None], m, 0.0), axis=1), np.nan)
    keep = np.isfinite(cmd) & (cmd > 0.05)
    if keep.sum() < 10 or (th[keep][-1] - th[keep][0]) < 10.0:
        return []
    window = np.floor((th[keep] - th[keep][0]) / ELASTIC_WINDOW_S).astype(int)
    count = np.bincount(window)
    used = count > 0
    lv = (np.bincount(window, np.log(v[hover][keep])) / np.maximum(count, 1))[used]
    lc = (np.bincount(window, np.log(cmd[keep])) / np.maximum(count, 1))[used]
    if len(lv) < 3 or np.ptp(lv) < ELASTIC_MIN_DV:
        return []
    A = np.column_stack([np.ones(len(lv)), lv - lv.mean()])
    coef, _res, *_ = np.linalg.lstsq(A, lc, rcond=None)
    dof = max(len(lv) - 2, 1)
    sigma = float(np.sqrt(np.sum((lc - A @ coef) ** 2) / dof))
    stderr = sigma / float(np.sqrt(np.sum((lv - lv.mean()) ** 2)))
    e = float(coef[1])
    if not (-3.0 < e < -0.5 and e + 2 * stderr < -0.25):
        return []
    return [Finding(
        'power', 'worth_a_look', 'The motors lose thrust as the pack voltage falls: enable '
        'battery voltage compensation (ArduPilot MOT_BAT_VOLT_MAX/MIN, PX4 thrust compensation)',
        f'in steady hover the mean command rose as the open-circuit voltage fell from '
        f'{np.exp(lv.max()):.2f} to {np.exp(lv.min()):.2f} V: d ln(command) / d ln(V) = '
        f'{e:.2f} ± {stderr:.2f} (-1: uncompensated, 0: compensated)',
        span(th[keep][0], th[keep][-1]), confidence=float(np.clip(-e, 0.3, 0.9)),
        section='actuators', plot='motor')]


def _load_sag(t: np.ndarray, v: np.ndarray,
              i: np.ndarray) -> tuple[float, float, float, str] | None:
    """Voltage drop [V] under the in-air peak load (99th percentile current) from the pack
    resistance: V = V_oc(t) - R I, with V_oc a quadratic in time (the slow discharge, which is
    not sag). None when the current is not logged or does not vary by 1 A."""
    ok = np.isfinite(v) & np.isfinite(i)
    if ok.sum() < 20 or np.std(i[ok]) < 1.0:
        return None
    tau = (t[ok] - t[ok][0]) / max(t[ok][-1] - t[ok][0], 1e-9)
    A = np.column_stack([np.ones(ok.sum()), tau, tau**2, -i[ok]])
    coef, *_ = np.linalg.lstsq(A, v[ok], rcond=None)
    r_ohm = float(max(coef[3], 0.0))
    i_peak = float(np.percentile(i[ok], 99))
    return r_ohm * i_peak, r_ohm, i_peak, 'in-air voltage against current, discharge removed'


def _board_supply(fl: Flight, until: float | None) -> list[Finding]:
    for key, col in (('POWR', 'Vcc'), ('system_power', 'voltage5v_v')):
        frame = fl.log.topics.get(key)
        if frame is None or col not in frame:
            continue
        t = frame.index.to_numpy()
        v = frame[col].to_numpy(dtype=float)
        air = fl.phases.in_air_mask(t) & np.isfinite(v) & (v > 0.5)
        if until is not None:
            air &= t < until
        low = air & (v < VCC_MIN)
        if low.any():
            return [Finding('power', 'should_change', 'Brown-out signs: the flight controller '
                            'supply dropped in the air', f'{key}.{col} down to '
                            f'{np.min(v[low]):.2f} V (< {VCC_MIN} V) at {t[low][0]:.1f} s',
                            span(t[low][0], t[low][-1]), confidence=0.8, section='summary')]
    return []
