"""Simulated flights of one vehicle for the compare and fleet tests (seeded, short hovers)."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np

from logtool import LogImportWarning, open_log
from logtool.airframe import Airframe
from logtool.model import FlightLog
from logtool.model.phase_physics import hover_segments
from logtool.model.phases import FlightPhases
from logtool.sim import SimConfig, save_flight, simulate
from logtool.sim.disturbances import Disturbances
from logtool.sim.faults import Faults, RotorLoss
from logtool.sim.sensors import SensorConfig

DURATION_S = 16.0   # hover flight length [s]: CI time stays small


def fly(path: Path, frame: Airframe, seed: int, *, loss: tuple[int, float] | None = None,
        mass_factor: float = 1.0, v_full: float = 4.2, capacity_mah: float = 5000.0,
        cg: tuple[float, float] = (0.0, 0.0), duration: float = DURATION_S) -> Path:
    """Simulate one hover of `frame` (its mass scaled, one rotor's loss) and write a .ulg.

    Args:
        loss: (motor 1-based, fraction) of a damaged propeller, or None.
        mass_factor: True mass / the airframe file's mass (the controller is not told).
        v_full: Cell voltage at take-off [V]; capacity_mah: pack size (sag through the flight).
        cg: The vehicle's own CG offset x, y [m] (the same on every flight of that vehicle).
    """
    faults = Faults(rotor_loss=(RotorLoss(*loss),) if loss else (),
                    cg_offset=(cg[0], cg[1], 0.0), battery_sag=True)
    truth = dataclasses.replace(frame, mass=frame.mass * mass_factor)
    config = SimConfig(manoeuvre='hover', duration=duration, seed=seed, faults=faults,
                       sensors=SensorConfig(v_full=v_full, capacity_mah=capacity_mah),
                       disturbances=Disturbances(turbulence_std=0.3, turbulence_tau=1.0))
    out, _ = save_flight(simulate(truth, config), path, groundtruth=False,
                         truth_name=f'{path.stem}.truth.json')
    return out


def open_with_truth_phases(path: Path) -> FlightLog:
    """Open a simulated log (hovering from start to end: the whole log is in the air)."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path)
    air = ((0.0, log.duration),)
    phases = FlightPhases(armed=air, in_air=air, hover=hover_segments(log, air), source='truth')
    object.__setattr__(log, '_phases', phases)
    return log


def draw(rng: np.random.Generator) -> dict:
    """Battery and mass of one flight: cell voltage 3.9-4.2 V, pack 2-5 Ah, mass +-10 %."""
    return {'v_full': float(rng.uniform(3.9, 4.2)), 'capacity_mah': float(rng.uniform(2000, 5000)),
            'mass_factor': float(rng.uniform(0.9, 1.1))}
