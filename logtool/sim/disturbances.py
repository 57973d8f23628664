"""Wind and external disturbances on the physics grid: constant, 1-cos gusts, turbulence, steps."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.dsp import lfilter

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Disturbances:
    """Wind [m/s NED] and external force [N NED] / torque [N m FRD] acting on the airframe.

    Attributes:
        wind: Constant wind velocity.
        gust: Peak of a 1-cos gust added to the wind; gust_start [s], gust_duration [s].
        turbulence_std: Std of first-order (Dryden-like) turbulence per axis [m/s].
        turbulence_tau: Its correlation time [s].
        step_force, step_torque: Steps switched on at step_time [s] (e.g. 001's -50 N step).
        torque_noise_std: White torque noise std [N m] per physics step (001 injects variance 25).
    """

    wind: Vec3 = (0.0, 0.0, 0.0)
    gust: Vec3 = (0.0, 0.0, 0.0)
    gust_start: float = 0.0
    gust_duration: float = 0.0
    turbulence_std: float = 0.0
    turbulence_tau: float = 1.0
    step_force: Vec3 = (0.0, 0.0, 0.0)
    step_torque: Vec3 = (0.0, 0.0, 0.0)
    step_time: float = float('inf')
    torque_noise_std: float = 0.0

    def to_dict(self) -> dict[str, object]:
        """Return the settings as a plain dictionary (for truth.json)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    def sample(self, t: Float1D, rng: np.random.Generator) -> tuple[Float2D, Float2D, Float2D]:
        """Return wind [m/s NED], force [N NED] and torque [N m FRD] on the grid t [s]."""
        n = len(t)
        wind = np.tile(np.asarray(self.wind, dtype=np.float64), (n, 1))
        if self.gust_duration > 0:
            tau = (t - self.gust_start) / self.gust_duration
            shape = np.where((tau >= 0) & (tau <= 1), 0.5 * (1 - np.cos(2 * np.pi * tau)), 0.0)
            wind += shape[:, None] * np.asarray(self.gust)
        if self.turbulence_std > 0 and n > 1:
            dt = float(t[1] - t[0])
            a = np.exp(-dt / self.turbulence_tau)
            white = rng.normal(0.0, self.turbulence_std * np.sqrt(1 - a * a), (n, 3))
            wind += lfilter([1.0], [1.0, -a], white, axis=0)
        on = (t >= self.step_time).astype(np.float64)[:, None]
        force = on * np.asarray(self.step_force, dtype=np.float64)
        torque = on * np.asarray(self.step_torque, dtype=np.float64)
        if self.torque_noise_std > 0:
            torque = torque + rng.normal(0.0, self.torque_noise_std, (n, 3))
        return wind, force, torque
