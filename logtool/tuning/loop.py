"""Loop analysis of a rate controller on the identified plant: margins, crossover, noise gain,
and the step response flown by the closed-loop kernel.

Frequency response per axis: plant P(jw) = (b + lead jw) e^(-jw delay) / (jw (1 + jw tau)) (lead:
the rotors' reaction torque on yaw, 0 elsewhere); controller
C(jw) = F_e(jw) (Kp + Ki / jw + Kd jw F_d(jw)) with the autopilot's filters: PX4's D term on the
IMU_DGYRO_CUTOFF-filtered derivative (2nd-order Butterworth), ArduPilot's error filter FLTE and
derivative filter FLTD (first order). Units: rad/s, normalised torque command.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from logtool.tuning.closed_loop import KIND_PX4, LoopController, PlantParams, fly

W = np.geomspace(0.5, 2000.0, 4000)      # analysis grid [rad/s]
STEP_RAD_S = 0.5                          # rate step of the predicted step response [rad/s]
STEP_S = 1.0


@dataclass(frozen=True, slots=True)
class LoopFigures:
    """Predicted behaviour of one axis: crossover [rad/s], phase margin [deg], gain margin [dB],
    noise gain (largest |C| above 3 x crossover, torque per rad/s), rise time 10-90 % [s],
    overshoot [fraction of the step]; None where not defined."""

    crossover_rad_s: float | None
    phase_margin_deg: float | None
    gain_margin_db: float | None
    noise_gain: float | None
    rise_s: float | None
    overshoot: float | None

    def to_dict(self) -> dict[str, float | None]:
        """JSON-ready."""
        return {k: (None if v is None or not np.isfinite(v) else float(v))
                for k, v in zip(self.__slots__, (getattr(self, s) for s in self.__slots__),
                                strict=True)}


def _butter2(w: np.ndarray, fc: float) -> np.ndarray:
    if fc <= 0:
        return np.ones_like(w, dtype=complex)
    s = 1j * w / (2 * np.pi * fc)
    return 1.0 / (s * s + np.sqrt(2.0) * s + 1.0)


def _first(w: np.ndarray, fc: float) -> np.ndarray:
    if fc <= 0:
        return np.ones_like(w, dtype=complex)
    return 1.0 / (1.0 + 1j * w / (2 * np.pi * fc))


def controller_response(ctrl: LoopController, axis: int, w: np.ndarray = W) -> np.ndarray:
    """C(jw) of one axis (torque per rad/s of rate error)."""
    kp, ki, kd = (float(ctrl.gains[i, axis]) for i in range(3))
    s = 1j * w
    if ctrl.kind == KIND_PX4:
        return kp + ki / s + kd * s * _butter2(w, ctrl.dgyro_hz)
    flte, fltd = float(ctrl.extra[1, axis]), float(ctrl.extra[2, axis])
    return _first(w, flte) * (kp + ki / s + kd * s * _first(w, fltd))


def plant_response(plant: PlantParams, axis: int, w: np.ndarray = W) -> np.ndarray:
    """P(jw) of one axis (rad/s per unit command)."""
    s = 1j * w
    lead = 0.0 if plant.lead is None else float(plant.lead[axis])
    return ((plant.b[axis] + lead * s) * np.exp(-s * plant.delay[axis])
            / (s * (1.0 + s * plant.tau[axis])))


def margins(ctrl: LoopController, plant: PlantParams, axis: int,
            extra_phase: np.ndarray | None = None) -> tuple[float | None, float | None,
                                                            float | None, float | None]:
    """(crossover [rad/s], phase margin [deg], gain margin [dB], noise gain) of one axis.

    extra_phase: a factor (len(W),) multiplying the loop (e.g. a changed gyro filter).
    """
    c = controller_response(ctrl, axis)
    loop = c * plant_response(plant, axis)
    if extra_phase is not None:
        loop = loop * extra_phase
    mag = np.abs(loop)
    below = np.nonzero(mag < 1.0)[0]
    if len(below) == 0 or below[0] == 0:
        return None, None, None, None
    i = below[0]
    wc = float(W[i])
    phase = np.unwrap(np.angle(loop))
    pm = float(180.0 + np.degrees(phase[i]))
    cross = np.nonzero(phase < -np.pi)[0]
    gm = float(-20 * np.log10(mag[cross[0]])) if len(cross) else float('inf')
    high = W >= 3 * wc  # noqa: SIM300
    noise = float(np.max(np.abs(c[high]))) if np.any(high) else None
    return wc, pm, gm, noise


def step_response(ctrl: LoopController, plant: PlantParams, axis: int,
                  rate_hz: float) -> tuple[float | None, float | None]:
    """(rise time 10-90 % [s], overshoot [fraction]) of a STEP_RAD_S rate step on one axis."""
    t = np.arange(0.0, STEP_S + 0.2, 0.002)
    sp = np.zeros((len(t), 3))
    sp[t >= 0.2, axis] = STEP_RAD_S
    zeros = np.zeros((len(t), 3))
    hold = t < 0.1
    bare = replace(plant, bias=np.zeros(3))
    lc = replace(ctrl, att_gain=np.zeros(3))
    tl, w, _ = fly(lc, bare, t, sp, zeros, zeros, hold, rate_hz)
    y = w[tl >= 0.2, axis] / STEP_RAD_S
    tt = tl[tl >= 0.2] - 0.2
    if not np.all(np.isfinite(y)) or np.max(np.abs(y)) > 10:
        return None, None
    try:
        t10 = tt[np.nonzero(y >= 0.1)[0][0]]
        t90 = tt[np.nonzero(y >= 0.9)[0][0]]
    except IndexError:
        return None, float(max(np.max(y) - 1.0, 0.0))
    return float(t90 - t10), float(max(np.max(y) - 1.0, 0.0))


def figures(ctrl: LoopController, plant: PlantParams, axis: int, rate_hz: float,
            extra_phase: np.ndarray | None = None) -> LoopFigures:
    """All predicted figures of one axis."""
    wc, pm, gm, noise = margins(ctrl, plant, axis, extra_phase)
    rise, over = step_response(ctrl, plant, axis, rate_hz)
    return LoopFigures(wc, pm, gm, noise, rise, over)
