"""Sensor, estimator-noise, ESC-telemetry and battery models (vectorised, seeded).

All functions take truth sampled on the physics grid and return sampled, noisy streams.
Noise standard deviations are per sample at the stated rate. Units: SI; ESC speeds in rpm.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from logtool._typing import Float1D, Float2D

RAD_S_TO_RPM = 60.0 / (2.0 * np.pi)


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """Sensor and telemetry settings.

    Attributes:
        imu_rate_hz: Logged IMU (sensor_combined) rate [Hz].
        gyro_noise: Gyro white noise, std per sample [rad/s].
        gyro_bias_std: Std of the constant gyro bias drawn per flight [rad/s].
        accel_noise: Accelerometer white noise, std per sample [m/s^2].
        accel_bias_std: Std of the constant accelerometer bias [m/s^2].
        esc_rate_hz: ESC RPM telemetry rate [Hz] (50-200 typical).
        esc_delay_s: ESC telemetry delay [s].
        esc_rpm_quantum: RPM quantisation step [rpm].
        est_rate_hz: Rate [Hz] of the logged attitude / local-position estimates.
        pos_noise: Position estimate noise [m]; vel_noise: velocity estimate noise [m/s].
        att_noise: Attitude estimate noise, small-angle std [rad].
        battery_rate_hz: Battery telemetry rate [Hz].
        cells: Series cells; v_full, v_empty: cell voltage full / empty [V].
        capacity_mah: Capacity [mAh]; r_internal: pack resistance [ohm].
        efficiency: Electrical-to-shaft efficiency of motors and ESCs.
        i_avionics: Constant avionics current [A].
        raw_gyro_log: Also log every raw gyro sample, as the autopilots' raw IMU logging does
            (DataFlash GYR of INS_RAW_LOG_OPT, ULog sensor_gyro_fifo); needs a raw IMU
            (Realism.imu_sample_rate_hz, or vibration).
    """

    imu_rate_hz: float = 250.0
    gyro_noise: float = 0.004
    gyro_bias_std: float = 0.002
    accel_noise: float = 0.05
    accel_bias_std: float = 0.03
    esc_rate_hz: float = 100.0
    esc_delay_s: float = 0.01
    esc_rpm_quantum: float = 10.0
    est_rate_hz: float = 50.0
    pos_noise: float = 0.01
    vel_noise: float = 0.02
    att_noise: float = 0.002
    battery_rate_hz: float = 10.0
    cells: int = 4
    v_full: float = 4.2
    v_empty: float = 3.5
    capacity_mah: float = 5000.0
    r_internal: float = 0.03
    efficiency: float = 0.7
    i_avionics: float = 0.5
    raw_gyro_log: bool = False

    def __post_init__(self) -> None:
        for name in ('imu_rate_hz', 'esc_rate_hz', 'est_rate_hz', 'battery_rate_hz',
                     'capacity_mah', 'efficiency'):
            if not getattr(self, name) > 0:
                msg = f'SensorConfig.{name} must be > 0, got {getattr(self, name)}'
                raise ValueError(msg)
        for name in ('esc_delay_s', 'esc_rpm_quantum', 'r_internal', 'i_avionics', 'gyro_noise',
                     'accel_noise', 'gyro_bias_std', 'accel_bias_std', 'pos_noise', 'vel_noise',
                     'att_noise'):
            if not getattr(self, name) >= 0:
                msg = f'SensorConfig.{name} must be >= 0, got {getattr(self, name)}'
                raise ValueError(msg)
        if not 0 < self.v_empty < self.v_full or self.cells < 1 or self.efficiency > 1:
            msg = (f'SensorConfig: cells {self.cells} >= 1, 0 < v_empty {self.v_empty} < v_full '
                   f'{self.v_full} V and efficiency {self.efficiency} <= 1 are needed')
            raise ValueError(msg)

    def to_dict(self) -> dict[str, float | int | bool]:
        """Return the settings as a plain dictionary (for truth.json)."""
        return asdict(self)


def sample_indices(n_physics: int, physics_rate_hz: float, rate_hz: float) -> np.ndarray:
    """Return indices into the physics grid of samples taken at rate_hz [Hz] from t = 0."""
    step = physics_rate_hz / rate_hz
    return np.round(np.arange(0.0, n_physics - 0.5, step)).astype(np.int64)


def imu(t: Float1D, omega: Float2D, specific_force: Float2D, idx: np.ndarray,
        cfg: SensorConfig, rng: np.random.Generator) -> tuple[dict[str, Float1D], Float2D]:
    """Sample gyro [rad/s] and accelerometer [m/s^2] (FRD) at idx with bias and white noise.

    Returns:
        The stream (t, gyro_x..z, accel_x..z) and the biases, shape (2, 3): gyro, accel.
    """
    bias = np.vstack([rng.normal(0.0, cfg.gyro_bias_std, 3),
                      rng.normal(0.0, cfg.accel_bias_std, 3)])
    gyro = omega[idx] + bias[0] + rng.normal(0.0, cfg.gyro_noise, (len(idx), 3))
    acc = specific_force[idx] + bias[1] + rng.normal(0.0, cfg.accel_noise, (len(idx), 3))
    out = {'t': t[idx]}
    for i, ax in enumerate('xyz'):
        out[f'gyro_{ax}'] = gyro[:, i]
        out[f'accel_{ax}'] = acc[:, i]
    return out, bias


def esc_rpm(t: Float1D, rotor_speed: Float2D, physics_rate_hz: float, cfg: SensorConfig,
            ) -> dict[str, Float1D]:
    """Sample rotor speeds as ESC telemetry: delayed by esc_delay_s, quantised [rpm].

    Returns:
        t [s] and m1..mN [rad/s] (the quantised rpm converted back, as a reader would).
    """
    idx = sample_indices(len(t), physics_rate_hz, cfg.esc_rate_hz)
    lag = round(cfg.esc_delay_s * physics_rate_hz)
    src = np.clip(idx - lag, 0, len(t) - 1)
    rpm = rotor_speed[src] * RAD_S_TO_RPM
    if cfg.esc_rpm_quantum > 0:
        rpm = np.round(rpm / cfg.esc_rpm_quantum) * cfg.esc_rpm_quantum
    out = {'t': t[idx]}
    for i in range(rotor_speed.shape[1]):
        out[f'm{i + 1}'] = rpm[:, i] / RAD_S_TO_RPM
    return out


def battery(t: Float1D, pack: Float2D, physics_rate_hz: float, cfg: SensorConfig,
            ) -> dict[str, Float1D]:
    """Sample the pack voltage [V], current [A] and charge used [mAh] at battery_rate_hz.

    `pack` (n, 3) per physics step comes from the flight kernel (kernel.pack_state: V_oc falls
    with the charge used, V = V_oc - R I, I from the shaft power / efficiency + avionics).
    """
    idx = sample_indices(len(t), physics_rate_hz, cfg.battery_rate_hz)
    used = pack[idx, 2]
    return {'t': t[idx], 'voltage': pack[idx, 0], 'current': pack[idx, 1],
            'discharged_mah': used, 'remaining': np.clip(1.0 - used / cfg.capacity_mah, 0.0, 1.0)}


def estimator_noise(n: int, cfg: SensorConfig, gyro_bias: Float1D,
                    rng: np.random.Generator) -> dict[str, Float2D]:
    """Draw the per-tick noise of what the controller sees: gyro, attitude, position, velocity."""
    return {'gyro': gyro_bias + rng.normal(0.0, cfg.gyro_noise, (n, 3)),
            'att': rng.normal(0.0, cfg.att_noise, (n, 3)),
            'pos': rng.normal(0.0, cfg.pos_noise, (n, 3)),
            'vel': rng.normal(0.0, cfg.vel_noise, (n, 3))}
