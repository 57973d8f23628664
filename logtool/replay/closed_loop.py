"""Closed-loop replay: an attitude stack flies the simulator (logtool.sim) along a log's setpoints.

The stack tracks the log's attitude setpoint (euler_setpoint, resampled onto the controller's
uniform grid) on a quad-X airframe; the collective thrust comes from the simulator's reference
vertical-velocity loop (002 PID, holding v_z = 0), so only the attitude stack differs between runs.
Physics: logtool.sim.rigid_body RK4 at 1 kHz, mixer logtool.control.mixer (000 eq. 3-36..3-38);
disturbances logtool.sim.disturbances (wind, gusts, force/torque steps, torque noise).

Every control law is a logtool.control step (attitude_step/rate_step, mcc3_step/mcc2_step,
ladrc_step, the CFO/LESO updates); this module only composes them with the mixer and physics.
Stacks: 'pid' (002 attitude P + rate PID, the simulator's default gains), 'mcc' (000: 3rd-order
MCC on roll/pitch, 2nd-order on yaw rate from a yaw P loop), 'ladrc' / 'mc-ladrc' (001, on the
three angles; MC-LADRC is told the disturbance torque step as its known w0). The input gain b of
MCC/LADRC is k_eff / J with k_eff = 2 w_h / C_r, the torque actually produced per unit commanded
by the tau-Sigma conversion (approximation 3-29 of 000, see logtool.sim.flight.default_gains).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Final

import numpy as np
from numba import njit

from logtool.airframe import Airframe
from logtool.control.cfo import cfo2_update, cfo3_update
from logtool.control.ladrc import ladrc_step, leso_update
from logtool.control.mcc import mcc2_step, mcc3_step
from logtool.control.mixer import mix_quad_x, tau_sigma_gains
from logtool.control.pid import (
    G_VKI_Z,
    S_INIT,
    S_VI,
    attitude_step,
    init_state,
    quat_to_euler_scalar,
    rate_step,
    velocity_step,
)
from logtool.errors import LogtoolError
from logtool.model.flightlog import FlightLog
from logtool.replay.inputs import ReplayInputs
from logtool.replay.result import AxisReplay, ReplayResult
from logtool.sim.disturbances import Disturbances
from logtool.sim.flight import default_gains
from logtool.sim.rigid_body import rk4_step
from logtool.sim.rotors import hover_speed, hover_state, hover_throttle, quad_x_plant

KINDS: Final = {'pid': 0, 'mcc': 1, 'ladrc': 2, 'mc-ladrc': 3}
RPY: Final = ('roll', 'pitch', 'yaw')
PHYSICS_HZ: Final = 1000.0


@njit(cache=True)
def _wrap(a: float) -> float:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True)
def _fly(kind: int, x0: np.ndarray, dt: float, div: int, eul_sp: np.ndarray, prm: np.ndarray,
         r_pos: np.ndarray, r_axis: np.ndarray, r_spin: np.ndarray, c_r: float, w_b: float,
         pid_g: np.ndarray, cstate: np.ndarray, mix_g: np.ndarray, mix_m: np.ndarray,
         cp: np.ndarray, wind: np.ndarray, f_ext: np.ndarray, tau_ext: np.ndarray,
         tau_known: np.ndarray) -> np.ndarray:
    """Fly len(eul_sp) ticks; returns (n, 14): euler(3), omega(3), tau(3), F, f_hat(3), sat.

    cp (per axis rows 0..2): [b, kp, kd, hod1, hod2, hod3, cfo_l1, cfo_l2, cfo_lam, r_td, h_td,
    omega_o, k_yaw]; unused entries are ignored by the stack.
    """
    n = eul_sp.shape[0]
    nx = x0.shape[0]
    x = x0.copy()
    work = np.empty((5, nx))
    out = np.zeros((n, 14))
    euler = np.empty(3)
    q = np.empty(4)
    tau = np.zeros(3)
    rsp = np.empty(3)
    zero3 = np.zeros(3)
    vout = np.empty(3)
    sigma = np.empty(4)
    sig = np.empty(4)
    w_ss = np.empty(x0.shape[0] - 13)
    zh = np.zeros((3, 3))
    zc = np.zeros((3, 3))
    zo = np.zeros((3, 3))
    vt = np.zeros((3, 2))
    hbuf = np.empty(3)
    beta = np.empty(3)
    dtc = dt * div
    f_hat = np.zeros(3)
    psi_u = 0.0
    psi_prev = 0.0
    k = 0
    for j in range(n):
        for i in range(4):
            q[i] = x[6 + i]
        quat_to_euler_scalar(q, euler)
        om = x[10:13]
        tilt = np.cos(euler[0]) * np.cos(euler[1])
        velocity_step(pid_g, cstate, x[3:6], zero3, zero3, euler[2], tilt, dtc, vout)
        force = vout[2]
        if j == 0:
            psi_prev = euler[2]
            psi_u = euler[2]
            for a in range(3):
                y0 = euler[a]
                zh[a, 0] = eul_sp[0, a] if a < 2 else 0.0
                zc[a, 0] = y0 if a < 2 else om[2]
                zc[a, 1] = om[a] if a < 2 else 0.0
                zo[a, 0] = y0
                zo[a, 1] = om[a]
                vt[a, 0] = y0
        # unwrapped yaw, and the yaw reference on its branch (no 2 pi jumps)
        psi_u += _wrap(euler[2] - psi_prev)
        psi_prev = euler[2]
        psi_ref = psi_u + _wrap(eul_sp[j, 2] - euler[2])
        if kind == 0:
            attitude_step(pid_g, euler, eul_sp[j], zero3, rsp)
            rate_step(pid_g, cstate, om, rsp, dtc, tau)
        elif kind == 1:
            for a in range(2):
                c = cp[a]
                tau[a], f_hat[a] = mcc3_step(zh[a], zc[a], eul_sp[j, a], euler[a], om[a],
                                             c[3:6], c[6], c[7], c[0], c[1], c[2], -np.inf,
                                             np.inf, dtc, hbuf)
            c = cp[2]
            r_ref = c[12] * (psi_ref - psi_u)
            tau[2], f_hat[2] = mcc2_step(zh[2, :2], zc[2, :2], r_ref, om[2], c[3:5], c[6], c[0],
                                         c[1], -np.inf, np.inf, dtc, hbuf[:2])
        else:
            for a in range(3):
                c = cp[a]
                ref = eul_sp[j, a] if a < 2 else psi_ref
                w0 = tau_known[k, a] if kind == 3 else 0.0
                tau[a] = ladrc_step(vt[a], zo[a], ref, w0, c[9], c[10], c[0], c[1], c[2],
                                    -np.inf, np.inf, dtc)
                f_hat[a] = zo[a, 2]
        sat = mix_quad_x(force, tau, mix_g, mix_m, sigma, sig)
        # torque actually commanded after desaturation, for the observers (000 1.12 step 6)
        ua0, ua1, ua2 = sig[1] / mix_g[1], sig[2] / mix_g[2], sig[3] / mix_g[3]
        if kind == 1:
            for a in range(2):
                c = cp[a]
                cfo3_update(zc[a], euler[a], om[a], ua0 if a == 0 else ua1, c[6], c[7], c[8],
                            c[0], dtc)
            c = cp[2]
            cfo2_update(zc[2, :2], om[2], ua2, c[6], c[8], c[0], dtc)
        elif kind >= 2:
            for a in range(3):
                c = cp[a]
                w0 = tau_known[k, a] if kind == 3 else 0.0
                beta[0], beta[1], beta[2] = 3.0 * c[11], 3.0 * c[11] ** 2, c[11] ** 3
                ua = ua0 if a == 0 else (ua1 if a == 1 else ua2)
                y = euler[a] if a < 2 else psi_u
                leso_update(zo[a], y, ua, w0, beta, c[0], dtc)
        out[j, 0:3] = euler
        out[j, 3:6] = om
        out[j, 6:9] = tau
        out[j, 9] = force
        out[j, 10:13] = f_hat
        out[j, 13] = sat
        for i in range(w_ss.shape[0]):
            w_ss[i] = c_r * sigma[i] + w_b
        for _ in range(div):
            rk4_step(x, dt, w_ss, wind[k], f_ext[k], tau_ext[k], prm, r_pos, r_axis, r_spin, work)
            k += 1
        cstate[S_INIT] = 1.0
    return out


def _stack_params(kind: str, frame: Airframe, gains: Mapping[str, Any], dtc: float) -> np.ndarray:
    """Per-axis parameter rows of `_fly` from defaults and the gains mapping."""
    k_eff = 2.0 * hover_speed(frame) / float(frame.C_r)  # type: ignore[arg-type]
    inertia = np.array([frame.J_xx, frame.J_yy, frame.J_zz], dtype=np.float64)
    cp = np.zeros((3, 13))
    for a in range(3):
        b = k_eff / inertia[a]
        if kind == 'mcc':
            order = 3 if a < 2 else 2
            a_h = float(gains.get('a_h', 10.0 if a < 2 else 5.0))
            a_c = float(gains.get('a_c', 2.3))       # Table 6 flown a_c (digest 1.16)
            c = float(gains.get('c', 4.0))
            hod = np.poly([-a_h] * order)[1:]
            cp[a, 3:3 + order] = hod
            cp[a, 6:9] = (9 * a_c, 12 * a_c**2, 4 * a_c / 3) if a < 2 else (2 * a_c, 0.0, a_c / 2)
            cp[a, 0:3] = (b, c * c, 2 * c) if a < 2 else (b, c, 0.0)
            cp[a, 12] = float(gains.get('k_yaw', 2.0))
        else:
            # 3x observer/controller spacing: the 60 ms rotor lag of the quads caps omega_o
            wc = float(gains.get('omega_c', 4.0))
            wo = float(gains.get('omega_o', 3.0 * wc))
            cp[a, 0:3] = (b, wc * wc / b, 2 * wc / b)
            cp[a, 9:12] = (float(gains.get('r', 50.0)), float(gains.get('h', 5 * dtc)), wo)
    return cp


def run_closed_loop(log: FlightLog, controller: str, frame: Airframe,
                    gains: Mapping[str, Any] | None = None, *, ctrl_rate_hz: float = 250.0,
                    disturbances: Disturbances | None = None, altitude: float = 10.0,
                    seed: int = 0, max_duration: float | None = None) -> ReplayResult:
    """Fly `controller` on `frame` along the log's attitude setpoints (closed loop).

    Raises:
        LogtoolError: Unknown stack, airframe not a quad-X or lacking simulation parameters,
            or the log lacks euler_setpoint.
    """
    if controller not in KINDS:
        msg = f'closed loop supports {", ".join(KINDS)}; not {controller!r}'
        raise LogtoolError(msg)
    g = dict(gains or {})
    plant, mix_m = quad_x_plant(frame, purpose='closed-loop replay')
    inputs = ReplayInputs.uniform(log, ('euler_setpoint',), ctrl_rate_hz, max_duration)
    t = inputs.t
    div = round(PHYSICS_HZ / ctrl_rate_hz)
    dt = 1.0 / PHYSICS_HZ
    t_phys = t[0] + np.arange(len(t) * div + 1) * dt
    dist = disturbances or Disturbances()
    rng = np.random.default_rng(seed)
    wind, f_ext, tau_ext = dist.sample(t_phys - t[0], rng)
    # MC-LADRC's known w0 in commanded-torque units (the plant produces k_eff x the command)
    k_eff = 2.0 * hover_speed(frame) / float(frame.C_r)  # type: ignore[arg-type]
    known = (t_phys - t[0] >= dist.step_time)[:, None] * np.asarray(dist.step_torque) / k_eff
    pid_gains = default_gains(frame)
    packed = pid_gains.pack()
    cstate = init_state()
    mix = tau_sigma_gains(frame.c_T, frame.c_M, frame.C_r, frame.arm_length)  # type: ignore[arg-type]
    u0 = hover_throttle(frame) / (mix.th2s * frame.mass) - pid_gains.velocity.g
    cstate[S_VI + 2] = u0 / packed[G_VKI_Z] if packed[G_VKI_Z] > 0 else 0.0
    cp = _stack_params(controller, frame, g, 1.0 / ctrl_rate_hz)
    x0 = hover_state(frame, plant, altitude=altitude)
    psi0 = float(inputs['euler_setpoint'][0, 2])       # start on the log's heading
    x0[6:10] = (np.cos(psi0 / 2), 0.0, 0.0, np.sin(psi0 / 2))
    out = _fly(KINDS[controller], x0, dt, div, np.ascontiguousarray(inputs['euler_setpoint']),
               plant.prm, plant.r_pos, plant.r_axis, plant.r_spin, plant.C_r, plant.w_b, packed,
               cstate, mix.as_array(), mix_m, cp, wind, f_ext, tau_ext, known)
    sp = inputs['euler_setpoint']
    err = sp - out[:, 0:3]
    err[:, 2] = (err[:, 2] + np.pi) % (2 * np.pi) - np.pi
    outputs = {f'u_{ax}': out[:, 6 + j] for j, ax in enumerate(RPY)}
    outputs['thrust'] = out[:, 9]
    states = {f'sim_{ax}': out[:, j] for j, ax in enumerate(RPY)}
    states |= {f'sim_rate_{a}': out[:, 3 + j] for j, a in enumerate('xyz')}
    if controller != 'pid':
        states |= {f'f_hat_{ax}': out[:, 10 + j] for j, ax in enumerate(RPY)}
    states['mixer_saturated'] = out[:, 13]
    axes = {ax: AxisReplay(err[:, j], f'u_{ax}') for j, ax in enumerate(RPY)}
    notes = (*inputs.notes, f'closed loop on airframe {frame.name!r} at {ctrl_rate_hz:g} Hz',
             f'mixer desaturated on {100 * float(np.mean(out[:, 13])):.1f} % of ticks')
    return ReplayResult(t, outputs, states, axes, controller, mode='closed', notes=notes)
