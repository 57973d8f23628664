"""What every detector needs from one flight, computed once: phases, output limits, motor
commands in [floor, ceiling] units, attitude error and tilt, the rotor layout.

Conventions: time [s] from log start; angles [rad] internally, degrees only in evidence text;
body FRD (x forward, y right); motors 1-based in evidence, 0-based in arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from logtool.airframe import Airframe, Rotor
from logtool.model import FlightLog, resample

if TYPE_CHECKING:
    import pandas as pd

NOT_MULTIROTOR = ('vtol', 'fixed_wing', 'plane', 'rover', 'boat', 'submarine')
SETPOINT_STALE_S = 1.0   # an attitude setpoint older than this [s] is not the one flown


class Phases(Protocol):
    """The part of logtool.model.phases.FlightPhases the detectors use."""

    armed: tuple[tuple[float, float], ...]
    in_air: tuple[tuple[float, float], ...]
    takeoffs: tuple[float, ...]
    landings: tuple[float, ...]
    hover: tuple[tuple[float, float], ...]
    source: str

    @property
    def armed_s(self) -> float: ...

    @property
    def in_air_s(self) -> float: ...

    def in_air_mask(self, t: np.ndarray) -> np.ndarray: ...

    def armed_mask(self, t: np.ndarray) -> np.ndarray: ...

    def hover_mask(self, t: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True, slots=True)
class Limits:
    """The autopilot's real per-motor output range in [0, 1] (see logtool.model.limits)."""

    floor: np.ndarray
    ceiling: np.ndarray
    idle: np.ndarray
    source: str


def flight_phases(log: FlightLog) -> Phases:
    """The log's flight phases (FlightLog.phases, computed once by the model)."""
    phases = getattr(log, 'phases', None)
    if phases is not None:
        return phases
    from logtool.model.phases import flight_phases as compute

    return compute(log)


def output_limits(log: FlightLog, n: int) -> Limits:
    """Per-motor floor/ceiling/idle from logtool.model.limits; [0, 1] when it cannot say."""
    try:
        from logtool.model.limits import output_limits as limits_of
    except ImportError:   # the model's limits module is newer than this checkout
        limits_of = None
    lim = limits_of(log) if limits_of is not None and log.has('motor') else None
    if lim is not None and len(np.atleast_1d(lim.ceiling)) == n:
        floor = np.broadcast_to(np.asarray(lim.floor, dtype=float), (n,)).copy()
        ceiling = np.broadcast_to(np.asarray(lim.ceiling, dtype=float), (n,)).copy()
        idle = np.broadcast_to(np.asarray(getattr(lim, 'idle', lim.floor), dtype=float),
                               (n,)).copy()
        return Limits(floor, ceiling, idle, str(getattr(lim, 'source', 'output limits')))
    return Limits(np.zeros(n), np.ones(n), np.zeros(n), 'full range [0, 1] (limits unknown)')


def rotor_layout(log: FlightLog, airframe: Airframe | None, n: int) -> tuple[Rotor, ...] | None:
    """Rotor positions and spins in motor order: the airframe file's, else the log's."""
    if airframe is not None and airframe.n_rotors == n:
        return tuple(airframe.rotors)
    from identification.geometry import rotors_from_log

    rotors, _ = rotors_from_log(log.parameters, arm_length=1.0, n_motors=n)
    return tuple(rotors) if rotors is not None and len(rotors) == n else None


@dataclass
class Flight:
    """One flight's shared quantities for the detectors (lazily computed, cached).

    Attributes:
        log: The flight.
        phases: Its flight phases.
        airframe: The owner's airframe, if given (rotor layout, motor map).
    """

    log: FlightLog
    phases: Phases
    airframe: Airframe | None = None
    cache: dict[str, Any] = field(default_factory=dict)

    def loop_grid(self, sp_name: str, y_name: str) -> pd.DataFrame:
        """A loop's setpoint and response on one uniform grid (model_tracking.loop_grid),
        built once: the tracking detector and the loop tracking share it."""
        key = f'loop_grid:{sp_name}:{y_name}'
        if key not in self.cache:
            from logtool.analysis.model_tracking import loop_grid

            self.cache[key] = loop_grid(self.log, sp_name, y_name)
        return self.cache[key]

    @cached_property
    def has_motors(self) -> bool:
        """True if lift-motor commands are logged (not on a VTOL: its lift motors stop by
        design in forward flight, so their commands say nothing about a failure)."""
        if (self.log.source.vehicle or '') in NOT_MULTIROTOR:
            return False
        return self.log.has('motor') and len(self.log.channel('motor').columns) >= 1

    @cached_property
    def motor_t(self) -> np.ndarray:
        """Times [s] of the motor commands."""
        return self.log.channel('motor').index.to_numpy(dtype=np.float64)

    @cached_property
    def motor(self) -> np.ndarray:
        """Motor commands in [0, 1], shape (n, motors)."""
        return self.log.channel('motor').to_numpy(dtype=np.float64)

    @cached_property
    def limits(self) -> Limits:
        """The autopilot's real output range per motor."""
        return output_limits(self.log, self.motor.shape[1])

    @cached_property
    def live(self) -> np.ndarray:
        """Motors whose output moved while armed (an unused all-zero output is not live)."""
        armed = self.phases.armed_mask(self.motor_t) if self.phases.armed else \
            np.ones(len(self.motor_t), bool)
        m = self.motor[armed] if armed.any() else self.motor
        top = np.max(np.where(np.isfinite(m), m, -np.inf), axis=0, initial=-np.inf)
        return top > np.maximum(self.limits.floor, 0.0) + 0.02

    @cached_property
    def unit(self) -> np.ndarray:
        """Commands scaled to the real range: 0 at the floor, 1 at the ceiling."""
        lim = self.limits
        return (self.motor - lim.floor) / np.maximum(lim.ceiling - lim.floor, 1e-6)

    @cached_property
    def motor_in_air(self) -> np.ndarray:
        """In-air mask on the motor times."""
        return self.phases.in_air_mask(self.motor_t)

    @cached_property
    def rotors(self) -> tuple[Rotor, ...] | None:
        """Rotor layout in motor order, or None when unknown."""
        return rotor_layout(self.log, self.airframe, self.motor.shape[1])

    @cached_property
    def attitude_t(self) -> np.ndarray:
        """Times [s] of the attitude estimate (euler channel)."""
        return self.log.channel('euler').index.to_numpy(dtype=np.float64) \
            if self.log.has('euler') else np.empty(0)

    @cached_property
    def euler(self) -> np.ndarray:
        """Roll, pitch, yaw [rad], shape (n, 3) on attitude_t."""
        return self.log.channel('euler')[['roll', 'pitch', 'yaw']].to_numpy(dtype=np.float64) \
            if self.log.has('euler') else np.empty((0, 3))

    @cached_property
    def euler_sp(self) -> np.ndarray | None:
        """Attitude setpoint [rad] held onto attitude_t (zero-order hold), or None. NaN where
        the last setpoint is older than SETPOINT_STALE_S (or 5 of its periods): a rate mode
        (PX4 Acro publishes no attitude setpoint) must not be read against a stale one."""
        if not (self.log.has('euler_setpoint') and len(self.attitude_t)):
            return None
        sp = self.log.channel('euler_setpoint')[['roll', 'pitch', 'yaw']]
        held = np.array(resample(sp, self.attitude_t, method='previous'), dtype=np.float64)
        ts = sp.index.to_numpy(dtype=np.float64)
        if len(ts) > 1:
            stale = max(SETPOINT_STALE_S, 5.0 * float(np.median(np.diff(ts))))
            k = np.searchsorted(ts, self.attitude_t, side='right') - 1
            age = self.attitude_t - ts[np.clip(k, 0, len(ts) - 1)]
            held[(k < 0) | (age > stale)] = np.nan
        return held

    @cached_property
    def tilt(self) -> np.ndarray:
        """Angle [rad] between body z and world down, on attitude_t."""
        if self.log.has('attitude') and len(self.attitude_t):
            q = resample(self.log.channel('attitude'), self.attitude_t).to_numpy()
            x, y = q[:, 1], q[:, 2]
            norm = np.sum(q**2, axis=1)
            c = 1.0 - 2.0 * (x**2 + y**2) / np.where(norm > 0, norm, np.nan)
            return np.arccos(np.clip(c, -1.0, 1.0))
        roll, pitch = self.euler[:, 0], self.euler[:, 1]
        return np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0))

    @cached_property
    def tilt_sp(self) -> np.ndarray | None:
        """Commanded tilt [rad] on attitude_t, or None."""
        sp = self.euler_sp
        if sp is None:
            return None
        return np.arccos(np.clip(np.cos(sp[:, 0]) * np.cos(sp[:, 1]), -1.0, 1.0))

    @cached_property
    def attitude_error(self) -> np.ndarray | None:
        """Roll and pitch error [rad] setpoint minus estimate, shape (n, 2), or None."""
        sp = self.euler_sp
        if sp is None:
            return None
        err = sp[:, :2] - self.euler[:, :2]
        return (err + np.pi) % (2 * np.pi) - np.pi

    @cached_property
    def attitude_in_air(self) -> np.ndarray:
        """In-air mask on attitude_t."""
        return self.phases.in_air_mask(self.attitude_t)


def unmapped(log: FlightLog) -> str | None:
    """Why a tabular log has no canonical channels (no mapping file), else None."""
    if str(getattr(log.source, 'format', '')) != 'tabular' or log.channels:
        return None
    how = ('no mapping file' if not log.metadata.get('mapping') else
           'the mapping file maps no column')
    guessed = any(i.kind == 'time_unit' for i in log.issues)
    return (f'the table\'s columns are not mapped to channels ({how}'
            + ('; the time column was guessed' if guessed else '') + ')')


def sustained(t: np.ndarray, cond: np.ndarray, min_s: float,
              bridge_s: float = 0.0) -> list[tuple[float, float]]:
    """Spans (t0, t1) [s] where `cond` holds for at least `min_s`, counting interruptions
    shorter than `bridge_s` as held (a tumbling vehicle passes a limit and back)."""
    cond = np.asarray(cond, dtype=bool)
    if not cond.any():
        return []
    edges = np.diff(np.r_[0, cond.astype(np.int8), 0])
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    spans: list[list[float]] = []
    for a, b in zip(starts, stops, strict=True):
        if spans and t[a] - spans[-1][1] <= bridge_s:
            spans[-1][1] = float(t[b])
        else:
            spans.append([float(t[a]), float(t[b])])
    return [(a, b) for a, b in spans if b - a >= min_s]


def deg(rad: float) -> float:
    """Radians to degrees as a plain float."""
    return float(np.degrees(rad))
