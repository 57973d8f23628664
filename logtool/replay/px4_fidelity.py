"""PX4 before v1.10: how far the logged inputs can reproduce the rate controller's output.

Up to v1.9 mc_att_control ran the rate loop on every raw sensor_gyro sample (e.g. 400 Hz in
SITL), with D = KD (w[k-1] - w[k]) / dt on the rate low-passed by MC_DTERM_CUTOFF (none when 0).
The log holds sensor_combined, whose gyro is the integral over gyro_integral_dt (several raw
samples) divided by it, and actuator_controls_0 at ~10 Hz. The D term of white gyro noise at the
loop rate then is a signal the log does not hold: its variance, KD^2 sigma^2 sum (dh)^2 / T^2
with sigma the raw-sample noise and h the D filter's impulse response, bounds what any replay
from the logged gyro can explain of the logged output:

    R^2 <= 1 - var(D of raw noise) / var(logged output)

sigma is estimated from the in-air sensor_combined gyro: 1.4826 MAD of consecutive differences
/ sqrt(2), times sqrt(n) for the n raw samples each logged value averages (mean / minimum
gyro_integral_dt); only where sensor_combined is logged about every integration interval (a
gyro logged at 10 Hz holds motion in its differences, not noise). The estimate counts only
the D term (P on the raw noise lowers the ceiling further), so it is a ceiling, not a
prediction.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.control.px4_rate import Px4RateParams
from logtool.model.flightlog import FlightLog

RPY: Final = ('roll', 'pitch', 'yaw')
MIN_AVERAGED: Final = 1.2  # raw samples per logged gyro value: the loop's own ones unlogged


def _d_noise_gain(cutoff_hz: float, loop_hz: float) -> float:
    """sqrt(sum (h[k] - h[k-1])^2) of the D path's impulse response (1 without a filter)."""
    from scipy.signal import lfilter

    from logtool.control.indi import butter2

    if not 0 < cutoff_hz < 0.5 * loop_hz:
        return float(np.sqrt(2.0))
    c = butter2(cutoff_hz, loop_hz)
    imp = np.zeros(512)
    imp[0] = 1.0
    h = lfilter(c[:3], np.r_[1.0, c[3:]], imp)
    return float(np.sqrt(np.sum(np.diff(np.r_[0.0, h]) ** 2)))


def raw_gyro_ceiling(log: FlightLog, params: Px4RateParams, logged: Float2D,
                     active: np.ndarray, t: Float1D) -> dict[str, Any] | None:
    """The R^2 ceiling per axis set by the unlogged loop-rate gyro samples, or None where
    sensor_combined holds the loop's own samples (or no gyro_integral_dt is logged)."""
    if 'sensor_combined' not in log.topics:
        return None
    sc = log.topics['sensor_combined']
    cols = [f'gyro_rad[{i}]' for i in range(3)]
    if 'gyro_integral_dt' not in sc.columns or any(c not in sc.columns for c in cols):
        return None
    tg = sc.index.to_numpy(dtype=np.float64)
    t_air = np.asarray(t)[np.asarray(active, bool)]
    if len(t_air) < 3:
        return None
    air = (tg >= t_air[0]) & (tg <= t_air[-1])
    idt = sc['gyro_integral_dt'].to_numpy(dtype=np.float64)[air] * 1e-6   # us -> s
    idt = idt[idt > 0]
    if len(idt) < 30:
        return None
    period = float(np.percentile(idt, 2))
    n_avg = float(np.mean(idt)) / period
    spacing = float(np.median(np.diff(tg[air])))
    # the noise estimate needs consecutive logged samples about one integration interval apart
    if n_avg < MIN_AVERAGED or spacing > 2.0 * float(np.mean(idt)):
        return None
    d = np.diff(sc[cols].to_numpy(dtype=np.float64)[air], axis=0)
    mad = 1.4826 * np.median(np.abs(d - np.median(d, axis=0)), axis=0)
    sigma = mad / np.sqrt(2.0) * np.sqrt(n_avg)
    gain = _d_noise_gain(params.dgyro_cutoff_hz, 1.0 / period)
    d_noise = params.gains[2] * sigma * gain / period
    ok = np.asarray(active, bool) & np.isfinite(logged[:, 0])
    var = np.var(logged[ok], axis=0)
    axes = {a: {'raw_gyro_noise': round(float(sigma[j]), 5),
                'd_noise': round(float(d_noise[j]), 5),
                'logged_std': round(float(np.sqrt(var[j])), 5),
                'r2_ceiling': (round(float(1.0 - d_noise[j] ** 2 / var[j]), 3)
                               if var[j] > 0 and d_noise[j] > 0 else None)}
            for j, a in enumerate(RPY)}
    return {'loop_hz': round(1.0 / period, 1), 'raw_samples_per_logged': round(n_avg, 2),
            'axes': axes}
