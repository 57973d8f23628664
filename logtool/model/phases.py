"""Flight phases: when the vehicle was armed, in the air, taking off, landing and hovering.

The autopilot's own signals come first (logtool.model.phase_signals: PX4 land detector and arming
state, ArduPilot ARM/EV events, MAVLink HEARTBEAT/EXTENDED_SYS_STATE, mavros state); only a log
without them falls back to physics (logtool.model.phase_physics: thrust, altitude). Logging gaps
longer than GAP_S are never armed or in-air time: nothing is known about them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from logtool.model import intervals as iv
from logtool.model.intervals import Intervals
from logtool.model.phase_physics import hover_segments, in_air_from_physics, motors_running
from logtool.model.phase_signals import armed_signal, in_air_samples, in_air_signal
from logtool.model.timebase import percentile

if TYPE_CHECKING:
    from logtool.model.flightlog import FlightLog

GAP_S: Final = 1.0  # a logging gap longer than this [s] is never in-air time
EDGE_S: Final = 0.5  # a take-off/landing within this [s] of the log's ends is not in the log
SPARSE_LAND_SAMPLES: Final = 3  # a land detector logged fewer times cannot show a landing
TUMBLE_S: Final = 2.0  # physics in-air spans this close [s] are one flight (a tumble, a bounce)


@dataclass(frozen=True, slots=True)
class FlightPhases:
    """When the vehicle was armed and in the air, as closed intervals [s from log start].

    Attributes:
        armed: Armed intervals (t0, t1), sorted, disjoint.
        in_air: In-air intervals (always inside `armed` when the log has an armed signal).
        takeoffs: Take-off times [s] that the log contains (an in-air edge not at a log end).
        landings: Landing times [s] that the log contains.
        hover: Steady-hover segments inside `in_air` (low rates, low velocity, steady thrust).
        source: Which signals gave `armed` and `in_air`, for people.
        known: False when the log has no signal to tell the in-air time from (then `in_air` is
            empty and analyses use the whole log, saying so).
        gaps: Logging gaps longer than GAP_S, excluded from `armed` and `in_air`.
    """

    armed: Intervals = ()
    in_air: Intervals = ()
    takeoffs: tuple[float, ...] = ()
    landings: tuple[float, ...] = ()
    hover: Intervals = ()
    source: str = ''
    known: bool = True
    gaps: Intervals = ()

    @property
    def armed_s(self) -> float:
        """Total armed time [s]."""
        return iv.total(self.armed)

    @property
    def in_air_s(self) -> float:
        """Total time in the air [s]."""
        return iv.total(self.in_air)

    @property
    def flew(self) -> bool:
        """True if the log holds any in-air time."""
        return bool(self.in_air)

    def in_air_mask(self, t: np.ndarray) -> np.ndarray:
        """Boolean mask of samples at times t [s] that lie in the air."""
        return iv.mask(self.in_air, t)

    def armed_mask(self, t: np.ndarray) -> np.ndarray:
        """Boolean mask of samples at times t [s] that lie in an armed interval."""
        return iv.mask(self.armed, t)

    def hover_mask(self, t: np.ndarray) -> np.ndarray:
        """Boolean mask of samples at times t [s] that lie in a steady-hover segment."""
        return iv.mask(self.hover, t)

    def analysis_mask(self, t: np.ndarray) -> np.ndarray:
        """In-air mask, or all True when in-air time is not determinable (`known` False)."""
        return self.in_air_mask(t) if self.known else np.ones(np.shape(t), dtype=bool)

    def summary(self) -> dict[str, Any]:
        """JSON-safe {'armed_s', 'in_air_s', 'in_air': [[t0, t1], ...]} for `info --json`."""
        return {'armed_s': round(self.armed_s, 3), 'in_air_s': round(self.in_air_s, 3),
                'in_air': [[round(a, 3), round(b, 3)] for a, b in self.in_air]}


def logging_gaps(log: FlightLog, max_gap_s: float = GAP_S) -> Intervals:
    """Spans longer than `max_gap_s` [s] in which the flight data has no sample.

    The flight data are the canonical channels (all topics for a log without any). A stream
    covers the time between two of its samples up to max(max_gap_s, 3 x its 95th-percentile
    sample interval) apart. Streams at 2 Hz or faster decide; only a log without any (bursty
    telemetry) uses its slower ones.
    """
    streams = ([log.channels.times(name) for name in log.channels if name != 'mode']
               or [log.topics.times(key) for key in log.topics])
    spans: list[tuple[np.ndarray, float]] = []
    for t in streams:
        t = np.asarray(t, dtype=np.float64)
        t = t[np.isfinite(t)]
        if len(t) >= 10:
            spans.append((t, percentile(np.diff(t), 95)))
    fast = [s for s in spans if s[1] <= max_gap_s / 2]
    covered: list[tuple[float, float]] = []
    for t, p95 in fast or spans:
        cut = np.flatnonzero(np.diff(t) > max(max_gap_s, 3.0 * p95))
        starts = np.r_[t[0], t[cut + 1]]
        ends = np.r_[t[cut], t[-1]]
        covered.extend(zip(starts.tolist(), ends.tolist(), strict=True))
    if not covered:
        return ()
    holes = iv.complement(iv.normalise(covered), 0.0, log.duration)
    return tuple(h for h in holes if h[1] - h[0] > max_gap_s)


def flight_phases(log: FlightLog) -> FlightPhases:
    """Compute the flight phases of a log (use `FlightLog.phases`, which caches this)."""
    end = log.duration
    gaps = logging_gaps(log)
    armed_sig = armed_signal(log, end)
    air_sig = in_air_signal(log, end)
    sources = []
    if armed_sig is not None:
        sources.append(f'armed: {armed_sig[1]}')
    sparse = air_sig is not None and \
        (in_air_samples(log) or SPARSE_LAND_SAMPLES) < SPARSE_LAND_SAMPLES
    if air_sig is None or sparse:
        guard = armed_sig[0] if armed_sig is not None else motors_running(log, end)
        air_sig = in_air_from_physics(log, end, guard) if air_sig is None else \
            _with_physics(log, end, guard, air_sig)
    if air_sig is not None:
        sources.append(f'in air: {air_sig[1]}')
    if air_sig is None:
        armed = armed_sig[0] if armed_sig is not None else ()
        return FlightPhases(armed=iv.subtract(armed, gaps), source='; '.join(sources) or 'none',
                            known=armed_sig is not None and not armed, gaps=gaps)
    raw_air = air_sig[0]
    if armed_sig is not None:
        raw_air = iv.intersect(raw_air, armed_sig[0])
        armed = armed_sig[0]
    else:
        armed = raw_air
        sources.append('armed: taken as the in-air time (no arming signal)')
    takeoffs = tuple(a for a, _ in raw_air if a > EDGE_S)
    landings = tuple(b for _, b in raw_air if b < end - EDGE_S)
    in_air = iv.subtract(raw_air, gaps)
    return FlightPhases(armed=iv.subtract(armed, gaps), in_air=in_air, takeoffs=takeoffs,
                        landings=landings, hover=hover_segments(log, in_air),
                        source='; '.join(sources), known=True, gaps=gaps)


def _with_physics(log: FlightLog, end: float, guard: Intervals | None,
                  air_sig: tuple[Intervals, str]) -> tuple[Intervals, str]:
    """A land detector logged only once or twice, cut by physics: motors at idle and no height
    change end the in-air time it would otherwise hold to the log's end (an sdlog2 LAND record
    is written on change, so a crash that ends with motors off may never be logged)."""
    phys = in_air_from_physics(log, end, guard)
    if phys is None:
        return air_sig
    spans = iv.bridge(phys[0], TUMBLE_S)
    return (iv.intersect(air_sig[0], spans),
            f'{air_sig[1]} (logged under {SPARSE_LAND_SAMPLES} times) cut by {phys[1]}')
