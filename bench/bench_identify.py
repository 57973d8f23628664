"""Identification speed: a 10-minute simulated flight, least squares (and optionally the EKF).

Usage: python bench/bench_identify.py [--minutes M] [--method ls|ekf|both] [--repeat N] [--json OUT]
Simulates the identification manoeuvre on the fx450 fixture airframe with logtool.sim, writes it
as ULog, then times open_log and identify_airframe separately (best of --repeat after a warm-up),
pinned to one core where the OS allows. Target (issue): identify a 10-minute log in < 10 s.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main() -> int:
    """Run the benchmark; print one line per stage and return 1 if the target is missed."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=10.0)
    parser.add_argument('--method', default='ls', choices=('ls', 'ekf', 'both'))
    parser.add_argument('--repeat', type=int, default=2)
    parser.add_argument('--json', type=Path, default=None)
    args = parser.parse_args()
    if hasattr(os, 'sched_setaffinity'):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    for var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
        os.environ.setdefault(var, '1')

    from identification import identify_airframe
    from logtool import open_log
    from logtool.airframe import Airframe, load_airframe
    from logtool.sim import SimConfig, save_flight, simulate

    frame = load_airframe(REPO / 'fixtures' / 'airframes' / 'fx450.toml')
    owner = Airframe(frame.name, frame.mass, frame.rotors)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = simulate(frame, SimConfig(manoeuvre='identification',
                                           duration=60.0 * args.minutes, seed=1))
        path, _ = save_flight(result, Path(tmp) / 'flight.ulg', groundtruth=False)
        t_sim = time.perf_counter() - t0
        size = path.stat().st_size / 2**20
        times_open, times_id, times_ls, cpu_ls = [], [], [], []
        for _ in range(args.repeat + 1):
            t0 = time.perf_counter()
            log = open_log(path)
            times_open.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            ident = identify_airframe(log, owner, method=args.method)
            times_id.append(time.perf_counter() - t0)
            if args.method != 'ls':   # the least-squares share on its own
                t0, c0 = time.perf_counter(), time.process_time()
                identify_airframe(log, owner, method='ls')
                times_ls.append(time.perf_counter() - t0)
                cpu_ls.append(time.process_time() - c0)
    t_open, t_id = min(times_open[1:]), min(times_id[1:])
    t_ls = min(times_ls[1:]) if times_ls else t_id
    report = {'minutes': args.minutes, 'method': args.method, 'log_mib': round(size, 1),
              'simulate_s': round(t_sim, 2), 'open_log_s': round(t_open, 3),
              'identify_s': round(t_id, 3), 'ls_only_s': round(t_ls, 3),
              'ls_only_cpu_s': round(min(cpu_ls[1:]), 3) if cpu_ls else None,
              'total_s': round(t_open + t_id, 3),
              'identified': ident.n_identified, 'target_s': 10.0,
              'load_average_1min': round(os.getloadavg()[0], 2)}
    print(f'{args.minutes:g}-minute log ({size:.1f} MiB): open_log {t_open:.2f} s, '
          f'identify ({args.method}) {t_id:.2f} s (least squares alone {t_ls:.2f} s), total '
          f'{t_open + t_id:.2f} s (target < 10 s); {ident.n_identified} parameters identified; '
          f'load {os.getloadavg()[0]:.1f}')
    if args.json:
        args.json.write_text(json.dumps(report, indent=2))
    return 0 if t_open + t_id < 10.0 else 1


if __name__ == '__main__':
    raise SystemExit(main())
