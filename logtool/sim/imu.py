"""IMU model: raw sensor at kHz with blade-pass vibration, clipping at full scale, decimation to
the logged rate (aliasing), and the vibration / clip metrics the autopilots log.

Without vibration and without a raw rate (realism.imu_sample_rate_hz None) the IMU is sampled
at the log rate straight from the physics grid (sensors.imu), the identification model.
Otherwise the raw IMU runs at imu_sample_rate_hz (default: the physics rate), truth linearly
interpolated; each rotor adds sinusoids at blades x its angle (blade pass) with amplitude
growing as (w / w_hover)^2 and a random, slowly wandering phase per axis; white noise has the
configured std per raw sample; accelerometer samples clip at +-accel_range_g. The logged sample
is the latest raw one (aliasing) or the mean since the previous (realism.imu_average).

Vibration metrics (stream 'vibration' at 10 Hz, as ArduPilot logs VIBE): ArduPilot's
VibeX/Y/Z = sqrt(LPF_2Hz((a - LPF_5Hz(a))^2)) per axis [m/s^2] on the raw (or logged) samples
(the same of the gyro, as a norm: gyro_vibe [rad/s]);
clip = cumulative count of samples with any axis at full scale (VIBE.Clip); clip_x..z =
cumulative per axis (PX4 vehicle_imu_status.accel_clipping).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Final

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.sim import sensors
from logtool.sim.rigid_body import GRAVITY, N_BODY

if TYPE_CHECKING:
    from logtool.sim.flight import SimConfig

VIBE_RATE_HZ: Final = 10.0
ACCEL_AXIS_WEIGHT: Final = (0.6, 0.6, 1.0)
GYRO_AXIS_WEIGHT: Final = (1.0, 1.0, 0.5)
PHASE_WALK: Final = 2.5  # rad / sqrt(s)


def _lowpass(x: Float2D, fc: float, fs: float) -> Float2D:
    """First-order low-pass (ArduPilot LowPassFilter) along axis 0, started at x[0]."""
    from logtool.dsp import lfilter
    a = 1.0 - np.exp(-2.0 * np.pi * fc / fs)
    y, _ = lfilter([a], [1.0, a - 1.0], x, axis=0, zi=(1.0 - a) * x[:1])
    return y


def _vibe(x: Float2D, rate_hz: float) -> Float2D:
    """ArduPilot's vibration level sqrt(LPF_2Hz((x - LPF_5Hz(x))^2)) per axis."""
    return np.sqrt(_lowpass((x - _lowpass(x, 5.0, rate_hz)) ** 2, 2.0, rate_hz))


def vibration_metrics(t: Float1D, acc: Float2D, gyro: Float2D, clipped: np.ndarray,
                      rate_hz: float) -> dict[str, Float1D]:
    """Return the 10 Hz vibration stream of IMU samples acc [m/s^2], gyro [rad/s] at rate_hz.

    Columns: vibe_x..z [m/s^2], gyro_vibe [rad/s] (norm of the per-axis gyro levels), clip,
    clip_x..z (cumulative clipped-sample counts).
    """
    vibe = _vibe(acc, rate_hz)
    idx = sensors.sample_indices(len(t), rate_hz, VIBE_RATE_HZ)
    per_axis = np.cumsum(clipped, axis=0)[idx]
    total = np.cumsum(np.any(clipped, axis=1))[idx]
    out = {'t': t[idx], 'clip': total.astype(np.float64),
           'gyro_vibe': np.linalg.norm(_vibe(gyro, rate_hz)[idx], axis=1)}
    for i, ax in enumerate('xyz'):
        out[f'vibe_{ax}'] = vibe[idx, i]
        out[f'clip_{ax}'] = per_axis[:, i].astype(np.float64)
    return out


def _blade_pass(t_raw: Float1D, t: Float1D, rotor_speed: Float2D, w_hover: float, blades: int,
                amplitude: float, weights: tuple[float, float, float], phase: Float2D,
                rng: np.random.Generator) -> Float2D:
    """Sum over rotors of amplitude w_a (w_i / w_h)^2 / sqrt(n) sin(blades theta_i + phase).

    Each rotor's phase also random-walks (PHASE_WALK rad/sqrt(s)): the rotors' tones decorrelate
    within about 0.2 s even at equal speeds, so the mean square is sum_i a_i^2 / 2 (RMS
    amplitude / sqrt 2) whatever the initial phases, with a ~0.5 Hz wide line.
    """
    n = rotor_speed.shape[1]
    dt = np.diff(t)
    theta = np.vstack([np.zeros((1, n)),
                       np.cumsum(0.5 * (rotor_speed[1:] + rotor_speed[:-1]) * dt[:, None], axis=0)])
    theta *= blades
    theta[1:] += np.cumsum(rng.normal(0.0, 1.0, (len(dt), n)) * PHASE_WALK
                           * np.sqrt(dt)[:, None], axis=0)
    out = np.zeros((len(t_raw), 3))
    for i in range(n):
        th = np.interp(t_raw, t, theta[:, i])
        level = (np.interp(t_raw, t, rotor_speed[:, i]) / w_hover) ** 2 * amplitude / np.sqrt(n)
        for a in range(3):
            out[:, a] += weights[a] * level * np.sin(th + phase[i, a])
    return out


RESONANCE_TONES: Final = (0.8, 1.0, 1.25)   # x the frame resonance frequency
RESONANCE_GRID_HZ: Final = 200.0            # grid of the tones' wandering phases (slow)


def resonance(t: Float1D, config: SimConfig) -> Float2D:
    """Gyro signal of the frame resonance (Faults.frame_resonance) at times t [s], (n, 3)
    [rad/s]: per axis GYRO_AXIS_WEIGHT x amplitude / sqrt 3 x the sum of sin(2 pi k f t + phase)
    over k in RESONANCE_TONES, each phase random-walking (PHASE_WALK) on one fixed grid, so
    that the controller's ticks and the raw IMU samples read one signal."""
    freq, amp = config.faults.frame_resonance
    out = np.zeros((len(t), 3))
    if freq <= 0.0 or amp <= 0.0 or not len(t):
        return out
    rng = np.random.default_rng([config.seed, 4])
    grid = np.arange(0.0, max(float(t[-1]), config.duration) + 0.01, 1.0 / RESONANCE_GRID_HZ)
    walk = np.cumsum(rng.normal(0.0, PHASE_WALK / np.sqrt(RESONANCE_GRID_HZ),
                                (len(grid), len(RESONANCE_TONES), 3)), axis=0)
    start = rng.uniform(0.0, 2.0 * np.pi, (len(RESONANCE_TONES), 3))
    for k, mult in enumerate(RESONANCE_TONES):
        for a in range(3):
            phase = np.interp(t, grid, walk[:, k, a]) + start[k, a]
            out[:, a] += GYRO_AXIS_WEIGHT[a] * amp / np.sqrt(len(RESONANCE_TONES)) \
                * np.sin(2.0 * np.pi * mult * freq * t + phase)
    return out


def imu_streams(t: Float1D, xs: Float2D, fs: Float2D, w_hover: float, config: SimConfig,
                rng: np.random.Generator) -> tuple[dict[str, Float1D], Float2D,
                                                   dict[str, Float1D], dict[str, Any],
                                                   dict[str, Float1D] | None]:
    """Return the logged IMU stream, its biases (2, 3), the vibration stream, a truth note and
    the raw gyro at the raw IMU rate (SensorConfig.raw_gyro_log with a raw IMU, else None)."""
    cfg, faults, realism = config.sensors, config.faults, config.realism
    limit = faults.accel_range_g * GRAVITY
    raw = faults.vibration_g > 0 or faults.vibration_gyro > 0 \
        or faults.frame_resonance[1] > 0 or realism.imu_sample_rate_hz is not None
    if not raw:
        idx = sensors.sample_indices(len(t) - 1, config.physics_rate_hz, cfg.imu_rate_hz)
        stream, bias = sensors.imu(t, xs[:, 10:13], fs, idx, cfg, rng)
        acc = np.column_stack([stream[f'accel_{a}'] for a in 'xyz'])
        clipped = np.abs(acc) >= limit
        for i, a in enumerate('xyz'):
            stream[f'accel_{a}'] = np.clip(acc[:, i], -limit, limit)
        gyro = np.column_stack([stream[f'gyro_{a}'] for a in 'xyz'])
        vib = vibration_metrics(stream['t'], np.clip(acc, -limit, limit), gyro, clipped,
                                cfg.imu_rate_hz)
        info = {'raw_rate_hz': None, 'log_rate_hz': cfg.imu_rate_hz, 'decimation': 'none'}
        return stream, bias, vib, info, None
    raw_hz = realism.imu_sample_rate_hz or config.physics_rate_hz
    t_raw = np.arange(0.0, t[-1] - 0.5 / raw_hz, 1.0 / raw_hz)
    omega = np.column_stack([np.interp(t_raw, t, xs[:, 10 + i]) for i in range(3)])
    acc = np.column_stack([np.interp(t_raw, t, fs[:, i]) for i in range(3)])
    bias = np.vstack([rng.normal(0.0, cfg.gyro_bias_std, 3),
                      rng.normal(0.0, cfg.accel_bias_std, 3)])
    omega += bias[0] + rng.normal(0.0, cfg.gyro_noise, omega.shape)
    acc += bias[1] + rng.normal(0.0, cfg.accel_noise, acc.shape)
    speeds = xs[:, N_BODY:]
    vib_rng = np.random.default_rng([config.seed, 2])  # own stream: noise draws unchanged
    phases = vib_rng.uniform(0, 2 * np.pi, (2, speeds.shape[1], 3))
    if faults.vibration_g > 0:
        acc += _blade_pass(t_raw, t, speeds, w_hover, realism.blades,
                           faults.vibration_g * GRAVITY, ACCEL_AXIS_WEIGHT, phases[0], vib_rng)
    if faults.vibration_gyro > 0:
        omega += _blade_pass(t_raw, t, speeds, w_hover, realism.blades, faults.vibration_gyro,
                             GYRO_AXIS_WEIGHT, phases[1], vib_rng)
    omega += resonance(t_raw, config)
    clipped = np.abs(acc) >= limit
    acc = np.clip(acc, -limit, limit)
    idx = sensors.sample_indices(len(t_raw), raw_hz, min(cfg.imu_rate_hz, raw_hz))
    if realism.imu_average:
        starts = np.r_[0, idx[:-1] + 1]
        starts = np.minimum(starts, idx)
        csum_g = np.vstack([np.zeros((1, 3)), np.cumsum(omega, axis=0)])
        csum_a = np.vstack([np.zeros((1, 3)), np.cumsum(acc, axis=0)])
        cnt = (idx + 1 - starts)[:, None]
        gyro_log = (csum_g[idx + 1] - csum_g[starts]) / cnt
        acc_log = (csum_a[idx + 1] - csum_a[starts]) / cnt
    else:
        gyro_log, acc_log = omega[idx], acc[idx]
    stream = {'t': t_raw[idx]}
    for i, ax in enumerate('xyz'):
        stream[f'gyro_{ax}'] = gyro_log[:, i]
        stream[f'accel_{ax}'] = acc_log[:, i]
    vib = vibration_metrics(t_raw, acc, omega, clipped, raw_hz)
    info = {'raw_rate_hz': raw_hz, 'log_rate_hz': min(cfg.imu_rate_hz, raw_hz),
            'decimation': 'mean' if realism.imu_average else 'latest sample (aliasing)',
            'blade_pass_hz_hover': realism.blades * w_hover / (2 * np.pi),
            'clipped_samples': int(np.any(clipped, axis=1).sum())}
    raw_gyro = ({'t': t_raw, **{f'gyro_{ax}': omega[:, i] for i, ax in enumerate('xyz')}}
                if cfg.raw_gyro_log else None)
    return stream, bias, vib, info, raw_gyro
