"""Steady-flight windows of one flight: battery-normalised mean motor commands per window.

A comparison or a fleet trend needs each quantity with its uncertainty. The steady flight is cut
into windows of WINDOW_S seconds; each window gives one mean command vector (battery-normalised:
command x V / v_ref, logtool.model.battery). Resampling whole windows (a block bootstrap) keeps the
correlation inside a window, so the spread of the bootstrap means is an honest standard error.

Which samples: the steady-hover segments of the flight phases when both flights have at least
MIN_STEADY_S of them, else the in-air time without EDGE_S after take-off and before landing and,
where a velocity estimate is logged, with a vertical speed below MAX_VZ (level flight: the thrust
balances the weight, as in hover).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from logtool.analysis.context import Flight
from logtool.errors import LogtoolError

WINDOW_S = 1.0        # window length [s]
MIN_STEADY_S = 5.0    # steady time needed to use hover segments only [s]
MIN_WINDOWS = 4       # fewer windows than this: not determinable
EDGE_S = 1.5          # skipped after take-off / before landing [s]
MAX_VZ = 0.3          # level flight: |vertical speed| below this [m/s]
N_BOOT = 400          # bootstrap resamples


@dataclass(frozen=True)
class Windows:
    """Per-window mean commands of one flight.

    Attributes:
        means: (k, n) battery-normalised mean command per window, motor order.
        seconds: Steady time used [s].
        basis: Which samples ('steady hover' or 'level in-air flight').
        normalised: How the commands were normalised (v_ref and its source) or why not.
        v_ref: Reference voltage [V] used, or None (raw commands).
        voltage: Mean pack voltage over the windows [V], or None.
    """

    means: np.ndarray
    seconds: float
    basis: str
    normalised: str
    v_ref: float | None
    voltage: float | None

    @property
    def count(self) -> int:
        """Number of windows."""
        return int(self.means.shape[0])


class NotDeterminable(LogtoolError):
    """The flight has no steady windows to measure from (the message says why)."""


def commands(fl: Flight, v_ref: float | None,
             normalise: bool = True) -> tuple[np.ndarray, str, float | None]:
    """Motor commands (rows on fl.motor_t), battery-normalised when a voltage is logged."""
    if not normalise:
        return fl.motor, 'raw commands (the other flight logs no battery voltage)', None
    if not fl.log.has('battery'):
        return fl.motor, 'raw commands (no battery voltage logged)', None
    from logtool.model.battery import normalised_command

    try:
        frame = normalised_command(fl.log, v_ref)
    except LogtoolError as err:
        return fl.motor, f'raw commands ({err})', None
    ref = float(frame.attrs['v_ref'])
    return (frame.to_numpy(np.float64), f'x V / {ref:.2f} V ({frame.attrs["v_ref_source"]})',
            ref)


def steady_mask(fl: Flight, hover_only: bool) -> tuple[np.ndarray, str]:
    """Mask on fl.motor_t of the samples to measure from, and its name."""
    t = fl.motor_t
    if hover_only:
        return fl.phases.hover_mask(t), 'steady hover'
    ok = np.zeros(len(t), bool)
    for a, b in fl.phases.in_air:
        ok |= (t >= a + EDGE_S) & (t <= b - EDGE_S)
    if fl.log.has('velocity'):
        vel = fl.log.channel('velocity')
        vz = np.interp(t, vel.index.to_numpy(np.float64), vel['z'].to_numpy(np.float64))
        ok &= np.abs(vz) < MAX_VZ
    return ok, 'level in-air flight'


def hover_seconds(fl: Flight) -> float:
    """Steady-hover time [s] of the flight's phases."""
    return float(sum(b - a for a, b in fl.phases.hover))


def windows(fl: Flight, *, hover_only: bool, v_ref: float | None = None,
            normalise: bool = True) -> Windows:
    """Cut the steady flight into WINDOW_S windows of mean commands (normalise=False: raw).

    Raises:
        NotDeterminable: no motor commands, or fewer than MIN_WINDOWS windows.
    """
    if not fl.has_motors:
        raise NotDeterminable('no lift-motor commands logged')
    u, how, ref = commands(fl, v_ref, normalise)
    mask, basis = steady_mask(fl, hover_only)
    t = fl.motor_t
    mask &= np.all(np.isfinite(u), axis=1)
    if fl.phases.in_air:
        mask &= fl.motor_in_air
    rows, secs = [], 0.0
    if mask.any():
        edges = np.diff(np.r_[0, mask.astype(np.int8), 0])
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            tt = t[a:b]
            if len(tt) < 2:
                continue
            k = np.floor((tt - tt[0]) / WINDOW_S).astype(int)
            full = int((tt[-1] - tt[0]) // WINDOW_S)   # drop the last, partial window
            for j in range(full):
                sel = k == j
                if sel.sum() >= 3:
                    rows.append(u[a:b][sel].mean(axis=0))
                    secs += WINDOW_S
    if len(rows) < MIN_WINDOWS:
        raise NotDeterminable(f'{secs:.0f} s of {basis} (need {MIN_WINDOWS * WINDOW_S:.0f} s '
                              f'in windows of {WINDOW_S:g} s)')
    volt = None
    if fl.log.has('battery'):
        batt = fl.log.channel('battery')
        v = np.interp(t[mask], batt.index.to_numpy(np.float64),
                      batt['voltage'].to_numpy(np.float64))
        volt = float(np.nanmean(v)) if np.isfinite(v).any() else None
    return Windows(np.asarray(rows), secs, basis, how, ref, volt)


def bootstrap_means(w: Windows, seed: int = 0, n: int = N_BOOT) -> np.ndarray:
    """(n, motors) means of window resamples with replacement (the block bootstrap)."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, w.count, size=(n, w.count))
    return w.means[idx].mean(axis=1)


def interval(samples: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """Percentile interval of bootstrap samples."""
    s = np.asarray(samples, dtype=float)
    s = s[np.isfinite(s)]
    if not len(s):
        return (float('nan'), float('nan'))
    lo, hi = np.percentile(s, [50 * (1 - level), 50 * (1 + level)])
    return (float(lo), float(hi))
