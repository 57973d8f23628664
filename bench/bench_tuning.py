"""Tuning speed: `tuning_plan(log)` (rate model + closed-loop validation + proposals), warm.

Usage: python bench/bench_tuning.py [--minutes M] [--repeat N] [--log NAME ...] [--json OUT]

A simulated flight of M minutes (fx450, identification manoeuvre, 250 Hz gyro, ULog) with PX4
rate gains added to its parameters (the simulator writes none), and the shared real logs named
with --log (../shared/fixtures/logs). Each plan is computed N times on the same FlightLog with
the plan caches cleared (the log's import and flight phases are not timed); CPU time, median.
Target (issue 16 / the tuning brief): a 10-minute log's plan well under 1 s.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

PX4_GAINS = {'MC_ROLLRATE_P': 0.15, 'MC_ROLLRATE_I': 0.2, 'MC_ROLLRATE_D': 0.003,
             'MC_ROLLRATE_K': 1.0, 'MC_PITCHRATE_P': 0.15, 'MC_PITCHRATE_I': 0.2,
             'MC_PITCHRATE_D': 0.003, 'MC_PITCHRATE_K': 1.0, 'MC_YAWRATE_P': 0.2,
             'MC_YAWRATE_I': 0.1, 'MC_YAWRATE_K': 1.0, 'IMU_DGYRO_CUTOFF': 30.0,
             'IMU_GYRO_RATEMAX': 400}


def _simulated(folder: Path, minutes: float) -> Path:
    from logtool.airframe import load_airframe
    from logtool.sim import SimConfig, save_flight, simulate

    path = folder / f'flight_{minutes:g}min.ulg'
    frame = load_airframe(REPO / 'fixtures' / 'airframes' / 'fx450.toml')
    save_flight(simulate(frame, SimConfig(manoeuvre='identification', duration=60.0 * minutes,
                                          seed=1)), path, groundtruth=False)
    return path


def time_plan(log: object, repeat: int) -> dict[str, float]:
    """Median CPU seconds of tuning_plan and of its rate model alone (caches cleared)."""
    from logtool.tuning import plan as plan_mod
    from logtool.tuning.plant import rate_model

    _ = log.phases                      # type: ignore[attr-defined]
    plan_mod.tuning_plan(log)           # warm: numba caches, imports
    total, model = [], []
    for _ in range(repeat):
        plan_mod._CACHE.clear()
        plan_mod._MODELS.clear()
        c0 = time.process_time()
        rate_model(log)
        c1 = time.process_time()
        plan_mod.tuning_plan(log)
        c2 = time.process_time()
        model.append(c1 - c0)
        total.append(c2 - c1)
    return {'plan_cpu_s': statistics.median(total), 'model_cpu_s': statistics.median(model)}


def main() -> None:
    """Run the benchmark and print one line per log."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=10.0)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--log', action='append', default=[])
    parser.add_argument('--json', type=Path)
    args = parser.parse_args()
    warnings.simplefilter('ignore')
    from logtool.io import open_log

    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = _simulated(Path(tmp), args.minutes)
        log = open_log(path)
        object.__setattr__(log, 'parameters', {**log.parameters, **PX4_GAINS})
        rows[f'simulated {args.minutes:g} min'] = time_plan(log, args.repeat)
    for name in args.log:
        rows[name] = time_plan(open_log(REPO.parent / 'shared' / 'fixtures' / 'logs' / name),
                               args.repeat)
    for name, r in rows.items():
        print(f'{name}: tuning_plan {r["plan_cpu_s"]:.3f} s CPU (rate model '
              f'{r["model_cpu_s"]:.3f} s), median of {args.repeat}')
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == '__main__':
    main()
