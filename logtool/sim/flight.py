"""Run a simulated closed-loop quad-X flight: truth + sensor streams with known parameters.

The loop (physics RK4 at `physics_rate_hz`, cascaded PID + quad-X mixer every
physics_rate/ctrl_rate steps, motors, battery) is one numba kernel (kernel.py). IMU, ESC
telemetry and the land detector are sampled from the truth afterwards (imu.py, sensors.py,
streams.py); the controller sees truth plus pre-drawn noise. Faults (faults.py) and realism
(realism.py) are switched in SimConfig; the controller is tuned for the nominal airframe.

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
from typing import Any, Final

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.airframe import Airframe
from logtool.control.mixer import tau_sigma_gains
from logtool.control.pid import (
    G_VKI_Z,
    N_OUT,
    S_VI,
    AttitudeGains,
    CascadeGains,
    RateGains,
    VelocityGains,
    init_state,
)
from logtool.sim import imu, sensors
from logtool.sim.disturbances import Disturbances
from logtool.sim.faults import Faults
from logtool.sim.kernel import (
    B_VREF,
    M_CM,
    M_CT,
    M_FLOOR,
    M_LOSS,
    M_T_FAIL,
    M_T_LOSS,
    N_MOTOR_COLS,
    closed_loop,
    pack_state,
)
from logtool.sim.manoeuvres import Reference, make_reference
from logtool.sim.realism import Realism
from logtool.sim.rigid_body import N_BODY, P_CM, P_G, P_GROUND, P_MASS, P_TM_DOWN
from logtool.sim.rotors import Plant, hover_speed, hover_state, hover_throttle, quad_x_plant
from logtool.sim.streams import log_streams

IDLE_COMMAND: Final = 0.05  # armed idle on the ground [0, 1]
TAKEOFF_SLEW_S: Final = 1.5  # s, idle-to-hover collective slew before the take-off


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
        faults: Injected faults (faults.Faults); none by default.
        realism: Realism switches (realism.Realism); the identification model by default.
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
    faults: Faults = field(default_factory=Faults)
    realism: Realism = field(default_factory=Realism)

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
        truth: Every true parameter (airframe, sensors, disturbances, faults, realism, gains,
            seed).
        speed_cmd: Commanded steady rotor speeds [rad/s] per physics step, before the motor
            delay, shape (n + 1, 4).
        battery: Pack voltage [V], current [A], charge used [mAh] per physics step (n + 1, 3).
        wind: Wind [m/s NED] per physics step, shape (n + 1, 3).
        rotor_gain: Per-rotor (c_T, c_M) factors at the end of the flight, shape (4, 2).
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
    speed_cmd: Float2D
    battery: Float2D
    wind: Float2D
    rotor_gain: Float2D

    @property
    def saturation_fraction(self) -> float:
        """Return the fraction of controller ticks where the mixer desaturated."""
        return float(np.mean(self.saturated))


def _motor_table(n: int, faults: Faults, realism: Realism, seed: int) -> Float2D:
    """Per-rotor rows of kernel.closed_loop's motor table (c_T spread, losses, failures)."""
    motor = np.zeros((n, N_MOTOR_COLS))
    motor[:, [M_CT, M_CM]] = 1.0
    motor[:, [M_T_LOSS, M_T_FAIL]] = np.inf
    if realism.ct_spread > 0:   # own stream: the other draws stay those of the nominal flight
        spread = np.random.default_rng([seed, 1]).normal(0.0, realism.ct_spread, n)
        motor[:, M_CT] = np.clip(1.0 + spread, 0.5, 1.5)
    for loss in faults.rotor_loss:
        i = loss.motor - 1
        motor[i, M_LOSS] = 1.0 - (1.0 - motor[i, M_LOSS]) * (1.0 - loss.fraction)
        motor[i, M_T_LOSS] = min(motor[i, M_T_LOSS], loss.t)
    for fail in faults.motor_failure:
        i = fail.motor - 1
        motor[i, M_T_FAIL] = fail.t
        motor[i, M_FLOOR] = fail.floor if fail.mode == 'output' else -1.0
    return motor


def trimmed_hover_c_t(plant: Plant, c_t: Float1D, c_m: Float1D) -> float:
    """The one c_T that maps sum w_i^2 to the total thrust in a trimmed hover (what a hover's
    rotor speeds determine): the squared speeds u give a thrust with zero roll, pitch and yaw
    torque, and c_T = sum c_i u_i / sum u_i. With a c_T spread the weaker rotors spin faster,
    and the yaw balance moves thrust between the two spin directions, so the rotors do not
    carry equal shares: on sweep flights with a 1-4 % spread this is up to about 0.2 % above
    the rotors' harmonic mean (the equal-share value).

    Args:
        plant: Rotor positions, thrust axes and spins (FRD).
        c_t, c_m: Each rotor's thrust and drag-torque coefficients, shape (n,).
    """
    force = c_t[:, None] * plant.r_axis                        # N per unit w^2, (n, 3)
    torque = np.cross(plant.r_pos, force) - (plant.r_spin * c_m)[:, None] * plant.r_axis
    a = np.vstack([-force[:, 2], torque.T])                    # thrust up, roll, pitch, yaw
    u = np.linalg.lstsq(a, np.r_[1.0, 0.0, 0.0, 0.0], rcond=None)[0]
    return float(np.sum(c_t * u) / np.sum(u))


def _battery_array(cfg: sensors.SensorConfig) -> Float1D:
    """kernel.closed_loop's battery vector; V_ref is set from the starting state later."""
    return np.array([cfg.cells * cfg.v_full, cfg.cells * cfg.v_empty, cfg.capacity_mah * 3.6,
                     cfg.r_internal, cfg.efficiency, cfg.i_avionics, 1.0])


def simulate(frame: Airframe, config: SimConfig, *, gains: CascadeGains | None = None,
             ) -> FlightResult:
    """Fly `config.manoeuvre` with the reference PID on a quad-X airframe.

    The controller is tuned for, and its mixer built from, the nominal airframe: the faults'
    CG offset, added mass, rotor losses and failures are unknown to it.

    Raises:
        AirframeError: The airframe lacks a simulation parameter or is not a quad-X.
        FaultError: A fault names a motor the airframe does not have.
    """
    plant, mix_m = quad_x_plant(frame, purpose='the reference flight controller')
    faults, realism = config.faults, config.realism
    faults.check_motors(frame.n_rotors)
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
    on_ground = reference.on_ground
    x0 = hover_state(frame, plant, altitude=0.0 if on_ground else config.altitude)
    if on_ground:   # at rest on the ground, rotors at the armed idle (0.05 command)
        fac = realism.thr_mdl_fac
        u_idle = math.sqrt(fac * IDLE_COMMAND**2 + (1.0 - fac) * IDLE_COMMAND)
        x0[N_BODY:] = plant.C_r * u_idle + plant.w_b
    prm = plant.prm.copy()
    prm[P_MASS] += faults.added_mass
    prm[P_TM_DOWN] *= realism.motor_down_ratio
    prm[P_G] = realism.g
    if realism.ground or on_ground:
        prm[P_GROUND] = 0.0
    r_pos = plant.r_pos - np.asarray(faults.cg_offset, dtype=np.float64)
    motor = _motor_table(plant.n_rotors, faults, realism, config.seed)
    # armed on the ground before the take-off: idle, then the collective slewed to hover over
    # at most half of that time (none where the flight never takes off)
    idle_ticks = int(np.count_nonzero(t_ctrl < t_ctrl[0] + reference.idle_s))
    ramp_ticks = 0 if idle_ticks >= n_ticks else \
        min(round(TAKEOFF_SLEW_S * config.ctrl_rate_hz), idle_ticks // 2)
    opts = np.array([realism.thr_mdl_fac, round(realism.motor_delay_s * config.physics_rate_hz),
                     float(faults.battery_sag), float(faults.esc_compensated),
                     idle_ticks, IDLE_COMMAND, sigma_h, ramp_ticks,
                     np.count_nonzero(t_ctrl < t_ctrl[0] + reference.landed_s)])
    bat = _battery_array(config.sensors)
    # C_r and w_b hold at the full pack's voltage under the nominal hover load
    bat[B_VREF] = pack_state(hover_state(frame, plant), float(prm[P_CM]), motor[:, :2].copy(),
                             0.0, bat)[0]
    xs = np.empty((n_steps + 1, plant.n_state))
    fs = np.empty((n_steps + 1, 3))
    ctrl = np.empty((n_ticks, N_OUT))
    sigma = np.empty((n_ticks, 4))
    sig = np.empty((n_ticks, 4))
    sat = np.empty(n_ticks, dtype=np.int64)
    meas = np.empty((n_ticks, 13))
    speed_cmd = np.empty((n_steps + 1, plant.n_rotors))
    battery = np.empty((n_steps + 1, 3))
    crash = np.full(1, -1, dtype=np.int64)
    # a frame resonance reaches the controller's gyro as it reaches the logged IMU
    n_gyro = np.ascontiguousarray(noise['gyro'] + imu.resonance(t_ctrl, config))
    closed_loop(x0, dt, div, n_ticks, prm, r_pos, plant.r_axis, plant.r_spin,
                plant.C_r, plant.w_b, packed, cstate, reference.ref, n_gyro,
                noise['att'], noise['pos'], noise['vel'], mix.as_array(), mix_m, wind, f_ext,
                tau_ext, motor, opts, bat, xs, fs, ctrl, sigma, sig, sat, meas, speed_cmd,
                battery, crash)
    t_crash = float(t_ctrl[crash[0]]) if crash[0] >= 0 else None
    gain_end = motor[:, :2] * (1.0 - np.where(t[-1] >= motor[:, M_T_LOSS],
                                              motor[:, M_LOSS], 0.0))[:, None]
    streams, imu_bias, imu_info = log_streams(t, xs, fs, t_ctrl, reference, ctrl, sigma, sig,
                                              meas, battery, frame, config, rng)
    streams['armed'] = {'t': np.array([0.0] if t_crash is None else [0.0, t_crash]),
                        'armed': np.array([1.0] if t_crash is None else [1.0, 0.0])}
    truth = {
        'airframe': frame.to_dict(),
        'seed': config.seed,
        'manoeuvre': config.manoeuvre,
        'duration_s': config.duration,
        'physics_rate_hz': config.physics_rate_hz,
        'ctrl_rate_hz': config.ctrl_rate_hz,
        'log_rate_hz': min(config.log_rate_hz, config.ctrl_rate_hz),
        'slow_log_rate_hz': min(config.slow_log_rate_hz, config.ctrl_rate_hz),
        'altitude_m': config.altitude,
        'sensors': config.sensors.to_dict(),
        'disturbances': config.disturbances.to_dict(),
        'wind_mean_m_s_ned': np.mean(wind, axis=0).tolist(),
        'faults': faults.to_dict(),
        'realism': realism.to_dict(),
        'imu': imu_info,
        'mass_true_kg': frame.mass + faults.added_mass,
        'crash_disarm_s': t_crash,
        'rotors': [{'motor': i + 1, 'c_T': float(frame.c_T * motor[i, M_CT]),  # type: ignore[operator]
                    'c_T_end': float(frame.c_T * gain_end[i, 0]),  # type: ignore[operator]
                    'c_M_end': float(frame.c_M * gain_end[i, 1]),  # type: ignore[operator]
                    'thrust_factor': float(motor[i, M_CT]),
                    'thrust_factor_end': float(gain_end[i, 0])} for i in range(plant.n_rotors)],
        'c_T_trimmed_hover': trimmed_hover_c_t(plant, frame.c_T * motor[:plant.n_rotors, M_CT],
                                               frame.c_M * motor[:plant.n_rotors, M_CM]),
        'battery_v_ref': float(bat[B_VREF]),
        'gains': gains.to_dict(),
        'mixer': asdict(mix),
        'motor_order': 'as listed in airframe.rotor (the autopilot motor order)',
        'gyro_bias_controller_rad_s': gyro_bias.tolist(),
        'imu_gyro_bias_rad_s': imu_bias[0].tolist(),
        'imu_accel_bias_m_s2': imu_bias[1].tolist(),
        'hover': {'rotor_speed_rad_s': hover_speed(frame), 'throttle': sigma_h},
        'gravity_m_s2': float(prm[P_G]),
        'saturation_fraction': float(np.mean(sat)),
        'frames': 'world NED, body FRD, quaternion w-x-y-z body->NED, time s from start',
    }
    return FlightResult(frame, config, gains, t, xs, fs, reference, ctrl, sigma, sig, sat, meas,
                        streams, truth, speed_cmd, battery, wind, gain_end)
