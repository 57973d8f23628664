"""Run a simulated closed-loop quad-X flight: truth + sensor streams with known parameters.

The loop (physics RK4 at `physics_rate_hz`, cascaded PID + quad-X mixer every
physics_rate/ctrl_rate steps) is one numba kernel. Sensors, ESC telemetry and battery are
sampled from the truth afterwards (sensors.py); the controller sees truth plus pre-drawn noise.

Regenerate the bundled sample (fixtures/sample.ulg, under 2 MB, + fixtures/sample.truth.json)
from the repository root with:

    logtool simulate --airframe fixtures/airframes/fx450.toml --manoeuvre identification \
        --duration 60 --seed 1 --imu-rate 250 --esc-rate 100 --log-rate 50 --slow-log-rate 20 \
        --est-rate 20 --battery-rate 5 --no-groundtruth -o fixtures/sample.ulg \
        && mv fixtures/truth.json fixtures/sample.truth.json
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D
from logtool.airframe import Airframe
from logtool.control.mixer import mix_quad_x, tau_sigma_gains
from logtool.control.pid import (
    G_VKI_Z,
    N_OUT,
    S_VI,
    AttitudeGains,
    CascadeGains,
    RateGains,
    VelocityGains,
    cascade_step,
    init_state,
)
from logtool.sim import sensors
from logtool.sim.disturbances import Disturbances
from logtool.sim.manoeuvres import Reference, make_reference
from logtool.sim.rigid_body import N_BODY, derivative, rk4_step, specific_force
from logtool.sim.rotors import hover_speed, hover_state, hover_throttle, quad_x_plant
from logtool.sim.streams import log_streams


@dataclass(frozen=True, slots=True)
class SimConfig:
    """Settings of one simulated flight.

    Attributes:
        manoeuvre: Name in manoeuvres.MANOEUVRES.
        duration: Flight time [s].
        seed: Seed of every random draw.
        physics_rate_hz: RK4 rate [Hz] (>= 1000).
        ctrl_rate_hz: Controller rate [Hz]; must divide physics_rate_hz.
        altitude: Hover altitude [m] above the origin.
        log_rate_hz: Rate [Hz] of the logged rate-loop topics (gyro used, rate/torque/thrust
            setpoints, motor commands); at most ctrl_rate_hz.
        slow_log_rate_hz: Rate [Hz] of attitude and trajectory setpoints.
        sensors: Sensor settings.
        disturbances: Wind and disturbances.
    """

    manoeuvre: str = 'hover'
    duration: float = 10.0
    seed: int = 0
    physics_rate_hz: float = 1000.0
    ctrl_rate_hz: float = 250.0
    altitude: float = 5.0
    log_rate_hz: float = 250.0
    slow_log_rate_hz: float = 50.0
    sensors: sensors.SensorConfig = field(default_factory=sensors.SensorConfig)
    disturbances: Disturbances = field(default_factory=Disturbances)

    def __post_init__(self) -> None:
        div = self.physics_rate_hz / self.ctrl_rate_hz
        if self.duration <= 0 or self.physics_rate_hz <= 0 or abs(div - round(div)) > 1e-9 \
                or div < 1:
            msg = (f'duration {self.duration} s must be > 0 and ctrl_rate_hz '
                   f'{self.ctrl_rate_hz} must divide physics_rate_hz {self.physics_rate_hz}')
            raise ValueError(msg)


def default_gains(frame: Airframe) -> CascadeGains:
    """Tune the 002 cascade for an airframe (002 gives no gains, E002-08).

    The rate loop crosses over at min(15, 0.6 / T_m) rad/s on the linearised plant
    J s / k_eff, where k_eff = 2 w_h / C_r is the ratio of the true torque per Sigma at hover to
    the one assumed by the tau-Sigma gains of 000 eq. 3-37 (approximation 3-29); outer loops are
    spaced by about 3 in bandwidth.
    """
    keys = ('J_xx', 'J_yy', 'J_zz', 'c_T', 'c_M', 'C_r', 'T_m')
    frame.require(keys, purpose='PID tuning')
    jxx, jyy, jzz, c_t, c_m, c_r, t_m = (float(getattr(frame, k)) for k in keys)
    k_eff = 2.0 * hover_speed(frame) / c_r
    wc = min(15.0, 0.6 / t_m)
    wc_yaw = 0.5 * wc
    kp = (jxx * wc / k_eff, jyy * wc / k_eff, jzz * wc_yaw / k_eff)
    mix = tau_sigma_gains(c_t, c_m, c_r, frame.arm_length)
    tau_max = 0.4 / mix.tx2s
    rate = RateGains(kp=kp, ki=(kp[0] * wc / 5.0, kp[1] * wc / 5.0, kp[2] * wc_yaw / 5.0),
                     kd=(0.3 * kp[0] * t_m, 0.3 * kp[1] * t_m, 0.3 * kp[2] * t_m),
                     a9=3.0, a10=tau_max,
                     i_max=(0.3 * tau_max, 0.3 * tau_max, 0.3 * 0.4 / mix.tz2s))
    wz = 3.0
    vel = VelocityGains(mass=frame.mass, f_max=1.0 / mix.th2s, f_min=0.05 / mix.th2s,
                        kp_h=1.2, ki_h=0.3, kd_h=0.05, kp_z=wz / k_eff, ki_z=wz * wz / 4 / k_eff,
                        i_max_z=8.0)
    att = AttitudeGains(k=(wc / 3.0, wc / 3.0, wc_yaw / 3.0))
    return CascadeGains(velocity=vel, rate=rate, attitude=att)


@njit(cache=True, nogil=True)
def _closed_loop(x0: np.ndarray, dt: float, div: int, n_ticks: int, prm: np.ndarray,
                 r_pos: np.ndarray, r_axis: np.ndarray, r_spin: np.ndarray, c_r: float,
                 w_b: float, gains: np.ndarray, cstate: np.ndarray, ref: np.ndarray,
                 n_gyro: np.ndarray, n_att: np.ndarray, n_pos: np.ndarray, n_vel: np.ndarray,
                 mix_g: np.ndarray, mix_m: np.ndarray, wind: np.ndarray, f_ext: np.ndarray,
                 tau_ext: np.ndarray, xs: np.ndarray, fs: np.ndarray, ctrl: np.ndarray,
                 sigmas: np.ndarray, sig: np.ndarray, sat: np.ndarray, meas: np.ndarray) -> None:
    nx = x0.shape[0]
    x = x0.copy()
    work = np.empty((5, nx))
    dx = np.empty(nx)
    w_ss = np.empty(4)
    out = np.empty(N_OUT)
    q = np.empty(4)
    dtc = dt * div
    xs[0] = x
    derivative(x, x[N_BODY:], wind[0], f_ext[0], tau_ext[0], prm, r_pos, r_axis, r_spin, dx)
    specific_force(x, dx, prm[1], fs[0])
    k = 0
    for j in range(n_ticks):
        # what the controller sees: truth + noise (attitude noise as a small rotation)
        ax, ay, az = 0.5 * n_att[j, 0], 0.5 * n_att[j, 1], 0.5 * n_att[j, 2]
        qw, qx, qy, qz = x[6], x[7], x[8], x[9]
        q[0] = qw - qx * ax - qy * ay - qz * az
        q[1] = qx + qw * ax + qy * az - qz * ay
        q[2] = qy + qw * ay + qz * ax - qx * az
        q[3] = qz + qw * az + qx * ay - qy * ax
        qn = math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
        for i in range(4):
            q[i] /= qn
            meas[j, 6 + i] = q[i]
        for i in range(3):
            meas[j, i] = x[i] + n_pos[j, i]
            meas[j, 3 + i] = x[3 + i] + n_vel[j, i]
            meas[j, 10 + i] = x[10 + i] + n_gyro[j, i]
        cascade_step(gains, cstate, meas[j, 0:3], meas[j, 3:6], q, meas[j, 10:13], ref[j],
                     dtc, out)
        sat[j] = mix_quad_x(out[9], out[10:13], mix_g, mix_m, sigmas[j], sig[j])
        ctrl[j] = out
        for i in range(4):
            w_ss[i] = c_r * sigmas[j, i] + w_b
        for _ in range(div):
            rk4_step(x, dt, w_ss, wind[k], f_ext[k], tau_ext[k], prm, r_pos, r_axis, r_spin, work)
            k += 1
            xs[k] = x
            derivative(x, w_ss, wind[k - 1], f_ext[k - 1], tau_ext[k - 1], prm, r_pos, r_axis,
                       r_spin, dx)
            specific_force(x, dx, prm[1], fs[k])


@dataclass(frozen=True, slots=True)
class FlightResult:
    """A simulated flight: truth on the physics grid, controller signals per tick, log streams.

    Attributes:
        airframe, config, gains: What was simulated.
        t: Physics time [s], shape (n + 1,); state: (n + 1, 13 + 4) as in rigid_body.
        specific_force: True specific force [m/s^2] FRD, shape (n + 1, 3).
        reference: Controller reference per tick.
        ctrl: Controller outputs per tick (pid.O_* layout).
        sigma: Motor throttles [0, 1] per tick, shape (m, 4); Sigma: applied Sigma (m, 4).
        saturated: 1 where the mixer had to desaturate, shape (m,).
        measured: What the controller saw per tick: pos, vel, q, gyro (m, 13).
        streams: Log streams (see logtool.io.write_ulog) in SI units.
        truth: Every true parameter (airframe, sensors, disturbances, gains, seed).
    """

    airframe: Airframe
    config: SimConfig
    gains: CascadeGains
    t: Float1D
    state: Float2D
    specific_force: Float2D
    reference: Reference
    ctrl: Float2D
    sigma: Float2D
    Sigma: Float2D
    saturated: np.ndarray
    measured: Float2D
    streams: dict[str, dict[str, Float1D]]
    truth: dict[str, Any]

    @property
    def saturation_fraction(self) -> float:
        """Return the fraction of controller ticks where the mixer desaturated."""
        return float(np.mean(self.saturated))


def simulate(frame: Airframe, config: SimConfig, *, gains: CascadeGains | None = None,
             ) -> FlightResult:
    """Fly `config.manoeuvre` with the reference PID on a quad-X airframe.

    Raises:
        AirframeError: The airframe lacks a simulation parameter or is not a quad-X.
    """
    plant, mix_m = quad_x_plant(frame, purpose='the reference flight controller')
    sigma_h = hover_throttle(frame)
    gains = gains or default_gains(frame)
    mix = tau_sigma_gains(frame.c_T, frame.c_M, frame.C_r, frame.arm_length)  # type: ignore[arg-type]
    rng = np.random.default_rng(config.seed)
    div = round(config.physics_rate_hz / config.ctrl_rate_hz)
    n_ticks = max(2, round(config.duration * config.ctrl_rate_hz))
    n_steps = n_ticks * div
    dt = 1.0 / config.physics_rate_hz
    t = np.arange(n_steps + 1) * dt
    t_ctrl = t[:-1:div][:n_ticks]
    reference = make_reference(config.manoeuvre, t_ctrl, altitude=config.altitude)
    gyro_bias = rng.normal(0.0, config.sensors.gyro_bias_std, 3)
    noise = sensors.estimator_noise(n_ticks, config.sensors, gyro_bias, rng)
    wind, f_ext, tau_ext = config.disturbances.sample(t, rng)
    packed = gains.pack()
    cstate = init_state()
    # start the altitude integrator at the hover throttle: f = Sigma_1 / th2s
    u0 = sigma_h / (mix.th2s * frame.mass) - gains.velocity.g
    cstate[S_VI + 2] = u0 / packed[G_VKI_Z] if packed[G_VKI_Z] > 0 else 0.0
    x0 = hover_state(frame, plant, altitude=config.altitude)
    xs = np.empty((n_steps + 1, plant.n_state))
    fs = np.empty((n_steps + 1, 3))
    ctrl = np.empty((n_ticks, N_OUT))
    sigma = np.empty((n_ticks, 4))
    sig = np.empty((n_ticks, 4))
    sat = np.empty(n_ticks, dtype=np.int64)
    meas = np.empty((n_ticks, 13))
    _closed_loop(x0, dt, div, n_ticks, plant.prm, plant.r_pos, plant.r_axis, plant.r_spin,
                 plant.C_r, plant.w_b, packed, cstate, reference.ref, noise['gyro'],
                 noise['att'], noise['pos'], noise['vel'], mix.as_array(), mix_m, wind, f_ext,
                 tau_ext, xs, fs, ctrl, sigma, sig, sat, meas)
    streams, imu_bias = log_streams(t, xs, fs, t_ctrl, reference, ctrl, sigma, sig, meas,
                                    frame, config, rng)
    truth = {
        'airframe': frame.to_dict(),
        'seed': config.seed,
        'manoeuvre': config.manoeuvre,
        'duration_s': config.duration,
        'physics_rate_hz': config.physics_rate_hz,
        'ctrl_rate_hz': config.ctrl_rate_hz,
        'altitude_m': config.altitude,
        'sensors': config.sensors.to_dict(),
        'disturbances': config.disturbances.to_dict(),
        'gains': gains.to_dict(),
        'mixer': asdict(mix),
        'motor_order': 'as listed in airframe.rotor (the autopilot motor order)',
        'gyro_bias_controller_rad_s': gyro_bias.tolist(),
        'imu_gyro_bias_rad_s': imu_bias[0].tolist(),
        'imu_accel_bias_m_s2': imu_bias[1].tolist(),
        'hover': {'rotor_speed_rad_s': hover_speed(frame), 'throttle': sigma_h},
        'gravity_m_s2': float(plant.prm[1]),
        'saturation_fraction': float(np.mean(sat)),
        'frames': 'world NED, body FRD, quaternion w-x-y-z body->NED, time s from start',
    }
    return FlightResult(frame, config, gains, t, xs, fs, reference, ctrl, sigma, sig, sat, meas,
                        streams, truth)
