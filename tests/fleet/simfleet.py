"""Thirty simulated flights of three vehicles; vehicle B's rotor 2 loses thrust flight by flight."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from logtool.sim.random_frames import random_airframe
from tests.compare.simflights import draw, fly

VEHICLES = ('A', 'B', 'C')
FLIGHTS = 10
DRIFT_VEHICLE, DRIFT_MOTOR = 'B', 2
DRIFT_PER_FLIGHT = 0.015   # rotor thrust lost per flight (0 -> 13.5 % over ten flights)


def fleet_folder(root: Path, duration: float = 12.0) -> tuple[Path, dict[str, str]]:
    """Write the flights as root/sim/<vehicle>_<nn>.ulg; the vehicle-name table for them."""
    folder = root / 'sim'
    folder.mkdir(parents=True, exist_ok=True)
    for v, name in enumerate(VEHICLES):
        frame = random_airframe(500 + v)
        for k in range(FLIGHTS):
            rng = np.random.default_rng([v, k, 3])
            loss = (DRIFT_MOTOR, DRIFT_PER_FLIGHT * k) if name == DRIFT_VEHICLE and k else None
            fly(folder / f'{name}_{k:02d}.ulg', frame, seed=100 * v + k, loss=loss,
                duration=duration, **draw(rng))
    for p in folder.glob('*.truth.json'):
        p.unlink()   # the fleet folder holds logs only
    return folder, {f'{name}_*.ulg': f'vehicle-{name}' for name in VEHICLES}
