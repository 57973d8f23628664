"""Closed-loop validation: the autopilot's rate controller on the identified plant reproduces the
logged rates (R^2 per axis over the in-air samples).

The loop (logtool.tuning.closed_loop) is driven by the logged rate setpoint, with the attitude
loop closed to first order, and by the slow disturbance reconstructed from the log: the part of
dw/dt - b lag(u)(t - delay) - bias below DISTURBANCE_HZ (wind, trim drift; the fit itself uses
only what lies above that frequency, so the loop dynamics there come from the model alone).
R^2 is reported with and without that disturbance.

Where the rate log aliases vibration, the rates and the command it is compared on are those
logtool.tuning.alias rebuilt from the raw gyro (`aliased_share`, `r2_logged_rates` per axis).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from logtool.dsp import butter, sosfiltfilt
from logtool.model import FlightLog, resample
from logtool.replay.metrics import none_if_nan, r2
from logtool.tuning.alias import ALIAS_BAND, ALIAS_MAX
from logtool.tuning.closed_loop import LoopController, PlantParams, fly, loop_rate_hz
from logtool.tuning.data import RateData, flight_parameters, rate_data, rebuilt
from logtool.tuning.fit import HIGHPASS_HZ, _Regressor
from logtool.tuning.plant import AXES, RateModel

DISTURBANCE_HZ = HIGHPASS_HZ
SPECTRUM_S = 4.0         # Welch window of the coherence and setpoint-response figures [s]
R2_TARGET = 0.8          # the validation a model must pass to be tuned on (roll and pitch)


def modelled(data: RateData) -> np.ndarray:
    """Samples the rate-loop model describes: in the air with no motor at its limit (the fit's
    samples). Elsewhere the validation's loop follows the logged rate and command, no
    disturbance is reconstructed, and nothing is scored."""
    return data.in_air & ~data.saturated


def fitted_plant(model: RateModel) -> PlantParams:
    """Plant from every axis's fit (identified or not; b <= 0 or absent -> 0)."""
    def val(name: str, j: int, default: float) -> float:
        v = getattr(model.axes[AXES[j]], name)
        return float(v) if v is not None and np.isfinite(v) else default
    b = np.array([max(val('b', j, 0.0), 0.0) for j in range(3)])
    return PlantParams(b, np.array([val('delay_s', j, 0.02) for j in range(3)]),
                       np.array([val('tau_s', j, 0.0) for j in range(3)]),
                       np.array([val('bias', j, 0.0) if b[j] > 0 else 0.0 for j in range(3)]),
                       np.array([val('lead', j, 0.0) if b[j] > 0 else 0.0 for j in range(3)]))


def disturbance(data: RateData, plant: PlantParams, cutoff_hz: float = DISTURBANCE_HZ,
                ) -> np.ndarray:
    """Unexplained angular acceleration [rad/s^2] below cutoff_hz, row k over [t_k, t_k+1)."""
    out = np.zeros((len(data.t), 3))
    ok = modelled(data)
    air = ok[1:] & ok[:-1]
    dt = np.diff(data.t)
    fc = min(cutoff_hz, 0.4 * data.rate_hz)
    sos = butter(2, fc, 'low', fs=data.rate_hz, output='sos')
    for j in range(3):
        if plant.b[j] <= 0:
            continue
        reg = _Regressor(data.t, data.command[:, j])
        tau_d = (float(plant.tau[j]), np.array([float(plant.delay[j])]))
        x = reg.x(*tau_d)[:, 0]
        if plant.lead is not None and plant.lead[j] != 0:      # + lead d/dt lag(u)
            x = x + plant.lead[j] / plant.b[j] * np.diff(reg.v(*tau_d)[:, 0]) \
                / np.where(dt > 0, dt, 1.0)
        e = np.diff(data.gyro[:, j]) / np.where(dt > 0, dt, 1.0) - plant.b[j] * x - plant.bias[j]
        e = np.where(air, e, 0.0)
        out[:-1, j] = np.where(air, sosfiltfilt(sos, e), 0.0)
    return out


def as_flown(log: FlightLog, model: RateModel, overrides: Mapping[str, float] | None = None
             ) -> tuple[dict[str, Any], LoopController]:
    """The parameters in force during the flight window (+ overrides) and the autopilot's rate
    controller they give.

    Raises:
        ValueError: The parameters hold no rate gains of the model's autopilot.
    """
    params = {**flight_parameters(log)[0], **(overrides or {})}
    return params, LoopController.from_parameters(params, model.autopilot)


def simulate_log(log: FlightLog, model: RateModel, overrides: Mapping[str, float] | None = None,
                 *, with_disturbance: bool = True, plant: PlantParams | None = None,
                 ) -> dict[str, Any]:
    """Fly the autopilot's controller (the parameters in force during the flight window,
    logtool.tuning.data.flight_parameters, + overrides) on the model along the log.

    Returns:
        't' (loop grid [s]), 'rate' and 'command' (m, 3) simulated, 'controller', 'rate_hz'.

    Raises:
        ValueError: The log's parameters hold no rate gains of its autopilot, or no setpoint.
    """
    data = model.data if model.data is not None else rate_data(log)
    if not log.has('rate_setpoint'):
        msg = 'the log has no rate setpoint to drive the closed loop'
        raise ValueError(msg)
    params, ctrl = as_flown(log, model, overrides)
    plant = plant or fitted_plant(model)
    hz = loop_rate_hz(params, model.autopilot, data.rate_hz)
    sp_frame = log.channel('rate_setpoint')[['x', 'y', 'z']]
    t_sp = sp_frame.index.to_numpy(np.float64)
    dist = disturbance(data, plant) if with_disturbance else None
    tl, w, u = fly(ctrl, plant, data.t, np.nan_to_num(resample(sp_frame, data.t,
                                                                   method='previous').to_numpy()),
                   data.gyro, data.command, ~modelled(data), hz, disturbance=dist,
                   setpoint_source=(t_sp, np.nan_to_num(sp_frame.to_numpy())))
    return {'t': tl, 'rate': w, 'command': u, 'controller': ctrl.name, 'rate_hz': hz}


def _welch(signals: list[np.ndarray], nper: int) -> list[np.ndarray]:
    """Hann-windowed, mean-removed rfft of every half-overlapping nper-sample segment of each
    signal, (segments, bins) each: cross spectra are means of conj(F_a) F_b over segments."""
    idx = np.arange(0, len(signals[0]) - nper + 1, nper // 2)[:, None] + np.arange(nper)
    win = np.hanning(nper)
    out = []
    for x in signals:
        seg = x[idx]
        out.append(np.fft.rfft((seg - seg.mean(axis=1, keepdims=True)) * win, axis=1))
    return out


def setpoint_figures(data: RateData, setpoint: np.ndarray, sim: np.ndarray,
                     j: int) -> tuple[float | None, float | None]:
    """(coherent share, setpoint-response R^2) of axis j over the in-air samples (joined on a
    uniform grid at the gyro rate; Welch, SPECTRUM_S windows), None with too few samples.

    Coherent share: the part of the logged rate variance coherent with the rate setpoint, an
    upper bound (to the spectral resolution) of the R^2 any setpoint-driven model can reach.
    Setpoint-response R^2: the model's setpoint-to-rate response (flown without disturbance,
    `sim`) against the logged one, 1 - sum S_ss |T_sim - T_log|^2 / sum S_ss |T_log|^2 with
    H1 estimates T = S_s,w / S_ss. It scores what the model must reproduce to be tuned on and
    leaves out the rate the setpoint does not drive (disturbance torques, which no log
    records); T_log is biased where the setpoint itself answers disturbances (attitude loop).
    """
    m = data.in_air
    if m.sum() < 256:
        return None, None
    t = data.t[m]
    grid = np.arange(t[0], t[-1], 1.0 / data.rate_hz)
    keep = np.interp(grid, data.t, m.astype(float)) > 0.5
    nper = int(min(keep.sum() // 4, max(64, 2 ** int(np.log2(SPECTRUM_S * data.rate_hz)))))
    if nper < 32:
        return None, None
    fw, fs, fy = _welch([np.interp(grid, data.t, x)[keep]
                         for x in (data.gyro[:, j], setpoint[:, j], sim)], nper)
    sww = np.mean(np.abs(fw) ** 2, axis=0)[1:]
    sss = np.mean(np.abs(fs) ** 2, axis=0)[1:]
    ssw = np.mean(np.conj(fs) * fw, axis=0)[1:]
    ssy = np.mean(np.conj(fs) * fy, axis=0)[1:]
    ok = sss > 1e-12 * max(float(sss.max()), 1e-300)
    coh = np.where(ok & (sww > 0), np.abs(ssw) ** 2 / np.where(ok, sss, 1.0)
                   / np.where(sww > 0, sww, 1.0), 0.0)
    share = float(np.sum(coh * sww) / np.sum(sww)) if np.sum(sww) > 0 else None
    t_log, t_sim = ssw[ok] / sss[ok], ssy[ok] / sss[ok]
    den = float(np.sum(sss[ok] * np.abs(t_log) ** 2))
    resp = 1.0 - float(np.sum(sss[ok] * np.abs(t_sim - t_log) ** 2)) / den if den > 0 else None
    return share, resp


def _as_flown_stability(log: FlightLog, model: RateModel,
                        overrides: Mapping[str, float] | None) -> list[dict[str, float] | None]:
    """Per axis, the phase [deg] and gain [dB] margins of the controller as flown (+ overrides)
    on the identified plant (logtool.tuning.loop.margins), None where not determined."""
    from logtool.tuning.loop import margins

    try:
        ctrl = as_flown(log, model, overrides)[1]
    except ValueError:
        return [None, None, None]
    plant = fitted_plant(model)
    out: list[dict[str, float] | None] = []
    for j in range(3):
        _, pm, gm, _ = margins(ctrl, plant, j) if plant.b[j] > 0 else (None, None, None, None)
        out.append(None if pm is None or gm is None else
                   {'phase_margin_deg': float(pm),
                    'gain_margin_db': float(gm) if np.isfinite(gm) else None})
    return out


def _finite(x: float | None) -> float | None:
    return None if x is None else none_if_nan(x)


def validate_closed_loop(log: FlightLog, model: RateModel,
                         overrides: Mapping[str, float] | None = None) -> dict[str, Any]:
    """R^2 of the simulated against the logged rates per axis (in air), JSON-ready.

    Keys: 'controller', 'rate_hz', 'disturbance_hz', 'target_r2', 'axes' {AXIS: {'r2',
    'r2_setpoint_only', 'rms_error', 'identified', 'diverged' (the simulated loop ran away:
    the model or the replayed controller is wrong there), 'setpoint_coherent_share',
    'r2_setpoint_response' (setpoint_figures), 'aliased_share' (RateData), 'r2_logged_rates'
    (against the logged rates where they were rebuilt without their aliasing, else None)}},
    'passed' (r2 of roll and pitch >= target),
    'passed_setpoint_response' (r2_setpoint_response of roll and pitch >= target),
    'notes'; or 'error' with the reason when the loop cannot be flown.
    """
    data = model.data if model.data is not None else rate_data(log)
    try:
        full = simulate_log(log, model, overrides)
        bare = simulate_log(log, model, overrides, with_disturbance=False)
    except ValueError as err:
        return {'error': str(err), 'axes': {}, 'passed': False}
    m = modelled(data)
    sp_on = np.nan_to_num(resample(log.channel('rate_setpoint')[['x', 'y', 'z']], data.t,
                                   method='previous').to_numpy())
    alias = data.aliased_share
    logged = data.logged_gyro
    stable = _as_flown_stability(log, model, overrides)
    axes = {}
    for j, ax in enumerate(AXES):
        sim = np.interp(data.t, full['t'], full['rate'][:, j])
        sim0 = np.interp(data.t, bare['t'], bare['rate'][:, j])
        share, resp = setpoint_figures(data, sp_on, sim0, j)
        axes[ax] = {'r2': none_if_nan(r2(data.gyro[m, j], sim[m])),
                    'r2_setpoint_only': none_if_nan(r2(data.gyro[m, j], sim0[m])),
                    'rms_error': none_if_nan(float(np.sqrt(np.mean((sim[m] - data.gyro[m, j])
                                                                   ** 2))) if m.any() else
                                             float('nan')),
                    'identified': model.axes[ax].identifiable,
                    'diverged': bool(m.any() and np.max(np.abs(sim[m])) > 10.0 * np.max(
                        np.abs(data.gyro[m, j])) + 1.0),
                    'setpoint_coherent_share': share,
                    'aliased_share': _finite(alias[j]),
                    'as_flown_margins': stable[j],
                    'r2_logged_rates': None if logged is None else none_if_nan(
                        r2(logged[m, j], sim[m])),
                    'r2_setpoint_response': _finite(resp)}
    passed = all((axes[a]['r2'] or -np.inf) >= R2_TARGET for a in ('roll', 'pitch'))
    passed_sr = all((axes[a]['r2_setpoint_response'] or -np.inf) >= R2_TARGET
                    for a in ('roll', 'pitch'))
    notes = [f'{full["controller"]} rate controller with the parameters in force during the '
             f'flight window at {full["rate_hz"]:.0f} Hz on the identified plant, driven by the '
             'logged rate setpoint (attitude loop closed to first order)',
             *flight_parameters(log)[1],
             f'r2 adds the disturbance reconstructed below {DISTURBANCE_HZ:g} Hz; '
             'r2_setpoint_only flies without it; setpoint_coherent_share is the share of the '
             'logged rate variance coherent with the setpoint (what a setpoint-driven model can '
             'explain at most)',
             'r2_setpoint_response: the setpoint-to-rate response of the model (no '
             'disturbance) against the logged one, weighted by the setpoint spectrum; it leaves '
             'out the rate the setpoint does not drive (unlogged disturbance torques)']
    worst = max((a for a in alias[:2] if a is not None), default=None)
    if worst is not None:
        notes.append(f'aliased_share: the share of the logged rates\' variance that the raw '
                     f'gyro below {ALIAS_BAND * data.rate_hz:.0f} Hz does not hold (vibration '
                     f'folded in by the {data.rate_hz:.0f} Hz rate log); roll/pitch up to '
                     f'{worst:.0%}')
    if logged is not None:
        notes.append(f'above {ALIAS_MAX:.0%} the rates and the command were rebuilt without '
                     f'the aliasing (rates: {data.rates_source}; command: '
                     f'{data.command_source}): r2 is against those rates, r2_logged_rates '
                     'against the aliased logged ones')
    elif worst is not None and worst > 1.0 - R2_TARGET:
        notes.append('the aliased share alone keeps r2 below the target and the signals could '
                     f'not be rebuilt ({data.rates_source}): log the rates faster (PX4 '
                     'SDLOG_PROFILE high rate, ArduPilot fast RATE)')
    if logged is None and (how := rebuilt(data)) is not None:
        notes.append(f'signals rebuilt: {how}')   # a command logged too slowly
    bad = [f'{ax} (phase margin {st["phase_margin_deg"]:.0f} deg, gain margin '
           f'{st["gain_margin_db"]:.1f} dB)' if st['gain_margin_db'] is not None else
           f'{ax} (phase margin {st["phase_margin_deg"]:.0f} deg)'
           for ax, st in zip(AXES, stable, strict=True)
           if st is not None and model.axes[ax].identifiable
           and (st['phase_margin_deg'] < 0.0 or (st['gain_margin_db'] or 0.0) < 0.0)]
    if bad:
        notes.append('the controller as flown is unstable on the identified plant on '
                     + ', '.join(bad) + ', though the vehicle flew: the plant contradicts '
                     'the flight there (too little excitation, or a delay or gain the log '
                     'cannot resolve), and it is not tuned on')
    if not m.any():
        notes.append('no in-air samples: nothing to compare')
    return {'controller': full['controller'], 'rate_hz': full['rate_hz'],
            'disturbance_hz': DISTURBANCE_HZ, 'target_r2': R2_TARGET, 'axes': axes,
            'passed': passed, 'passed_setpoint_response': passed_sr, 'notes': notes}


def highlighted_notes(validation: Mapping[str, Any] | None) -> list[str]:
    """The validation notes a reader of `tune` and the report must see: signals rebuilt (an
    aliasing or too slow log) and a plant the flown controller is unstable on."""
    keys = ('alias', 'signals rebuilt', 'unstable on the identified plant')
    return [n for n in (validation or {}).get('notes', ()) if any(k in n for k in keys)]
