"""Closed-loop flight of the 001 tilt-rotor: the 002 PID cascade with 001's allocation (26)-(28).

Per controller tick (numba kernel): cascade_step (002) gives f_d [N] and tau_d [N m FRD]; the
wrench is turned into 001's body axes (X_b beam, Y_b forward, Z_b up: M_001 = P M_FRD with
P = [[0,1,0],[1,0,0],[0,0,-1]]), then N = A+ [f_z, M] with the constant A of eq. 26 over
N = [n1^2, s2 n2^2, c2 n2^2, s3 n3^2, c3 n3^2, n4^2], and eq. 28 gives the rotor speeds and the
tilts alpha_2, alpha_3 (limited to +-alpha_max and slewed at alpha_rate). Physics: rigid_body RK4
with tiltrotor.tilt_step_torque (servo reaction, tilt gyro, nozzle torque). Rotors 2 and 3 need
a vertical offset L_1 != 0 from the CG, or pitch (about the beam) has no control authority.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D
from logtool.airframe import Airframe, AirframeError
from logtool.control.allocation import tiltrotor_effectiveness, tiltrotor_pinv, tiltrotor_speeds
from logtool.control.pid import (
    N_OUT,
    O_FORCE,
    O_TORQUE,
    R_YAW,
    AttitudeGains,
    CascadeGains,
    RateGains,
    VelocityGains,
    cascade_step,
    init_state,
)
from logtool.sim.manoeuvres import Reference, make_reference
from logtool.sim.rigid_body import N_BODY, rk4_step
from logtool.sim.rotors import hover_speed, plant_from_airframe
from logtool.sim.tiltrotor import Nozzles, tilt_step_torque


@dataclass(frozen=True, slots=True)
class TiltrotorFlight:
    """A closed-loop tilt-rotor flight.

    Attributes:
        t: Physics time [s]; state: (len(t), 17) rigid_body states.
        reference: Controller reference per tick; ctrl: cascade outputs per tick (pid.O_*).
        rotor_cmd: Commanded rotor speeds [rad/s] per tick, shape (m, 4).
        tilt: Tilt angles alpha_2, alpha_3 [rad] per physics step, shape (len(t), 2).
    """

    t: Float1D
    state: Float2D
    reference: Reference
    ctrl: Float2D
    rotor_cmd: Float2D
    tilt: Float2D


def allocation_pinv(frame: Airframe) -> Float2D:
    """Return A+ (6, 4) of 001 eq. 26 for the airframe (rotors in 001 order, one c_T, c_M)."""
    r = frame.rotors
    l4 = 0.5 * (abs(r[0].y) + abs(r[3].y))
    l3 = 0.5 * (abs(r[1].y) + abs(r[2].y))
    l1 = -0.5 * (r[1].z + r[2].z)   # height of rotors 2, 3 above the CG (FRD z is down)
    kf, km = float(frame.c_T), float(frame.c_M)  # type: ignore[arg-type]
    return tiltrotor_pinv(tiltrotor_effectiveness(kf, kf, km, km, l1, l3, l4))


def tiltrotor_gains(frame: Airframe) -> CascadeGains:
    """Gains for the exact allocation (no tau-Sigma approximation): rate loop at 0.6 / T_m."""
    frame.require(('J_xx', 'J_yy', 'J_zz', 'T_m'), purpose='tilt-rotor PID tuning')
    j = (float(frame.J_xx), float(frame.J_yy), float(frame.J_zz))  # type: ignore[arg-type]
    wc = min(10.0, 0.6 / float(frame.T_m))  # type: ignore[arg-type]
    kp = (j[0] * wc, j[1] * wc, j[2] * wc)
    weight = frame.mass * 9.80665
    tau_max = 0.25 * weight * max(abs(r.y) for r in frame.rotors)
    rate = RateGains(kp=kp, ki=tuple(k * wc / 5.0 for k in kp),  # type: ignore[arg-type]
                     kd=tuple(0.3 * k * float(frame.T_m) for k in kp),  # type: ignore[arg-type]
                     a9=3.0, a10=tau_max, i_max=(0.3 * tau_max,) * 3)
    vel = VelocityGains(mass=frame.mass, f_max=2.5 * weight, f_min=0.1 * weight, a2=0.3)
    return CascadeGains(velocity=vel, rate=rate,
                        attitude=AttitudeGains(k=(wc / 3.0, wc / 3.0, wc / 3.0)))


@njit(cache=True, nogil=True)
def _allocate(out: np.ndarray, a_pinv: np.ndarray, cmd: np.ndarray, alpha_cmd: np.ndarray,
              n_max: float) -> None:
    wrench = np.empty(4)
    wrench[0] = out[O_FORCE]
    wrench[1] = out[O_TORQUE + 1]    # M_x 001 (about the beam) = pitch FRD
    wrench[2] = out[O_TORQUE]        # M_y 001 (about Y_b forward) = roll FRD
    wrench[3] = -out[O_TORQUE + 2]   # M_z 001 (Z_b up) = -yaw FRD
    tiltrotor_speeds(a_pinv @ wrench, n_max, cmd, alpha_cmd)


@njit(cache=True, nogil=True)
def _fly(x0: np.ndarray, dt: float, div: int, gains: np.ndarray, cstate: np.ndarray,
         ref: np.ndarray, a_pinv: np.ndarray, n_max: float, alpha_max: float, alpha_rate: float,
         nozzle_on: np.ndarray, w0_frd: float, n_noz: float, j_gyro3: float, j_ilt: float,
         j_gyro2: float, prm: np.ndarray, r_pos: np.ndarray, r_axis: np.ndarray,
         r_spin: np.ndarray, xs: np.ndarray, ctrl: np.ndarray, cmds: np.ndarray,
         tilts: np.ndarray) -> None:
    nx = x0.shape[0]
    x = x0.copy()
    axis = r_axis.copy()
    work = np.empty((5, nx))
    out = np.empty(N_OUT)
    cmd = np.empty(4)
    alpha_cmd = np.zeros(2)
    alpha = np.zeros(2)
    alpha_d = np.zeros(2)
    alpha_dd = np.zeros(2)
    zero = np.zeros(3)
    tau = np.zeros(3)
    xs[0] = x
    k = 0
    for j in range(ctrl.shape[0]):
        cascade_step(gains, cstate, x[0:3], x[3:6], x[6:10], x[10:13], ref[j], dt * div, out)
        _allocate(out, a_pinv, cmd, alpha_cmd, n_max)
        ctrl[j] = out
        cmds[j] = cmd
        for _ in range(div):
            for i in range(2):   # ideal servo with a slew-rate limit
                target = min(max(alpha_cmd[i], -alpha_max), alpha_max)
                step = min(max(target - alpha[i], -alpha_rate * dt), alpha_rate * dt)
                rate = step / dt
                alpha_dd[i] = (rate - alpha_d[i]) / dt
                alpha_d[i] = rate
                alpha[i] += step
            tilt_step_torque(x, alpha, alpha_d, alpha_dd, nozzle_on[k], w0_frd, n_noz, j_gyro3,
                             j_ilt, j_gyro2, r_spin, axis, tau)
            rk4_step(x, dt, cmd, zero, zero, tau, prm, r_pos, axis, r_spin, work)
            k += 1
            xs[k] = x
            tilts[k] = alpha


def fly_tiltrotor(frame: Airframe, *, manoeuvre: str = 'hover', duration: float = 20.0,
                  physics_rate_hz: float = 1000.0, ctrl_rate_hz: float = 250.0,
                  altitude: float = 3.0, yaw_step: float = 0.0, yaw_step_time: float = 1.0,
                  nozzles: Nozzles | None = None, alpha_max: float = 0.5,
                  alpha_rate: float = 6.0, j_ilt: float = 0.0, j_gyro2: float | None = None,
                  gains: CascadeGains | None = None) -> TiltrotorFlight:
    """Fly the 001 tilt-rotor closed loop (no sensor noise: truth in, truth out).

    Args:
        frame: Four rotors in 001's order with c_T, c_M, C_r, w_b, T_m and inertia.
        manoeuvre: A manoeuvres.MANOEUVRES name; duration [s]; rates [Hz]; altitude [m].
        yaw_step: Yaw setpoint step [rad] added at yaw_step_time [s] (001's 20 deg test).
        nozzles: Nozzle torque switched on at nozzles.t_on (001: -12.56 N m at 10 s).
        alpha_max [rad], alpha_rate [rad/s]: tilt servo limits.
        j_ilt, j_gyro2: coefficients of 001 eqs. 13-14 [kg m^2] (j_gyro2 default J_r).
        gains: Cascade gains (default `tiltrotor_gains`).

    Raises:
        AirframeError: Not four rotors or a parameter is missing.
    """
    if frame.n_rotors != 4:
        msg = f'airframe {frame.name!r}: the 001 tilt-rotor has 4 rotors, not {frame.n_rotors}'
        raise AirframeError(msg)
    plant = plant_from_airframe(frame)
    gains = gains or tiltrotor_gains(frame)
    div = round(physics_rate_hz / ctrl_rate_hz)
    n_ticks = round(duration * ctrl_rate_hz)
    dt = 1.0 / physics_rate_hz
    t = np.arange(n_ticks * div + 1) * dt
    reference = make_reference(manoeuvre, t[:-1:div][:n_ticks], altitude=altitude)
    ref = reference.ref.copy()
    ref[:, R_YAW] += yaw_step * (reference.t >= yaw_step_time)
    reference = Reference(reference.t, ref, reference.nav_state)
    noz = nozzles or Nozzles(t_on=np.inf)
    jg2 = (frame.J_r or 0.0) if j_gyro2 is None else j_gyro2
    x0 = np.zeros(plant.n_state)
    x0[2], x0[6] = -altitude, 1.0
    x0[N_BODY:] = hover_speed(frame)
    xs = np.empty((len(t), plant.n_state))
    tilts = np.zeros((len(t), 2))
    ctrl = np.empty((n_ticks, N_OUT))
    cmds = np.empty((n_ticks, 4))
    _fly(x0, dt, div, gains.pack(), init_state(), ref, allocation_pinv(frame),
         plant.C_r + plant.w_b, alpha_max, alpha_rate, t[:-1] >= noz.t_on, -noz.w0,
         noz.speed_rpm, noz.j_gyro3, j_ilt, jg2, plant.prm, plant.r_pos, plant.r_axis,
         plant.r_spin, xs, ctrl, cmds, tilts)
    return TiltrotorFlight(t, xs, reference, ctrl, cmds, tilts)
