"""Identification from odometry when the log has no IMU channel (e.g. a RotorS ground-truth bag).

Body rates come from the attitude quaternion (w-x-y-z, body FRD -> NED), w_b = 2 vec(q* (x) q'),
after a zero-phase low-pass of the (sign-continuous) quaternion; angular acceleration is their
derivative. The specific force is f_b = R^T (dv/dt - g e3) from the NED velocity. With rotor
speeds w_i (rad/s) and the airframe's mass and rotor spins:

    -m f_b,z = c_T sum_i w_i^2                       (thrust along -z; no intercept: T(0) = 0)
    r' = (c_M/J_zz) sum s_i w_i^2 + (J_r/J_zz) sum s_i w_i' + k pq + b

c_T is 'combined' (the identified thrust per unit mass times the file's mass, whose uncertainty
is propagated); c_M/J_zz is identified, with the verdict from its own HAC relative standard
error. Differentiating odometry twice amplifies noise: the cut-off is ODOM_CUTOFF_HZ.
"""

from __future__ import annotations

import math

import numpy as np

from identification import least_squares
from identification.estimate import ParameterEstimate, estimated, not_identifiable
from identification.signals import derivative, lowpass
from identification.torque import MAX_REL_SE, file_stderr
from logtool.airframe import Airframe
from logtool.geodesy import STANDARD_GRAVITY
from logtool.model import FlightLog

G = STANDARD_GRAVITY
ODOM_CUTOFF_HZ = 5.0
MIN_SPEED = 50.0  # rad/s: every rotor spinning (in the air)


def odometry_rates(t: np.ndarray, q: np.ndarray, fc: float = ODOM_CUTOFF_HZ
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Return body rates (n, 3) [rad/s] and angular acceleration (n, 3) [rad/s^2] from q (n, 4)."""
    q = np.array(q, dtype=np.float64)
    flip = np.cumprod(np.where(np.sum(q[1:] * q[:-1], axis=1) < 0, -1.0, 1.0))
    q[1:] *= flip[:, None]
    fs = 1.0 / float(np.median(np.diff(t)))
    qs = lowpass(q, fs, fc)
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    dq = np.gradient(qs, t, axis=0)
    w, x, y, z = qs.T
    dw, dx, dy, dz = dq.T
    # 2 conj(q) (x) dq, vector part
    rates = 2.0 * np.c_[w * dx - x * dw - y * dz + z * dy,
                        w * dy + x * dz - y * dw - z * dx,
                        w * dz - x * dy + y * dx - z * dw]
    return rates, np.gradient(rates, t, axis=0)


def _dcm(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q.T
    return np.stack([np.c_[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     np.c_[2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     np.c_[2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]],
                    axis=1)


def identify_odometry(log: FlightLog, frame: Airframe) -> dict[str, ParameterEstimate]:
    """Identify c_T and c_M/J_zz (J_r/J_zz) from attitude, velocity and rotor speeds.

    Raises:
        IdentificationError: The log lacks attitude, velocity or rotor speeds.
    """
    try:
        att, vel, rs = (log.channel(c) for c in ('attitude', 'velocity', 'rotor_speed'))
    except Exception as err:
        raise least_squares.IdentificationError(f'odometry identification: {err}') from err
    t = att.index.to_numpy(dtype=np.float64)
    fs = 1.0 / float(np.median(np.diff(t)))
    q = att[['w', 'x', 'y', 'z']].to_numpy(dtype=np.float64)
    v = np.column_stack([np.interp(t, vel.index.to_numpy(float), vel[c].to_numpy(float))
                         for c in ('x', 'y', 'z')])
    tr = rs.index.to_numpy(float)
    n = len(frame.rotors)
    omega = np.abs(np.column_stack([np.interp(t, tr, rs[f'm{i + 1}'].to_numpy(float))
                                    for i in range(n)]))
    rates, alpha = odometry_rates(t, q)
    a_w = derivative(v, fs, ODOM_CUTOFF_HZ)
    f_b = np.einsum('nji,nj->ni', _dcm(lowpass(q, fs, ODOM_CUTOFF_HZ)), a_w - [0.0, 0.0, G])
    use = np.all(omega > MIN_SPEED, axis=1)
    edge = int(2 * fs)  # filter edges
    use[:edge] = use[-edge:] = False
    if use.sum() < 3 * fs:
        why = f'only {use.sum() / fs:.1f} s with every rotor spinning'
        return {k: not_identifiable(k, why) for k in ('c_T', 'c_M_over_J_zz', 'J_r_over_J_zz')}
    w2 = lowpass(omega**2, fs, ODOM_CUTOFF_HZ)
    out: dict[str, ParameterEstimate] = {}
    thr = least_squares.fit(w2[use].sum(axis=1)[:, None], -f_b[use, 2], ('k',))
    k, ke = thr['k']
    m_se, src = file_stderr(frame.extra, 'mass', frame.mass)
    rel = math.hypot(ke / k, m_se / frame.mass)
    out['c_T'] = estimated('c_T', k * frame.mass, rel * k * frame.mass, fit=thr.quality,
                           segments=('odometry',),
                           note=f'combined: c_T = (thrust per unit mass from odometry specific '
                                f'force) x mass from the airframe file (stderr from {src})')
    out['c_T'].extra.update(provenance='combined', thrust_per_mass=k,
                            thrust_per_mass_stderr=ke)
    spin = np.array([float(r.spin) for r in frame.rotors])
    regs = [w2 @ spin, lowpass(np.gradient(omega @ spin, t), fs, ODOM_CUTOFF_HZ),
            rates[:, 0] * rates[:, 1], np.ones(len(t))]
    A = np.column_stack(regs)[use]
    yaw = least_squares.fit(A, alpha[use, 2], ('k', 'j_r', 'cross', 'bias'))
    c, ce = yaw['k']
    exc = float(np.std(alpha[use, 2]))
    if c > 0 and ce <= MAX_REL_SE * c:
        out['c_M_over_J_zz'] = estimated('c_M_over_J_zz', c, ce, fit=yaw.quality,
                                         segments=('odometry',), excitation=exc,
                                         condition=yaw.quality.condition)
        out['c_M_over_J_zz'].extra['provenance'] = 'identified'
    else:
        out['c_M_over_J_zz'] = not_identifiable(
            'c_M_over_J_zz', f'yaw not excited enough in the odometry: {c:.3g} +- {ce:.2g} '
            f'(relative standard error {ce / abs(c) if c else math.inf:.0%}, need <= '
            f'{MAX_REL_SE:.0%}; yaw-acceleration RMS {exc:.3g} rad/s^2 from twice-differentiated '
            'attitude); fly yaw doublets', fit=yaw.quality, excitation=exc)
    jr, jre = yaw['j_r']
    out['J_r_over_J_zz'] = (estimated('J_r_over_J_zz', jr, jre, fit=yaw.quality)
                            if jr > 0 and jre <= 0.4 * jr else
                            not_identifiable('J_r_over_J_zz', f'{jr:.3g} +- {jre:.2g}'))
    return out
