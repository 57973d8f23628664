"""Faults and realism from an airframe file's [simulation] table (kept in Airframe.extra).

    [simulation]                 # every key optional; see faults.Faults and realism.Realism
    faults = ["rotor_loss:m3:10%", "motor_failure:m1@20"]
    cg_offset = [0.01, 0.0, 0.0] # m, body FRD
    added_mass = 0.2             # kg
    vibration_g = 2.0            # g at the blade-pass frequency
    vibration_gyro = 0.0         # rad/s
    frame_resonance = [70.0, 0.3]  # Hz, rad/s: a frame resonance the rate controller's gyro sees
    accel_range_g = 16.0
    battery_sag = true
    esc_compensated = false
    thr_mdl_fac = 0.7            # PX4 THR_MDL_FAC-style thrust curve
    ct_spread = 0.03             # per-rotor c_T spread (std)
    motor_delay_s = 0.005
    motor_down_ratio = 2.0
    imu_sample_rate_hz = 1000.0
    imu_average = false
    blades = 2
    ground = true
    gravity = 9.80665            # m/s^2, local gravity (9.780-9.832; default: the normal
                                 # gravity at home, else 9.80665)
    home = [47.4, 8.55, 490.0]   # deg, deg, m above sea level: the local origin, logged
                                 # as the global position

Rotor inertia is the airframe's [propulsion] J_r.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, Final

from logtool.sim.faults import FaultError, Faults, with_faults
from logtool.sim.realism import Realism

_FAULT_KEYS: Final = ('cg_offset', 'added_mass', 'vibration_g', 'vibration_gyro',
                      'frame_resonance', 'accel_range_g', 'battery_sag', 'esc_compensated')
_REALISM_KEYS: Final = tuple(f.name for f in dataclasses.fields(Realism))
_BOOL_KEYS: Final = ('battery_sag', 'esc_compensated', 'imu_average', 'ground')
_LIST_KEYS: Final = {'cg_offset': (3, 'three numbers [x, y, z] in m (body FRD)'),
                     'frame_resonance': (2, 'two numbers [Hz, rad/s]'),
                     'home': (3, 'three numbers [latitude deg, longitude deg, altitude m]')}
KEYS: Final = ('faults', *_FAULT_KEYS, *_REALISM_KEYS)


def _value(key: str, value: Any) -> Any:
    where = f'[simulation] {key}'
    if key in _BOOL_KEYS:
        if not isinstance(value, bool):
            msg = f'{where} must be true or false, got {value!r}'
            raise FaultError(msg)
        return value
    if key in _LIST_KEYS:
        n, what = _LIST_KEYS[key]
        if not isinstance(value, list) or len(value) != n \
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            msg = f'{where} must be {what}, got {value!r}'
            raise FaultError(msg)
        return tuple(float(v) for v in value)
    if key == 'blades':
        if not isinstance(value, int) or isinstance(value, bool):
            msg = f'{where} must be an integer, got {value!r}'
            raise FaultError(msg)
        return value
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        msg = f'{where} must be a finite number, got {value!r}'
        raise FaultError(msg)
    return float(value)


def settings_from_table(table: Mapping[str, Any] | None) -> tuple[Faults, Realism]:
    """Return the faults and realism of a [simulation] table (defaults when None).

    Raises:
        FaultError / RealismError: An unknown key, a wrong type or a value out of range.
    """
    if table is None:
        return Faults(), Realism()
    if not isinstance(table, Mapping):
        msg = '[simulation] must be a table'
        raise FaultError(msg)
    unknown = set(table) - set(KEYS)
    if unknown:
        msg = f'[simulation] has unknown keys {sorted(unknown)}; allowed: {list(KEYS)}'
        raise FaultError(msg)
    specs = table.get('faults', [])
    if not isinstance(specs, list) or not all(isinstance(s, str) for s in specs):
        msg = f'[simulation] faults must be a list of strings, got {specs!r}'
        raise FaultError(msg)
    faults = Faults(**{k: _value(k, table[k]) for k in _FAULT_KEYS if k in table})
    realism = Realism(**{k: _value(k, table[k]) for k in _REALISM_KEYS if k in table})
    return with_faults(faults, specs), realism


def airframe_settings(extra: Mapping[str, Any]) -> tuple[Faults, Realism]:
    """Return the faults and realism of an Airframe's extra tables ([simulation])."""
    return settings_from_table(extra.get('simulation'))
