"""Synthetic identification flights for unit tests: a closed-loop quadrotor with known truth.

Independent of logtool.sim: Euler integration at 1 kHz of the rigid body (000 eqs. 1-14..1-19,
J_r = 0), first-order motors w' = (C_r sigma + w_b - w)/T_m, quadratic body drag; a cascaded
velocity/attitude/rate controller at 250 Hz with a pseudo-inverse mixer; excitation by doublets
on the rate setpoints, velocity runs and climbs. Sensors: gyro/accel at 250 Hz, attitude 100 Hz,
velocity 50 Hz, motor commands at the control rate, RPM at `rpm_hz`, with Gaussian noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from logtool.airframe import Airframe, Rotor
from logtool.model import FlightLog, SourceInfo
from logtool.model.channels import make_channel

G = 9.80665


@dataclass(frozen=True)
class Truth:
    """True parameters of a synthetic airframe."""

    mass: float
    J: tuple[float, float, float]
    c_T: float
    c_M: float
    C_r: float
    w_b: float
    T_m: float
    C_d: tuple[float, float, float]
    arm: float

    def airframe(self, *, known: tuple[str, ...] = ()) -> Airframe:
        """Return the owner's airframe (mass + PX4 quad-X rotors) plus the `known` truth keys."""
        a = self.arm / np.sqrt(2)
        rotors = (Rotor(a, a, 0.0, 'ccw'), Rotor(-a, -a, 0.0, 'ccw'), Rotor(a, -a, 0.0, 'cw'),
                  Rotor(-a, a, 0.0, 'cw'))
        full = self.as_dict()
        return Airframe(name='synthetic', mass=self.mass, rotors=rotors,
                        **{k: full[k] for k in known})

    def as_dict(self) -> dict[str, float]:
        """Return the truth keyed like the identification parameters."""
        return {'c_T': self.c_T, 'c_M': self.c_M, 'C_r': self.C_r, 'w_b': self.w_b,
                'T_m': self.T_m, 'J_xx': self.J[0], 'J_yy': self.J[1], 'J_zz': self.J[2],
                'c_M_over_J_zz': self.c_M / self.J[2], 'C_d_x': self.C_d[0],
                'C_d_y': self.C_d[1], 'C_d_z': self.C_d[2]}


FX450 = Truth(2.125, (0.0211, 0.0219, 0.0366), 1.105e-5, 1.779e-7, 748.72, 176.79, 0.062,
              (0.0101, 0.0101, 0.0101), 0.225)


def random_truth(rng: np.random.Generator) -> Truth:
    """Draw a plausible quadrotor (0.8-3 kg, hover throttle 0.4-0.65, T/W ~ 2)."""
    mass = rng.uniform(0.8, 3.0)
    arm = 0.12 * (mass / 0.8) ** 0.4 * rng.uniform(0.9, 1.1)
    jxx = mass * arm**2 * rng.uniform(0.35, 0.5)
    J = (jxx, jxx * rng.uniform(0.95, 1.1), jxx * rng.uniform(1.6, 2.0))
    w_h = rng.uniform(450.0, 1100.0)
    c_T = mass * G / (4 * w_h**2)
    sigma_h = rng.uniform(0.4, 0.6)
    w_b = rng.uniform(0.1, 0.3) * w_h
    C_r = (w_h - w_b) / sigma_h
    c_M = c_T * rng.uniform(0.014, 0.022)
    T_m = rng.uniform(0.03, 0.08)
    C_d = tuple(float(x) for x in rng.uniform(0.005, 0.02, 3) * mass / 1.5)
    return Truth(mass, J, c_T, c_M, C_r, w_b, T_m, C_d, arm)  # type: ignore[arg-type]


@njit(cache=True)
def _simulate(prm, pos, spin, t_end, dt, ctrl_every, sched, seed):
    m, jx, jy, jz, ct, cm, cr, wb, tm, cdx, cdy, cdz = prm
    n_steps = int(t_end / dt)
    n_ctrl = n_steps // ctrl_every + 1
    rec = np.zeros((n_ctrl, 3 + 3 + 4 + 3 + 4 + 4 + 3))  # p v q w omega sigma f
    x = np.zeros(17)
    x[6] = 1.0
    w_h = np.sqrt(m * 9.80665 / (4 * ct))
    x[13:17] = w_h
    sigma = np.full(4, (w_h - wb) / cr)
    B = np.zeros((4, 4))
    for i in range(4):
        B[0, i] = ct
        B[1, i] = -ct * pos[i, 1]
        B[2, i] = ct * pos[i, 0]
        B[3, i] = cm * spin[i]
    Binv = np.linalg.inv(B)
    k = 0
    f_spec = np.zeros(3)
    for step in range(n_steps):
        t = step * dt
        qw, qx, qy, qz = x[6], x[7], x[8], x[9]
        R = np.array([
            [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
            [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
            [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)]])
        # dynamics
        om = x[13:17]
        T = ct * om * om
        fz = -np.sum(T)
        tx = -np.sum(T * pos[:, 1])
        ty = np.sum(T * pos[:, 0])
        tz = np.sum(cm * om * om * spin)
        vb = R.T @ x[3:6]
        fb = np.array([-cdx * vb[0] * abs(vb[0]), -cdy * vb[1] * abs(vb[1]),
                       fz - cdz * vb[2] * abs(vb[2])])
        f_spec = fb / m
        acc = R @ fb / m
        acc[2] += 9.80665
        if step % ctrl_every == 0:
            j = min(int(t * 10.0), sched.shape[0] - 1)
            v_sp = sched[j, 0:3]
            rate_exc = sched[j, 3:6]
            roll = np.arctan2(R[2, 1], R[2, 2])
            pitch = -np.arcsin(min(1.0, max(-1.0, R[2, 0])))
            yaw = np.arctan2(R[1, 0], R[0, 0])
            a = 1.5 * (v_sp - x[3:6])
            pitch_d = max(-0.5, min(0.5, -(a[0] * np.cos(yaw) + a[1] * np.sin(yaw)) / 9.80665))
            roll_d = max(-0.5, min(0.5, (-a[0] * np.sin(yaw) + a[1] * np.cos(yaw)) / 9.80665))
            F = m * (9.80665 - a[2]) / max(0.5, np.cos(roll) * np.cos(pitch))
            rate_sp = np.array([6.0 * (roll_d - roll), 6.0 * (pitch_d - pitch), -1.0 * yaw])
            rate_sp += rate_exc
            w = x[10:13]
            tau = np.array([jx * 12.0 * (rate_sp[0] - w[0]), jy * 12.0 * (rate_sp[1] - w[1]),
                            jz * 6.0 * (rate_sp[2] - w[2])])
            u = np.array([F, tau[0], tau[1], tau[2]])
            w2 = Binv @ u
            for i in range(4):
                wi = np.sqrt(max(w2[i], 0.0))
                sigma[i] = min(1.0, max(0.0, (wi - wb) / cr))
            rec[k, 0:13] = x[0:13]
            rec[k, 13:17] = x[13:17]
            rec[k, 17:21] = sigma
            rec[k, 21:24] = f_spec
            k += 1
        p, q, r = x[10], x[11], x[12]
        dp = (tx - (jz - jy) * q * r) / jx
        dq = (ty - (jx - jz) * r * p) / jy
        dr = (tz - (jy - jx) * p * q) / jz
        dqw = 0.5 * (-qx * p - qy * q - qz * r)
        dqx = 0.5 * (qw * p + qy * r - qz * q)
        dqy = 0.5 * (qw * q + qz * p - qx * r)
        dqz = 0.5 * (qw * r + qx * q - qy * p)
        x[0:3] += dt * x[3:6]
        x[3:6] += dt * acc
        x[6] += dt * dqw
        x[7] += dt * dqx
        x[8] += dt * dqy
        x[9] += dt * dqz
        x[6:10] /= np.sqrt(np.sum(x[6:10] ** 2))
        x[10] += dt * dp
        x[11] += dt * dq
        x[12] += dt * dr
        x[13:17] += (1.0 - np.exp(-dt / tm)) * (cr * sigma + wb - om)  # exact first order
    return rec[:k]


def schedule(duration: float, rng: np.random.Generator, *, hover_only: bool = False) -> np.ndarray:
    """Velocity setpoints and rate-excitation doublets at 10 Hz: columns vx vy vz p q r."""
    n = int(duration * 10) + 1
    s = np.zeros((n, 6))
    if hover_only:
        return s
    t = np.arange(n) / 10.0
    phase = (t // 6).astype(int) % 7
    local = t % 6
    doublet = np.where(local % 2 < 0.5, 1.0, np.where(local % 2 < 1.0, -1.0, 0.0))
    amp = rng.uniform(0.7, 1.3)
    s[phase == 1, 3] = 2.5 * amp * doublet[phase == 1]
    s[phase == 2, 4] = 2.5 * amp * doublet[phase == 2]
    s[phase == 3, 5] = 2.0 * amp * doublet[phase == 3]
    s[phase == 4, 0] = np.where(local[phase == 4] < 3, 7.0, -7.0)
    s[phase == 5, 1] = np.where(local[phase == 5] < 3, 7.0, -7.0)
    s[phase == 6, 2] = np.where(local[phase == 6] < 1.5, -3.5,
                                np.where(local[phase == 6] < 3, 0.0,
                                         np.where(local[phase == 6] < 4.5, 3.5, 0.0)))
    # collective chirp-ish: small vertical velocity steps during hover phases
    s[phase == 0, 2] = np.where(local[phase == 0] % 2 < 1, 0.6, -0.6)
    return s


def synthetic_flight(truth: Truth, *, duration: float = 60.0, seed: int = 0, rpm_hz: float = 100.0,
                     with_rpm: bool = True, hover_only: bool = False, motor_hz: float = 250.0,
                     noise: float = 1.0) -> FlightLog:
    """Simulate a flight and return it as a FlightLog with canonical channels only."""
    rng = np.random.default_rng(seed)
    a = truth.arm / np.sqrt(2)
    pos = np.array([[a, a, 0.0], [-a, -a, 0.0], [a, -a, 0.0], [-a, a, 0.0]])
    spin = np.array([1.0, 1.0, -1.0, -1.0])
    prm = np.array([truth.mass, *truth.J, truth.c_T, truth.c_M, truth.C_r, truth.w_b, truth.T_m,
                    *truth.C_d])
    rec = _simulate(prm, pos, spin, duration, 0.001, 4, schedule(duration, rng,
                                                                  hover_only=hover_only), seed)
    t = np.arange(len(rec)) * 0.004
    nz = rng.standard_normal
    n = len(t)

    def pick(rate: float) -> np.ndarray:
        return np.arange(0, n, max(1, round(250.0 / rate)))

    ch: dict[str, object] = {}
    g = rec[:, 10:13] + noise * 0.003 * nz((n, 3))
    f = rec[:, 21:24] + noise * 0.05 * nz((n, 3))
    ch['gyro'] = make_channel('gyro', t, dict(zip('xyz', g.T, strict=True)))
    ch['accel'] = make_channel('accel', t, dict(zip('xyz', f.T, strict=True)))
    ia = pick(100)
    ch['attitude'] = make_channel('attitude', t[ia],
                                  dict(zip('wxyz', rec[ia, 6:10].T, strict=True)))
    iv = pick(50)
    v = rec[iv, 3:6] + noise * 0.02 * nz((len(iv), 3))
    ch['velocity'] = make_channel('velocity', t[iv], dict(zip('xyz', v.T, strict=True)))
    im = pick(motor_hz)
    ch['motor'] = make_channel('motor', t[im], {f'm{i + 1}': rec[im, 17 + i] for i in range(4)})
    if with_rpm:
        ir = pick(rpm_hz)
        om = rec[ir, 13:17] + noise * 2.0 * nz((len(ir), 4))
        ch['rotor_speed'] = make_channel('rotor_speed', t[ir],
                                         {f'm{i + 1}': om[:, i] for i in range(4)})
    return FlightLog(source=SourceInfo('tabular', 'synthetic'), topics={}, channels=ch)  # type: ignore[arg-type]
