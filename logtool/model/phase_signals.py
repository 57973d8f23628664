"""The autopilot's own armed and landed signals, per format, as time intervals [s].

Each reader keeps the source's topic and field names, so this module names them: PX4 uORB
(`actuator_armed.armed`, `vehicle_status.arming_state`, `vehicle_land_detected.landed`), PX4
sdlog2 (`STAT.ArmS`, `LAND.Landed`), ArduPilot DataFlash (`ARM.ArmState`, `EV` ids, ArduPlane
`STAT.Armed` / `STAT.isFlying`), MAVLink (`HEARTBEAT.base_mode`, `EXTENDED_SYS_STATE.landed_state`)
and ROS mavros (`.../mavros/state` armed, `.../mavros/extended_state` landed_state).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Final

import numpy as np

from logtool.model.intervals import Intervals, runs

if TYPE_CHECKING:
    from logtool.model.flightlog import FlightLog

Signal = tuple[Intervals, str]
_Test = Callable[[np.ndarray], np.ndarray]

ARMING_STATE_ARMED: Final = 2  # PX4 vehicle_status / sdlog2 STAT arming_state (v1.6 .. v1.17)
ARMING_STATE_ARMED_ERROR: Final = 3  # armed with an error, before v1.8 (then STANDBY_ERROR)
MAV_MODE_FLAG_SAFETY_ARMED: Final = 128
MAV_TYPE_GCS: Final = 6
MAV_AUTOPILOT_INVALID: Final = 8
MAV_LANDED_STATE_IN_AIR: Final = (2, 3, 4)  # IN_AIR, TAKEOFF, LANDING
# ArduPilot LogEvent ids (AP_Logger LogStructure.h; the same numbers since Copter 3.x).
EV_ARMED: Final = 10
EV_DISARMED: Final = 11
EV_AUTO_ARMED: Final = 15  # armed with throttle raised: armed at that time
EV_LAND_COMPLETE: Final = 18
EV_NOT_LANDED: Final = 28
# ArduPilot AP_Arming's own text messages (MSG) at arming and disarming
ARMING_TEXTS: Final = {'Arming motors': True, 'Disarming motors': False}


def _nonzero(v: np.ndarray) -> np.ndarray:
    return np.nan_to_num(v.astype(np.float64)) != 0


def _zero(v: np.ndarray) -> np.ndarray:
    return np.nan_to_num(v.astype(np.float64), nan=1.0) == 0


def _armed_state(v: np.ndarray) -> np.ndarray:
    return v.astype(np.float64) == ARMING_STATE_ARMED


def _armed_state_legacy(v: np.ndarray) -> np.ndarray:
    return np.isin(v.astype(np.float64), (ARMING_STATE_ARMED, ARMING_STATE_ARMED_ERROR))


def _legacy_px4(log: FlightLog) -> bool:
    """PX4 before v1.8 (and every sdlog2 .px4log), whose arming_state 3 was ARMED_ERROR."""
    if log.source.format == 'px4log':
        return True
    m = re.match(r'v?(\d+)\.(\d+)', log.source.software or '')
    return m is not None and (int(m.group(1)), int(m.group(2))) < (1, 8)


def _landed_state_in_air(v: np.ndarray) -> np.ndarray:
    return np.isin(v.astype(np.float64), MAV_LANDED_STATE_IN_AIR)


# (topic, field, state test), tried in order; the first topic present with samples wins.
ARMED_FIELDS: Final[tuple[tuple[str, str, _Test], ...]] = (
    ('actuator_armed', 'armed', _nonzero),
    ('vehicle_status', 'arming_state', _armed_state),
    ('STAT', 'ArmS', _armed_state),         # PX4 sdlog2
    ('STAT', 'Armed', _nonzero),            # ArduPlane
    ('mavros/state', 'armed', _nonzero),    # ROS, matched as a topic-name suffix
)
IN_AIR_FIELDS: Final[tuple[tuple[str, str, _Test], ...]] = (
    ('vehicle_land_detected', 'landed', _zero),
    ('LAND', 'Landed', _zero),              # PX4 sdlog2
    ('STAT', 'isFlying', _nonzero),         # ArduPlane
    ('EXTENDED_SYS_STATE', 'landed_state', _landed_state_in_air),
    ('mavros/extended_state', 'landed_state', _landed_state_in_air),
)


def armed_signal(log: FlightLog, end: float) -> Signal | None:
    """Armed intervals from the autopilot's own signal, or None when the log has none."""
    table = ARMED_FIELDS
    if _legacy_px4(log):
        table = tuple((topic, name, _armed_state_legacy if test is _armed_state else test)
                      for topic, name, test in ARMED_FIELDS)
    found = _fields(log, table, end)
    if found is not None:
        return found
    ta, sa = _event_stream(log, 'ARM', 'ArmState', {})
    te, se = _event_stream(log, 'EV', 'Id', {EV_ARMED: True, EV_DISARMED: False})
    tm, sm = _arming_texts(log)
    if len(ta) or len(te):
        names = (('ARM.ArmState', len(ta)), (f'EV ids {EV_ARMED}/{EV_DISARMED}', len(te)),
                 ('MSG "Arming/Disarming motors"', len(tm)))
        what = ' + '.join(name for name, count in names if count)
        t, state = np.r_[ta, te, tm], np.r_[sa, se, sm]
        t, state, note = _armed_in_a_gap(log, t, state)
        return _from_events(t, state, end), what + note
    if 'EV' in log.topics and log.parameters.get('LOG_DISARMED') == 0:
        # ArduPilot with LOG_DISARMED = 0 logs only while armed: no event, armed throughout
        return ((0.0, end),), 'LOG_DISARMED = 0 (ArduPilot logs only while armed), no arm event'
    t_auto, _ = _event_stream(log, 'EV', 'Id', {EV_AUTO_ARMED: True})
    if len(t_auto):
        return ((float(t_auto.min()), end),), f'EV id {EV_AUTO_ARMED} AUTO_ARMED, no arm event'
    return _heartbeat_armed(log, end)


def in_air_signal(log: FlightLog, end: float) -> Signal | None:
    """In-air intervals from the autopilot's own land detector, or None when the log has none."""
    found = _fields(log, IN_AIR_FIELDS, end)
    if found is not None:
        return found
    found = _events(log, 'EV', 'Id', end, {EV_NOT_LANDED: True, EV_LAND_COMPLETE: False})
    if found is None and log.source.format == 'tabular':  # a table exported with PX4's flag
        keys = [k for k in log.topics if 'landed' in log.topics.columns(k)]
        found = _fields(log, tuple((k, 'landed', _zero) for k in keys[:1]), end)
    if found is None and _copter_events(log):
        # ArduCopter starts landed and logs EV NOT_LANDED at take-off: none means no take-off
        return (), f'EV (no id {EV_NOT_LANDED} NOT_LANDED: ArduCopter saw no take-off)'
    return found


def in_air_samples(log: FlightLog) -> int | None:
    """How many samples the land-detector field that `in_air_signal` reads holds (None when
    the log has none of IN_AIR_FIELDS; its EV/tabular fallbacks are not counted)."""
    for topic, name, _ in IN_AIR_FIELDS:
        key = _topic_key(log, topic)
        if key is not None and name in log.topics.columns(key):
            t = np.asarray(log.topics.times(key), dtype=np.float64)
            if np.isfinite(t).any():
                return int(np.isfinite(t).sum())
    return None


def _copter_events(log: FlightLog) -> bool:
    """True for an ArduPilot multirotor log with an EV stream (its land detector's events)."""
    return (log.source.autopilot == 'ardupilot' and 'EV' in log.topics
            and len(log.topics.times('EV')) > 0
            and log.source.vehicle not in {'vtol', 'fixed_wing', None})


def _topic_key(log: FlightLog, name: str) -> str | None:
    if name in log.topics:
        return name
    if '/' in name:
        return next((k for k in log.topics if k.endswith(name)), None)
    return None


def _fields(log: FlightLog, table: tuple[tuple[str, str, _Test], ...], end: float,
            ) -> Signal | None:
    for topic, name, test in table:
        key = _topic_key(log, topic)
        if key is None or name not in log.topics.columns(key):
            continue
        t = log.topics.times(key)
        if not len(t):
            continue
        try:
            state = test(np.asarray(log.topics.column(key, name)))
        except (TypeError, ValueError):
            continue
        ok = np.isfinite(t)
        t, state = t[ok], state[ok]
        if not len(t):
            continue
        t = np.r_[min(0.0, float(t[0])), t[1:]]  # the first state holds back to log start
        return runs(t, state, end), f'{key}.{name}'
    return None


def _event_stream(log: FlightLog, topic: str, name: str,
                  states: dict[int, bool]) -> tuple[np.ndarray, np.ndarray]:
    """(t, state) of the events of `topic` that set a state; ARM.ArmState is its own state."""
    if topic not in log.topics or name not in log.topics.columns(topic):
        return np.empty(0), np.empty(0, dtype=bool)
    t = np.asarray(log.topics.times(topic), dtype=np.float64)
    try:
        v = np.nan_to_num(np.asarray(log.topics.column(topic, name), dtype=np.float64), nan=-1.0)
    except (TypeError, ValueError):  # a damaged column that is not numbers holds no events
        return np.empty(0), np.empty(0, dtype=bool)
    ok = np.isfinite(t)
    t, v = t[ok], v[ok]
    if not states:
        return t, v != 0
    keep = np.isin(v, list(states))
    return t[keep], np.array([states[int(x)] for x in v[keep]], dtype=bool)


def _arming_texts(log: FlightLog) -> tuple[np.ndarray, np.ndarray]:
    """(t, armed) of ArduPilot's MSG texts 'Arming motors' / 'Disarming motors' (AP_Arming)."""
    if 'MSG' not in log.topics or 'Message' not in log.topics.columns('MSG'):
        return np.empty(0), np.empty(0, dtype=bool)
    text = np.array([str(x).strip() for x in log.topics.column('MSG', 'Message').tolist()],
                    dtype=object)  # no DataFrame: `info` builds none
    keep = np.isin(text, list(ARMING_TEXTS))
    t = np.asarray(log.topics.times('MSG'), dtype=np.float64)[keep]
    return t, np.array([ARMING_TEXTS[x] for x in text[keep]], dtype=bool)


def _armed_in_a_gap(log: FlightLog, t: np.ndarray, state: np.ndarray,
                    ) -> tuple[np.ndarray, np.ndarray, str]:
    """A disarm with no arm event before it, after a logging gap: the arming was lost in the
    gap, so the vehicle is taken as armed from the end of the last gap before that disarm (not
    from the log start). Returns the events with that arm event added, and a note."""
    order = np.argsort(t, kind='stable')
    t, state = t[order], state[order]
    if not len(t) or state[0]:
        return t, state, ''
    from logtool.model.phases import logging_gaps

    before = [g for g in logging_gaps(log) if g[1] <= t[0]]
    if not before:
        return t, state, ''
    t_arm = float(before[-1][1])
    return (np.r_[t_arm, t], np.r_[True, state],
            f' (no arm event before the disarm at {t[0]:.2f} s: armed from the end of the '
            f'logging gap at {t_arm:.2f} s)')


def _from_events(t: np.ndarray, state: np.ndarray, end: float) -> Intervals:
    """Intervals of an event stream; before the first event the opposite state holds."""
    order = np.argsort(t, kind='stable')
    t, state = t[order], state[order]
    return runs(np.r_[0.0, t], np.r_[not state[0], state], end)


def _events(log: FlightLog, topic: str, name: str, end: float,
            states: dict[int, bool]) -> Signal | None:
    t, state = _event_stream(log, topic, name, states)
    if not len(t):
        return None
    what = f'{topic}.{name}' if not states else f'{topic} ids ' + '/'.join(map(str, states))
    return _from_events(t, state, end), what


def _heartbeat_armed(log: FlightLog, end: float) -> Signal | None:
    """MAVLink HEARTBEAT base_mode armed bit of the vehicle (not ground stations)."""
    for key in log.topics:
        if key.split('.')[0] != 'HEARTBEAT':
            continue
        cols = log.topics.columns(key)
        if 'base_mode' not in cols:
            continue
        t = np.asarray(log.topics.times(key), dtype=np.float64)
        keep = np.isfinite(t)
        try:
            for col, bad in (('type', MAV_TYPE_GCS), ('autopilot', MAV_AUTOPILOT_INVALID)):
                if col in cols:
                    keep &= np.asarray(log.topics.column(key, col)).astype(np.float64) != bad
            mode = np.nan_to_num(np.asarray(log.topics.column(key, 'base_mode'), np.float64))
        except (TypeError, ValueError):
            continue
        if not keep.any():
            continue
        armed = (mode[keep].astype(np.int64) & MAV_MODE_FLAG_SAFETY_ARMED) != 0
        tk = t[keep]
        return runs(np.r_[min(0.0, float(tk[0])), tk[1:]], armed, end), f'{key}.base_mode'
    return None
