"""Rate logs that alias vibration, and the rate-loop signals rebuilt without it.

A rate logged as 50 Hz snapshots of a loop-rate signal low-passed at, say, 40 Hz keeps the
50-100 Hz vibration that filter passes, and the sampling folds it anywhere into 0-25 Hz. No
rate-loop model reproduces that part of the logged rates, and in the logged torque command (the
controller's answer to the same vibration, sampled the same way) it is noise in the regressor:
the fitted effectiveness b is biased (simulated 70 Hz resonances: +1..+30 %).

Where the raw gyro is logged at least RAW_FASTER times as fast as the rates, `aliased_share`
measures that part per axis. Where it exceeds ALIAS_MAX on roll or pitch, the raw gyro covers
RAW_COVER_MIN of the in-air samples and the autopilot's rate law can be replayed (PX4 v1.10+),
`unaliased` rebuilds the signals on the same clock:
- rates: the raw gyro through the autopilot's rate low-pass (causal, as flown), then a zero-phase
  low-pass at ALIAS_BAND of the rate log's sample rate, plus the mean in-air difference to the
  logged rates (the gyro bias the estimator removed from them);
- command: PX4's rate law with the gains in force (logtool.control.px4_rate) replayed on those
  rates before the zero-phase low-pass, at the raw gyro's rate, the setpoint's snapshots
  interpolated, its integrator from rate_ctrl_status where logged, then the same low-pass.
Body FRD, rad/s; the command is dimensionless as the autopilot's.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.dsp import butter, sosfilt, sosfiltfilt
from logtool.model import FlightLog, median_rate, resample
from logtool.tuning.data import RateData, flight_parameters

ALIAS_BAND = 0.4    # fraction of the rate log's sample rate kept of the raw gyro
RAW_FASTER = 2.0    # the raw gyro must be logged at least this much faster than the rates
RAW_COVER_MIN = 0.99  # share of the in-air samples the raw gyro must cover to rebuild from it
ALIAS_MAX = 0.1     # design choice: aliased share (roll or pitch) above which the data are rebuilt


@dataclass(frozen=True, slots=True)
class RawRates:
    """The raw gyro at its own samples t [s]: `filtered` through the autopilot's rate low-pass,
    `band` also through the zero-phase low-pass at ALIAS_BAND x the rate log's rate [rad/s]."""

    t: Float1D
    filtered: Float2D
    band: Float2D
    note: str


def on_times(t: Float1D, t_src: Float1D, x: Float2D) -> Float2D:
    """The columns of x (sampled at t_src [s]) linearly interpolated at t [s]."""
    return np.column_stack([np.interp(t, t_src, x[:, j]) for j in range(x.shape[1])])


def _rate_lowpass_hz(params: Mapping[str, Any], autopilot: str) -> float:
    from logtool.tuning.filters import gyro_filters

    return next((float(f.freq_hz) for f in gyro_filters(params, autopilot)
                 if f.kind == 'lowpass2' and f.applies_to == 'rates' and f.freq_hz), 0.0)


def raw_rates(log: FlightLog, data: RateData, params: Mapping[str, Any],
              autopilot: str) -> RawRates | None:
    """The raw gyro filtered for comparison with the rates of `data`; None where it is not
    logged at least RAW_FASTER times as fast. The logged rates are bias-corrected (PX4's
    vehicle_angular_velocity by the estimator's gyro bias) and the raw gyro is not: their mean
    in-air difference is added to it."""
    rate_hz = data.rate_hz
    if not log.has('gyro_raw'):
        return None
    raw = log.channel('gyro_raw')[['x', 'y', 'z']]
    t = raw.index.to_numpy(np.float64)
    vals = raw.to_numpy(np.float64)
    ok = np.all(np.isfinite(vals), axis=1)
    t, vals = t[ok], vals[ok]
    if len(t) < 100:
        return None
    fs = median_rate(t)
    if not fs >= RAW_FASTER * rate_hz:
        return None
    fc = _rate_lowpass_hz(params, autopilot)
    note = f'raw gyro at {fs:.0f} Hz'
    if 0.0 < fc < 0.45 * fs:
        vals = sosfilt(butter(2, fc, 'low', fs=fs, output='sos'), vals, axis=0)
        note += f' through the {fc:g} Hz rate low-pass'
    band = sosfiltfilt(butter(4, ALIAS_BAND * rate_hz, 'low', fs=fs, output='sos'), vals, axis=0)
    diff = data.gyro - on_times(data.t, t, band)
    inside = (data.t >= t[0]) & (data.t <= t[-1])
    use = data.in_air & inside if (data.in_air & inside).sum() > 10 else inside
    bias = diff[use].mean(axis=0)
    return RawRates(t, vals + bias, band + bias,
                    note + f', zero-phase low-pass at {ALIAS_BAND * rate_hz:.0f} Hz, plus the '
                    'mean in-air difference of the logged rates (the bias the estimator removed)')


def aliased_share(data: RateData, raw: RawRates) -> tuple[float | None, ...]:
    """Per axis, the share of the logged rates' in-air variance that the raw gyro below
    ALIAS_BAND x the rate log's rate does not hold, compared at the logged samples."""
    m = data.in_air & (data.t >= raw.t[0]) & (data.t <= raw.t[-1])
    out: list[float | None] = [None, None, None]
    for j in range(3):
        y = data.gyro[m, j]
        var = float(np.var(y)) if len(y) > 10 else 0.0
        if var > 0:
            clean = np.interp(data.t[m], raw.t, raw.band[:, j])
            out[j] = float(np.clip(np.mean((y - clean) ** 2) / var, 0.0, 1.0))
    return tuple(out)


def _covered(data: RateData, raw: RawRates) -> float:
    """Share of the in-air samples of `data` with a raw gyro sample within two of its
    intervals (a rebuild interpolates across nothing longer)."""
    t = data.t[data.in_air] if data.in_air.any() else data.t
    if not len(t):
        return 0.0
    k = np.clip(np.searchsorted(raw.t, t), 1, len(raw.t) - 1)
    gap = np.minimum(np.abs(raw.t[k] - t), np.abs(t - raw.t[k - 1]))
    return float(np.mean(gap <= 2.0 / median_rate(raw.t)))


def _replayed_command(log: FlightLog, data: RateData, raw: RawRates,
                      params: Mapping[str, Any]) -> tuple[Float2D | None, str]:
    """PX4's rate law replayed on the filtered raw gyro, low-passed like the rates, on data.t."""
    from logtool.control.px4_rate import Px4RateController, Px4RateParams
    from logtool.replay.inputs import topic_on

    if not log.has('rate_setpoint'):
        return None, 'no rate setpoint to replay the rate law on'
    try:
        p = Px4RateParams.from_parameters(params)
    except ValueError as err:
        return None, str(err)
    if p.generation == 'legacy':
        return None, 'PX4 before v1.10: its rate loop read other rates than the raw gyro'
    # the setpoint's snapshots interpolated: held, they would lag it by half a log interval
    sp = np.nan_to_num(resample(log.channel('rate_setpoint')[['x', 'y', 'z']], raw.t)
                       .to_numpy())
    integ = topic_on(log, 'rate_ctrl_status',
                     ['rollspeed_integ', 'pitchspeed_integ', 'yawspeed_integ'], raw.t)
    idx = np.clip(np.searchsorted(data.t, raw.t), 0, len(data.t) - 1)
    out = Px4RateController(p).run(raw.filtered, sp, raw.t, freeze=~data.in_air[idx],
                                   logged_integrator=integ)
    fs = median_rate(raw.t)
    tq = sosfiltfilt(butter(4, ALIAS_BAND * data.rate_hz, 'low', fs=fs, output='sos'),
                     out['torque'], axis=0)
    cmd = on_times(data.t, raw.t, tq)
    how = ('integrator from rate_ctrl_status' if integ is not None
           else 'integrator replayed (rate_ctrl_status not logged)')
    return cmd, (f'PX4 rate law ({p.generation}, the gains in force) replayed on the raw gyro '
                 f'at its {fs:.0f} Hz before the zero-phase low-pass, then low-passed the same; '
                 f'{how}')


def unaliased(log: FlightLog, data: RateData) -> RateData:
    """`data` with its aliased share; rebuilt without the aliasing where that share exceeds
    ALIAS_MAX on roll or pitch and the rate law can be replayed (see the module text)."""
    autopilot = str(log.source.autopilot or '').lower()
    params = flight_parameters(log)[0]
    raw = raw_rates(log, data, params, autopilot)
    if raw is None:
        return data
    share = aliased_share(data, raw)
    data = replace(data, aliased_share=share)
    worst = max((s for s in share[:2] if s is not None), default=0.0)
    if worst <= ALIAS_MAX:
        return data
    covered = _covered(data, raw)
    if covered < RAW_COVER_MIN:
        return replace(data, rates_source=f'{data.rates_source}; not rebuilt: the raw gyro '
                       f'covers {covered:.0%} of the in-air samples (needs '
                       f'{RAW_COVER_MIN:.0%})')
    if autopilot == 'px4':
        cmd, how = _replayed_command(log, data, raw, params)
    else:
        cmd, how = None, f'only PX4\'s rate law is replayed here ({autopilot or "unknown"})'
    if cmd is None:
        return replace(data, rates_source=f'{data.rates_source}; not rebuilt: {how}')
    gyro = on_times(data.t, raw.t, raw.band)
    return replace(
        data, gyro=gyro, command=cmd, logged_gyro=data.gyro,
        rates_source=f'{raw.note} ({worst:.0%} of the logged rates\' variance was vibration '
                     f'aliased by their {data.rate_hz:.0f} Hz log)',
        command_source=f'{how} (the logged command, {data.command_source}, is aliased the '
                       'same way)')
