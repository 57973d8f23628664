"""Model-compensation control (MCC) of manual 000: laws (3-19)/(3-22), outer P (3-25), tau-Sigma.

One MCC channel = HOD (reference derivatives) + CFO (total disturbance f_hat) + law:

* 3rd order (angle reference; phi, theta), eq. (3-19):
  u = [k_p (y_r - y) + k_d (y_r'_hat - y') + y_r''_hat - f_hat] / b, error poly s^2 + k_d s + k_p
  (eq. 3-20/3-21 corrected, E000-11); rule (s + c)^2 -> k_p = c^2, k_d = 2c.
* 2nd order (velocity / yaw-rate reference), eq. (3-22): u = [k_p (v_r - v) + v_r'_hat - f_hat] / b,
  pole -k_p (3-23); rule k_p = c (Table 1 prints "k_d = c", E000-13).

Per-tick order of 000 section 1.12: HOD and CFO outputs, law, saturation, HOD update, CFO update
with the u actually applied. The tau-Sigma gains of eq. (3-37) and the mixer live in
logtool.control.mixer; `throttles` applies them to whole signals.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D
from logtool.control.cfo import Cfo2, Cfo3, cfo2_output, cfo2_update, cfo3_output, cfo3_update
from logtool.control.hod import Hod, hod_output, hod_update
from logtool.control.mixer import QUAD_X_MATRIX


@njit(cache=True)
def mcc3_step(zh: np.ndarray, zc: np.ndarray, yr: float, y: float, ydot: float, hg: np.ndarray,
              lc1: float, lc2: float, b: float, kp: float, kd: float, umin: float, umax: float,
              dt: float, h: np.ndarray) -> tuple[float, float]:
    """One tick of a 3rd-order MCC channel up to the command (000 section 1.12).

    HOD and CFO outputs, law (3-19), saturation, HOD update; h (3,) receives the HOD outputs.
    Returns (u, f_hat); the caller then runs `cfo3_update` with the input really applied.
    """
    hod_output(zh, yr, hg, h)
    f_hat = cfo3_output(zc, y, ydot, lc1, lc2)
    u = (kp * (yr - y) + kd * (h[1] - ydot) + h[2] - f_hat) / b
    hod_update(zh, yr, hg, dt)
    return min(max(u, umin), umax), f_hat


@njit(cache=True)
def mcc2_step(zh: np.ndarray, zc: np.ndarray, vr: float, v: float, hg: np.ndarray, lc: float,
              b: float, kp: float, umin: float, umax: float, dt: float,
              h: np.ndarray) -> tuple[float, float]:
    """One tick of a 2nd-order MCC channel up to the command: law (3-22); h (2,) HOD outputs.

    Returns (u, f_hat); the caller then runs `cfo2_update` with the input really applied.
    """
    hod_output(zh, vr, hg, h)
    f_hat = cfo2_output(zc, v, lc)
    u = (kp * (vr - v) + h[1] - f_hat) / b
    hod_update(zh, vr, hg, dt)
    return min(max(u, umin), umax), f_hat


@njit(cache=True)
def mcc3_run(yr: np.ndarray, y: np.ndarray, ydot: np.ndarray, u_applied: np.ndarray,
             use_applied: bool, hg: np.ndarray, zh: np.ndarray, cp: np.ndarray,
             zc: np.ndarray, kp: float, kd: float, umin: float, umax: float,
             dt: float) -> np.ndarray:
    """Run a 3rd-order MCC channel; cp = [l_c1, l_c2, lambda, b].

    Returns:
        (n, 5): u, f_hat, y_r_hat, y_r'_hat, y_r''_hat.
    """
    n = yr.shape[0]
    out = np.empty((n, 5))
    h = np.empty(3)
    b = cp[3]
    for k in range(n):
        u, f_hat = mcc3_step(zh, zc, yr[k], y[k], ydot[k], hg, cp[0], cp[1], b, kp, kd, umin,
                             umax, dt, h)
        out[k, 0] = u
        out[k, 1] = f_hat
        out[k, 2] = h[0]
        out[k, 3] = h[1]
        out[k, 4] = h[2]
        ua = u_applied[k] if use_applied else u
        cfo3_update(zc, y[k], ydot[k], ua, cp[0], cp[1], cp[2], b, dt)
    return out


@njit(cache=True)
def mcc2_run(vr: np.ndarray, v: np.ndarray, u_applied: np.ndarray, use_applied: bool,
             hg: np.ndarray, zh: np.ndarray, cp: np.ndarray, zc: np.ndarray, kp: float,
             umin: float, umax: float, dt: float) -> np.ndarray:
    """Run a 2nd-order MCC channel; cp = [l_c, lambda, b].

    Returns:
        (n, 4): u, f_hat, v_r_hat, v_r'_hat.
    """
    n = vr.shape[0]
    out = np.empty((n, 4))
    h = np.empty(2)
    b = cp[2]
    for k in range(n):
        u, f_hat = mcc2_step(zh, zc, vr[k], v[k], hg, cp[0], b, kp, umin, umax, dt, h)
        out[k, 0] = u
        out[k, 1] = f_hat
        out[k, 2] = h[0]
        out[k, 3] = h[1]
        ua = u_applied[k] if use_applied else u
        cfo2_update(zc, v[k], ua, cp[0], cp[1], b, dt)
    return out


def _applied(u_applied: Float1D | None, n: int) -> tuple[np.ndarray, bool]:
    if u_applied is None:
        return np.zeros(n), False
    arr = np.ascontiguousarray(u_applied, dtype=np.float64)
    if arr.shape != (n,):
        msg = f'u_applied must have shape ({n},), got {arr.shape}'
        raise ValueError(msg)
    return arr, True


@dataclass(frozen=True, slots=True)
class Mcc3:
    """3rd-order MCC channel (phi or theta): k_p [1/s^2], k_d [1/s], u limits [u unit]."""

    hod: Hod
    cfo: Cfo3
    k_p: float
    k_d: float
    u_min: float = -np.inf
    u_max: float = np.inf

    def __post_init__(self) -> None:
        if self.hod.order != 3:
            msg = f'Mcc3 needs a 3rd-order HOD, got order {self.hod.order}'
            raise ValueError(msg)
        if self.k_p <= 0 or self.k_d <= 0 or not self.u_min < self.u_max:
            msg = f'Mcc3 needs k_p, k_d > 0 and u_min < u_max, got {self}'
            raise ValueError(msg)

    @classmethod
    def from_bandwidth(cls, a_h: float, a_c: float, c: float, b: float) -> Mcc3:
        """Table 1 of 000: HOD (s+a_h)^3, CFO (s+a_c)(s+4a_c)^2, law (s+c)^2, b = 1/J."""
        return cls(Hod.from_bandwidth(a_h, 3), Cfo3.from_bandwidth(a_c, b), c * c, 2.0 * c)

    def error_matrix(self) -> Float2D:
        """Tracking-error matrix A of eq. (3-17)."""
        return np.array([[0.0, 1.0], [-self.k_p, -self.k_d]])

    def reset(self, y0: float = 0.0, ydot0: float = 0.0, yr0: float | None = None) -> None:
        """Initialise HOD to the reference and CFO to the first measurement."""
        self.hod.reset(y0 if yr0 is None else yr0)
        self.cfo.reset(y0, ydot0)

    def run(self, y_r: Float1D, y: Float1D, ydot: Float1D, dt: float,
            u_applied: Float1D | None = None) -> dict[str, Float1D]:
        """Run over signals: reference y_r and measured y [rad], y' [rad/s]; dt [s].

        Args:
            u_applied: Input actually applied to the plant (open-loop replay of a log flown by
                another controller); None feeds the CFO with this law's own output.

        Returns:
            'u' [N m for attitude], 'f_hat' [rad/s^2], 'yr_hat', 'yr_dot_hat', 'yr_ddot_hat'.
        """
        yr, yy, yd = (np.ascontiguousarray(a, dtype=np.float64) for a in (y_r, y, ydot))
        ua, use = _applied(u_applied, len(yr))
        c = self.cfo
        out = mcc3_run(yr, yy, yd, ua, use, self.hod.gains_array, self.hod.state,
                       np.array([c.l_c1, c.l_c2, c.lam, c.b]), c.state, self.k_p, self.k_d,
                       self.u_min, self.u_max, float(dt))
        return dict(zip(('u', 'f_hat', 'yr_hat', 'yr_dot_hat', 'yr_ddot_hat'), out.T,
                        strict=True))


@dataclass(frozen=True, slots=True)
class Mcc2:
    """2nd-order MCC channel (x, y, z velocity or yaw rate): k_p [1/s], u limits."""

    hod: Hod
    cfo: Cfo2
    k_p: float
    u_min: float = -np.inf
    u_max: float = np.inf

    def __post_init__(self) -> None:
        if self.hod.order != 2:
            msg = f'Mcc2 needs a 2nd-order HOD, got order {self.hod.order}'
            raise ValueError(msg)
        if self.k_p <= 0 or not self.u_min < self.u_max:
            msg = f'Mcc2 needs k_p > 0 and u_min < u_max, got {self}'
            raise ValueError(msg)

    @classmethod
    def from_bandwidth(cls, a_h: float, a_c: float, c: float, b: float) -> Mcc2:
        """Table 1 of 000: HOD (s+a_h)^2, CFO (s+a_c)^2, k_p = c [1/s]."""
        return cls(Hod.from_bandwidth(a_h, 2), Cfo2.from_bandwidth(a_c, b), c)

    def reset(self, v0: float = 0.0, vr0: float | None = None) -> None:
        """Initialise HOD to the reference and CFO to the first measurement."""
        self.hod.reset(v0 if vr0 is None else vr0)
        self.cfo.reset(v0)

    def run(self, v_r: Float1D, v: Float1D, dt: float,
            u_applied: Float1D | None = None) -> dict[str, Float1D]:
        """Run over signals: reference v_r and measurement v [m/s or rad/s]; dt [s].

        Returns:
            'u', 'f_hat' [unit of v'], 'vr_hat', 'vr_dot_hat'.
        """
        vr, vv = (np.ascontiguousarray(a, dtype=np.float64) for a in (v_r, v))
        ua, use = _applied(u_applied, len(vr))
        c = self.cfo
        out = mcc2_run(vr, vv, ua, use, self.hod.gains_array, self.hod.state,
                       np.array([c.l_c, c.lam, c.b]), c.state, self.k_p, self.u_min,
                       self.u_max, float(dt))
        return dict(zip(('u', 'f_hat', 'vr_hat', 'vr_dot_hat'), out.T, strict=True))


def position_p(x_r: Float1D, x: Float1D, gain: float, v_r: Float1D | float = 0.0) -> Float1D:
    """Outer P loop of eq. (3-25) [corrected reading E000-18]: v_cmd = v_r + K (x_r - x) [m/s]."""
    return np.asarray(v_r, dtype=np.float64) + gain * (np.asarray(x_r) - np.asarray(x))


def throttles(wrench: Float2D, gains: Float1D) -> Float2D:
    """Eqs. (3-36)/(3-38) over rows: sigma = M^T diag(gains) [F, tau] clipped to [0, 1].

    Args:
        wrench: Rows [F N, tau_phi, tau_theta, tau_psi N m], shape (n, 4).
        gains: [th2s, tx2s, ty2s, tz2s] (logtool.control.mixer.tau_sigma_gains(...).as_array()).

    Without the desaturation of logtool.control.mixer.mix_quad_x (a plain clip).
    """
    sigma_cap = np.asarray(wrench, dtype=np.float64) * np.asarray(gains)
    return np.clip(sigma_cap @ QUAD_X_MATRIX, 0.0, 1.0)  # (M^T Sigma)^T = Sigma^T M


def _row(hod: tuple[float, ...], cfo: tuple[float, ...], kp: float, kd: float | None,
         tau_sigma: float | None, b: float) -> dict[str, object]:
    return {'hod': hod, 'cfo': cfo, 'k_p': kp, 'k_d': kd, 'tau_sigma': tau_sigma, 'b': b}


_RP: Final = ((30.0, 300.0, 1000.0), (20.7, 63.48, 3.0))
_Y: Final = ((32.0, 192.0), (12.0, 2.25))

# Table 6 of 000 (flown control parameters), exact; roll/pitch share a row. Channel keys:
# 'roll', 'yaw', 'xy', 'z'. b as printed (see E000-26 for its relation to the airframe tables).
TABLE6: Final[dict[str, dict[str, dict[str, object]]]] = {
    'FX200': {'roll': _row(*_RP, 16.0, 16.0, 0.574, 1 / 0.0039),
              'yaw': _row(*_Y, 16.0, None, 2.17248, 1 / 0.0059),
              'xy': _row((20.0, 75.0), (12.0, 2.25), 5.0, None, None, 5 / 1.072),
              'z': _row((20.0, 75.0), (12.0, 2.25), 5.0, None, 0.04058, -1 / 1.072)},
    'FX310': {'roll': _row(*_RP, 16.0, 16.0, 0.135, 1 / 0.009),
              'yaw': _row(*_Y, 4.0, None, 1.2028, 1 / 0.0103),
              'xy': _row((20.0, 75.0), (12.0, 3.75), 5.0, None, None, 5 / 1.615),
              'z': _row((20.0, 75.0), (12.0, 2.25), 5.0, None, 0.0086, -1 / 1.615)},
    'FX350': {'roll': _row(*_RP, 16.0, 16.0, 0.13896, 1 / 0.0078),
              'yaw': _row(*_Y, 4.0, None, 0.13896, 1 / 0.019),
              'xy': _row((20.0, 75.0), (12.0, 2.25), 5.0, None, None, 5 / 1.297),
              'z': _row((20.0, 75.0), (12.0, 2.25), 5.0, None, 0.0095, -1 / 1.297)},
    'FX450': {'roll': _row(*_RP, 16.0, 16.0, 0.1627, 1 / 0.02174),
              'yaw': _row(*_Y, 4.0, None, 1.47516, 1 / 0.0323),
              'xy': _row((20.0, 75.0), (12.0, 3.75), 6.0, None, None, 1 / 0.1667),
              'z': _row((20.0, 75.0), (12.0, 3.75), 6.0, None, 0.02849, -1 / 6.375)},
}


def table6_channel(airframe: str, channel: str) -> Mcc3 | Mcc2:
    """Build the flown MCC channel of Table 6 ('FX450', 'roll'|'pitch'|'yaw'|'x'|'y'|'z')."""
    key = {'pitch': 'roll', 'x': 'xy', 'y': 'xy'}.get(channel, channel)
    try:
        row = TABLE6[airframe.upper()][key]
    except KeyError:
        msg = f'no Table 6 entry for {airframe!r} / {channel!r}'
        raise ValueError(msg) from None
    hod, cfo, b = row['hod'], row['cfo'], float(row['b'])  # type: ignore[arg-type]
    if key == 'roll':
        lc1, lc2, lam = cfo  # type: ignore[misc]
        return Mcc3(Hod(hod), Cfo3(lc1, lc2, lam, b),  # type: ignore[arg-type]
                    float(row['k_p']), float(row['k_d']))  # type: ignore[arg-type]
    lc, lam = cfo  # type: ignore[misc]
    return Mcc2(Hod(hod), Cfo2(lc, lam, b), float(row['k_p']))  # type: ignore[arg-type]
