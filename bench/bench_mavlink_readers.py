"""MAVLink-family reader speed: logtool import vs pymavlink's raw parse, same run, as ratios.

Usage: python bench/bench_mavlink_readers.py [--repeat N] [--json OUT] [PATHS...]
Default paths: every .bin/.BIN and .tlog in ../shared/fixtures/logs/. 'ours' is
`open_log(path)`: the whole import, canonical channels included. References: for .bin,
pymavlink DFReader_binary(path) and recv_msg() until None; for .tlog,
mavutil.mavlink_connection(path) and recv_msg() until None, with the MAVLink-1 dialect
restored before each run (pymavlink keeps a v2 switch in process state). Times are the best of
--repeat runs after one warm-up; 'first' is the warm-up (numba kernels loaded from their cache
on the first file). Target (issue): ratio <= 0.2.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / 'shared' / 'fixtures' / 'logs'
sys.path.insert(0, str(REPO))


def ref_dataflash(path: Path) -> int:
    """Parse every message of a .bin with pymavlink's DFReader; return the message count."""
    from pymavlink import DFReader
    with contextlib.redirect_stderr(io.StringIO()):  # it prints about trailing bytes
        reader = DFReader.DFReader_binary(str(path))
        n = 0
        while reader.recv_msg() is not None:
            n += 1
    return n


def ref_tlog(path: Path) -> int:
    """Parse every message of a .tlog with mavutil.mavlink_connection; return the count."""
    from pymavlink import mavutil
    os.environ.pop('MAVLINK20', None)
    mavutil.set_dialect('all')
    conn = mavutil.mavlink_connection(str(path))
    n = 0
    while conn.recv_msg() is not None:
        n += 1
    conn.close()
    return n


def timed(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Return (first run [s], best of `repeat` further runs [s])."""
    start = time.perf_counter()
    fn()
    first = time.perf_counter() - start
    best = float('inf')
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return first, best


def main() -> None:
    """Print one row per file: reference time, our time, ratio."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('paths', nargs='*', type=Path)
    parser.add_argument('--repeat', type=int, default=5)
    parser.add_argument('--json', type=Path, help='write the rows as JSON here')
    args = parser.parse_args()
    from logtool import LogImportWarning, open_log

    paths = args.paths or sorted(p for p in SHARED.iterdir()
                                 if p.suffix.lower() in {'.bin', '.tlog'})
    rows = []
    print(f'{"file":58s} {"MB":>5s} {"pymavlink s":>11s} {"ours s":>7s} {"ratio":>6s} '
          f'{"first ours":>10s}')
    for path in paths:
        def ours(path: Path = path) -> None:
            with warnings.catch_warnings():
                warnings.simplefilter('ignore', LogImportWarning)
                open_log(path)

        ref = ref_tlog if path.suffix.lower() == '.tlog' else ref_dataflash
        first_ours, best_ours = timed(ours, args.repeat)
        _, best_ref = timed(lambda path=path, ref=ref: ref(path), max(1, args.repeat // 2))
        row = {'file': path.name, 'mb': path.stat().st_size / 1e6, 'pymavlink_s': best_ref,
               'ours_s': best_ours, 'ratio': best_ours / best_ref, 'first_ours_s': first_ours}
        rows.append(row)
        print(f'{path.name:58s} {row["mb"]:5.2f} {best_ref:11.3f} {best_ours:7.3f} '
              f'{row["ratio"]:6.3f} {first_ours:10.3f}')
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == '__main__':
    main()
