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
    from logtool.control.indi import butter2
    from logtool.dsp import lfilter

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


def _biquad_response(cutoff_hz: float, fs_hz: float, z1: np.ndarray) -> np.ndarray:
    """Frequency response of logtool.control.indi.butter2 at z^-1 = z1 (1 when off)."""
    from logtool.control.indi import butter2

    if not 0 < cutoff_hz < 0.5 * fs_hz:
        return np.ones_like(z1)
    c = butter2(cutoff_hz, fs_hz)
    return (c[0] + c[1] * z1 + c[2] * z1 * z1) / (1.0 + c[3] * z1 + c[4] * z1 * z1)


def aliased_gain_px4(params: Px4RateParams, loop_hz: float, gyro_lpf_hz: float,
                     f_lo_hz: float, n: int = 4000) -> Float1D:
    """In-phase gain (3,) of the legacy loop to rate-error content the log cannot resolve.

    The loop read the rate low-passed at IMU_GYRO_CUTOFF and differenced it through
    MC_DTERM_CUTOFF at loop_hz: G(f) = Re[LPF_g (KP + KD LPF_d (1 - z^-1) / T)], averaged
    from f_lo_hz to the loop Nyquist with a flat weight (sensor_combined logs unfiltered
    integrals, so the vibration in its samples is the IMU's, white as assumed).
    """
    dt = 1.0 / loop_hz
    f = np.linspace(max(f_lo_hz, 1e-3), 0.5 * loop_hz, n)
    z1 = np.exp(-2j * np.pi * f * dt)
    lpf_g = _biquad_response(gyro_lpf_hz, loop_hz, z1)
    lpf_d = _biquad_response(params.dgyro_cutoff_hz, loop_hz, z1)
    g = params.gains
    return np.array([float(np.mean(np.real(lpf_g * (g[0, j] + g[2, j] * lpf_d
                                                          * (1.0 - z1) / dt))))
                     for j in range(3)])


def decimated_legacy(ctl: Any, w: Float2D, sp: Float2D, t: Float1D, gain: Float1D,
                     split_hz: float = 0.5, **kw: Any) -> dict[str, Float2D]:
    """Legacy PX4 law on a gyro logged below twice IMU_GYRO_CUTOFF (see aliased_gain_px4).

    Rate and setpoint below split_hz [Hz] of the log run through Px4RateController.run (`kw`
    passed on); the error content above it (vibration the log aliases, sampled at other
    instants than the output's) adds gain x that error.
    """
    from logtool.dsp import butter, lfilter, lfilter_zi

    t = np.asarray(t, np.float64)
    fs = 1.0 / float(np.median(np.diff(t)))
    bb, aa = butter(1, min(split_hz / (0.5 * fs), 0.9))

    def low(x: Float2D) -> Float2D:
        x = np.asarray(x, np.float64)
        return lfilter(bb, aa, x, axis=0, zi=lfilter_zi(bb, aa)[:, None] * x[0][None, :])[0]

    w_low, sp_low = low(w), low(sp)
    out = dict(ctl.run(w_low, sp_low, t, **kw))
    e_hi = (np.asarray(sp) - sp_low) - (np.asarray(w) - w_low)
    kp = ctl.params.gains[0]
    out['torque'] = out['torque'] + gain * e_hi
    out['p'] = out['p'] + kp * e_hi
    out['d'] = out['d'] + (gain - kp) * e_hi
    return out
