"""ArduPilot DataFlash MSG, ERR and EV records as the canonical `messages`, and decoded events.

Tables from ArduPilot's AP_Logger (LogStructure.h / AP_Logger.h: `LogEvent`, `LogErrorSubsystem`,
`LogErrorCode`; older Copter defines.h DATA_* ids for the same events). An ERR record is
(Subsys, ECode); what ECode means depends on the subsystem: 0 is "resolved" for most, the
FLIGHT_MODE code is the mode number that could not be entered, the EKF_PRIMARY code is the new
primary core.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Final

import numpy as np

from logtool.model.messages import RawMessages, merge_message_arrays, message_arrays
from logtool.model.topics import Topics

if TYPE_CHECKING:
    import pandas as pd

EVENTS: Final[dict[int, str]] = {
    7: 'AP_STATE', 8: 'SYSTEM_TIME_SET', 9: 'INIT_SIMPLE_BEARING', 10: 'ARMED', 11: 'DISARMED',
    15: 'AUTO_ARMED', 17: 'LAND_COMPLETE_MAYBE', 18: 'LAND_COMPLETE', 19: 'LOST_GPS',
    21: 'FLIP_START', 22: 'FLIP_END', 25: 'SET_HOME', 26: 'SET_SIMPLE_ON', 27: 'SET_SIMPLE_OFF',
    28: 'NOT_LANDED', 29: 'SET_SUPERSIMPLE_ON', 30: 'AUTOTUNE_INITIALISED', 31: 'AUTOTUNE_OFF',
    32: 'AUTOTUNE_RESTART', 33: 'AUTOTUNE_SUCCESS', 34: 'AUTOTUNE_FAILED',
    35: 'AUTOTUNE_REACHED_LIMIT', 36: 'AUTOTUNE_PILOT_TESTING', 37: 'AUTOTUNE_SAVEDGAINS',
    38: 'SAVE_TRIM', 39: 'SAVEWP_ADD_WP', 41: 'FENCE_ENABLE', 42: 'FENCE_DISABLE',
    43: 'ACRO_TRAINER_OFF', 44: 'ACRO_TRAINER_LEVELING', 45: 'ACRO_TRAINER_LIMITED',
    46: 'GRIPPER_GRAB', 47: 'GRIPPER_RELEASE', 49: 'PARACHUTE_DISABLED', 50: 'PARACHUTE_ENABLED',
    51: 'PARACHUTE_RELEASED', 52: 'LANDING_GEAR_DEPLOYED', 53: 'LANDING_GEAR_RETRACTED',
    54: 'MOTORS_EMERGENCY_STOPPED', 55: 'MOTORS_EMERGENCY_STOP_CLEARED',
    56: 'MOTORS_INTERLOCK_DISABLED', 57: 'MOTORS_INTERLOCK_ENABLED', 58: 'ROTOR_RUNUP_COMPLETE',
    59: 'ROTOR_SPEED_BELOW_CRITICAL', 60: 'EKF_ALT_RESET', 61: 'LAND_CANCELLED_BY_PILOT',
    62: 'EKF_YAW_RESET', 63: 'AVOIDANCE_ADSB_ENABLE', 64: 'AVOIDANCE_ADSB_DISABLE',
    65: 'AVOIDANCE_PROXIMITY_ENABLE', 66: 'AVOIDANCE_PROXIMITY_DISABLE',
    67: 'GPS_PRIMARY_CHANGED', 68: 'WINCH_RELAXED', 69: 'WINCH_LENGTH_CONTROL',
    70: 'WINCH_RATE_CONTROL', 71: 'ZIGZAG_STORE_A', 72: 'ZIGZAG_STORE_B', 73: 'LAND_REPO_ACTIVE',
    74: 'STANDBY_ENABLE', 75: 'STANDBY_DISABLE', 76: 'FENCE_ALT_MAX_ENABLE',
    77: 'FENCE_ALT_MAX_DISABLE', 78: 'FENCE_CIRCLE_ENABLE', 79: 'FENCE_CIRCLE_DISABLE',
    80: 'FENCE_ALT_MIN_ENABLE', 81: 'FENCE_ALT_MIN_DISABLE', 82: 'FENCE_POLYGON_ENABLE',
    83: 'FENCE_POLYGON_DISABLE', 85: 'EK3_SOURCES_SET_TO_PRIMARY',
    86: 'EK3_SOURCES_SET_TO_SECONDARY', 87: 'EK3_SOURCES_SET_TO_TERTIARY',
    90: 'AIRSPEED_PRIMARY_CHANGED', 163: 'SURFACED', 164: 'NOT_SURFACED', 165: 'BOTTOM_REACHED',
    166: 'NOT_BOTTOMED'}
EVENT_IDS: Final[dict[str, int]] = {name: i for i, name in EVENTS.items()}
_EVENT_SEVERITY: Final = {'LOST_GPS': 'warning', 'MOTORS_EMERGENCY_STOPPED': 'warning',
                          'PARACHUTE_RELEASED': 'critical', 'ROTOR_SPEED_BELOW_CRITICAL': 'warning',
                          'AUTOTUNE_FAILED': 'warning', 'EKF_ALT_RESET': 'notice',
                          'EKF_YAW_RESET': 'notice', 'ARMED': 'notice', 'DISARMED': 'notice'}

ERROR_SUBSYSTEMS: Final[dict[int, str]] = {
    1: 'MAIN', 2: 'RADIO', 3: 'COMPASS', 4: 'OPTFLOW', 5: 'FAILSAFE_RADIO', 6: 'FAILSAFE_BATT',
    7: 'FAILSAFE_GPS', 8: 'FAILSAFE_GCS', 9: 'FAILSAFE_FENCE', 10: 'FLIGHT_MODE', 11: 'GPS',
    12: 'CRASH_CHECK', 13: 'FLIP', 14: 'AUTOTUNE', 15: 'PARACHUTES', 16: 'EKFCHECK',
    17: 'FAILSAFE_EKFINAV', 18: 'BARO', 19: 'CPU', 20: 'FAILSAFE_ADSB', 21: 'TERRAIN',
    22: 'NAVIGATION', 23: 'FAILSAFE_TERRAIN', 24: 'EKF_PRIMARY', 25: 'THRUST_LOSS_CHECK',
    26: 'FAILSAFE_SENSORS', 27: 'FAILSAFE_LEAK', 28: 'PILOT_INPUT', 29: 'FAILSAFE_VIBE',
    30: 'INTERNAL_ERROR', 31: 'FAILSAFE_DEADRECKON'}
# Subsystem-specific codes (LogErrorCode); codes not listed fall back to _GENERAL_CODES.
_ERROR_CODES: Final[dict[str, dict[int, str]]] = {
    'MAIN': {1: 'INS_DELAY'},
    'RADIO': {0: 'ERROR_RESOLVED', 2: 'LATE_FRAME'},
    'CRASH_CHECK': {1: 'CRASH', 2: 'LOSS_OF_CONTROL'},
    'FLIP': {2: 'ABANDONED'},
    'TERRAIN': {2: 'MISSING_TERRAIN_DATA'},
    'NAVIGATION': {2: 'FAILED_TO_SET_DESTINATION', 3: 'RESTARTED_RTL', 4: 'FAILED_CIRCLE_INIT',
                   5: 'DEST_OUTSIDE_FENCE', 6: 'RTL_MISSING_RNGFND'},
    'INTERNAL_ERROR': {1: 'INTERNAL_ERRORS_DETECTED'},
    'PARACHUTES': {2: 'TOO_LOW', 3: 'LANDED'},
    'EKFCHECK': {0: 'VARIANCE_CLEARED', 2: 'BAD_VARIANCE'},
    'BARO': {2: 'GLITCH', 3: 'BAD_DEPTH'},
    'GPS': {2: 'GLITCH'},
}
_GENERAL_CODES: Final = {0: 'ERROR_RESOLVED', 1: 'FAILED_TO_INITIALISE', 4: 'UNHEALTHY'}
_FAILSAFE_CODES: Final = {0: 'FAILSAFE_RESOLVED', 1: 'FAILSAFE_OCCURRED'}
_CRITICAL_SUBSYSTEMS: Final = frozenset({'CRASH_CHECK', 'THRUST_LOSS_CHECK', 'PARACHUTES'})

_COLUMNS: Final = ('id', 'name')
_ERROR_COLUMNS: Final = ('subsystem', 'code', 'subsystem_name', 'code_name', 'severity', 'text')


def error_code_name(subsystem: str, code: int, modes: Mapping[int, str] | None = None) -> str:
    """Return the word for one ERR code of `subsystem` (e.g. 'FAILSAFE_OCCURRED')."""
    if subsystem == 'FLIGHT_MODE':
        return f'MODE_CHANGE_FAILED({(modes or {}).get(code, f"mode {code}")})'
    if subsystem == 'EKF_PRIMARY':
        return f'PRIMARY_CORE_{code}'
    if subsystem.startswith('FAILSAFE_') or subsystem in {'THRUST_LOSS_CHECK'}:
        return _FAILSAFE_CODES.get(code, f'CODE_{code}')
    specific = _ERROR_CODES.get(subsystem, {})
    return specific.get(code, _GENERAL_CODES.get(code, f'CODE_{code}'))


def _error_severity(subsystem: str, code: int) -> str:
    if subsystem == 'EKF_PRIMARY' or subsystem == 'FLIGHT_MODE':
        return 'warning'
    if code == 0:  # ERROR_RESOLVED / FAILSAFE_RESOLVED / VARIANCE_CLEARED
        return 'notice'
    return 'critical' if subsystem in _CRITICAL_SUBSYSTEMS else 'error'


def decode_events(ev: pd.DataFrame | None) -> pd.DataFrame:
    """Return the EV records as a frame indexed by t [s]: `id` (int) and `name` (LogEvent)."""
    import pandas as pd

    if ev is None or 'Id' not in ev or not len(ev):
        return pd.DataFrame({c: [] for c in _COLUMNS}, index=pd.Index([], name='t', dtype=float))
    ids, names = _event_names(ev['Id'].to_numpy())
    return pd.DataFrame({'id': ids, 'name': names}, index=pd.Index(ev.index.to_numpy(), name='t'))


def _event_names(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ids, LogEvent names) of an EV Id column."""
    ids = _int_values(values)
    return ids, np.array([EVENTS.get(i, f'EVENT_{i}') for i in ids.tolist()], dtype=object)


def decode_errors(err: pd.DataFrame | None, modes: Mapping[int, str] | None = None,
                  ) -> pd.DataFrame:
    """Return the ERR records decoded, indexed by t [s].

    Columns: subsystem, code (ints as logged), subsystem_name, code_name (LogErrorSubsystem and
    LogErrorCode words), severity (a messages severity) and text ('FAILSAFE_RADIO:
    FAILSAFE_OCCURRED'). `modes` names the flight-mode numbers of FLIGHT_MODE errors.
    """
    import pandas as pd

    if err is None or 'Subsys' not in err or 'ECode' not in err or not len(err):
        return pd.DataFrame({c: [] for c in _ERROR_COLUMNS},
                            index=pd.Index([], name='t', dtype=float))
    columns = _error_columns(err['Subsys'].to_numpy(), err['ECode'].to_numpy(), modes)
    return pd.DataFrame(columns, index=pd.Index(err.index.to_numpy(), name='t'))


def _error_columns(subsys: np.ndarray, ecode: np.ndarray, modes: Mapping[int, str] | None,
                   ) -> dict[str, np.ndarray]:
    """The columns of decode_errors (_ERROR_COLUMNS) from the ERR Subsys and ECode values."""
    sub, code = _int_values(subsys), _int_values(ecode)
    pairs = {(s, c) for s, c in zip(sub.tolist(), code.tolist(), strict=True)}
    words = {}
    for s, c in pairs:  # a handful of distinct pairs per log
        s_name = ERROR_SUBSYSTEMS.get(s, f'SUBSYSTEM_{s}')
        c_name = error_code_name(s_name, c, modes)
        words[s, c] = (s_name, c_name, _error_severity(s_name, c), f'{s_name}: {c_name}')
    rows = [words[s, c] for s, c in zip(sub.tolist(), code.tolist(), strict=True)]
    columns = {'subsystem': sub, 'code': code}
    for k, name in enumerate(_ERROR_COLUMNS[2:]):
        columns[name] = np.array([r[k] for r in rows], dtype=object)
    return columns


def _int_values(values: np.ndarray) -> np.ndarray:
    """Integers of an id column; damaged (non-finite or text) values become -1."""
    if values.dtype.kind in 'iu':
        return values.astype(np.int64)
    import pandas as pd  # only a damaged column that is not integers

    v = pd.to_numeric(pd.Series(values), errors='coerce').to_numpy(np.float64)
    ok = np.isfinite(v) & (np.abs(v) < 2**31)
    return np.where(ok, v, -1).astype(np.int64)


def _has(topics: Topics, key: str, *columns: str) -> bool:
    """True if topic `key` has samples and all of `columns`."""
    return (key in topics and len(topics.times(key)) > 0
            and all(c in topics.columns(key) for c in columns))


def dataflash_messages(topics: Topics, modes: Mapping[int, str] | None = None) -> RawMessages:
    """Return the `messages` of a DataFlash log (numpy arrays).

    messages merges MSG text (severity 'info': DataFlash MSG records none), ERR (decoded, see
    decode_errors) and EV (text = the LogEvent name) with sources 'MSG', 'ERR', 'EV'; one row per
    record, so the counts equal pymavlink's counts of those records. The decoded EV and ERR
    rows as frames are `decode_events(topics.get('EV'))` and `decode_errors(topics.get('ERR'),
    modes)`.
    """
    parts = []
    if 'MSG' in topics and 'Message' in topics.columns('MSG'):
        parts.append(message_arrays(topics.times('MSG'), 'info', 'MSG', np.asarray(
            topics.column('MSG', 'Message'), dtype=object)))
    if _has(topics, 'ERR', 'Subsys', 'ECode'):
        errors = _error_columns(topics.column('ERR', 'Subsys'), topics.column('ERR', 'ECode'),
                                modes)
        parts.append(message_arrays(topics.times('ERR'), errors['severity'], 'ERR',
                                    errors['text']))
    if _has(topics, 'EV', 'Id'):
        _, names = _event_names(topics.column('EV', 'Id'))
        severity = [_EVENT_SEVERITY.get(n, 'info') for n in names.tolist()]
        parts.append(message_arrays(topics.times('EV'), severity, 'EV', names))
    return merge_message_arrays(*parts)
