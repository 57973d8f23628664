"""Autopilot parameter values read defensively (stdlib only: every layer may use it)."""

from __future__ import annotations

import math
from collections.abc import Mapping


def param_int(params: Mapping[str, float | int | str], name: str) -> int | None:
    """Return an integer parameter, or None if absent, text, non-finite or out of range."""
    value = params.get(name)
    if isinstance(value, str) or value is None:
        return None
    value = float(value)
    return int(value) if math.isfinite(value) and abs(value) < 1e6 else None
