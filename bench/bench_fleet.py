"""Fleet throughput: logs per minute with 1 and 2 Dask workers, and Dask's overhead against a
plain loop over the same logs (logtool.fleets.rows.analyse_row on each).

Run: python bench/bench_fleet.py [N_LOGS] (default 24 simulated 30 s hover flights, .ulg, written
to a temporary folder; add shared logs with --shared). Target (issue 11): 2 workers at least 1.6x
one worker on 2 cores. Warm-up is excluded everywhere: the plain loop analyses one log first, and
each worker imports logtool and analyses one log before the clock starts (numba kernels come from
the on-disk cache); no row cache is used (out=None).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


INSIDE: dict[str, float] = {}   # summed in-task analysis seconds per run


def _logs(folder: Path, n: int, shared: bool) -> list[Path]:
    from logtool.sim.random_frames import random_airframe
    from tests.compare.simflights import fly

    paths = [fly(folder / f'f{k:02d}.ulg', random_airframe(900 + k % 3), seed=k, duration=30.0)
             for k in range(n)]
    if shared:
        logs = REPO.parent / 'shared' / 'fixtures' / 'logs'
        paths += sorted(p for p in logs.iterdir() if p.suffix.lower() in {'.ulg', '.bin'})
    return paths


def _warm() -> None:
    import logtool.analysis
    import logtool.fleets.rows  # noqa: F401


def plain_loop(paths: list[Path]) -> float:
    """Seconds for analyse_row over every log in this process (rows in INSIDE['loop'])."""
    from logtool.fleets.rows import analyse_row, file_hash

    analyse_row(str(paths[0]), 'warm')
    t0 = time.perf_counter()
    INSIDE['loop'] = sum(analyse_row(str(p), file_hash(p))['analysis_s'] for p in paths)
    return time.perf_counter() - t0


def on_dask(paths: list[Path], workers: int) -> float:
    """Seconds for logtool.fleets.fleet over every log on a warm LocalCluster."""
    from dask.distributed import Client

    from logtool.fleets import fleet
    from logtool.fleets.rows import analyse_row
    from logtool.fleets.run import local_cluster

    cluster = local_cluster(workers)
    with Client(cluster) as client:
        client.run(_warm)
        futures = [client.submit(analyse_row, str(paths[0]), 'warm', pure=False,
                                 workers=[w]) for w in client.scheduler_info()['workers']]
        client.gather(futures)
        t0 = time.perf_counter()
        table = fleet(paths, None, client=client)
        dt = time.perf_counter() - t0
    cluster.close()
    assert table['error'].isna().all(), table['error'].dropna().tolist()
    INSIDE[f'dask {workers}'] = float(table['analysis_s'].sum())
    return dt


def main() -> None:
    n = int(next((a for a in sys.argv[1:] if a.isdigit()), 24))
    with tempfile.TemporaryDirectory() as tmp:
        paths = _logs(Path(tmp), n, '--shared' in sys.argv)
        loop = plain_loop(paths)
        one = on_dask(paths, 1)
        two = on_dask(paths, 2)
    rate = {name: 60.0 * len(paths) / s for name, s in
            (('plain loop', loop), ('dask 1 worker', one), ('dask 2 workers', two))}
    print(f'{len(paths)} logs')
    for name, r in rate.items():
        print(f'{name:15s} {r:7.1f} logs/min')
    print(f'2 workers / 1 worker: {one / two:.2f}x (target >= 1.6x on 2 cores)')
    print(f'Dask overhead, 1 worker vs plain loop: {100 * (one - loop) / loop:+.1f} % '
          f'({(one - loop) / len(paths) * 1000:+.0f} ms per log)')
    print('analysis inside the tasks [ms per log]: ' + ', '.join(
        f'{k} {1000 * v / len(paths):.0f}' for k, v in INSIDE.items()))
    import os

    print(f'load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (other work on the '
          'machine slows the workers and the loop alike)')


if __name__ == '__main__':
    main()
