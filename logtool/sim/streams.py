"""Turn a simulated flight's arrays into the log streams the writers take (SI units).

Stream names and columns (every stream has 't' [s from start]); the writers convert them to each
format's native topics, fields and units:

* imu: gyro_x..z [rad/s], accel_x..z [m/s^2] (raw IMU, FRD)
* angular_velocity: x, y, z [rad/s] (the gyro the rate controller used)
* attitude: w, x, y, z (estimate); local_position: x, y, z [m], vx, vy, vz [m/s] (NED),
  heading [rad]
* global_position: lat, lon [rad], alt [m above sea level] (with Realism.home; flat earth)
* trajectory_setpoint: x, y, z [m], vx, vy, vz [m/s], ax, ay, az [m/s^2] (feed-forward), yaw [rad]
* attitude_setpoint: w, x, y, z, roll, pitch, yaw [rad], thrust (collective Sigma_1 in [0, 1])
* rates_setpoint: x, y, z [rad/s], thrust; torque_setpoint: x, y, z (Sigma_2..4, normalised)
* controller: force [N], torque_x..z [N m] (physical PID outputs before the mixer)
* motors: m1..mN (throttle in [0, 1]), also as motors_slow at 10 Hz
* rotor_speed: m1..mN [rad/s] (ESC telemetry)
* battery: voltage [V], current [A], discharged_mah, remaining [0, 1]
* vibration: vibe_x..z [m/s^2] (ArduPilot VIBE), clip (any axis), clip_x..z: cumulative
  clipped accelerometer samples, at 10 Hz (see imu.py)
* mode: nav_state (PX4 numbering), one row per change
* landed: landed, ground_contact (0/1), one row per change (the land detector, from truth)
* armed: armed (0/1), one row per change (added by flight.simulate: disarm at a crash)
* truth: x, y, z, vx, vy, vz, qw, qx, qy, qz, p, q, r, w1..wN [rad/s], fx, fy, fz [m/s^2]
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.control.pid import (
    O_EULER_SP,
    O_FORCE,
    O_RATE_SP,
    O_TORQUE,
    O_VEL_SP,
    R_AFF,
    R_POS,
    R_YAW,
)
from logtool.model.frames import euler_to_quat, quat_to_euler
from logtool.sim import imu, sensors
from logtool.sim.rigid_body import N_BODY
from logtool.sim.rotors import hover_speed

if TYPE_CHECKING:
    from logtool.airframe import Airframe
    from logtool.sim.flight import SimConfig
    from logtool.sim.manoeuvres import Reference

Streams = dict[str, dict[str, Float1D]]


def _cols(t: Float1D, names: str | list[str], values: Float2D) -> dict[str, Float1D]:
    names = list(names)
    out = {'t': t}
    for i, name in enumerate(names):
        out[name] = np.ascontiguousarray(values[:, i])
    return out


def landed_stream(t: Float1D, xs: Float2D, ground_z: float, *, hold_s: float = 1.0,
                  ) -> dict[str, Float1D]:
    """The land detector: landed once on the ground (within 5 cm of ground_z [m NED]) and at
    rest (speed < 0.3 m/s) for hold_s [s]; one row per change (t, landed 0/1, ground_contact)."""
    contact = xs[:, 2] > ground_z - 0.05
    rest = contact & (np.linalg.norm(xs[:, 3:6], axis=1) < 0.3)
    n = max(1, round(hold_s / float(t[1] - t[0])))
    padded = np.r_[np.full(n - 1, rest[0]), rest].astype(np.int64)   # at rest before t = 0
    csum = np.r_[0, np.cumsum(padded)]
    run = csum[n:] - csum[:-n]          # samples at rest in the trailing hold window
    landed = run >= n
    change = np.r_[True, (landed[1:] != landed[:-1]) | (contact[1:] != contact[:-1])]
    return {'t': t[change], 'landed': landed[change].astype(np.float64),
            'ground_contact': contact[change].astype(np.float64)}


EARTH_RADIUS = 6_371_000.0  # m, the flat-earth scale of the global position


def global_position(local: dict[str, Float1D], home: tuple[float, float, float],
                    ) -> dict[str, Float1D]:
    """Latitude, longitude [rad] and altitude [m above sea level] of a local NED position
    [m] around `home` (latitude [deg], longitude [deg], altitude [m]), flat earth."""
    lat0, lon0 = np.radians(home[0]), np.radians(home[1])
    lat = lat0 + local['x'] / EARTH_RADIUS
    lon = lon0 + local['y'] / (EARTH_RADIUS * max(np.cos(lat0), 1e-6))
    return {'t': local['t'], 'lat': lat, 'lon': (lon + np.pi) % (2 * np.pi) - np.pi,
            'alt': home[2] - local['z']}


def log_streams(t: Float1D, xs: Float2D, fs: Float2D, t_ctrl: Float1D, reference: Reference,
                ctrl: Float2D, sigma: Float2D, sig: Float2D, meas: Float2D, battery: Float2D,
                frame: Airframe, config: SimConfig, rng: np.random.Generator,
                ) -> tuple[Streams, Float2D, dict[str, Any]]:
    """Build every log stream from the truth (physics grid) and the per-tick controller arrays.

    Args:
        battery: Pack voltage [V], current [A], charge used [mAh] per physics step.

    Returns:
        The streams, the IMU biases, shape (2, 3): gyro [rad/s], accel [m/s^2], and the IMU
        truth note (raw rate, decimation).
    """
    cfg = config.sensors
    n_rot = xs.shape[1] - N_BODY
    motors = [f'm{i + 1}' for i in range(n_rot)]
    fast = sensors.sample_indices(len(t_ctrl), config.ctrl_rate_hz,
                                  min(config.log_rate_hz, config.ctrl_rate_hz))
    slow = sensors.sample_indices(len(t_ctrl), config.ctrl_rate_hz,
                                  min(config.slow_log_rate_hz, config.ctrl_rate_hz))
    est = sensors.sample_indices(len(t_ctrl), config.ctrl_rate_hz,
                                 min(cfg.est_rate_hz, config.ctrl_rate_hz))
    streams: Streams = {}
    streams['imu'], imu_bias, streams['vibration'], imu_info, raw_gyro = imu.imu_streams(
        t, xs, fs, hover_speed(frame), config, rng)
    if raw_gyro is not None:
        streams['gyro_raw'] = raw_gyro
    streams['angular_velocity'] = _cols(t_ctrl[fast], 'xyz', meas[fast, 10:13])
    streams['attitude'] = _cols(t_ctrl[est], 'wxyz', meas[est, 6:10])
    heading = quat_to_euler(meas[est, 6:10])[:, 2]
    streams['local_position'] = _cols(t_ctrl[est], ['x', 'y', 'z', 'vx', 'vy', 'vz', 'heading'],
                                      np.column_stack([meas[est, 0:6], heading]))
    if config.realism.home is not None:
        streams['global_position'] = global_position(streams['local_position'],
                                                     config.realism.home)
    ref = reference.ref
    traj = np.column_stack([ref[slow, R_POS:R_POS + 3], ctrl[slow, O_VEL_SP:O_VEL_SP + 3],
                            ref[slow, R_AFF:R_AFF + 3], ref[slow, R_YAW]])
    streams['trajectory_setpoint'] = _cols(
        t_ctrl[slow], ['x', 'y', 'z', 'vx', 'vy', 'vz', 'ax', 'ay', 'az', 'yaw'], traj)
    eul = ctrl[:, O_EULER_SP:O_EULER_SP + 3]
    yaw = (eul[:, 2] + np.pi) % (2 * np.pi) - np.pi
    q_sp = euler_to_quat(eul[:, 0], eul[:, 1], yaw)
    att_sp = np.column_stack([q_sp, eul[:, 0], eul[:, 1], yaw, sig[:, 0]])
    streams['attitude_setpoint'] = _cols(t_ctrl[slow], ['w', 'x', 'y', 'z', 'roll', 'pitch', 'yaw',
                                                        'thrust'], att_sp[slow])
    rates = np.column_stack([ctrl[:, O_RATE_SP:O_RATE_SP + 3], sig[:, 0]])
    streams['rates_setpoint'] = _cols(t_ctrl[fast], ['x', 'y', 'z', 'thrust'], rates[fast])
    streams['torque_setpoint'] = _cols(t_ctrl[fast], 'xyz', sig[fast, 1:4])
    phys = np.column_stack([ctrl[:, O_FORCE], ctrl[:, O_TORQUE:O_TORQUE + 3]])
    streams['controller'] = _cols(t_ctrl[fast], ['force', 'torque_x', 'torque_y', 'torque_z'],
                                  phys[fast])
    streams['motors'] = _cols(t_ctrl[fast], motors, sigma[fast])
    pwm = sensors.sample_indices(len(t_ctrl), config.ctrl_rate_hz, 10.0)  # PX4 logs at 100 ms
    streams['motors_slow'] = _cols(t_ctrl[pwm], motors, sigma[pwm])
    streams['rotor_speed'] = sensors.esc_rpm(t, xs[:, N_BODY:], config.physics_rate_hz, cfg)
    streams['battery'] = sensors.battery(t, battery, config.physics_rate_hz, cfg)
    nav = reference.nav_state
    change = np.r_[True, nav[1:] != nav[:-1]]
    streams['mode'] = {'t': t_ctrl[change], 'nav_state': nav[change].astype(np.float64)}
    ground = config.realism.ground or reference.on_ground
    streams['landed'] = landed_stream(t, xs, 0.0 if ground else np.inf)
    div = round(config.physics_rate_hz / config.ctrl_rate_hz)
    k = fast * div
    truth_cols = ['x', 'y', 'z', 'vx', 'vy', 'vz', 'qw', 'qx', 'qy', 'qz', 'p', 'q', 'r',
                  *[f'w{i + 1}' for i in range(n_rot)], 'fx', 'fy', 'fz']
    streams['truth'] = _cols(t[k], truth_cols, np.column_stack([xs[k], fs[k]]))
    return streams, imu_bias, imu_info
