"""Per-axis rate-loop plant for what-if flights: omega' = b u_a + d, u_a a lagged, delayed u.

Model per body axis (roll, pitch, yaw; FRD):

    u_a' = (u(t - delay) - u_a) / tau,      omega' = b u_a + d(t)

u is the autopilot's normalised torque command (PX4 torque setpoint / ArduPilot RATE.*Out, in
[-1, 1]), b [rad/s^2 per unit command] the control effectiveness, tau [s] the actuator (motor)
lag, delay [s] the pure delay, d [rad/s^2] everything the command does not explain (the
observers' unexplained acceleration, logtool.replay.observers).

`RatePlant.from_mapping` takes the per-axis numbers from any source and
`RatePlant.from_rate_model` those of logtool.tuning's rate model; `identify_rate_plant` is the
default fit: least squares of the band-passed gyro derivative on the lagged, delayed command over
a (delay, tau) grid. It is the default because it is fast (~0.3 s against 2.5-6 s) and, measured
on the what-if flights, the PX4 controller on it reproduces the logged rates at least as well
(pyulog_sample_px4_events: R^2 0.20/0.23 against an unstable loop on the tuning model).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from logtool._typing import Float1D, Float2D

AXES: Final = ('roll', 'pitch', 'yaw')
DELAYS_S: Final = np.arange(0.0, 0.0801, 0.004)       # grid of the pure delay [s]
TAUS_S: Final = np.geomspace(0.008, 0.25, 16)         # grid of the actuator lag [s]
HIGHPASS_HZ: Final = 1.0                              # slow disturbance removed below [Hz]


@dataclass(frozen=True, slots=True)
class RatePlant:
    """Identified rate loop per axis (roll, pitch, yaw).

    Attributes:
        b: Effectiveness [rad/s^2 per unit command], shape (3,).
        delay: Pure delay [s], shape (3,). tau: Actuator lag [s], shape (3,).
        u_limit: Command range +-u_limit [unit command] (1 for PX4/ArduPilot).
        r2: Fit quality of omega' per axis (None where not fitted), shape (3,).
        inertia: (J_x, J_y, J_z) [kg m^2] when known, for torques in N m.
        source: Where the numbers come from.
    """

    b: Float1D
    delay: Float1D
    tau: Float1D
    u_limit: float = 1.0
    r2: Float1D | None = None
    inertia: Float1D | None = None
    source: str = ''

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any], *, source: str = 'given') -> RatePlant:
        """Build from {'b': [3], 'delay': [3], 'tau': [3], 'u_limit'?, 'inertia'?}.

        Per-axis tables {'roll': {'b', 'delay', 'tau'}, ...} are accepted too (the layout of a
        per-axis rate-loop model).
        """
        if 'roll' in m:
            rows = [m[a] for a in AXES]
            vals = {k: [float(r[k]) for r in rows] for k in ('b', 'delay', 'tau')}
        else:
            vals = {k: [float(v) for v in m[k]] for k in ('b', 'delay', 'tau')}
        inertia = m.get('inertia')
        return cls(np.asarray(vals['b']), np.asarray(vals['delay']), np.asarray(vals['tau']),
                   float(m.get('u_limit', 1.0)), None,
                   None if inertia is None else np.asarray(inertia, dtype=np.float64), source)

    @classmethod
    def from_rate_model(cls, model: Any, fallback: RatePlant | None = None) -> RatePlant:
        """Build from logtool.tuning's RateModel (`rate_model(log)`): its identifiable axes,
        `fallback`'s for the others.

        Raises:
            ValueError: An axis is not identifiable there and there is no fallback.
        """
        vals = {k: np.zeros(3) for k in ('b', 'delay', 'tau')}
        r2 = np.full(3, np.nan)
        for j, a in enumerate(AXES):
            ax = model.axes[a]
            if ax.identifiable and ax.b is not None:
                vals['b'][j], vals['delay'][j] = ax.b, ax.delay_s or 0.0
                vals['tau'][j], r2[j] = ax.tau_s or 0.0, ax.r2 if ax.r2 is not None else np.nan
            elif fallback is not None:
                vals['b'][j], vals['delay'][j] = fallback.b[j], fallback.delay[j]
                vals['tau'][j] = fallback.tau[j]
            else:
                msg = f'{a}: not identifiable ({ax.reason})'
                raise ValueError(msg)
        return cls(vals['b'], vals['delay'], vals['tau'], 1.0, r2,
                   None if fallback is None else fallback.inertia,
                   'logtool.tuning rate model' + ('' if fallback is None else
                                                  f', else {fallback.source}'))

    @property
    def lag(self) -> Float1D:
        """Effective lag delay + tau [s] per axis."""
        return np.asarray(self.delay) + np.asarray(self.tau)

    def as_table(self) -> dict[str, dict[str, float | None]]:
        """Per-axis numbers for JSON: b [rad/s^2/unit], delay_s, tau_s, r2."""
        return {a: {'b': float(self.b[j]), 'delay_s': float(self.delay[j]),
                    'tau_s': float(self.tau[j]),
                    'r2': None if self.r2 is None or not np.isfinite(self.r2[j])
                    else float(self.r2[j])} for j, a in enumerate(AXES)}


def lag_delay(u: Float2D, dt: float, delay: Float1D, tau: Float1D) -> Float2D:
    """Columns of u delayed by delay [s] (whole samples) and lagged by tau [s] (exact ZOH)."""
    from scipy.signal import lfilter

    u = np.asarray(u, dtype=np.float64)
    out = np.empty_like(u)
    for j in range(u.shape[1]):
        k = round(float(delay[j]) / dt)
        shifted = np.concatenate([np.full(k, u[0, j]), u[:len(u) - k, j]]) if k else u[:, j]
        a = float(np.exp(-dt / float(tau[j]))) if tau[j] > 0 else 0.0
        out[:, j] = lfilter([1.0 - a], [1.0, -a], shifted, zi=[a * shifted[0]])[0]
    return out


def _fit_axis(wdot: Float1D, u: Float1D, dt: float,
              mask: np.ndarray) -> tuple[float, float, float, float]:
    """Best (b, delay, tau, r2) of wdot = b lag(delay(u)) + c over the grid."""
    from scipy.signal import lfilter

    best = (np.nan, 0.0, float(TAUS_S[0]), -np.inf)
    y = wdot[mask]
    ss = float(np.sum((y - y.mean()) ** 2))
    if ss <= 0 or mask.sum() < 20:
        return best
    for k in sorted({round(d / dt) for d in DELAYS_S}):
        shifted = np.concatenate([np.full(k, u[0]), u[:len(u) - k]]) if k else u
        for tau in TAUS_S:
            a = float(np.exp(-dt / tau))
            x = lfilter([1.0 - a], [1.0, -a], shifted, zi=[a * shifted[0]])[0][mask]
            xc = x - x.mean()
            den = float(xc @ xc)
            if den <= 0:
                continue
            b = float(xc @ (y - y.mean())) / den
            r2 = 1.0 - float(np.sum((y - y.mean() - b * xc) ** 2)) / ss
            if r2 > best[3] + 1e-9:
                best = (b, k * dt, float(tau), r2)
    return best


def identify_rate_plant(t: Float1D, gyro: Float2D, u: Float2D, *,
                        active: np.ndarray | None = None,
                        inertia: Float1D | None = None) -> RatePlant:
    """Fit b, delay and tau per axis from logged rates gyro [rad/s] and commands u (n, 3).

    The gyro derivative is the central difference on the (median-period) sample grid, and both
    it and u are band-passed identically (HIGHPASS_HZ to 0.3 of Nyquist, zero phase) so that
    neither gyro noise nor the slow disturbance biases b. Only `active` (in-air) samples enter
    the fit.

    Raises:
        ValueError: Fewer than 20 usable samples.
    """
    from scipy.signal import butter, filtfilt

    t = np.asarray(t, dtype=np.float64)
    dt = float(np.median(np.diff(t)))
    grid = t[0] + np.arange(int((t[-1] - t[0]) / dt) + 1) * dt
    w = np.column_stack([np.interp(grid, t, gyro[:, j]) for j in range(3)])
    uu = np.column_stack([np.interp(grid, t, u[:, j]) for j in range(3)])
    mask = (np.ones(len(grid), bool) if active is None
            else np.interp(grid, t, np.asarray(active, float)) > 0.5)
    if mask.sum() < 20:
        msg = 'fewer than 20 in-air samples to identify the rate loop from'
        raise ValueError(msg)
    wdot = np.gradient(w, dt, axis=0)
    # band-pass both sides alike: the low-pass keeps gyro noise from biasing b, the high-pass
    # removes the slow disturbance (trim, wind) that the command does not explain
    bb, aa = butter(2, [min(HIGHPASS_HZ * 2 * dt, 0.1), 0.3], btype='bandpass')
    wdot_f = filtfilt(bb, aa, wdot, axis=0)
    u_f = filtfilt(bb, aa, uu, axis=0)
    fits = [_fit_axis(wdot_f[:, j], u_f[:, j], dt, mask) for j in range(3)]
    b = np.array([f[0] for f in fits])
    return RatePlant(b, np.array([f[1] for f in fits]), np.array([f[2] for f in fits]), 1.0,
                     np.array([f[3] for f in fits]),
                     None if inertia is None else np.asarray(inertia, np.float64),
                     'least squares of the gyro derivative on the lagged, delayed command '
                     f'(delay grid {DELAYS_S[-1] * 1e3:.0f} ms, tau grid '
                     f'{TAUS_S[0] * 1e3:.0f}-{TAUS_S[-1] * 1e3:.0f} ms)')
