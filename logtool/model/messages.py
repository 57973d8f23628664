"""The canonical `messages` channel: the autopilot's own text messages and events.

One DataFrame indexed by 't' [s from log start] with columns `severity` (one of SEVERITIES),
`source` (where the line came from: 'logged_message', 'event', 'MSG', 'ERR', 'EV', 'STATUSTEXT',
'rosout', ...) and `text`. Mode changes stay in the `mode` channel.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np
import pandas as pd

# syslog order, as PX4 log levels and MAVLink MAV_SEVERITY use it: 0 = emergency ... 7 = debug
SEVERITIES: Final = ('emergency', 'alert', 'critical', 'error', 'warning', 'notice', 'info',
                     'debug')
COLUMNS: Final = ('severity', 'source', 'text')
_RANK: Final = {name: i for i, name in enumerate(SEVERITIES)}


def severity_rank(severity: str) -> int:
    """Return 0 (emergency) .. 7 (debug) for a severity name; unknown names rank as info."""
    return _RANK.get(severity, _RANK['info'])


def syslog_severity(levels: np.ndarray | Sequence[int]) -> np.ndarray:
    """Map syslog levels 0..7 (PX4, MAVLink) to severity names; out of range -> 'info'."""
    lv = np.asarray(levels, dtype=np.int64)
    names = np.array(SEVERITIES, dtype=object)
    return np.where((lv >= 0) & (lv < 8), names[np.clip(lv, 0, 7)], 'info').astype(object)


def make_messages(t: np.ndarray | Sequence[float], severity: np.ndarray | Sequence[str] | str,
                  source: np.ndarray | Sequence[str] | str,
                  text: np.ndarray | Sequence[str]) -> pd.DataFrame:
    """Build a `messages` frame, sorted in time (stable), rows with a NaN time dropped.

    Args:
        t: Time [s] from log start, shape (n,).
        severity: A name of SEVERITIES per row, or one for all rows.
        source: Origin per row, or one for all rows.
        text: The message text per row.
    """
    t = np.asarray(t, dtype=np.float64)
    n = len(t)

    def column(v: np.ndarray | Sequence[str] | str) -> np.ndarray:
        return np.full(n, v, dtype=object) if isinstance(v, str) else np.asarray(v, dtype=object)

    frame = pd.DataFrame({'severity': column(severity), 'source': column(source),
                          'text': column(text)}, index=pd.Index(t, name='t'))
    keep = np.isfinite(t)
    if not keep.all():
        frame = frame[keep]
    return frame.sort_index(kind='stable')


def empty_messages() -> pd.DataFrame:
    """Return an empty `messages` frame."""
    return make_messages([], [], [], [])


def merge_messages(*frames: pd.DataFrame) -> pd.DataFrame:
    """Concatenate message frames in time order (stable)."""
    parts = [f for f in frames if len(f)]
    if not parts:
        return empty_messages()
    return pd.concat(parts).sort_index(kind='stable')
