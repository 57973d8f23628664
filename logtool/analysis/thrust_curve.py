"""Thrust as a function of the motor command, for sizing a thrust deficit from a command excess.

A rotor's thrust is c_T w^2 (momentum theory, fixed pitch), so what a command excess means in
thrust depends on how the command sets the rotor speed w. In order of authority:

- the airframe's motor map (file or identification): w = C_r s + w_b, thrust ~ (s + w_b/C_r)^2;
- the autopilot's own thrust curve, where the log's parameters give one:
  ArduPilot MOT_THST_EXPO e (AP_MotorsMulticopter: thrust ~ (1 - e) a + e a^2, a the output
  between MOT_SPIN_MIN and MOT_SPIN_MAX, i.e. the command in its unit range), and
  PX4 THR_MDL_FAC f > 0 (rel_thrust = f p^2 + (1 - f) p, p the PWM output in its range; with
  `actuator_motors`, v1.13+, the channel is the thrust demand before that curve, so thrust is
  taken proportional to it). THR_MDL_FAC 0 is PX4's uncalibrated default (thrust linear in
  PWM, which a fixed-pitch rotor is not), so it falls through to the physics below;
- else physics with an assumed offset: rotor speed affine in the command,
  w = C_r (s + beta), thrust ~ (s + beta)^2 with beta = w_b/C_r = BETA (BETA_RANGE as its
  uncertainty: the Crazyflie 2.1 thrust stand gives 0.21, ArduPilot's default
  MOT_THST_EXPO 0.65 is the same curve with beta 0.27, hobby ESC/motor maps 0.1-0.3).

Each curve also gives the deficit at the ends of its parameter's plausible range, so a finding
can state how far the assumption moves the number.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

BETA = 0.2                # assumed w_b / C_r (rotor speed at zero command over its gain)
BETA_RANGE = (0.05, 0.4)  # plausible range of beta
EXPO_DEFAULT = 0.65       # ArduPilot MOT_THST_EXPO default
EXPO_SPREAD = 0.15        # MOT_THST_EXPO at its default: the true curve within +-0.15
CURVE_SPREAD = 0.05       # an owner-set MOT_THST_EXPO / THR_MDL_FAC: within +-0.05

Curve = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class ThrustCurve:
    """Relative thrust F(s) of a rotor at command s (the motor channel's [0, 1] scale).

    Attributes:
        f: F(s) at the nominal parameter (any positive scale: only ratios are used).
        low, high: F at the two ends of the parameter's plausible range (f itself when exact).
        text: The model and where it came from, for people.
        known: True for a motor map (airframe file or identification), False for a curve from
            the autopilot's parameters or the assumption.
    """

    f: Curve
    low: Curve
    high: Curve
    text: str
    known: bool

    def ratio(self, s_h, s_w):
        """F(s_h) / F(s_w): the weak rotor's thrust per command relative to the others'."""
        return self.f(np.asarray(s_h, float)) / self.f(np.asarray(s_w, float))

    def deficit_range(self, s_h: float, s_w: float) -> tuple[float, float]:
        """1 - F(s_h)/F(s_w) at the ends of the parameter range, (smaller, larger)."""
        a = 1.0 - float(self.low(np.float64(s_h)) / self.low(np.float64(s_w)))
        b = 1.0 - float(self.high(np.float64(s_h)) / self.high(np.float64(s_w)))
        return min(a, b), max(a, b)


def _affine(beta: float) -> Curve:
    return lambda s: (s + beta) ** 2


def _expo(e: float, floor: float, ceiling: float) -> Curve:
    def f(s):
        a = np.clip((s - floor) / max(ceiling - floor, 1e-6), 0.0, None)
        return (1.0 - e) * a + e * a**2
    return f


def _mdl_fac(f_true: float, f_log: float) -> Curve:
    """Thrust of a thrust demand s that PX4 turned into PWM with THR_MDL_FAC f_log, for a motor
    whose true curve factor is f_true."""
    def f(s):
        s = np.clip(s, 0.0, None)
        p = s if f_log <= 0 else (-(1 - f_log) + np.sqrt((1 - f_log) ** 2 + 4 * f_log * s)) / (
            2 * f_log)
        return f_true * p**2 + (1.0 - f_true) * p
    return f


def _num(params, name: str) -> float | None:
    v = params.get(name) if params else None
    return float(v) if isinstance(v, int | float) and np.isfinite(v) else None


def thrust_curve(airframe=None, log=None, limits=None) -> ThrustCurve:
    """The best-founded thrust curve for this flight (module docstring).

    Args:
        airframe: Airframe with C_r, w_b (the motor map), or None.
        log: The FlightLog (parameters, autopilot, topics), or None.
        limits: logtool.analysis.context.Limits (floor, ceiling) of the motor channel, or None.
    """
    C_r, w_b = getattr(airframe, 'C_r', None), getattr(airframe, 'w_b', None)
    if C_r and w_b is not None:
        beta = w_b / C_r
        return ThrustCurve(_affine(beta), _affine(beta), _affine(beta),
                           f'motor map w = {C_r:.0f} s + {w_b:.0f} rad/s, thrust ~ w^2', True)
    params = getattr(log, 'parameters', None) or {}
    autopilot = str(getattr(getattr(log, 'source', None), 'autopilot', '') or '')
    floor = float(np.mean(limits.floor)) if limits is not None else 0.0
    ceiling = float(np.mean(limits.ceiling)) if limits is not None else 1.0
    expo = _num(params, 'MOT_THST_EXPO')
    if autopilot == 'ardupilot' and expo is not None and 0.0 <= expo <= 1.0:
        spread = EXPO_SPREAD if abs(expo - EXPO_DEFAULT) < 1e-6 else CURVE_SPREAD
        lo, hi = max(expo - spread, 0.0), min(expo + spread, 1.0)
        how = "ArduPilot's default" if spread == EXPO_SPREAD else 'the log'
        return ThrustCurve(_expo(expo, floor, ceiling), _expo(lo, floor, ceiling),
                           _expo(hi, floor, ceiling),
                           f'ArduPilot thrust curve MOT_THST_EXPO {expo:g} ({how}; '
                           f'{lo:.2f}-{hi:.2f} as its uncertainty) over MOT_SPIN_MIN..MAX', False)
    fac = _num(params, 'THR_MDL_FAC')
    if autopilot == 'px4' and fac is not None and 0.0 < fac <= 1.0:
        lo, hi = max(fac - CURVE_SPREAD, 0.0), min(fac + CURVE_SPREAD, 1.0)
        demand = 'actuator_motors' in (getattr(log, 'topics', None) or {})
        f_log = fac if demand else 0.0
        what = ('thrust demand before the curve, so thrust ~ command' if demand else
                'over the PWM output range')
        return ThrustCurve(_mdl_fac(fac, f_log), _mdl_fac(lo, f_log), _mdl_fac(hi, f_log),
                           f'PX4 thrust curve THR_MDL_FAC {fac:g} ({what}; {lo:.2f}-{hi:.2f} '
                           'as its uncertainty)', False)
    return ThrustCurve(_affine(BETA), _affine(BETA_RANGE[0]), _affine(BETA_RANGE[1]),
                       f'no motor map: rotor speed taken affine in command, w = C_r (s + '
                       f'{BETA:g}), thrust ~ w^2 (w_b/C_r assumed {BETA:g}, '
                       f'{BETA_RANGE[0]:g}-{BETA_RANGE[1]:g} as its uncertainty)', False)
