"""Observers on what was applied: the torque the logged command does not explain, per axis.

The LESO of 001 (eq. 33) and the 2nd-order CFO of 000 (section 1.7) run open loop on the logged
body rates and on the command the airframe really received: the logged torque setpoint, delayed
and lagged through the identified actuator (logtool.replay.plant). Per axis (FRD) the channel is
omega' = b u_a + f, so their disturbance estimates f_hat [rad/s^2] are the angular acceleration
the command does not explain (with a yaw reaction-torque lead, omega' = b u_a + lead u_a' + f:
they run on omega - lead u_a). Divided by b it is an equivalent command [unit of the normalised
torque setpoint]; times J [kg m^2] (when the inertia is known) a torque [N m].

* the in-air mean is a trim: a CG offset (roll/pitch) or a yaw torque imbalance;
* its spectrum shows wind (below ~2 Hz) and vibration (propeller/motor frequencies);
* spikes (robust z-score > SPIKE_Z) mark impacts and hard landings.

The CFO runs on the rate (x1 = omega), the LESO on its integral (y = int omega dt, the body-axis
angle), so both see the same channel; they agree at low frequency and the report shows the CFO.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.control.cfo import Cfo2
from logtool.control.ladrc import Leso
from logtool.replay.plant import AXES, RatePlant, lag_delay

SPIKE_Z: Final = 8.0      # robust z-score of a spike (median / 1.4826 MAD)
OBSERVER_HZ: Final = 4.0  # default observer bandwidth [Hz] (error poles at 2 pi x this)


@dataclass(frozen=True, slots=True)
class UnexplainedTorque:
    """Per-axis unexplained acceleration on t [s] (uniform grid).

    Attributes:
        accel: CFO f_hat [rad/s^2], shape (n, 3); accel_leso: LESO z3 [rad/s^2], shape (n, 3).
        command: accel / b [unit of the normalised torque command], shape (n, 3).
        torque: accel x J [N m] where the inertia is known, else None.
        active: In-air samples the statistics use, shape (n,).
        bandwidth: Observer bandwidth [rad/s].
    """

    t: Float1D
    accel: Float2D
    accel_leso: Float2D
    command: Float2D
    torque: Float2D | None
    active: np.ndarray
    bandwidth: float

    @property
    def dt(self) -> float:
        """Median sample period [s]."""
        return float(np.median(np.diff(self.t)))

    def trim(self) -> dict[str, dict[str, float | None]]:
        """In-air mean per axis: rad/s^2, equivalent command [-] and N m (None if J unknown)."""
        m = self.active
        out = {}
        for j, a in enumerate(AXES):
            nm = None if self.torque is None else float(np.mean(self.torque[m, j]))
            out[a] = {'accel_rad_s2': float(np.mean(self.accel[m, j])),
                      'command': float(np.mean(self.command[m, j])), 'torque_nm': nm}
        return out

    def spectrum(self, axis: int) -> tuple[Float1D, Float1D]:
        """Welch PSD of the in-air accel on one axis: frequency [Hz], PSD [(rad/s^2)^2/Hz]."""
        from logtool.dsp import welch

        x = self.accel[self.active, axis]
        x = x - x.mean()
        return welch(x, fs=1.0 / self.dt, nperseg=min(len(x), 1024))

    def spikes(self) -> list[tuple[float, str, float]]:
        """In-air spikes: (t [s], axis, robust z-score), one per 0.5 s burst."""
        out = []
        for j, a in enumerate(AXES):
            x = self.accel[:, j]
            med = np.median(x[self.active])
            mad = 1.4826 * np.median(np.abs(x[self.active] - med))
            if not mad > 0:
                continue
            z = np.abs(x - med) / mad
            last = -np.inf
            for k in np.nonzero((z > SPIKE_Z) & self.active)[0]:
                if self.t[k] - last > 0.5:
                    out.append((float(self.t[k]), a, float(z[k])))
                    last = self.t[k]
        return sorted(out)


def applied_command(t: Float1D, u: Float2D, plant: RatePlant) -> Float2D:
    """The command the airframe produced (logged u through the identified delay and lag)."""
    return lag_delay(u, float(np.median(np.diff(t))), plant.delay, plant.tau)


def unexplained_torque(t: Float1D, gyro: Float2D, u: Float2D, plant: RatePlant, *,
                       active: np.ndarray | None = None,
                       bandwidth_hz: float = OBSERVER_HZ) -> UnexplainedTorque:
    """Run CFO and LESO open loop on logged rates gyro [rad/s] and commands u (n, 3).

    t should be uniform (ReplayInputs.uniform); otherwise its median period is used. The CFO is
    placed by Table 1's rule (s + a_c)^2 and the LESO by (s + omega_o)^3 at the same bandwidth
    2 pi bandwidth_hz [rad/s], capped at a fifth of the sample rate (forward Euler, 000 1.12).
    """
    t = np.asarray(t, dtype=np.float64)
    dt = float(np.median(np.diff(t)))
    w = min(2.0 * np.pi * bandwidth_hz, 0.2 * 2.0 * np.pi / (2.0 * dt))
    ua = applied_command(t, u, plant)
    if plant.lead is not None:      # the reaction-torque lead: its rate is lead * u_a
        gyro = np.asarray(gyro, np.float64) - ua * np.asarray(plant.lead, np.float64)
    angle = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (gyro[1:] + gyro[:-1]) * dt,
                                                         axis=0)])
    accel = np.empty_like(ua)
    accel_l = np.empty_like(ua)
    for j in range(3):
        cfo = Cfo2.from_bandwidth(w, float(plant.b[j]))
        cfo.reset(float(gyro[0, j]))
        accel[:, j] = cfo.run(gyro[:, j], ua[:, j], dt)[:, 0]
        leso = Leso(w, float(plant.b[j]))
        leso.reset(0.0, float(gyro[0, j]))
        accel_l[:, j] = leso.run(angle[:, j], ua[:, j], dt)[:, 2]
    act = np.ones(len(t), bool) if active is None else np.asarray(active, bool)
    torque = None if plant.inertia is None else accel * np.asarray(plant.inertia)
    return UnexplainedTorque(t, accel, accel_l, accel / np.asarray(plant.b), torque, act, w)
