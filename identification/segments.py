"""Usable segments of a flight: in air, not saturated, RPM present, hover, vertical, excited.

Excited = doublets and chirps (attitude manoeuvres), found from the angular acceleration.

Each mask is a boolean array on the FlightSignals grid. `Segment` runs (start, end) are what a
report lists, and what each parameter names as the data that fed it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from identification.signals import FlightSignals, lowpass, row_mean

IDLE_FRACTION = 0.6       # in air: mean throttle above this fraction of the hover throttle
SATURATION = (0.02, 0.98)  # a motor command outside counts as saturated
HOVER_SPEED = 0.3         # m/s, |v| below this (and rates small) counts as hover
HOVER_RATE = 0.15         # rad/s
VERTICAL_SPEED = 0.3      # m/s, |v_z| above this counts as a vertical manoeuvre
THRUST_GATE_SPEED = 2.0   # m/s, thrust fits only where |body v_z| is below this (induced flow)
TRIM_S = 1.0              # s trimmed from each end of an in-air run (take-off and landing)
MAX_DIP_S = 2.0           # s: a shorter throttle dip between in-air runs (a punched descent)
                          # is flight, not a landing and a take-off
ARM_SETTLE_S = 1.0        # s after arming before the idle counts (ESC start-up, spool-up)
DISARM_MARGIN_S = 0.5     # s before disarming that no longer count (the ESCs stop)
EXCITED_ACCEL = 2.0       # rad/s^2, 1 s RMS angular acceleration of a doublet/chirp segment


@dataclass(frozen=True, slots=True)
class Segment:
    """One run of a condition: kind and time span [s]."""

    kind: str
    t0: float
    t1: float

    @property
    def label(self) -> str:
        """Return 'kind t0-t1 s'."""
        return f'{self.kind} {self.t0:.1f}-{self.t1:.1f} s'

    def to_dict(self) -> dict[str, float | str]:
        """Return a JSON-ready dictionary."""
        return {'kind': self.kind, 't0': round(self.t0, 3), 't1': round(self.t1, 3),
                'duration': round(self.t1 - self.t0, 3)}


@dataclass(frozen=True)
class Masks:
    """Boolean masks on the signal grid.

    Attributes:
        in_air: Flying (throttle well above idle), take-off and landing trimmed.
        unsaturated: No motor command at its limits (all True without motor data).
        rpm: Every rotor speed present and positive.
        hover: In air, slow and level-ish.
        vertical: In air with |v_z| above VERTICAL_SPEED.
        thrust_ok: In air with |body v_z| below THRUST_GATE_SPEED.
        excited: In air during attitude manoeuvres (doublets, chirps): 1 s RMS of the angular
            acceleration above EXCITED_ACCEL.
        ground_spin: Armed (the autopilot's armed intervals, ARM_SETTLE_S after arming to
            DISARM_MARGIN_S before disarming) with every rotor spinning, outside `in_air`: the
            idle on the ground, the take-off and the landing, where the motor map holds as in
            flight (the rigid-body fits leave them out).
    """

    in_air: np.ndarray
    unsaturated: np.ndarray
    rpm: np.ndarray
    hover: np.ndarray
    vertical: np.ndarray
    thrust_ok: np.ndarray
    excited: np.ndarray
    ground_spin: np.ndarray


def runs(mask: np.ndarray, t: np.ndarray, kind: str, *, min_s: float = 0.5) -> list[Segment]:
    """Return the runs of True in `mask` lasting at least `min_s` seconds."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    starts, ends = edges[::2], edges[1::2] - 1
    return [Segment(kind, float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)
            if t[b] - t[a] >= min_s]


def _trim(mask: np.ndarray, n_trim: int, min_len: int) -> np.ndarray:
    """Shrink each True run by n_trim samples at both ends; drop runs shorter than min_len."""
    out = np.zeros_like(mask)
    m = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        if b - a - 2 * n_trim >= min_len:
            out[a + n_trim:b - n_trim] = True
    return out


def in_air_mask(sig: FlightSignals) -> np.ndarray:
    """Return where the vehicle flies: throttle (or rotor speed) well above idle, ends trimmed."""
    if sig.sigma is not None:
        level = row_mean(sig.sigma)
    elif sig.omega is not None:
        level = row_mean(sig.omega)
    else:  # no actuator data: specific force deviating from the 1 g ground reaction is no guide
        level = np.linalg.norm(sig.accel, axis=1)
        return np.isfinite(level)
    finite = np.isfinite(level)
    if not finite.any():
        return np.zeros(sig.n, dtype=bool)
    active = level[finite & (level > 0.05 * np.nanmax(level))]
    if len(active) == 0:
        return np.zeros(sig.n, dtype=bool)
    hover_level = float(np.median(active[active >= np.median(active) * 0.5]))
    air = finite & (level > IDLE_FRACTION * hover_level)
    m = np.concatenate([[False], air, [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))   # run starts, ends (exclusive)
    for b, a in zip(edges[1:-1:2], edges[2::2], strict=True):   # gap [b, a) between runs
        if a - b < MAX_DIP_S * sig.fs:
            air[b:a] = True
    n_trim = int(TRIM_S * sig.fs)
    return _trim(air, n_trim, int(sig.fs))


def masks(sig: FlightSignals, armed: tuple[tuple[float, float], ...] = (),
          flying: tuple[tuple[float, float], ...] = ()) -> Masks:
    """Compute every segment mask for `sig` (`armed`, `flying`: the autopilot's armed and
    in-air intervals [s]; in air is then also inside `flying`, TRIM_S from its ends: a
    vehicle still on the ground while the throttle rises reads 1 g whatever its thrust)."""
    air = in_air_mask(sig)
    if flying:
        inside = np.zeros(sig.n, dtype=bool)
        for t0, t1 in flying:
            inside |= (sig.t >= t0 + TRIM_S) & (sig.t <= t1 - TRIM_S)
        air &= inside
    if sig.sigma is not None:
        sat = np.any((sig.sigma <= SATURATION[0]) | (sig.sigma >= SATURATION[1]), axis=1)
        # widen by 0.2 s: the rotor is still catching up after a saturation ends
        k = max(1, int(0.2 * sig.fs))
        sat = np.convolve(sat.astype(float), np.ones(2 * k + 1), mode='same') > 0
        unsat = ~sat
    else:
        unsat = np.ones(sig.n, dtype=bool)
    if sig.omega is not None:
        rpm = np.all(np.isfinite(sig.omega) & (sig.omega > 0), axis=1)
    else:
        rpm = np.zeros(sig.n, dtype=bool)
    rate = np.linalg.norm(lowpass(np.nan_to_num(sig.gyro), sig.fs, 2.0), axis=1)
    if sig.vel_ned is not None:
        vel = np.nan_to_num(sig.vel_ned)
        speed = np.linalg.norm(vel, axis=1)
        hover = air & (speed < HOVER_SPEED) & (rate < HOVER_RATE)
        vertical = air & (np.abs(vel[:, 2]) > VERTICAL_SPEED)
    else:
        hover = air & (rate < HOVER_RATE)
        vertical = np.zeros(sig.n, dtype=bool)
    if sig.v_body is not None:
        thrust_ok = air & (np.abs(np.nan_to_num(sig.v_body[:, 2])) < THRUST_GATE_SPEED)
    else:
        thrust_ok = air.copy()
    acc = np.gradient(lowpass(np.nan_to_num(sig.gyro), sig.fs, min(10.0, 0.4 * sig.fs)),
                      1.0 / sig.fs, axis=0)
    k = max(1, int(sig.fs))
    power = np.convolve(np.sum(acc**2, axis=1), np.ones(k) / k, mode='same')
    excited = air & (np.sqrt(power) > EXCITED_ACCEL)
    spin = np.zeros(sig.n, dtype=bool)
    for t0, t1 in armed:
        spin |= (sig.t >= t0 + ARM_SETTLE_S) & (sig.t <= t1 - DISARM_MARGIN_S)
    spin &= rpm & ~air
    return Masks(air, unsat, rpm, hover, vertical, thrust_ok, excited, spin)


def segment_list(sig: FlightSignals, m: Masks) -> list[Segment]:
    """Return the in-air, hover, vertical and saturated runs, sorted by start time."""
    segs = (runs(m.in_air, sig.t, 'in_air', min_s=2.0) + runs(m.hover, sig.t, 'hover', min_s=1.0)
            + runs(m.vertical, sig.t, 'vertical', min_s=0.5)
            + runs(m.excited, sig.t, 'excited', min_s=0.5)
            + runs(m.in_air & ~m.unsaturated, sig.t, 'saturated', min_s=0.1))
    return sorted(segs, key=lambda s: (s.t0, s.kind))


def labels_for(mask: np.ndarray, sig: FlightSignals, kind: str) -> tuple[str, ...]:
    """Return the labels of the runs of `mask` (what fed a parameter)."""
    return tuple(s.label for s in runs(mask, sig.t, kind, min_s=0.5))
