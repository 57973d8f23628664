"""Parameter diff of two logs: what the user changed between the flights.

Counters the autopilot updates by itself every flight (ArduPilot STAT_*, PX4 LND_FLIGHT_T_*,
COM_FLIGHT_UUID, ...) are not user changes and are left out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

COUNTERS = ('STAT_', 'LND_FLIGHT_T', 'COM_FLIGHT_UUID', 'SYS_RESTART_TYPE', 'STAT_BOOTCNT',
            'FORMAT_VERSION', 'SYSID_SW_MREV')


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, int | float) and isinstance(b, int | float):
        return a == b or (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-6,
                                                                         abs_tol=1e-9)
    return a == b


def parameter_diff(a: Mapping[str, Any] | None,
                   b: Mapping[str, Any] | None) -> tuple[dict[str, list[Any]], int]:
    """(NAME -> [old, new] for every parameter that differs or exists in one log only,
    number of parameters both logs hold). Flight counters are left out."""
    a, b = dict(a or {}), dict(b or {})
    out: dict[str, list[Any]] = {}
    for name in sorted(set(a) | set(b)):
        if name.startswith(COUNTERS):
            continue
        old, new = a.get(name), b.get(name)
        if name in a and name in b and _same(old, new):
            continue
        out[name] = [old, new]
    return out, len(set(a) & set(b))
