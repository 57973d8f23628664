"""Manoeuvre scripts: reference arrays for the cascaded PID on the controller time grid.

A `Reference` holds, per controller tick, the layout of logtool.control.pid (R_* indices):
position setpoint [m NED], velocity feed-forward [m/s NED], position-loop mask, yaw setpoint
[rad], attitude offsets [rad], rate offsets [rad/s] and acceleration feed-forward [m/s^2],
plus the PX4 nav_state to log.
Positions are relative to the hover point (0, 0, -altitude). All functions are vectorised.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.control.pid import N_REF, R_AFF, R_ATT_ADD, R_MASK, R_POS, R_RATE_ADD, R_VFF, R_YAW
from logtool.errors import LogtoolError

NAV_POSCTL: Final = 2
NAV_AUTO_MISSION: Final = 3
GROUND_SETPOINT: Final = 3.0  # m below the ground: a landed vehicle's thrust falls to idle
LAND_DETECT_S: Final = 1.5   # s from touch-down to the land detector's decision (thrust
                             # falling meanwhile), after which the outputs are at idle


class ManoeuvreError(LogtoolError, ValueError):
    """An unknown manoeuvre name or an impossible duration."""


@dataclass(frozen=True, slots=True)
class Reference:
    """Controller reference per tick: t [s], ref (n, N_REF) in pid.R_* layout, nav_state (n,).

    on_ground: the flight starts at rest on the ground (z = 0 NED, the simulator adds the
    ground plane) instead of hovering at the altitude.
    idle_s: the first idle_s seconds are armed on the ground before the take-off: every output
    at the armed idle with no control, as ArduPilot's ground-idle spool state (MOT_SPIN_ARM)
    and PX4's landed idle hold them, then (the last flight.TAKEOFF_SLEW_S, at most half of
    them) the collective slewed to the hover command, as the autopilots' take-off does.
    landed_s: from this time [s] on the vehicle has landed (its land detector has decided)
    and the outputs are back at the armed idle (inf: it does not land).
    """

    t: Float1D
    ref: Float2D
    nav_state: np.ndarray
    on_ground: bool = False
    idle_s: float = 0.0
    landed_s: float = math.inf


def _empty(t: Float1D, altitude: float) -> Float2D:
    ref = np.zeros((len(t), N_REF))
    ref[:, R_POS + 2] = -altitude
    ref[:, R_MASK:R_MASK + 3] = 1.0
    return ref


def _window(t: Float1D, t0: float, t1: float) -> np.ndarray:
    return (t >= t0) & (t < t1)


def doublet(t: Float1D, t0: float, width: float, amplitude: float) -> Float1D:
    """Return +amplitude on [t0, t0+width), -amplitude on [t0+width, t0+2 width), else 0."""
    return amplitude * (_window(t, t0, t0 + width).astype(float)
                        - _window(t, t0 + width, t0 + 2 * width))


def chirp(t: Float1D, t0: float, duration: float, f0: float, f1: float,
          amplitude: float) -> Float1D:
    """Return a linear chirp f0 -> f1 [Hz] on [t0, t0+duration) with 0.5 s cosine tapers."""
    tau = t - t0
    inside = _window(t, t0, t0 + duration)
    phase = 2 * np.pi * (f0 * tau + 0.5 * (f1 - f0) / duration * tau**2)
    ramp = np.clip(np.minimum(tau, duration - tau) / 0.5, 0.0, 1.0)
    taper = 0.5 - 0.5 * np.cos(np.pi * ramp)
    return np.where(inside, amplitude * taper * np.sin(phase), 0.0)


def trapezoid(t: Float1D, t0: float, ramp: float, cruise: float, speed: float) -> Float1D:
    """Return a trapezoidal speed profile [m/s]: ramp up, cruise, ramp down, starting at t0."""
    tau = t - t0
    up = np.clip(tau / ramp, 0.0, 1.0)
    down = np.clip((2 * ramp + cruise - tau) / ramp, 0.0, 1.0)
    return speed * np.minimum(up, down)


def _integrate(v: Float1D, t: Float1D) -> Float1D:
    dt = np.diff(t, prepend=t[0])
    return np.cumsum(v * dt)


def _set_velocity(ref: Float2D, t: Float1D, axis: int, v: Float1D) -> None:
    ref[:, R_VFF + axis] += v
    ref[:, R_POS + axis] += _integrate(v, t)
    ref[:, R_AFF + axis] += np.gradient(v, t)


def hover(t: Float1D, *, altitude: float = 5.0) -> Reference:
    """Hold (0, 0, -altitude)."""
    return Reference(t, _empty(t, altitude), np.full(len(t), NAV_POSCTL, dtype=np.uint8))


def vertical_steps(t: Float1D, *, altitude: float = 5.0, step: float = 1.0,
                   period: float = 3.0, t0: float = 0.0) -> Reference:
    """Alternate 'up by `step` m' and 'back' every `period` s from t0."""
    ref = _empty(t, altitude)
    up = (np.floor((t - t0) / period) % 2 == 0) & (t >= t0)
    ref[:, R_POS + 2] -= step * up
    return Reference(t, ref, np.full(len(t), NAV_POSCTL, dtype=np.uint8))


def _leg(t: Float1D, t0: float, ramp_in: float, cruise: float, ramp_out: float,
         speed: float) -> Float1D:
    """A speed leg [m/s]: ramp to `speed` in ramp_in s, hold `cruise` s, back to 0 in ramp_out s."""
    tau = t - t0
    up = np.clip(tau / ramp_in, 0.0, 1.0)
    down = np.clip((ramp_in + cruise + ramp_out - tau) / ramp_out, 0.0, 1.0)
    return speed * np.minimum(up, down)


def collective_steps(t: Float1D, *, altitude: float = 5.0, speed: float = 1.8,
                     ramp_up: float = 1.0, ramp_down: float = 0.35,
                     cruise: float = 0.3) -> Reference:
    """Climb at `speed` m/s and descend back, repeatedly, with feed-forward ramps (collective
    steps of a flight test).

    The collective swings well above and below hover, which the motor map's slope, bias and
    thrust curve need (a steady climb barely moves it). Thrust above hover (start of a climb,
    end of a descent) comes from ramps of ramp_up s, thrust below hover (end of a climb, start
    of a descent) from the sharper ramps of ramp_down s: a heavy airframe has less headroom
    above hover than below it, and the low commands carry the curve's shape.
    """
    ref = _empty(t, altitude)
    leg = ramp_up + cruise + ramp_down
    v = np.zeros(len(t))
    for k in range(int(np.ceil((t[-1] - t[0]) / (2 * leg))) + 1):
        start = t[0] + 2 * k * leg
        v += _leg(t, start, ramp_up, cruise, ramp_down, speed) \
            - _leg(t, start + leg, ramp_down, cruise, ramp_up, speed)
    _set_velocity(ref, t, 2, -v)
    return Reference(t, ref, np.full(len(t), NAV_POSCTL, dtype=np.uint8))


def _doublets(t: Float1D, column: int, amplitudes: tuple[float, float, float], width: float,
              spacing: float, t0: float, altitude: float) -> Reference:
    """Roll, pitch, yaw doublets into ref[:, column + axis], repeated every 3 spacings.

    The yaw doublet is twice as wide (the yaw channel is slower).
    """
    ref = _empty(t, altitude)
    cycle = 3 * spacing
    for k in range(int(np.ceil((t[-1] - t0) / cycle)) + 1):
        for axis in range(3):
            start = t0 + k * cycle + axis * spacing
            ref[:, column + axis] += doublet(t, start, width * (2 if axis == 2 else 1),
                                             amplitudes[axis])
    return Reference(t, ref, np.full(len(t), NAV_POSCTL, dtype=np.uint8))


def attitude_doublets(t: Float1D, *, altitude: float = 5.0, amplitude: float = 0.15,
                      width: float = 0.4, spacing: float = 2.5, t0: float = 0.5) -> Reference:
    """Roll, then pitch, then yaw (twice the amplitude) attitude doublets [rad]."""
    amps = (amplitude, amplitude, 2.0 * amplitude)
    return _doublets(t, R_ATT_ADD, amps, width, spacing, t0, altitude)


def rate_doublets(t: Float1D, *, altitude: float = 5.0, amplitude: float = 1.0,
                  width: float = 0.2, spacing: float = 1.0, t0: float = 0.3) -> Reference:
    """Roll, pitch and yaw (0.6 times the amplitude) rate doublets [rad/s]."""
    amps = (amplitude, amplitude, 0.6 * amplitude)
    return _doublets(t, R_RATE_ADD, amps, width, spacing, t0, altitude)


def chirps(t: Float1D, *, altitude: float = 5.0, amplitude: float = 0.8,
           f0: float = 0.3, f1: float = 5.0) -> Reference:
    """One rate chirp per axis (roll, pitch, yaw), each a third of the span."""
    ref = _empty(t, altitude)
    span = (t[-1] - t[0]) / 3
    for axis in range(3):
        amp = amplitude
        ref[:, R_RATE_ADD + axis] += chirp(t, t[0] + axis * span, span, f0, f1, amp)
    return Reference(t, ref, np.full(len(t), NAV_POSCTL, dtype=np.uint8))


def yaw_steps(t: Float1D, *, altitude: float = 5.0, step: float = np.pi / 6,
              period: float = 2.0) -> Reference:
    """Alternate yaw between +step and 0 every `period` s."""
    ref = _empty(t, altitude)
    ref[:, R_YAW] = step * (np.floor((t - t[0]) / period) % 2 == 0)
    return Reference(t, ref, np.full(len(t), NAV_POSCTL, dtype=np.uint8))


def velocity_steps(t: Float1D, *, altitude: float = 5.0, speed: float = 6.0, ramp: float = 2.5,
                   cruise: float = 1.5, axis: int = 0) -> Reference:
    """Fly out at `speed` m/s along `axis` (0 north, 1 east) and back to the start."""
    ref = _empty(t, altitude)
    leg = 2 * ramp + cruise
    v = trapezoid(t, t[0], ramp, cruise, speed) - trapezoid(t, t[0] + leg, ramp, cruise, speed)
    _set_velocity(ref, t, axis, v)
    return Reference(t, ref, np.full(len(t), NAV_POSCTL, dtype=np.uint8))


def u_track(t: Float1D, *, altitude: float = 3.0, length: float = 30.0, width: float = 4.0,
            speed: float = 3.0, ramp: float = 1.5) -> Reference:
    """The U-shaped spraying track of 001 (Fig. 8): north `length`, east `width`, south back.

    Each leg is a trapezoidal speed profile that stops at the corner (AUTO_MISSION mode).
    """
    ref = _empty(t, altitude)
    start = t[0] + 1.0
    for axis, dist, sign in ((0, length, 1.0), (1, width, 1.0), (0, length, -1.0)):
        cruise = max(dist / speed - ramp, 0.0)
        v_max = dist / (ramp + cruise)
        _set_velocity(ref, t, axis, sign * trapezoid(t, start, ramp, cruise, v_max))
        start += 2 * ramp + cruise + 1.0
    return Reference(t, ref, np.full(len(t), NAV_AUTO_MISSION, dtype=np.uint8))


def _min_jerk_step(t: Float1D, t0: float, duration: float) -> tuple[Float1D, Float1D, Float1D]:
    """0 -> 1 minimum-jerk (quintic) step on [t0, t0 + duration): value, rate [1/s], second
    derivative [1/s^2]; the acceleration starts and ends at zero, as a take-off's climb does."""
    tau = np.clip((t - t0) / duration, 0.0, 1.0)
    inside = (t >= t0) & (t < t0 + duration)
    value = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    rate = np.where(inside, 30.0 * tau**2 * (1.0 - tau) ** 2 / duration, 0.0)
    acc = np.where(inside, 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / duration**2, 0.0)
    return value, rate, acc


def _smooth_step(t: Float1D, t0: float, duration: float) -> tuple[Float1D, Float1D, Float1D]:
    """0 -> 1 cosine step on [t0, t0 + duration): value, rate [1/s], second derivative."""
    tau = np.clip((t - t0) / duration, 0.0, 1.0)
    inside = (t >= t0) & (t < t0 + duration)
    w = np.pi / duration
    return (0.5 - 0.5 * np.cos(np.pi * tau), np.where(inside, 0.5 * w * np.sin(np.pi * tau), 0.0),
            np.where(inside, 0.5 * w * w * np.cos(np.pi * tau), 0.0))


def takeoff_hover_land(t: Float1D, *, altitude: float = 5.0, idle: float = 3.0,
                       climb_rate: float = 1.0, descent_rate: float = 0.7) -> Reference:
    """Start at rest on the ground, idle `idle` s, climb to `altitude`, hover, land, idle.

    The landing ends `idle` s before the end; on the ground the setpoint is GROUND_SETPOINT
    below the surface so the thrust falls toward its minimum, as a landed autopilot's does.
    """
    ref = _empty(t, 0.0)
    span = t[-1] - t[0] - 2 * idle
    if span < 4.0:
        msg = f'takeoff_hover_land needs at least {2 * idle + 4:g} s'
        raise ManoeuvreError(msg)
    # a short flight climbs and descends faster: both take at most 80 % of the air time
    fit = min(1.0, 0.8 * span / (1.5 * altitude / climb_rate + 1.5 * altitude / descent_rate))
    t_climb = 1.5 * altitude / climb_rate * fit
    t_desc = 1.5 * altitude / descent_rate * fit
    t_up, t_down = t[0] + idle, t[-1] - idle - t_desc
    up, v_up, a_up = _smooth_step(t, t_up, t_climb)
    down, v_down, a_down = _smooth_step(t, t_down, t_desc)
    ref[:, R_POS + 2] = -altitude * (up - down)
    ref[:, R_VFF + 2] = -altitude * (v_up - v_down)
    ref[:, R_AFF + 2] = -altitude * (a_up - a_down)
    ground = (t < t_up) | (t >= t_down + t_desc)
    ref[ground, R_POS + 2] = GROUND_SETPOINT
    return Reference(t, ref, np.full(len(t), NAV_POSCTL, dtype=np.uint8), on_ground=True,
                     idle_s=idle, landed_s=t_down + t_desc + LAND_DETECT_S)


def ground_idle(t: Float1D, *, altitude: float = 5.0) -> Reference:
    """Armed on the ground, motors at idle, never taking off (a ground run); altitude unused."""
    ref = _empty(t, 0.0)
    ref[:, R_POS + 2] = GROUND_SETPOINT
    return Reference(t, ref, np.full(len(t), NAV_POSCTL, dtype=np.uint8), on_ground=True,
                     idle_s=float(t[-1] - t[0]) + 1.0)


# (name, nominal duration [s]) of the identification sequence; 73 s in all. The last leg flies east
# as fast as the north leg (6 m/s): drag grows with the square of the airspeed, and at 4 m/s alone
# C_d_y was separable from the wind in 13 of 40 random airframes (at 6 m/s: 38 of 40)
_ID_SEQUENCE: Final = (('hover', 3.0), ('collective_steps', 6.0), ('velocity_x', 13.0),
                       ('attitude_doublets', 6.0), ('chirps', 15.0), ('yaw_steps', 4.0),
                       ('rate_doublets', 3.0), ('velocity_y', 10.0), ('velocity_y_fast', 13.0))
ID_SEQUENCE_S: Final = sum(d for _, d in _ID_SEQUENCE)   # 73 s


def identification(t: Float1D, *, altitude: float = 5.0) -> Reference:
    """Rich excitation: hover, collective steps, fast forward flight, doublets, chirps, yaw steps.

    The 73 s sequence (`_ID_SEQUENCE`) repeats when the flight is longer and is cut when shorter
    (a 60 s flight ends after the first, 4 m/s, east leg).
    """
    ref = _empty(t, altitude)
    nav = np.full(len(t), NAV_POSCTL, dtype=np.uint8)
    start = t[0]
    while start < t[-1]:
        for name, dur in _ID_SEQUENCE:
            sel = _window(t, start, start + dur)
            if sel.any():
                part = _segment(name, t[sel] - start, altitude)
                ref[sel] = part.ref
            start += dur
    return Reference(t, ref, nav)


def identification_takeoff(t: Float1D, *, altitude: float = 5.0, idle: float = 3.0,
                           climb: float = 3.0) -> Reference:
    """An identification flight as flown: armed on the ground at idle for `idle` s, a climb to
    `altitude` in `climb` s, then the identification sequence (`identification`). The idle and
    the take-off give the motor map the low commands where a thrust curve bends."""
    if t[-1] - t[0] < idle + climb + 1.0:
        msg = f'identification_takeoff needs more than {idle + climb + 1:g} s'
        raise ManoeuvreError(msg)
    ref = _empty(t, altitude)
    t_up = t[0] + idle
    up, v_up, a_up = _min_jerk_step(t, t_up, climb)
    early = t < t_up + climb
    ref[early, R_POS + 2] = -altitude * up[early]
    ref[early, R_VFF + 2] = -altitude * v_up[early]
    ref[early, R_AFF + 2] = -altitude * a_up[early]
    ref[t < t_up, R_POS + 2] = GROUND_SETPOINT
    late = ~early
    ref[late] = identification(t[late], altitude=altitude).ref
    return Reference(t, ref, np.full(len(t), NAV_POSCTL, dtype=np.uint8), on_ground=True,
                     idle_s=idle)


def identification_flight(t: Float1D, *, altitude: float = 5.0, idle: float = 3.0,
                          climb: float = 3.0, descent: float = 5.0) -> Reference:
    """An identification flight from arming to landing: `identification_takeoff` with the
    sequence flown once (73 s; cut where the flight is shorter than 86.5 s), then a descent
    to the ground in `descent` s, the land detector's LAND_DETECT_S with the thrust falling,
    and the armed idle to the end (at least 1 s). The landing gives the motor map a second
    idle and the falling thrust."""
    ground = descent + LAND_DETECT_S + 1.0
    flown = min(ID_SEQUENCE_S, float(t[-1] - t[0]) - idle - climb - ground)
    if flown < 1.0:
        msg = f'identification_flight needs at least {idle + climb + ground + 1.0:g} s'
        raise ManoeuvreError(msg)
    t_end = t[0] + idle + climb + flown
    ref = identification_takeoff(t, altitude=altitude, idle=idle, climb=climb).ref
    after = t >= t_end
    last = int(np.flatnonzero(~after)[-1])
    ref[after] = 0.0
    ref[after, R_POS:R_POS + 2] = ref[last, R_POS:R_POS + 2]
    ref[after, R_MASK:R_MASK + 3] = 1.0
    ref[after, R_YAW] = ref[last, R_YAW]
    down, v_down, a_down = _min_jerk_step(t, t_end, descent)
    ref[after, R_POS + 2] = -altitude * (1.0 - down[after])
    ref[after, R_VFF + 2] = altitude * v_down[after]
    ref[after, R_AFF + 2] = altitude * a_down[after]
    ref[t >= t_end + descent, R_POS + 2] = GROUND_SETPOINT
    return Reference(t, ref, np.full(len(t), NAV_POSCTL, dtype=np.uint8), on_ground=True,
                     idle_s=idle, landed_s=t_end + descent + LAND_DETECT_S)


def _segment(name: str, tau: Float1D, altitude: float) -> Reference:
    if name == 'velocity_x':
        return velocity_steps(tau, altitude=altitude, speed=6.0, ramp=2.5, cruise=1.5, axis=0)
    if name == 'velocity_y':
        return velocity_steps(tau, altitude=altitude, speed=4.0, ramp=2.0, cruise=1.0, axis=1)
    if name == 'velocity_y_fast':
        return velocity_steps(tau, altitude=altitude, speed=6.0, ramp=2.5, cruise=1.5, axis=1)
    if name == 'vertical_steps':
        return vertical_steps(tau, altitude=altitude, step=1.5, period=3.0)
    if name == 'attitude_doublets':
        return attitude_doublets(tau, altitude=altitude, spacing=2.0, t0=0.3)
    if name == 'rate_doublets':
        return rate_doublets(tau, altitude=altitude)
    return MANOEUVRES[name](tau, altitude=altitude)


MANOEUVRES: Final[dict[str, Callable[..., Reference]]] = {
    'hover': hover,
    'vertical_steps': vertical_steps,
    'collective_steps': collective_steps,
    'attitude_doublets': attitude_doublets,
    'rate_doublets': rate_doublets,
    'chirps': chirps,
    'yaw_steps': yaw_steps,
    'velocity_steps': velocity_steps,
    'u_track': u_track,
    'identification': identification,
    'identification_takeoff': identification_takeoff,
    'identification_flight': identification_flight,
    'takeoff_hover_land': takeoff_hover_land,
    'ground_idle': ground_idle,
}


def make_reference(name: str, t: Float1D, *, altitude: float = 5.0) -> Reference:
    """Return the reference of manoeuvre `name` on the tick times t [s].

    Raises:
        ManoeuvreError: Unknown name or empty time grid.
    """
    if name not in MANOEUVRES:
        msg = f'unknown manoeuvre {name!r}; known: {", ".join(MANOEUVRES)}'
        raise ManoeuvreError(msg)
    if len(t) < 2:
        msg = 'the flight needs at least two controller ticks'
        raise ManoeuvreError(msg)
    return MANOEUVRES[name](t, altitude=altitude)
