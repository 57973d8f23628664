"""One flight of the identification sweep (bench/sweep_identify.py), identified, for tests."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from identification import identify_airframe
from logtool import open_log
from logtool.airframe import Airframe
from logtool.sim import save_flight, simulate
from tests.conftest import REPO


def identify_sweep_case(suffix: str, seed: int, esc_hz: float | None = None,
                        method: str = 'ls') -> tuple[dict, dict[str, float]]:
    """The sweep's flight `seed` in format `suffix` (its ESC RPM at `esc_hz`, else the drawn
    rate), identified with `method` from the owner's file (mass, rotors, J_zz): (estimates,
    truth)."""
    sys.path.insert(0, str(REPO / 'bench'))
    from sweep_identify import case_settings, truth_of

    frame, cfg = case_settings(suffix, seed, 88.0, esc_rate_hz=esc_hz)
    result = simulate(frame, cfg)
    with tempfile.TemporaryDirectory() as d:
        path, _ = save_flight(result, Path(d) / f'f{suffix}', groundtruth=False)
        ident = identify_airframe(open_log(path), Airframe(frame.name, frame.mass, frame.rotors,
                                                           J_zz=frame.J_zz), method=method)
    return ident.parameters, truth_of(frame, result)
