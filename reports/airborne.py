"""The in-air scope of the report's analyses: which samples count, and one line that says so.

Every analysis section uses the in-air time of `FlightLog.phases` (the autopilot's own land
detector first); where a log cannot tell its in-air time the whole log is analysed and the
sections say that instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from logtool.model import FlightLog


@dataclass(frozen=True, slots=True)
class Scope:
    """Which samples the analyses use.

    Attributes:
        note: One line for the section: what was analysed and why.
        usable: False when the log holds no in-air time to analyse (never armed, never left
            the ground); `note` then says which.
        whole_log: True when in-air time is not determinable and the whole log is used.
    """

    note: str
    usable: bool
    whole_log: bool


def scope(log: FlightLog) -> Scope:
    """The in-air scope of a log, with its one-line explanation."""
    ph = log.phases
    if not ph.known:
        return Scope('In-air time is not determinable (no land detector, arming signal, thrust '
                     'or height in the log): the whole log is analysed.', True, True)
    if not ph.armed:
        return Scope('The vehicle was never armed in this log: there is no flight to analyse.',
                     False, False)
    if not ph.in_air:
        return Scope(f'The vehicle was armed ({ph.armed_s:.1f} s) but never left the ground in '
                     'this log: there is no flight to analyse.', False, False)
    spans = ', '.join(f'{a:.1f}-{b:.1f} s' for a, b in ph.in_air[:4])
    more = f' and {len(ph.in_air) - 4} more' if len(ph.in_air) > 4 else ''
    return Scope(f'In-air data only: {ph.in_air_s:.1f} s in the air ({spans}{more}; '
                 f'{ph.source}).', True, False)


def in_air(log: FlightLog, t: np.ndarray) -> np.ndarray:
    """Mask of the samples at times t [s] the analyses use (all True if not determinable)."""
    return log.phases.analysis_mask(np.asarray(t, dtype=np.float64))


def missing_channels(log: FlightLog, what: str) -> str:
    """A section's missing line: `what` (e.g. 'no gyro channel'), or on a table whose columns
    are not mapped to channels, that and how to give the mapping."""
    from logtool.analysis.context import unmapped

    why = unmapped(log)
    if why is None:
        return what
    return (f'{why}: give the channel mapping with --mapping FILE (a TOML that maps the '
            'table\'s columns to logtool\'s channels) to analyse it')


def shade(ax: object, log: FlightLog, *, armed: bool = False) -> None:
    """Shade the in-air (and optionally armed) intervals on a time axis."""
    ph = log.phases
    if armed:
        for a, b in ph.armed:
            ax.axvspan(a, b, color='#ff7f0e', alpha=0.10, lw=0)
    for a, b in ph.in_air:
        ax.axvspan(a, b, color='#2ca02c', alpha=0.15, lw=0)
