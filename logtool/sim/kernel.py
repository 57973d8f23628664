"""The closed-loop flight kernel: physics RK4 + cascaded PID + quad-X mixer + motors + battery.

One numba loop. Per controller tick: the controller sees truth plus pre-drawn noise, the mixer
gives the autopilot's outputs u in [0, 1], failed outputs are forced to their floor, and the
motors' steady speeds follow the thrust curve (realism.Realism.thr_mdl_fac) and the pack voltage
(battery sag). Per physics step: the commanded speeds pass a transport delay, RK4 integrates
the rigid body with per-rotor thrust / drag-torque factors, and the battery discharges by the
shaft power sum c_M g_i w_i^3 / efficiency. A vehicle lying on the ground (prm[P_GROUND])
tilted past 60 deg has crashed: as ArduPilot's crash check and PX4's failure detector do, the
autopilot disarms (outputs 0, motors stop) from that tick on.

Motor table `motor` (n, 6), one row per rotor: [c_T factor, c_M factor, loss fraction,
loss start t (inf: none), failure t (inf: none), failure floor (-1: output left free)].
Options `opts`: [thr_mdl_fac, delay steps, battery sag (0/1), ESC compensated (0/1), idle
ticks, idle command, hover command, ramp ticks, landed tick]. The first idle ticks are armed
on the ground before the take-off: every output at the idle command with no control
(ArduPilot's ground-idle spool state, PX4's landed idle), then over their last ramp ticks the
attitude control runs and the collective is slewed from the idle to the hover command
(ArduCopter's take-off throttle slew, TKOFF_SLEW_TIME; PX4's smooth take-off ramp). The
position and velocity loops take over after the idle ticks, with the vertical integrator where
it started (the hover). From the landed tick on (the land detector has decided) the outputs
are at the idle again.
Battery `bat`: [pack V full, pack V empty, capacity (A s), R internal (ohm), efficiency,
avionics current (A), V_ref (V) at which C_r and w_b hold].
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numba import njit

from logtool.control.mixer import mix_quad_x
from logtool.control.pid import N_OUT, O_FORCE, S_VI, cascade_step
from logtool.sim.rigid_body import (
    N_BODY,
    P_CM,
    P_GROUND,
    derivative_g,
    rk4_step_g,
    specific_force,
)

M_CT: Final = 0
M_CM: Final = 1
M_LOSS: Final = 2
M_T_LOSS: Final = 3
M_T_FAIL: Final = 4
M_FLOOR: Final = 5
N_MOTOR_COLS: Final = 6
CRASH_COS_TILT: Final = 0.5  # cos 60 deg: on the ground and tilted beyond it is a crash
B_V_FULL, B_V_EMPTY, B_CAP, B_R, B_EFF, B_IAV, B_VREF = range(7)


@njit(cache=True, nogil=True)
def pack_state(x: np.ndarray, cm: float, r_gain: np.ndarray, used_as: float,
               bat: np.ndarray) -> tuple[float, float]:
    """Return the pack voltage [V] and current [A] at state x after used_as [A s] drawn.

    V_oc falls linearly with the charge used; V = V_oc - R I with I = P / (eff V) + I_avionics
    solved in closed form, P = sum c_M g_i |w_i|^3 the shaft power [W].
    """
    power = 0.0
    for i in range(r_gain.shape[0]):
        w = abs(x[N_BODY + i])
        power += cm * r_gain[i, 1] * w * w * w
    power /= bat[B_EFF]
    soc = min(max(1.0 - used_as / bat[B_CAP], 0.0), 1.0)
    v_oc = bat[B_V_EMPTY] + (bat[B_V_FULL] - bat[B_V_EMPTY]) * soc
    r = bat[B_R]
    if r > 0.0:
        disc = max(v_oc * v_oc - 4.0 * r * power, 0.0)
        current = (v_oc - math.sqrt(disc)) / (2.0 * r) + bat[B_IAV]
    else:
        current = power / v_oc + bat[B_IAV]
    return v_oc - r * current, current


@njit(cache=True, nogil=True)
def closed_loop(x0: np.ndarray, dt: float, div: int, n_ticks: int, prm: np.ndarray,
                r_pos: np.ndarray, r_axis: np.ndarray, r_spin: np.ndarray, c_r: float,
                w_b: float, gains: np.ndarray, cstate: np.ndarray, ref: np.ndarray,
                n_gyro: np.ndarray, n_att: np.ndarray, n_pos: np.ndarray, n_vel: np.ndarray,
                mix_g: np.ndarray, mix_m: np.ndarray, wind: np.ndarray, f_ext: np.ndarray,
                tau_ext: np.ndarray, motor: np.ndarray, opts: np.ndarray, bat: np.ndarray,
                xs: np.ndarray, fs: np.ndarray, ctrl: np.ndarray, sigmas: np.ndarray,
                sig: np.ndarray, sat: np.ndarray, meas: np.ndarray, w_cmd: np.ndarray,
                battery: np.ndarray, crash: np.ndarray) -> None:
    """Fly n_ticks controller ticks; write the outputs in place.

    Outputs: xs (n_steps + 1, 13 + n) states, fs (n_steps + 1, 3) specific force FRD,
    ctrl (n_ticks, N_OUT), sigmas / sig (n_ticks, n) outputs and Sigma, sat (n_ticks,),
    meas (n_ticks, 13) what the controller saw, w_cmd (n_steps + 1, n) commanded steady
    speeds [rad/s] before the delay, battery (n_steps + 1, 3) voltage [V], current [A],
    charge used [mAh], crash (1,) the tick at which the vehicle lay on the ground tilted past
    CRASH_TILT (the autopilot's crash check disarms: every output 0, motors stop), -1 if none.
    """
    nx = x0.shape[0]
    n = r_spin.shape[0]
    x = x0.copy()
    work = np.empty((5, nx))
    dx = np.empty(nx)
    w_ss = np.empty(n)
    out = np.empty(N_OUT)
    q = np.empty(4)
    r_gain = np.empty((n, 2))
    for i in range(n):
        r_gain[i, 0] = motor[i, M_CT]
        r_gain[i, 1] = motor[i, M_CM]
    thr_fac, delay, sag, compensated = opts[0], int(opts[1]), opts[2] > 0, opts[3] > 0
    idle_ticks, idle_cmd, hover_cmd, ramp = int(opts[4]), opts[5], opts[6], int(opts[7])
    vi_hover = cstate[S_VI + 2]
    landed = int(opts[8])
    cm = prm[P_CM]
    dtc = dt * div
    used = 0.0
    volt, curr = pack_state(x, cm, r_gain, used, bat)
    battery[0, 0], battery[0, 1], battery[0, 2] = volt, curr, 0.0
    xs[0] = x
    derivative_g(x, x[N_BODY:], wind[0], f_ext[0], tau_ext[0], prm, r_pos, r_axis, r_spin,
                 r_gain, dx)
    specific_force(x, dx, prm[1], fs[0])
    k = 0
    for j in range(n_ticks):
        t_j = j * dtc
        for i in range(n):
            if t_j >= motor[i, M_T_LOSS]:
                r_gain[i, 0] = motor[i, M_CT] * (1.0 - motor[i, M_LOSS])
                r_gain[i, 1] = motor[i, M_CM] * (1.0 - motor[i, M_LOSS])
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
        if j < idle_ticks - ramp or j >= landed:   # armed idle on the ground: no control
            out[:] = 0.0
            out[O_FORCE] = idle_cmd / mix_g[0]
        else:
            if j == idle_ticks:   # the take-off: the vertical loop starts at the hover
                cstate[S_VI + 2] = vi_hover
            cascade_step(gains, cstate, meas[j, 0:3], meas[j, 3:6], q, meas[j, 10:13], ref[j],
                         dtc, out)
            if j < idle_ticks:   # the take-off slew: attitude control, collective slewed
                frac = (j - (idle_ticks - ramp) + 1) / ramp
                out[O_FORCE] = (idle_cmd + frac * (hover_cmd - idle_cmd)) / mix_g[0]
        sat[j] = mix_quad_x(out[9], out[10:13], mix_g, mix_m, sigmas[j], sig[j])
        ctrl[j] = out
        scale = volt / bat[B_VREF] if sag and not compensated else 1.0
        if crash[0] < 0 and x[2] > prm[P_GROUND] - 0.05 \
                and 1.0 - 2.0 * (x[7] * x[7] + x[8] * x[8]) < CRASH_COS_TILT:
            crash[0] = j
        for i in range(n):
            if crash[0] >= 0:
                sigmas[j, i] = 0.0
                w_ss[i] = 0.0
                continue
            failed = t_j >= motor[i, M_T_FAIL]
            if failed and motor[i, M_FLOOR] >= 0.0:
                sigmas[j, i] = motor[i, M_FLOOR]
            u = sigmas[j, i]
            if thr_fac < 1.0:
                u = math.sqrt(max(thr_fac * u * u + (1.0 - thr_fac) * u, 0.0))
            w_ss[i] = 0.0 if failed else (c_r * u + w_b) * scale
        for _ in range(div):
            w_cmd[k] = w_ss
            src = w_cmd[max(k - delay, 0)]
            rk4_step_g(x, dt, src, wind[k], f_ext[k], tau_ext[k], prm, r_pos, r_axis, r_spin,
                       r_gain, work)
            k += 1
            xs[k] = x
            derivative_g(x, src, wind[k - 1], f_ext[k - 1], tau_ext[k - 1], prm, r_pos, r_axis,
                         r_spin, r_gain, dx)
            specific_force(x, dx, prm[1], fs[k])
            used += curr * dt
            volt, curr = pack_state(x, cm, r_gain, used, bat)
            battery[k, 0], battery[k, 1], battery[k, 2] = volt, curr, used / 3.6
    w_cmd[k] = w_ss
