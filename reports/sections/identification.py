"""Identified parameters: both methods with uncertainties, fit plots, and what could not be
identified and why (manual 000 tables 3-6 layout)."""

from __future__ import annotations

import numpy as np

from identification.airframe_id import IdentificationResult
from identification.estimate import PARAMETERS, ParameterEstimate
from logtool.airframe import Airframe
from logtool.model import FlightLog, resample
from reports.airborne import missing_channels
from reports.figures import COLORS, figure, to_svg
from reports.model import Figure, Finding, Section, Table

TITLE = 'Identified parameters'
SCATTER_POINTS = 4000  # per figure; dots are drawn as one raster image


def _cell(est: ParameterEstimate | None) -> str:
    if est is None:
        return '-'
    if not est.identifiable:
        return 'not identifiable'
    rel = abs(est.stderr / est.value) if est.value else float('nan')
    return f'{est.value:.4g} ± {est.stderr:.2g} ({100 * rel:.1f} %)'


def build(log: FlightLog, frame: Airframe | None, result: IdentificationResult | str | None,
          why: str | None) -> tuple[Section, list[Finding]]:
    """Build the section from the analysis' identification result (or the reason there is
    none); logtool.analysis.runs runs it (owner_airframe, run_identification, model_airframe)."""
    if frame is None or result is None:
        return Section('identification', TITLE,
                       missing=missing_channels(log, why or 'no airframe')), []
    if isinstance(result, str):
        return Section('identification', TITLE, missing=result), []
    findings: list[Finding] = []   # the analysis turns result.findings into findings
    ekf = result.ekf or {}
    rows, unknown = [], []
    for name, info in PARAMETERS.items():
        ls = result.parameters.get(name)
        combined = ls is not None and ls.identifiable and \
            ls.extra.get('provenance') == 'combined'
        rows.append((name, _cell(ls) + (' (combined with the airframe file)' if combined else ''),
                     _cell(ekf.get(name)), info.unit,
                     ', '.join(ls.segments[:3]) if ls is not None else ''))
        if ls is not None and not ls.identifiable:
            unknown.append(f'{name}: {ls.reason}')
    paragraphs = [f'Airframe {frame.name!r}: m = {frame.mass:.3f} kg, {frame.n_rotors} rotors, '
                  f'arm {frame.arm_length:.3f} m. Least squares (LS) with standard errors from '
                  'the residual covariance; the EKF estimates the same parameters as '
                  'random-walk states.']
    if unknown:
        paragraphs.append('Not identifiable from this log: ' + '; '.join(unknown) + '.')
    paragraphs += [f'Telemetry: {f.detail}' for f in result.findings]
    figures = [f for f in (_motor_plot(log, result), _thrust_plot(log, result)) if f is not None]
    derived = result.derived
    rows_d = tuple((k, f'{derived[k]:.4g}') for k in
                   ('th2s', 'tx2s', 'tz2s', 'hover_throttle', 'hover_throttle_logged',
                    'thrust_to_weight') if isinstance(derived.get(k), float))
    tables = [Table(('parameter', 'least squares', 'EKF', 'unit', 'segments'), tuple(rows),
                    'Identified parameters (manual 000 tables 3-6).')]
    if rows_d:
        tables.append(Table(('derived', 'value'), rows_d, 'Derived constants (000 eq. 3-37).'))
    data = result.to_json()
    return Section('identification', TITLE, tuple(paragraphs), tuple(tables), tuple(figures),
                   data=data), findings


def _estimate(result: IdentificationResult, name: str) -> float | None:
    est = result.parameters.get(name)
    return float(est.value) if est is not None and est.identifiable else None


def _motor_plot(log: FlightLog, result: IdentificationResult) -> Figure | None:
    C_r, w_b = _estimate(result, 'C_r'), _estimate(result, 'w_b')
    if C_r is None or w_b is None or not (log.has('motor') and log.has('rotor_speed')):
        return None
    rpm = log.channel('rotor_speed')
    cmd = resample(log.channel('motor'), rpm.index.to_numpy(), method='previous')
    step = max(1, len(rpm) * len(rpm.columns) // SCATTER_POINTS)
    with figure(height=3.4) as (fig, ax):
        a = ax[0]
        for i, col in enumerate(rpm.columns):
            if col in cmd:
                a.plot(cmd[col].to_numpy()[::step], rpm[col].to_numpy()[::step], '.', ms=2,
                       color=COLORS[i % len(COLORS)], alpha=0.4, label=col)
        s = np.linspace(0.0, 1.0, 20)
        a.plot(s, C_r * s + w_b, color='k', label=f'ω = {C_r:.0f}σ + {w_b:.0f}')
        a.set_xlabel('motor command σ [0-1]')
        a.set_ylabel('rotor speed [rad/s]')
        a.legend(loc='upper left', ncol=3)
        return Figure(to_svg(fig), 'Motor map: measured rotor speed against command, and the '
                      'least-squares fit (steady segments; lag makes dynamic points scatter).')


def _thrust_plot(log: FlightLog, result: IdentificationResult) -> Figure | None:
    c_T = _estimate(result, 'c_T')
    if c_T is None or not (log.has('rotor_speed') and log.has('accel')):
        return None
    rpm = log.channel('rotor_speed')
    acc = resample(log.channel('accel'), rpm.index.to_numpy())['z'].to_numpy()
    pred = -c_T * np.nansum(rpm.to_numpy() ** 2, axis=1) / result.airframe.mass
    ok = np.isfinite(acc) & np.isfinite(pred) & (pred < -2.0)
    if ok.sum() < 10:
        return None
    step = max(1, int(ok.sum()) // SCATTER_POINTS)
    with figure(height=3.2) as (fig, ax):
        t = rpm.index.to_numpy()[ok][::step]
        ax[0].plot(t, (acc[ok] - pred[ok])[::step], '.', ms=2, color=COLORS[0])
        ax[0].axhline(0.0, color='k', lw=0.8)
        ax[0].set_xlabel('time [s]')
        ax[0].set_ylabel('a_z - (-c_T Σω²/m) [m/s²]')
        return Figure(to_svg(fig), 'Thrust fit residual: measured vertical specific force minus '
                      'the identified thrust model (drag and manoeuvres show as structure).')
