"""The one closed-loop rate-loop kernel: controller, observer, allocation, per-axis plant.

Used by the tuning validation (logtool.tuning.closed_loop.fly, the autopilot's own controller
on the identified plant) and the what-if flights (logtool.replay.whatif.fly, every stack).

Per control tick (dt), all three axes (roll, pitch, yaw; body FRD):

1. measurement: rate omega (+ optional measurement noise) and its body-axis integral theta;
   the rate derivative as the firmware forms it (difference then the D biquad, or the biquad
   on the rate then the difference: PX4 before v1.12);
2. attitude loop to first order: setpoint sp - att_gain * a, a = integral(omega - w_log) dt
   (the logged setpoint came from the logged attitude; att_gain 0 turns it off);
3. controller (one of KIND_*), each a kernel of logtool.control stepped once:
   px4_rate_step, acpid_step, rate_step (002), mcc2_step (000), ladrc_step (001),
   indi_base (003, with the identified effectiveness b instead of the vane model);
4. allocation: per-axis clip to +-u_limit and, for a quad-X, mix_quad_x (PX4's priorities:
   roll/pitch first, then collective, yaw shed last) around the logged collective;
5. observer update with the command really applied (cfo2_update, leso_update);
6. plant: delay line (fractional delay, linear interpolation), first-order actuator lag,
   omega' = b u_a + lead u_a' + d, integrated in `div` forward-Euler sub-steps.

Where `hold` is True (on the ground) the plant follows the logged rate and command, the
integrators do not run and the controller state is reset, so each in-air window starts from
the logged state.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numba import njit

from logtool.control.ardupilot_rate import AP_STATE, acpid_step
from logtool.control.cfo import cfo2_update
from logtool.control.indi import biquad, biquad_init, indi_base
from logtool.control.ladrc import ladrc_step, leso_update
from logtool.control.mcc import mcc2_step
from logtool.control.mixer import mix_quad_x
from logtool.control.pid import N_STATE, S_INIT, rate_step
from logtool.control.px4_rate import P4_STATE, px4_rate_step

KIND_PX4, KIND_AP, KIND_PID, KIND_MCC, KIND_LADRC, KIND_MCLADRC, KIND_INDI = range(7)
N_OUT: Final = 13    # omega (3), u command (3), u applied (3), saturated, theta (3)
# per-axis parameter row cp (3, N_CP):
#   mcc:   [c, l_h1, l_h2, l_c, lambda]
#   ladrc: [k_p, k_d, r_td, h_td, omega_o]
#   indi:  [K_w]
N_CP: Final = 6


@njit(cache=True)
def fly_rate_loop(kind: int, dt: float, div: int, sp: np.ndarray, ang_sp: np.ndarray,
                  dist: np.ndarray, known: np.ndarray, thrust: np.ndarray, omega0: np.ndarray,
                  b: np.ndarray, tau: np.ndarray, dk: np.ndarray, u_lim: float, use_mix: bool,
                  mix_m: np.ndarray, mix_g: np.ndarray, g4: np.ndarray, lim4: np.ndarray,
                  i_factor: bool, yaw_fc: float, dfilt: np.ndarray, filter_rate_first: bool,
                  gap: np.ndarray, fap: np.ndarray, imax: np.ndarray, gpid: np.ndarray,
                  cp: np.ndarray, sfilt: np.ndarray, hold: np.ndarray, w_log: np.ndarray,
                  u_log: np.ndarray, w_noise: np.ndarray, att_gain: np.ndarray,
                  lead: np.ndarray | None = None) -> np.ndarray:
    """Fly len(sp) ticks of `kind`; returns (n, N_OUT).

    Args:
        sp, ang_sp: Rate setpoint [rad/s] and its integral [rad], (n, 3).
        dist: Disturbance acceleration [rad/s^2] (n, 3); known: MC-LADRC's w0 [unit cmd].
        thrust: Collective [0, 1] for the mixer (n,). b, tau, dk: plant effectiveness
            [rad/s^2/unit], lag [s], delay [ticks, fractional] (3,). dfilt: D-term biquad (5,)
            or empty; sfilt: INDI synchronous biquad (5,).
        hold: (n,) bool, plant and controller follow w_log / u_log (n, 3) there.
        w_noise: (n, 3) [rad/s] added to what the controller sees. att_gain: (3,) [1/s].
        lead: (3,) [rad/s per unit] or None: omega' += lead * d/dt u_a (the rotors' reaction
            torque, yaw), integrated exactly over each sub-step.
    """
    n = sp.shape[0]
    out = np.zeros((n, N_OUT))
    w = omega0.copy()
    prev = omega0.copy()
    th = np.zeros(3)
    ang = np.zeros(3)
    ua = np.zeros(3)                 # actuator state
    nbuf = int(dk.max()) + 2
    buf = np.zeros((nbuf, 3))
    u = np.zeros(3)
    uapp = np.zeros(3)
    wm = np.zeros(3)
    spk = np.zeros(3)
    wdot = np.zeros(3)
    raw = np.zeros(3)
    zero3 = np.zeros(3)
    o15 = np.zeros(15)
    st4 = np.zeros(P4_STATE)
    stap = np.zeros(AP_STATE)
    spid = np.zeros(N_STATE)
    zh = np.zeros((3, 2))
    zc = np.zeros((3, 2))
    hb = np.zeros(2)
    vt = np.zeros((3, 2))
    zo = np.zeros((3, 3))
    beta = np.zeros(3)
    fd = np.zeros((3, 2))
    fs = np.zeros((3, 2))
    fu = np.zeros((3, 2))
    sigma = np.zeros(4)
    sig = np.zeros(4)
    use_d = dfilt.shape[0] == 5
    for a in range(3):
        zh[a, 0] = sp[0, a]
        zc[a, 0] = w[a]
        zo[a, 1] = w[a]
        biquad_init(0.0, sfilt, fs[a])
        biquad_init(0.0, sfilt, fu[a])
    started = False
    hp = dt / div
    for k in range(n):
        if hold[k]:
            for a in range(3):
                w[a] = w_log[k, a]
                ua[a] = u_log[k, a]
                for i in range(nbuf):
                    buf[i, a] = u_log[k, a]
            st4[:] = 0.0
            st4[3] = u_log[k, 2]     # yaw torque filter starts from the logged command
            st4[4] = 1.0
            stap[:] = 0.0
            spid[:] = 0.0
            ang[:] = 0.0
            started = False
        for a in range(3):
            wm[a] = w[a] + w_noise[k, a]
            spk[a] = sp[k, a] - att_gain[a] * ang[a]
        # rate derivative as the firmware forms it (difference then filter, or the reverse)
        for a in range(3):
            x = wm[a]
            if not started and use_d:
                biquad_init(x if filter_rate_first else 0.0, dfilt, fd[a])
            if filter_rate_first:
                xf = biquad(x, dfilt, fd[a]) if use_d else x
                raw[a] = (xf - prev[a]) / dt if started else 0.0
                wdot[a] = raw[a]
                prev[a] = xf
            else:
                raw[a] = (x - prev[a]) / dt if started else 0.0
                prev[a] = x
                wdot[a] = biquad(raw[a], dfilt, fd[a]) if use_d else raw[a]
        if kind == KIND_PX4:
            px4_rate_step(st4, wm, spk, wdot, dt, hold[k], zero3, False, g4, lim4, i_factor,
                          yaw_fc, o15)
            for a in range(3):
                u[a] = o15[a]
        elif kind == KIND_AP:
            acpid_step(stap, spk, wm, dt, gap, fap, imax, zero3, False, hold[k], o15)
            for a in range(3):
                u[a] = o15[a]
        elif kind == KIND_PID:
            rate_step(gpid, spid, wm, spk, dt, u)
            spid[S_INIT] = 1.0
        elif kind == KIND_MCC:
            for a in range(3):
                c = cp[a]
                hg = c[1:3]
                u[a], _ = mcc2_step(zh[a], zc[a], spk[a], wm[a], hg, c[3], b[a], c[0], -u_lim,
                                    u_lim, dt, hb)
        elif kind in (KIND_LADRC, KIND_MCLADRC):
            for a in range(3):
                c = cp[a]
                w0 = known[k, a] if kind == KIND_MCLADRC else 0.0
                u[a] = ladrc_step(vt[a], zo[a], ang_sp[k, a], w0, c[2], c[3], b[a], c[0], c[1],
                                  -u_lim, u_lim, dt)
        else:
            for a in range(3):
                ws = biquad(raw[a], sfilt, fs[a])
                us = biquad(ua[a], sfilt, fu[a])
                u[a] = indi_base(ws, us, b[a]) + cp[a, 0] * (spk[a] - wm[a]) / b[a]
        started = True
        sat = 0.0
        for a in range(3):
            v = min(max(u[a], -u_lim), u_lim)
            if v != u[a]:
                sat = 1.0
            uapp[a] = v
        if use_mix:
            if mix_quad_x(thrust[k], uapp, mix_g, mix_m, sigma, sig) == 1:
                sat = 1.0
            for a in range(3):
                uapp[a] = sig[1 + a] / mix_g[1 + a]
        if kind == KIND_MCC:
            for a in range(3):
                c = cp[a]
                cfo2_update(zc[a], wm[a], uapp[a], c[3], c[4], b[a], dt)
        elif kind in (KIND_LADRC, KIND_MCLADRC):
            for a in range(3):
                wo = cp[a, 4]
                beta[0], beta[1], beta[2] = 3.0 * wo, 3.0 * wo * wo, wo * wo * wo
                w0 = known[k, a] if kind == KIND_MCLADRC else 0.0
                leso_update(zo[a], th[a], uapp[a], w0, beta, b[a], dt)
        for a in range(3):
            out[k, a] = w[a]
            out[k, 3 + a] = u[a]
            out[k, 6 + a] = uapp[a]
            out[k, 10 + a] = th[a]
        out[k, 9] = sat
        # plant: delay line (ring buffer, fractional delay), actuator lag, rigid rate axis
        slot = k % nbuf
        for a in range(3):
            buf[slot, a] = u_log[k, a] if hold[k] else uapp[a]
        for a in range(3):
            i0 = int(dk[a])
            fr = dk[a] - i0
            ud = ((1.0 - fr) * buf[(k - i0) % nbuf, a]
                  + fr * buf[(k - i0 - 1) % nbuf, a])
            al = 1.0 - np.exp(-hp / tau[a]) if tau[a] > 1e-6 else 1.0
            if hold[k]:
                ua[a] += al * (ud - ua[a])
                continue
            ang[a] += dt * (w[a] - w_log[k, a])
            for _ in range(div):
                u0 = ua[a]
                ua[a] += al * (ud - ua[a])
                w[a] += hp * (b[a] * ua[a] + dist[k, a])
                if lead is not None:
                    w[a] += lead[a] * (ua[a] - u0)
                th[a] += hp * w[a]
    return out
