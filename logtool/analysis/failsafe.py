"""Failsafes in the air: the autopilot's own messages that it took the flight over, or was told
to stop it.

Sources (logtool.model messages, any severity): PX4's commander, navigator and failsafe
messages and events ("Failsafe activated", "Low battery level, return advised", "Critical
battery level, land now", "Emergency battery level, land immediately", "Dangerous battery
level!", "Manual control lost", "Data link lost", "Geofence ...", "Kill-switch engaged",
"MANUAL KILL SWITCH ENGAGED", "Flight termination active"); ArduPilot's ERR records as imported
(logtool.io.ardupilot_events: "FAILSAFE_RADIO: FAILSAFE_OCCURRED", FAILSAFE_BATT, FAILSAFE_GCS,
FAILSAFE_FENCE, FAILSAFE_EKFINAV, FAILSAFE_VIBE, "EKFCHECK: BAD_VARIANCE", "GPS: GLITCH", ...)
and its text messages ("Radio Failsafe", "Battery 1 is low 10.50V used ...", "Vibration
compensation ON"). Only messages inside an in-air interval count: on the ground a kill
switch is how a pilot disarms, and a low-battery message is an arming check. Arming checks
("Preflight Fail: ...") and cleared failsafes are not triggers; a thrust-loss or
loss-of-control failsafe is the loss-of-control detector's (logtool.analysis.flight).
"""

from __future__ import annotations

import re
from typing import Final

import numpy as np

from logtool.analysis.context import Flight
from logtool.analysis.findings import Finding, span
from logtool.analysis.flight import is_failure_text
from logtool.analysis.power import pack_cells

# (kind, pattern, severity, title); the first kind whose pattern matches names a message
KINDS: Final = (
    ('kill', re.compile(r'kill[- _]?switch engaged|flight termination|termination active', re.I),
     'worth_a_look', 'The kill switch or flight termination engaged in the air: confirm it was '
     'commanded (at touchdown) and not a switch or RC fault'),
    ('battery', re.compile(r'FAILSAFE_BATT|(?:low|critical|emergency|dangerous) battery|'
                           r'battery\b.*\b(?:low|critical|emergency|failsafe)', re.I),
     'should_change', 'A battery failsafe fired in the air: fly shorter or carry more '
     'capacity, or check the battery settings if the pack was not low'),
    ('link', re.compile(r'FAILSAFE_(?:RADIO|GCS)|(?:radio|gcs|rc) failsafe|no rc\b|'
                        r'(?:manual control|rc signal|radio|data ?link|telemetry|ground station|'
                        r'gcs)\b[^.]*\blost', re.I),
     'should_change', 'The RC or data link was lost in the air: check the link (range, '
     'antennas, interference) and its failsafe action'),
    ('fence', re.compile(r'FAILSAFE_FENCE|geofence|fence (?:breach|violat)', re.I),
     'should_change', 'A geofence failsafe fired in the air'),
    ('estimator', re.compile(r'FAILSAFE_(?:EKFINAV|GPS|DEADRECKON|SENSORS)|ekf failsafe|'
                             r'EKFCHECK: BAD_VARIANCE|GPS: GLITCH|gps glitch|'
                             r'navigation failure|position (?:estimate )?lost', re.I),
     'should_change', "The position estimate failed in the air (the estimator's failsafe): "
     'check GPS, compass and vibration'),
    ('vibration', re.compile(r'FAILSAFE_VIBE|vibration compensation on', re.I),
     'should_change', "The autopilot's vibration failsafe fired in the air (ArduPilot switched "
     'its altitude control to vibration compensation): isolate the flight controller or '
     'balance the propellers'),
    ('other', re.compile(r'failsafe', re.I),
     'worth_a_look', 'A failsafe fired in the air: read the messages around it'),
)
NOT_A_TRIGGER: Final = re.compile(r'preflight|arming|resolved|cleared|disengaged|deactivat|'
                                   r'regained|restored|recovered|\boff\b', re.I)
MAX_LISTED = 5     # messages listed per finding
JOIN_S = 2.0       # a generic "Failsafe activated" this close to a named one is part of it [s]
ACTION_S = 5.0     # a flight-mode change this soon after a failsafe is its action [s]
FULL_CELL = 3.7    # V per cell under load: a LiPo this high is not empty (power.LAND_WORTH 3.5)
BATTERY_PARAMS: Final = ('BAT_LOW_THR', 'BAT_CRIT_THR', 'BAT_EMERGEN_THR', 'COM_LOW_BAT_ACT',
                         'BATT_LOW_VOLT', 'BATT_CRT_VOLT', 'BATT_LOW_MAH', 'BATT_CRT_MAH',
                         'BATT_FS_LOW_ACT')


def kind_of(text: str) -> str | None:
    """The failsafe kind a message triggers, or None (not a failsafe, or not a trigger)."""
    if NOT_A_TRIGGER.search(text) or is_failure_text(text):
        return None
    return next((kind for kind, pattern, _, _ in KINDS if pattern.search(text)), None)


def mentions(text: str, kinds: set[str]) -> bool:
    """True when a message (an arming check's "Low battery" too) is about one of `kinds`."""
    return any(kind in kinds and pattern.search(text) for kind, pattern, _, _ in KINDS)


def failsafes(fl: Flight) -> tuple[list[Finding], set[str]]:
    """One finding per failsafe kind that fired in the air, its messages in time order (a
    generic "Failsafe activated" within JOIN_S of a named one joins it), and the kinds."""
    msgs, ph = fl.log.messages, fl.phases
    if msgs is None or not len(msgs) or not ph.in_air:
        return [], set()
    t = msgs.index.to_numpy(dtype=np.float64)
    air = ph.in_air_mask(t)
    hits = [(float(ti), str(text), kind_of(str(text)))
            for ti, text in zip(t[air], msgs['text'].astype(str).to_numpy()[air], strict=True)]
    named = [(ti, kind) for ti, _, kind in hits if kind not in (None, 'other')]
    fired: dict[str, list[tuple[float, str]]] = {}
    for ti, text, kind in hits:
        if kind == 'other':
            near = min(named, key=lambda n: abs(n[0] - ti), default=None)
            kind = near[1] if near is not None and abs(near[0] - ti) <= JOIN_S else kind
        if kind is not None and text not in (x for _, x in fired.get(kind, [])):
            fired.setdefault(kind, []).append((ti, text))
    found = []
    for kind, _, severity, title in KINDS:
        rows = sorted(fired.get(kind, []))
        if not rows:
            continue
        listed = '; '.join(f'{ti:.1f} s "{text}"' for ti, text in rows[:MAX_LISTED])
        more = f' and {len(rows) - MAX_LISTED} more' if len(rows) > MAX_LISTED else ''
        evidence = (f'in the air: {listed}{more}' + _context(fl, kind, rows[0][0])
                    + _action(fl, rows[0][0]))
        found.append(Finding('failsafe', severity, title, evidence, span(rows[0][0], rows[-1][0]),
                             confidence=0.9, section='summary'))
    return found, set(fired)


def _action(fl: Flight, t0: float) -> str:
    """What the autopilot did: the flight-mode change within ACTION_S after t0 [s], if any."""
    if not fl.log.has('mode'):
        return ''
    mode = fl.log.channel('mode')['mode']
    t = mode.index.to_numpy(dtype=np.float64)
    before = mode[t <= t0]
    now = str(before.iloc[-1]) if len(before) else None
    after = mode[(t > t0) & (t <= t0 + ACTION_S)]
    for ti, name in zip(after.index, after.astype(str), strict=True):
        if name != now:
            return f'; the flight mode went {now or "?"} -> {name} at {float(ti):.1f} s'
    return (f'; no flight-mode change followed within {ACTION_S:g} s'
            + (f' (it stayed {now})' if now else ''))


def _context(fl: Flight, kind: str, t0: float) -> str:
    """What the user needs beside the messages: the pack and the battery settings at a battery
    failsafe, the time to the detected landing after a kill."""
    if kind == 'kill':
        end = next((b for a, b in fl.phases.in_air if a <= t0 <= b), None)
        return '' if end is None else (f'; the landing was detected {end - t0:.1f} s later '
                                       f'({end:.1f} s)')
    if kind != 'battery':
        return ''
    params = fl.log.parameters
    prefix = next((p for p in ('BAT1_', 'BAT_') if f'{p}V_EMPTY' in params), None)
    keys = ((f'{prefix}V_EMPTY', f'{prefix}V_CHARGED') if prefix else ()) + BATTERY_PARAMS
    set_ = [f'{k} = {params[k]:g}' for k in keys if isinstance(params.get(k), int | float)]
    out = f'; {", ".join(set_)}' if set_ else ''
    if not fl.log.has('battery'):
        return out
    bat = fl.log.channel('battery')
    tb = bat.index.to_numpy(dtype=np.float64)
    v = bat['voltage'].to_numpy(dtype=np.float64)
    ok = np.isfinite(v) & (v > 0.5)
    now = ok & (tb <= t0)
    if not now.any():
        return out
    v0 = float(v[now][-1])
    air = ok & fl.phases.in_air_mask(tb)
    n, source = pack_cells(fl, tb, v, ok, air if air.any() else ok)
    full = (": under load that is not an empty LiPo (about 3.5 V), so the failsafe's "
            'settings below may read the charge too high' if v0 / n >= FULL_CELL else '')
    return (f'; the pack read {v0:.2f} V there, {v0 / n:.2f} V per cell ({n} cells: '
            f'{source}){full}') + out
