"""Per-axis rate-loop plant for what-if flights: omega' = b u_a + d, u_a a lagged, delayed u.

Model per body axis (roll, pitch, yaw; FRD):

    u_a' = (u(t - delay) - u_a) / tau,      omega' = b u_a + d(t)

u is the autopilot's normalised torque command (PX4 torque setpoint / ArduPilot RATE.*Out, in
[-1, 1]), b [rad/s^2 per unit command] the control effectiveness, tau [s] the actuator (motor)
lag, delay [s] the pure delay, d [rad/s^2] everything the command does not explain (the
observers' unexplained acceleration, logtool.replay.observers).

The numbers come from the one rate-loop model of the project, logtool.tuning's `rate_model`
(`RatePlant.from_rate_model`, what the what-if flights and the model stacks fly by default), or
from any source through `RatePlant.from_mapping`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from logtool._typing import Float1D, Float2D

AXES: Final = ('roll', 'pitch', 'yaw')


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
        reasons: Per axis, why b is not determined (None where it is); None if not given.
        lead: [rad/s per unit] omega' += lead d/dt u_a (the rotors' reaction torque, yaw;
            logtool.tuning.fit), shape (3,); None for none.
    """

    b: Float1D
    delay: Float1D
    tau: Float1D
    u_limit: float = 1.0
    r2: Float1D | None = None
    inertia: Float1D | None = None
    source: str = ''
    reasons: tuple[str | None, ...] | None = None
    lead: Float1D | None = None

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
    def from_rate_model(cls, model: Any, *, inertia: Float1D | None = None,
                        fitted: bool = False) -> RatePlant:
        """Build from logtool.tuning's RateModel (`rate_model(log)` / `tuning_model(log)`).

        An axis the model does not identify gets its reason in `reasons` and b = NaN (with
        `fitted`, the fitted b where there is one); its delay and lag are the fit's where
        finite, else 20 ms and 0.
        """
        vals = {k: np.zeros(3) for k in ('b', 'delay', 'tau', 'lead')}
        r2 = np.full(3, np.nan)
        reasons: list[str | None] = []

        def num(v: float | None, default: float) -> float:
            return float(v) if v is not None and np.isfinite(v) else default

        for j, a in enumerate(AXES):
            ax = model.axes[a]
            ok = bool(ax.identifiable and ax.b is not None)
            vals['b'][j] = float(ax.b) if ok or (fitted and ax.b is not None) else np.nan
            vals['delay'][j] = num(ax.delay_s, 0.02)
            vals['tau'][j] = num(ax.tau_s, 0.0)
            vals['lead'][j] = num(getattr(ax, 'lead', None), 0.0) if ok else 0.0
            r2[j] = num(ax.r2, np.nan)
            reasons.append(None if ok else (ax.reason or 'not identifiable'))
        return cls(vals['b'], vals['delay'], vals['tau'], 1.0, r2,
                   None if inertia is None else np.asarray(inertia, np.float64),
                   f'logtool.tuning rate model ({model.command_source}; gyro at '
                   f'{model.rate_hz:.0f} Hz)', tuple(reasons),
                   vals['lead'] if np.any(vals['lead'] != 0) else None)

    @property
    def lag(self) -> Float1D:
        """Effective lag delay + tau [s] per axis."""
        return np.asarray(self.delay) + np.asarray(self.tau)

    def as_table(self) -> dict[str, dict[str, float | None]]:
        """Per-axis numbers for JSON: b [rad/s^2/unit], delay_s, tau_s, r2, lead [rad/s/unit]."""
        def num(v: float) -> float | None:
            return float(v) if np.isfinite(v) else None

        return {a: {'b': num(self.b[j]), 'delay_s': num(self.delay[j]),
                    'tau_s': num(self.tau[j]),
                    'r2': None if self.r2 is None or not np.isfinite(self.r2[j])
                    else float(self.r2[j]),
                    'lead': 0.0 if self.lead is None else num(self.lead[j])}
                for j, a in enumerate(AXES)}


def lag_delay(u: Float2D, dt: float, delay: Float1D, tau: Float1D) -> Float2D:
    """Columns of u delayed by delay [s] (whole samples) and lagged by tau [s] (exact ZOH)."""
    from logtool.dsp import lfilter

    u = np.asarray(u, dtype=np.float64)
    out = np.empty_like(u)
    for j in range(u.shape[1]):
        k = round(float(delay[j]) / dt)
        shifted = np.concatenate([np.full(k, u[0, j]), u[:len(u) - k, j]]) if k else u[:, j]
        a = float(np.exp(-dt / float(tau[j]))) if tau[j] > 0 else 0.0
        out[:, j] = lfilter([1.0 - a], [1.0, -a], shifted, zi=[a * shifted[0]])[0]
    return out
