"""Flight-level detectors: no flight, crash and loss of control.

Limits (stated in the README):
- loss of control: roll or pitch error (setpoint minus estimate) beyond 30 deg for 1 s, or tilt
  past 60 deg for 0.3 s while the setpoint asks for less than 45 deg (PX4's failure detector
  trips at FD_FAIL_R/P = 60 deg; ArduPilot's crash check at 30 deg of angle error), in the air;
- impact: specific force beyond 3 g within 1.5 s of the end of an in-air interval;
- disarm in the air: the in-air interval ends with the arming interval, with no landing first
  (a land detector declares landed before the disarm), or the log ends in the air;
- the autopilot's own words: crash, hit ground, thrust loss, loss of control, free fall,
  attitude failure, parachute (ArduPilot MSG/ERR, PX4 logged messages and events).
A crash is a loss of control followed within 10 s by an impact, a disarm in the air or the end
of the log, or the autopilot saying so.
"""

from __future__ import annotations

import re

import numpy as np

from logtool.analysis.context import Flight, deg, sustained
from logtool.analysis.findings import Finding, span
from logtool.geodesy import STANDARD_GRAVITY
from logtool.model import resample

ERROR_LIMIT = np.radians(30.0)
ERROR_HOLD_S = 1.0
TILT_LIMIT = np.radians(60.0)
TILT_HOLD_S = 0.3
TILT_COMMANDED = np.radians(45.0)
BRIDGE_S = 0.2           # a tumbling vehicle dips back under a limit this briefly [s]
IMPACT_G = 3.0
G = STANDARD_GRAVITY
CRASH_WINDOW_S = 10.0
MIN_AIR_S = 1.0          # less than this in the air is not a flight
BENCH_CLIMB_M = 0.3     # a take-off climbs more than this [m]
BENCH_TILT_P95 = np.radians(10.0)
BENCH_RATE_SP = np.radians(10.0)   # commanded roll/pitch rate RMS that must show in the gyro
BENCH_FOLLOW = 0.3
REST_TILT = np.radians(35.0)   # at rest tilted beyond this: lying on the ground
REST_RATE = 0.1                # rad/s: "at rest"
REST_S = 1.0
IMPACT_ANY_G = 5.0             # a spike this large anywhere after a loss of control

CRASH_WORDS = re.compile(r'crash|hit ground|impact', re.I)
LOSS_WORDS = re.compile(r'thrust[ _]loss|loss[ _]of[ _]control|lost control|attitude fail|'
                        r'free ?fall|parachute|motor fail|flip(?:ped)? detected|'
                        r'critical failure', re.I)


def no_flight(fl: Flight) -> list[Finding]:
    """Never armed, armed but never airborne, or a bench/ground run (rates commanded, no motion)."""
    ph = fl.phases
    if not getattr(ph, 'known', True):
        return []
    if ph.armed_s <= 0.0 and ph.in_air_s <= 0.0:
        return [Finding('no_flight', 'info', 'The vehicle never armed in this log: nothing '
                        'about its flight can be said', f'no armed time ({ph.source})',
                        confidence=0.95, section='summary')]
    if ph.in_air_s < MIN_AIR_S:
        return [Finding('no_flight', 'info', 'The vehicle was armed but never left the '
                        'ground: no flight to analyse', f'armed {ph.armed_s:.1f} s, in the air '
                        f'{ph.in_air_s:.1f} s ({ph.source})', span(ph.armed[0][0], ph.armed[-1][1]),
                        confidence=0.9, section='summary')]
    bench = _bench_run(fl)
    return [bench] if bench is not None else []


def _bench_run(fl: Flight) -> Finding | None:
    """In-air time by the phases, but the vehicle never climbed 0.3 m, and either the detector's
    take-off led nowhere or the body did not follow the commanded rates: a bench or ground run.
    A hover that starts in the air holds its height too, but its gyro follows the setpoint."""
    ph = fl.phases
    if not fl.log.has('position'):
        return None
    pos = fl.log.channel('position')
    z = pos['z'].to_numpy()[ph.in_air_mask(pos.index.to_numpy())]
    z = z[np.isfinite(z)]
    if len(z) < 5 or np.ptp(z) >= BENCH_CLIMB_M:
        return None
    climb = float(np.ptp(z))
    follows, commanded = _rates_followed(fl)
    air = fl.attitude_in_air
    tilt = fl.tilt[air][np.isfinite(fl.tilt[air])]
    hop = bool(ph.takeoffs) and len(tilt) >= 10 and np.percentile(tilt, 95) < BENCH_TILT_P95
    if not (follows is False or hop):
        return None
    why = (f'the gyro followed only {commanded}' if follows is False else
           f'after the detected take-off at {ph.takeoffs[0]:.1f} s')
    return Finding('no_flight', 'info', 'Bench or ground run: the motors ran but the vehicle did '
                   'not fly', f'{ph.in_air_s:.1f} s "in the air" by {ph.source}, but the altitude '
                   f'varied only {climb:.2f} m (< {BENCH_CLIMB_M} m) {why}', confidence=0.8,
                   section='summary', plot='attitude')


def _rates_followed(fl: Flight) -> tuple[bool | None, str]:
    """Whether the body rates followed commanded rates in the air (None: nothing commanded)."""
    if not (fl.log.has('rate_setpoint') and fl.log.has('gyro')):
        return None, ''
    sp = fl.log.channel('rate_setpoint')
    t = sp.index.to_numpy()
    air = fl.phases.in_air_mask(t)
    if air.sum() < 10:
        return None, ''
    s = sp[['x', 'y']].to_numpy()[air]
    g = resample(fl.log.channel('gyro')[['x', 'y']], t[air]).to_numpy()
    ok = np.all(np.isfinite(s), axis=1) & np.all(np.isfinite(g), axis=1)
    rms_sp = float(np.sqrt(np.mean(s[ok] ** 2))) if ok.any() else 0.0
    if rms_sp < BENCH_RATE_SP:
        return None, ''
    rms_g = float(np.sqrt(np.mean(g[ok] ** 2)))
    text = (f'{deg(rms_g):.0f} deg/s RMS of {deg(rms_sp):.0f} deg/s RMS commanded roll/pitch '
            'rates')
    return rms_g >= BENCH_FOLLOW * rms_sp, text


def is_failure_text(text: str) -> bool:
    """True for an autopilot message about a crash or a loss of control."""
    return bool(CRASH_WORDS.search(text) or LOSS_WORDS.search(text))


def _message_events(fl: Flight) -> list[tuple[float, str, str]]:
    msgs = fl.log.messages
    out = []
    if msgs is None or not len(msgs):
        return out
    for t, text in zip(msgs.index.to_numpy(), msgs['text'].astype(str), strict=True):
        if LOSS_WORDS.search(text):   # first: "CRASH_CHECK: LOSS_OF_CONTROL" is no crash yet
            out.append((float(t), 'loss', f'the autopilot said "{text}"'))
        elif CRASH_WORDS.search(text):
            out.append((float(t), 'crash', f'the autopilot said "{text}"'))
    return out


def _attitude_events(fl: Flight) -> list[tuple[float, str, str, str | None]]:
    """(t, kind, text, axis) of loss-of-control signs in the air (cached per flight)."""
    if 'attitude_events' not in fl.cache:
        fl.cache['attitude_events'] = _attitude_signs(fl)
    return fl.cache['attitude_events']


def _attitude_signs(fl: Flight) -> list[tuple[float, str, str, str | None]]:
    t, air = fl.attitude_t, fl.attitude_in_air
    if len(t) < 5 or not air.any():
        return []
    out = []
    err = fl.attitude_error
    if err is not None:
        for k, axis in enumerate(('roll', 'pitch')):
            e = np.abs(err[:, k])
            for a, b in sustained(t, air & (e > ERROR_LIMIT), ERROR_HOLD_S, BRIDGE_S):
                sel = (t >= a) & (t <= b)
                out.append((a, 'loss', f'{axis} error beyond {deg(ERROR_LIMIT):.0f} deg from '
                            f'{a:.2f} s (peak {deg(np.nanmax(e[sel])):.0f} deg)', axis))
                break
    tilt_ok = np.ones(len(t), bool) if fl.tilt_sp is None else fl.tilt_sp < TILT_COMMANDED
    for a, b in sustained(t, air & (fl.tilt > TILT_LIMIT) & tilt_ok, TILT_HOLD_S, BRIDGE_S):
        sel = (t >= a) & (t <= b)
        out.append((a, 'loss', f'tilt past {deg(TILT_LIMIT):.0f} deg at {a:.2f} s (peak '
                    f'{deg(np.nanmax(fl.tilt[sel])):.0f} deg)', None))
        break
    return out


def _impact_events(fl: Flight) -> list[tuple[float, str, str]]:
    """Impacts at the end of in-air intervals, disarms in the air, a log ending in the air."""
    ph, log = fl.phases, fl.log
    out = []
    end = log.duration
    ends = [b for _, b in ph.in_air]
    if log.has('accel') and ends:
        acc = log.channel('accel')
        ta = acc.index.to_numpy()
        mag = np.linalg.norm(acc[['x', 'y', 'z']].to_numpy(), axis=1)
        for b in ends:
            sel = (ta >= b - 1.5) & (ta <= b + 1.5)
            if sel.any() and np.nanmax(mag[sel]) > IMPACT_G * G:
                k = np.flatnonzero(sel)[np.nanargmax(mag[sel])]
                out.append((float(ta[k]), 'impact', f'impact {np.nanmax(mag[sel]) / G:.1f} g at '
                            f'{ta[k]:.2f} s'))
    for _a, b in ph.in_air:
        if b >= end - 0.5:
            out.append((b, 'end', f'the log ends in the air at {b:.2f} s'))
        elif any(abs(b - arm_end) < 0.3 for _, arm_end in ph.armed) and _falling(fl, b):
            out.append((b, 'disarm', f'disarmed in the air at {b:.2f} s'))
    return out


def _rest_tilted(fl: Flight) -> list[tuple[float, str, str]]:
    """The vehicle came to rest tilted (no rotation for 1 s at > 35 deg): on its side, down."""
    t = fl.attitude_t
    if len(t) < 5:
        return []
    if fl.log.has('gyro'):
        g = resample(fl.log.channel('gyro'), t).to_numpy()
        rate = np.linalg.norm(g, axis=1)
    else:
        rate = np.abs(np.gradient(fl.tilt, t))
    for a, _ in sustained(t, (fl.tilt > REST_TILT) & (rate < REST_RATE), REST_S):
        k = int(np.searchsorted(t, a))
        return [(a, 'rest', f'came to rest tilted {deg(fl.tilt[k]):.0f} deg at {a:.2f} s '
                 '(lying on the ground)')]
    return []


def _spikes(fl: Flight, t0: float, t1: float) -> list[tuple[float, str, str]]:
    """The first specific-force spike beyond 5 g in [t0, t1] [s]."""
    if not fl.log.has('accel'):
        return []
    acc = fl.log.channel('accel')
    ta = acc.index.to_numpy()
    sel = (ta >= t0) & (ta <= t1)
    if not sel.any():
        return []
    mag = np.linalg.norm(acc[['x', 'y', 'z']].to_numpy()[sel], axis=1)
    hit = np.flatnonzero(mag > IMPACT_ANY_G * G)
    if not len(hit):
        return []
    return [(float(ta[sel][hit[0]]), 'impact', f'impact {mag[hit[0]] / G:.1f} g at '
             f'{ta[sel][hit[0]]:.2f} s')]


def first_loss(fl: Flight) -> float | None:
    """Time [s] the attitude first passed a loss-of-control limit (error or tilt, even briefly)
    when a loss of control is confirmed later, or None."""
    att = _attitude_events(fl)
    if not att:
        return None
    t, air = fl.attitude_t, fl.attitude_in_air
    past = air & (fl.tilt > TILT_LIMIT)
    if fl.attitude_error is not None:
        past |= air & np.any(np.abs(fl.attitude_error) > ERROR_LIMIT, axis=1)
    confirmed = min(e[0] for e in att)
    past &= t >= confirmed - 5.0   # the excursions that led into it, not an earlier flip
    return min(float(t[np.argmax(past)]) if past.any() else np.inf, confirmed)


def _falling(fl: Flight, t_end: float) -> bool:
    """True if the vehicle moved down faster than 1 m/s just before t_end (or no velocity)."""
    if not fl.log.has('velocity'):
        return True
    v = fl.log.channel('velocity')
    tv = v.index.to_numpy()
    sel = (tv >= t_end - 1.0) & (tv <= t_end)
    return not sel.any() or float(np.nanmax(v['z'].to_numpy()[sel], initial=0.0)) > 1.0


def crash(fl: Flight, *, causes: list[tuple[float, str]] = ()) -> list[Finding]:
    """Crash or loss of control, with the time and the sequence of signs (what came first).

    Args:
        causes: (t, text) of failures found by other detectors (motor failure, thrust loss):
            they count as a loss of control and lead the sequence when they came first.
    """
    msgs = _message_events(fl)
    att = _attitude_events(fl)
    hits = _impact_events(fl)
    losses = [(t, txt) for t, k, txt in msgs if k == 'loss'] + \
        [(t, txt) for t, _, txt, _ in att] + list(causes)
    crash_msgs = [(t, txt) for t, k, txt in msgs if k == 'crash']
    if not losses and not crash_msgs:
        return []
    axis = next((ax for _, _, _, ax in att if ax is not None), None)
    first_loss = min(t for t, _ in losses) if losses else None
    if first_loss is not None:
        hits += _spikes(fl, first_loss, first_loss + CRASH_WINDOW_S)
    impacts = [(t, txt) for t, _, txt in hits
               if first_loss is not None and first_loss - 1.0 <= t <= first_loss + CRASH_WINDOW_S]
    if crash_msgs or impacts:
        events = sorted(losses + crash_msgs + impacts)
        t0 = events[0][0]
        t1 = max(t for t, _ in events)
        sure = len({'msg' if crash_msgs else '', 'att' if att else '',
                    'hit' if impacts else ''} - {''})
        return [Finding('crash', 'critical', 'The flight ended in a crash', 'first '
                        + '; then '.join(txt for _, txt in events[:5]), span(t0, t1), axis=axis,
                        confidence=min(0.95, 0.5 + 0.2 * sure), section='summary',
                        plot='attitude')]
    if not att and not any(k == 'loss' for _, k, _ in msgs):
        return []   # only the other detectors' failures: their own findings say it
    events = sorted(losses)
    return [Finding('loss_of_control', 'critical', 'Loss of control in the air',
                    'first ' + '; then '.join(txt for _, txt in events[:4]),
                    span(events[0][0], events[-1][0]), axis=axis,
                    confidence=0.8 if att else 0.6, section='tracking', plot='attitude')]
