"""JSON that is valid JSON: NaN and infinities become null, numpy values plain Python.

`json.dumps` writes the non-JSON tokens NaN / Infinity for float('nan') / float('inf');
every logtool JSON writer goes through `dumps` (or `json_safe` first) instead.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from datetime import date, datetime, time
from enum import Enum
from pathlib import PurePath
from typing import Any

import numpy as np


def json_safe(value: Any) -> Any:
    """A copy of `value` that json.dumps(..., allow_nan=False) accepts.

    Non-finite floats -> None; numpy scalars and arrays -> Python numbers and lists; tuples and
    sets -> lists; mapping keys -> str; paths, dates and enums -> str; dataclasses -> dicts.
    Anything else is turned into its str().
    """
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int | np.integer) and not isinstance(value, np.bool_):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [json_safe(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return json_safe(dataclasses.asdict(value))
    if isinstance(value, datetime | date | time):
        return value.isoformat()
    if isinstance(value, Enum):
        return json_safe(value.value)
    if isinstance(value, PurePath):
        return str(value)
    if hasattr(value, '__float__'):
        return json_safe(float(value))
    return str(value)


def dumps(value: Any, **kwargs: Any) -> str:
    """json.dumps of json_safe(value): never NaN, never a TypeError for numpy values."""
    return json.dumps(json_safe(value), allow_nan=False, **kwargs)
