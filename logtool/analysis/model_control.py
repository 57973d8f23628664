"""Controller settings of one flight, computed once: the tuning plan (logtool.tuning: rate-loop
model -> closed-loop validation -> the autopilot's next parameters), the design documents'
controllers (HOD/CFO/MCC, LADRC, INDI) seeded from the same per-axis model, and the airframe
constants (tau-Sigma gains, INDI effectiveness) where an identified airframe is available.

Seed rule (a design choice): the rate-loop crossover w_c is where the plant's delay and lag cost
45 deg (atan(w tau) + w d = pi/4), leaving 45 deg of phase margin for an integrator-free loop;
the angle loop runs at w_c / ATT_RATIO. The report's controller and noise sections render it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from logtool.airframe import Airframe
from logtool.model import FlightLog

NEEDED = ('J_xx', 'J_yy', 'J_zz', 'c_T', 'c_M', 'C_r', 'w_b', 'T_m')
PHASE_BUDGET = math.pi / 4     # plant phase (delay + lag) allowed at the seed crossover


@dataclass(frozen=True)
class AirframeConstants:
    """Controller constants of an identified airframe.

    Attributes:
        hover_speed: Rotor speed in hover [rad/s].
        k_lin: Torque per unit Sigma linearised at hover over the eq. 3-37 value (2 w_h / C_r).
        effectiveness: INDI per-motor effectiveness at hover [rad/s^2 per unit], shape (3, n).
        data: The JSON numbers (tau_sigma, b, bandwidth_rad_s, indi_effectiveness, sources).
    """

    hover_speed: float
    k_lin: float
    effectiveness: np.ndarray
    data: dict[str, Any]


@dataclass(frozen=True)
class ControllerSettings:
    """The controller analysis of one flight.

    Attributes:
        plan: The tuning plan (logtool.tuning.plan.TuningPlan; `error` says why no model).
        seeds: Axis -> seed controller settings (seed_settings), identified axes only.
        crossover_rad_s: The highest predicted rate-loop crossover (proposed gains, else
            current) [rad/s]; None without a validated recommendation.
        airframe: Constants of the identified airframe, None without one.
        sources: Parameter -> where its value came from (identified method or airframe file).
    """

    plan: Any
    seeds: dict[str, dict[str, float]] = field(default_factory=dict)
    crossover_rad_s: float | None = None
    airframe: AirframeConstants | None = None
    sources: Mapping[str, str] = field(default_factory=dict)


def seed_crossover(delay: float, tau: float) -> float:
    """w [rad/s] where atan(w tau) + w delay = pi/4 (the seed controllers' rule)."""
    from logtool.optim import brentq

    f = lambda w: math.atan(w * tau) + w * delay - PHASE_BUDGET  # noqa: E731
    hi = 1.0
    while f(hi) < 0 and hi < 1e4:
        hi *= 2
    return brentq(f, 1e-6, hi) if f(hi) > 0 else hi


def seed_settings(plan: Any) -> dict[str, dict[str, float]]:
    """MCC (HOD/CFO), LADRC and INDI settings per identified axis, with the numbers used."""
    from logtool.tuning.recommend import ATT_RATIO

    out = {}
    if plan.model is None:
        return out
    for axis, a in plan.model.axes.items():
        if not a.identifiable or a.b is None:
            continue
        d, tau, b = float(a.delay_s or 0.0), float(a.tau_s or 0.0), float(a.b)
        wc = seed_crossover(d, tau)
        watt = wc / ATT_RATIO
        a_c = min(wc / 4.0, 0.15 / tau) if tau > 0 else wc / 4.0
        out[axis] = {'b': b, 'delay_s': d, 'tau_s': tau, 'w_c': wc, 'w_att': watt,
                     'mcc_c': watt, 'hod_a_h': wc / 2.0, 'cfo_a_c': a_c,
                     'ladrc_w_c': watt, 'ladrc_w_o': min(3.0 * watt, wc),
                     'indi_gain': wc / 2.0}
    return out


def crossover(plan: Any) -> float | None:
    """The highest predicted crossover [rad/s] of the proposed (else current) gains."""
    if plan.recommendation is None:
        return None
    cands = [d['proposed'] or d['current'] for d in plan.recommendation.predicted.values()]
    wcs = [c.crossover_rad_s for c in cands if c is not None and c.crossover_rad_s]
    return max(wcs) if wcs else None


def airframe_constants(frame: Airframe | None,
                       sources: Mapping[str, str]) -> AirframeConstants | None:
    """tau-Sigma gains (000 eq. 3-37), their hover linearisation and the INDI effectiveness of
    an airframe with inertia and propulsion; None where it lacks them."""
    if frame is None or frame.missing(NEEDED):
        return None
    from logtool.control.mixer import tau_sigma_gains
    from logtool.sim.rotors import hover_speed

    J = np.array([frame.J_xx, frame.J_yy, frame.J_zz], dtype=float)
    c_T, c_M, C_r, T_m = (float(v) for v in (frame.c_T, frame.c_M, frame.C_r, frame.T_m))
    w_h = hover_speed(frame)
    k_lin = 2.0 * w_h / C_r
    ts = tau_sigma_gains(c_T, c_M, C_r, frame.arm_length)
    effect = indi_effectiveness(frame, J, w_h)
    data = {'tau_sigma': {'th2s': ts.th2s, 'tx2s': ts.tx2s, 'ty2s': ts.ty2s, 'tz2s': ts.tz2s,
                          'hover_linearisation_factor': k_lin},
            'b': {'roll': 1 / J[0], 'pitch': 1 / J[1], 'yaw': 1 / J[2], 'x': 1 / frame.mass,
                  'y': 1 / frame.mass, 'z': -1 / frame.mass},
            'bandwidth_rad_s': min(15.0, 0.6 / T_m), 'indi_effectiveness': effect.tolist(),
            'sources': dict(sources)}
    return AirframeConstants(w_h, k_lin, effect, data)


def indi_effectiveness(frame: Airframe, J: np.ndarray, w_h: float) -> np.ndarray:
    """d(angular acceleration)/d(sigma_j) at hover [rad/s² per unit throttle], shape (3, n)."""
    dT = 2.0 * float(frame.c_T) * w_h * float(frame.C_r)   # thrust per unit throttle [N]
    dQ = 2.0 * float(frame.c_M) * w_h * float(frame.C_r)   # reaction torque per unit [N m]
    # thrust along -z at (x, y): torque (-y T, x T); CCW rotors yaw the body clockwise (+)
    cols = [(-r.y * dT * math.cos(r.tilt), r.x * dT * math.cos(r.tilt), r.spin * dQ)
            for r in frame.rotors]
    return np.array(cols).T / J[:, None]


def controller_settings(log: FlightLog, peaks: Sequence[Mapping[str, float]] | None = None,
                        frame: Airframe | None = None,
                        sources: Mapping[str, str] | None = None, *,
                        plan: Any = None) -> ControllerSettings:
    """The flight's tuning plan (with the gyro noise peaks `peaks`, as `logtool tune` uses
    them; or `plan`, that plan computed already), the seed controllers and the airframe
    constants of `frame`."""
    if plan is None:
        from logtool.tuning.plan import tuning_plan

        plan = tuning_plan(log, peaks)
    sources = dict(sources or {})
    return ControllerSettings(plan, seed_settings(plan), crossover(plan),
                              airframe_constants(frame, sources), sources)
