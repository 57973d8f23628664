"""The canonical `messages` channel: the autopilot's own text messages and events.

One DataFrame indexed by 't' [s from log start] with columns `severity` (one of SEVERITIES),
`source` (where the line came from: 'logged_message', 'event', 'MSG', 'ERR', 'EV', 'STATUSTEXT',
'rosout', ...) and `text`. Mode changes stay in the `mode` channel.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Final

import numpy as np

if TYPE_CHECKING:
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


@dataclass(frozen=True, slots=True)
class RawMessages:
    """The `messages` channel as numpy arrays, before any DataFrame is built.

    Attributes:
        t: Time [s] from log start, finite, ascending (stable), shape (n,).
        severity, source, text: Object arrays, shape (n,).
    """

    t: np.ndarray
    severity: np.ndarray
    source: np.ndarray
    text: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    def select(self, rows: np.ndarray) -> RawMessages:
        """The rows where the boolean mask `rows` is True."""
        return RawMessages(self.t[rows], self.severity[rows], self.source[rows], self.text[rows])

    def frame(self) -> pd.DataFrame:
        """The messages as a DataFrame indexed by 't' (what make_messages returns)."""
        import pandas as pd

        return pd.DataFrame({'severity': self.severity, 'source': self.source,
                             'text': self.text}, index=pd.Index(self.t, name='t'))


def message_arrays(t: np.ndarray | Sequence[float], severity: np.ndarray | Sequence[str] | str,
                   source: np.ndarray | Sequence[str] | str,
                   text: np.ndarray | Sequence[str]) -> RawMessages:
    """Hold messages as numpy arrays, sorted in time (stable), rows with a NaN time dropped.

    Args: as make_messages.
    """
    t = np.asarray(t, dtype=np.float64)
    n = len(t)

    def column(v: np.ndarray | Sequence[str] | str) -> np.ndarray:
        return np.full(n, v, dtype=object) if isinstance(v, str) else np.asarray(v, dtype=object)

    rows = RawMessages(t, column(severity), column(source), column(text))
    keep = np.isfinite(t)
    if not keep.all():
        rows = rows.select(keep)
    if np.all(rows.t[1:] >= rows.t[:-1]):
        return rows
    return rows.select(np.argsort(rows.t, kind='stable'))


def merge_message_arrays(*parts: RawMessages) -> RawMessages:
    """Concatenate RawMessages in time order (stable), as merge_messages does frames."""
    parts = tuple(p for p in parts if len(p))
    if len(parts) == 1:
        return parts[0]
    if not parts:
        return message_arrays([], [], [], [])
    joined = RawMessages(*(np.concatenate([getattr(p, f) for p in parts])
                           for f in ('t', 'severity', 'source', 'text')))
    return joined.select(np.argsort(joined.t, kind='stable'))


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
    return message_arrays(t, severity, source, text).frame()


def empty_messages() -> pd.DataFrame:
    """Return an empty `messages` frame."""
    return make_messages([], [], [], [])


def merge_messages(*frames: pd.DataFrame) -> pd.DataFrame:
    """Concatenate message frames in time order (stable)."""
    parts = [f for f in frames if len(f)]
    if not parts:
        return empty_messages()
    import pandas as pd

    return pd.concat(parts).sort_index(kind='stable')
