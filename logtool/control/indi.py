"""INDI of thesis 003: SO(3) attitude error (2-23), rate loop (2-42..2-48), gyroscopic
compensation (2-53/2-54), synchronous 2nd-order Butterworth filtering (section 2.3.1, digest 4.16)
and the INDI position loop (3-8, 3-22..3-24).

Rate loop per tick k (digest 4.16), dt = control period:
  omega_dot_raw = (omega_k - omega_{k-1}) / dt                                    (2-49)
  omega_dot_s, nu_s, Omega_s, omega_s = same Butterworth on each subscript-0 signal
  nu_f = (H Omega_s^2)^-1 K_w (omega_d - omega)                                     (2-48)
         [or K_w (omega_d - omega) directly in vane radians, the reading of E003-14]
  T = [2 H nu_s Omega_s + H_gyro(omega_s)] (Omega_d - Omega_s)                      (2-41)
  nu_gyro = J_fan / (k_d k_f^2 Omega_s) [-q_s / (2 l1), p_s / (2 l1), 0]            (2-53)
  nu_i = -(H Omega_s^2)^-1 [omega_dot_s + T] + nu_s - nu_gyro                       (2-54)
  delta = priority LP (2-60) or clipped pseudo-inverse (2-57); nu_k = B delta.
nu_s filters nu_applied + nu_gyro, the INDI state without the feed-forward, so the gyroscopic
term is not counted twice (erratum E003-15).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D
from logtool.control.allocation import DFUAV_B, PriorityAllocator, priority_allocate


def butter2(cutoff_hz: float, fs_hz: float) -> Float1D:
    """2nd-order Butterworth low-pass, bilinear with pre-warping: [b0, b1, b2, a1, a2] (a0 = 1)."""
    if not 0 < cutoff_hz < fs_hz / 2:
        msg = f'cutoff {cutoff_hz} Hz must lie in (0, fs/2 = {fs_hz / 2}) Hz'
        raise ValueError(msg)
    out = np.empty(5)
    butter2_into(cutoff_hz, fs_hz, out)
    return out


@njit(cache=True)
def butter2_into(cutoff_hz: float, fs_hz: float, out: np.ndarray) -> None:
    """`butter2` into out (5,) without the range check (numba kernels)."""
    k = math.tan(math.pi * cutoff_hz / fs_hz)
    norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
    b0 = k * k * norm
    out[0], out[1], out[2] = b0, 2.0 * b0, b0
    out[3] = 2.0 * (k * k - 1.0) * norm
    out[4] = (1.0 - math.sqrt(2.0) * k + k * k) * norm


@njit(cache=True)
def biquad(x: float, c: np.ndarray, s: np.ndarray) -> float:
    """One transposed direct-form-II step of the biquad c with the 2-element state s."""
    y = c[0] * x + s[0]
    s[0] = c[1] * x - c[3] * y + s[1]
    s[1] = c[2] * x - c[4] * y
    return y


@njit(cache=True)
def biquad_init(x0: float, c: np.ndarray, s: np.ndarray) -> None:
    """Set the state s to the steady state of a constant input x0 (unit DC gain)."""
    s[1] = (c[2] - c[4]) * x0
    s[0] = (c[1] - c[3]) * x0 + s[1]


@njit(cache=True)
def butter_run(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Filter every column of x (n, k) with the biquad c, starting in steady state."""
    n, m = x.shape
    y = np.empty((n, m))
    s = np.zeros(2)
    for j in range(m):
        biquad_init(x[0, j], c, s)
        for i in range(n):
            y[i, j] = biquad(x[i, j], c, s)
    return y


def so3_error(r: Float2D, r_d: Float2D) -> Float1D:
    """Eq. (2-23) [corrected, E003-11]: e_R = 1/2 (R_d^T R - R^T R_d)^vee; R body->world (3, 3)."""
    m = 0.5 * (r_d.T @ r - r.T @ r_d)
    return np.array([m[2, 1], m[0, 2], m[1, 0]])


def rate_command(e_r: Float1D, k_r: Float1D, euler: Float1D, euler_d_dot: Float1D,
                 printed: bool = True) -> Float1D:
    """Eqs. (2-24)-(2-26): omega_d [rad/s] from e_R, K_R [1/s] and the feed-forward eta_d'.

    Args:
        euler: Current (roll, pitch, yaw) [rad] for Q^-1 (ZYX Euler rates -> body rates).
        printed: True applies Q^-1 to both terms as printed; False uses the cleaner
            -K_R e_R + Q^-1 eta_d' of erratum E003-12.
    """
    phi, theta = euler[0], euler[1]
    q_inv = np.array([[1.0, 0.0, -np.sin(theta)],
                      [0.0, np.cos(phi), np.sin(phi) * np.cos(theta)],
                      [0.0, -np.sin(phi), np.cos(phi) * np.cos(theta)]])
    fb = -np.asarray(k_r) * e_r
    return q_inv @ (fb + euler_d_dot) if printed else fb + q_inv @ euler_d_dot


@njit(cache=True)
def indi_base(wdot_s: float, u_s: float, g: float) -> float:
    """INDI increment base (2-45 / 2-54): u_s - wdot_s / g.

    The input that would cancel the measured (filtered) angular acceleration wdot_s [rad/s^2]
    given the filtered applied input u_s and the control effectiveness g [rad/s^2 per unit];
    the command is this plus the virtual feedback nu_f = K_w (omega_d - omega) / g.
    """
    return u_s - wdot_s / g


@njit(cache=True)
def indi_rate_run(omega: np.ndarray, omega_d: np.ndarray, fan: np.ndarray, fan_d: np.ndarray,
                  p: np.ndarray, bmat: np.ndarray, bpinv: np.ndarray, nv: np.ndarray,
                  lo: np.ndarray, hi: np.ndarray, filt: np.ndarray, dt: float,
                  priority: bool, fb_in_nu: bool, gyro_comp: bool,
                  state: np.ndarray) -> np.ndarray:
    """INDI rate loop with allocation over whole signals, continuing from `state`.

    p = [Hx, Hy, Hz, Jx, Jy, J_fan, k_delta k_f^2, l1, Kwp, Kwq, Kwr]. state (STATE_SIZE,):
    filter states (10 x 2), previous omega (3), INDI state nu (3), delta (4), nu_gyro (3) and an
    initialised flag; all zero = start in steady state on the first sample.

    Returns:
        (n, 20), the columns of INDI_COLUMNS.
    """
    n = omega.shape[0]
    out = np.zeros((n, 20))
    st = state[0:20].reshape((10, 2))
    prev = state[20:23]
    nu_state = state[23:26]
    delta = state[26:30]
    nu_g = state[30:33]
    nu_i = np.empty(3)
    nu_f = np.empty(3)
    w_s = np.empty(3)
    wdot_s = np.empty(3)
    nu_s = np.empty(3)
    if state[33] == 0.0 and n > 0:
        for j in range(3):
            biquad_init(0.0, filt, st[j])
            biquad_init(0.0, filt, st[3 + j])
            biquad_init(omega[0, j], filt, st[7 + j])
            prev[j] = omega[0, j]
        biquad_init(fan[0], filt, st[6])
        state[33] = 1.0
    for k in range(n):
        fan_s = biquad(fan[k], filt, st[6])
        fan_s = max(fan_s, 1.0)
        for j in range(3):
            wdot_s[j] = biquad((omega[k, j] - prev[j]) / dt, filt, st[j])
            nu_s[j] = biquad(nu_state[j], filt, st[3 + j])
            w_s[j] = biquad(omega[k, j], filt, st[7 + j])
            prev[j] = omega[k, j]
        hg0 = p[5] * (-w_s[1] / p[3])
        hg1 = p[5] * (w_s[0] / p[4])
        dfan = fan_d[k] - fan_s
        if gyro_comp:
            nu_g[0] = p[5] / (p[6] * fan_s) * (-w_s[1] / (2.0 * p[7]))
            nu_g[1] = p[5] / (p[6] * fan_s) * (w_s[0] / (2.0 * p[7]))
        for j in range(3):
            h2 = p[j] * fan_s * fan_s
            hgj = hg0 if j == 0 else (hg1 if j == 1 else 0.0)
            tj = (2.0 * p[j] * nu_s[j] * fan_s + hgj) * dfan
            nu_i[j] = indi_base(wdot_s[j] + tj, nu_s[j], h2) - nu_g[j]
            fb = p[8 + j] * (omega_d[k, j] - omega[k, j])
            nu_f[j] = fb if fb_in_nu else fb / h2
        if priority:
            alpha, status = priority_allocate(nu_i, nu_f, bpinv, nv, lo, hi, delta)
        else:
            alpha, status = 1.0, 0
            for i in range(4):
                acc = 0.0
                for j in range(3):
                    acc += bpinv[i, j] * (nu_i[j] + nu_f[j])
                delta[i] = min(max(acc, lo[i]), hi[i])
        for j in range(3):
            acc = 0.0
            for i in range(4):
                acc += bmat[j, i] * delta[i]
            out[k, 15 + j] = acc
            nu_state[j] = acc + nu_g[j]
            out[k, 6 + j] = nu_i[j]
            out[k, 9 + j] = nu_f[j]
            out[k, 12 + j] = nu_g[j]
        out[k, :4] = delta
        out[k, 4] = alpha
        out[k, 5] = status
        e = 0.0
        for j in range(3):
            e += (nu_i[j] + nu_f[j] - out[k, 15 + j]) ** 2
        out[k, 18] = np.sqrt(e)
        out[k, 19] = fan_s
    return out


@njit(cache=True)
def indi_multirotor_run(omega: np.ndarray, omega_d: np.ndarray, u_applied: np.ndarray,
                        g: np.ndarray, k_w: np.ndarray, filt: np.ndarray, dt: float,
                        u_min: float, u_max: float) -> np.ndarray:
    """Rate INDI of a multirotor over whole signals (003's law, identified effectiveness g).

    u = indi_base(omega_dot_s, u_s, g) + K_w (omega_d - omega) / g per axis, clipped; omega_dot
    is the first difference of omega, u_s the applied input, both through the same biquad filt.

    Returns:
        (n, 9): u (3) [unit of u_applied], the increment base u_s - omega_dot_s / g (3), and
        omega_dot_s (3) [rad/s^2].
    """
    n = omega.shape[0]
    out = np.zeros((n, 9))
    sw = np.zeros((3, 2))
    su = np.zeros((3, 2))
    for j in range(3):
        biquad_init(0.0, filt, sw[j])
        biquad_init(u_applied[0, j], filt, su[j])
    for k in range(n):
        for j in range(3):
            raw = (omega[k, j] - omega[k - 1, j]) / dt if k > 0 else 0.0
            ws = biquad(raw, filt, sw[j])
            us = biquad(u_applied[k, j], filt, su[j])
            base = indi_base(ws, us, g[j])
            u = base + k_w[j] * (omega_d[k, j] - omega[k, j]) / g[j]
            out[k, j] = min(max(u, u_min), u_max)
            out[k, 3 + j] = base
            out[k, 6 + j] = ws
    return out


STATE_SIZE = 34
INDI_COLUMNS = ('delta1', 'delta2', 'delta3', 'delta4', 'alpha', 'status',
                'nu_i_roll', 'nu_i_pitch', 'nu_i_yaw', 'nu_f_roll', 'nu_f_pitch', 'nu_f_yaw',
                'nu_gyro_roll', 'nu_gyro_pitch', 'nu_gyro_yaw', 'nu_roll', 'nu_pitch', 'nu_yaw',
                'alloc_error', 'fan_s')


@dataclass(frozen=True, slots=True)
class IndiRate:
    """INDI rate loop of the 4-vane DFUAV (003); defaults are Table 1-1 and Table 2-1.

    Attributes:
        inertia: (J_x, J_y, J_z) [kg m^2]. j_fan: fan inertia [kg m^2].
        k_delta_kf2: k_delta k_f^2 [N m... per (rad (rad/s)^2)], digest 4.7: 2.0809e-6.
        l1, l2: vane arms [m]. k_omega: Table 2-1 rate gains.
        limits: (4,) symmetric vane limits [rad] or a (2, 4) array of lower/upper limits.
        cutoff_hz: synchronous filter cut-off [Hz] (30 Hz in 003).
        feedback_in_nu: True maps K_w (omega_d - omega) straight to vane radians (E003-14).
    """

    inertia: tuple[float, float, float] = (0.0149, 0.0149, 0.005516)
    j_fan: float = 3.7e-5
    k_delta_kf2: float = 2.0809e-6
    l1: float = 0.1708
    l2: float = 0.0066
    k_omega: tuple[float, float, float] = (0.3, 0.3, 0.18)
    limits: Float2D = field(default_factory=lambda: np.full((2, 4), np.radians(40.0)) *
                            np.array([[-1.0], [1.0]]))
    cutoff_hz: float = 30.0
    priority: bool = True
    feedback_in_nu: bool = False
    gyro_compensation: bool = True
    state: Float1D = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'state', np.zeros(STATE_SIZE))

    def reset(self) -> None:
        """Forget the filter and INDI states: the next `run` starts in steady state."""
        self.state[:] = 0.0

    @property
    def h_vane(self) -> Float1D:
        """H_vane diagonal of eq. (2-30) [(rad/s^2) / (rad (rad/s)^2)]."""
        jx, jy, jz = self.inertia
        return self.k_delta_kf2 * np.array([2 * self.l1 / jx, 2 * self.l1 / jy, 4 * self.l2 / jz])

    @property
    def allocator(self) -> PriorityAllocator:
        """The vane allocator with this loop's limits."""
        lim = np.asarray(self.limits, dtype=np.float64)
        lo, hi = (-lim, lim) if lim.ndim == 1 else (lim[0], lim[1])
        return PriorityAllocator(DFUAV_B, lo, hi)

    def run(self, omega: Float2D, omega_d: Float2D, fan: Float1D, fan_d: Float1D,
            dt: float) -> dict[str, Float1D]:
        """Run over body rates omega, omega_d [rad/s] (n, 3) and fan speeds Omega, Omega_d [rad/s].

        Continues from the state left by the previous call (see `reset`).

        Returns:
            Columns of INDI_COLUMNS: vane angles delta [rad], alpha, virtual controls [rad],
            allocation error norm [rad], filtered fan speed [rad/s].
        """
        alloc = self.allocator
        p = np.concatenate([self.h_vane, self.inertia[:2],
                            [self.j_fan, self.k_delta_kf2, self.l1], self.k_omega])
        arr = [np.ascontiguousarray(a, dtype=np.float64) for a in (omega, omega_d, fan, fan_d)]
        out = indi_rate_run(*arr, p, alloc.B, alloc.pinv, alloc.null, alloc.lower, alloc.upper,
                            butter2(self.cutoff_hz, 1.0 / dt), float(dt), self.priority,
                            self.feedback_in_nu, self.gyro_compensation, self.state)
        return dict(zip(INDI_COLUMNS, out.T, strict=True))


def indi_position(p_d: Float2D, p: Float2D, v: Float2D, p_d_dot: Float2D, v_d_dot: Float2D,
                  accel_f: Float2D, a_u_f: Float2D, k_p: Float1D, k_v: Float1D, mass: float,
                  k_fan: float) -> dict[str, np.ndarray]:
    """INDI position loop, eqs. (3-8) and (3-22)-(3-24), world NED, rows (n, 3).

    Args:
        accel_f: Filtered measured acceleration (R A^b + g e3) [m/s^2] (3-11, E003-17).
        a_u_f: Filtered thrust acceleration (1/m) R [0, 0, -k_fan Omega^2] [m/s^2].
        k_p, k_v: Position [1/s] and velocity [1/s] gains per axis. k_fan [N/(rad/s)^2].

    Returns:
        'v_d' [m/s], 'a_ud' [m/s^2], 'fan_d' [rad/s], 'z_bd' (desired body z axis, unit).
    """
    v_d = np.asarray(k_p) * (np.asarray(p_d) - p) + p_d_dot
    a_ud = np.asarray(k_v) * (v_d - v) + v_d_dot - accel_f + a_u_f
    norm = np.linalg.norm(a_ud, axis=1)
    fan_d = np.sqrt(mass * norm / k_fan)
    with np.errstate(invalid='ignore', divide='ignore'):
        z_bd = -a_ud / norm[:, None]  # thrust along -Z_b (reconstructed, E003-18)
    return {'v_d': v_d, 'a_ud': a_ud, 'fan_d': fan_d, 'z_bd': z_bd}
