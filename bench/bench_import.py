"""Import speed and memory: logtool.open_log vs the reference readers, same run, as ratios.

Usage: python bench/bench_import.py [--repeat N] [--json OUT] [FILES...]
Default files: every log in ../shared/fixtures/logs/. Reference: pyulog (ULog), pymavlink
(DataFlash, tlog with the 'all' dialect as a fresh process uses it; every message decoded),
rosbags (bags: read + deserialise every message), mcap + mcap-ros2-support (MCAP),
pandas.read_csv (CSV). Times are the best of --repeat runs after one warm-up ('cold' is that
first logtool run, which includes loading numba's cache); peak memory [MiB] is measured in a
separate run with tracemalloc (--memory).
logtool's time includes decoding every topic's numpy columns (topics decode lazily; pandas
frames are not built, as the references build none).
Targets: ratio <= 0.5 for ULog (issue 16; logtool's own decoder), <= 1.5 for bags, <= 0.2 for
DataFlash and tlog (issue 2).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import time
import tracemalloc
import warnings
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / 'shared' / 'fixtures' / 'logs'
sys.path.insert(0, str(REPO))


def ref_pyulog(path: Path) -> None:
    from pyulog import ULog
    with contextlib.redirect_stdout(io.StringIO()):
        ULog(str(path))


def ref_pymavlink_dataflash(path: Path) -> int:
    from pymavlink import DFReader
    reader = (DFReader.DFReader_binary(str(path)) if path.suffix.lower() == '.bin'
              else DFReader.DFReader_text(str(path)))
    return sum(1 for _ in iter(reader.recv_msg, None))


def ref_pymavlink_tlog(path: Path) -> int:
    from pymavlink import mavutil
    os.environ.pop('MAVLINK20', None)  # pymavlink keeps its v2 switch in process state
    mavutil.set_dialect('all')
    conn = mavutil.mavlink_connection(str(path))
    count = sum(1 for _ in iter(conn.recv_msg, None))
    conn.close()
    return count


def ref_rosbags(path: Path) -> None:
    from rosbags.highlevel import AnyReader
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)


def ref_mcap(path: Path) -> int:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with path.open('rb') as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        return sum(1 for _ in reader.iter_decoded_messages())


def ref_csv(path: Path) -> None:
    import pandas as pd
    pd.read_csv(path)


def reference_for(path: Path) -> tuple[str, Callable[[Path], None]]:
    """Return (name, function) of the reference reader for a log."""
    suffix = path.suffix.lower()
    if path.is_dir() or suffix == '.bag':
        return 'rosbags', ref_rosbags
    return {
        '.ulg': ('pyulog', ref_pyulog),
        '.bin': ('pymavlink', ref_pymavlink_dataflash),
        '.log': ('pymavlink', ref_pymavlink_dataflash),
        '.tlog': ('pymavlink', ref_pymavlink_tlog),
        '.mcap': ('mcap', ref_mcap),
        '.csv': ('pandas', ref_csv),
    }[suffix]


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


def peak_mib(fn: Callable[[], object]) -> float:
    """Peak Python-allocated memory [MiB] of one run."""
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 2**20


def main() -> None:
    """Run the benchmark and print one row per log."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('files', nargs='*', type=Path)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--memory', action='store_true', help='also measure peak memory')
    parser.add_argument('--json', type=Path, help='write the rows as JSON here')
    args = parser.parse_args()
    from logtool import LogImportWarning, LogtoolError, open_log

    files = args.files or sorted(p for p in SHARED.iterdir()
                                 if p.name not in {'README.md', 'manifest.json'})
    rows = []
    print(f'{"file":58s} {"MB":>6s} {"ref":>9s} {"ref s":>8s} {"logtool s":>9s} {"ratio":>6s}'
          f' {"cold s":>7s}'
          + (f' {"ref MiB":>8s} {"lt MiB":>8s}' if args.memory else ''))
    for path in files:
        name, ref = reference_for(path)
        size = (sum(p.stat().st_size for p in path.iterdir()) if path.is_dir()
                else path.stat().st_size) / 1e6

        def ours(path: Path = path) -> None:
            with warnings.catch_warnings():
                warnings.simplefilter('ignore', LogImportWarning)
                log = open_log(path)
            for key in log.topics:  # materialise every topic's columns, as the references do
                log.topics.times(key)
                log.topics.columns(key)

        try:
            cold, t_ours = timed(ours, args.repeat)
        except LogtoolError as err:
            print(f'{path.name:58s} logtool cannot read it: {err}')
            continue
        _, t_ref = timed(lambda path=path, ref=ref: ref(path), 1 if name == 'pymavlink'
                         else args.repeat)
        row = {'file': path.name, 'size_mb': round(size, 3), 'reference': name,
               'reference_s': t_ref, 'logtool_s': t_ours, 'ratio': t_ours / t_ref,
               'logtool_first_s': cold}
        line = (f'{path.name[:58]:58s} {size:6.2f} {name:>9s} {t_ref:8.3f} {t_ours:9.3f} '
                f'{row["ratio"]:6.2f} {cold:7.3f}')
        if args.memory:
            row['reference_peak_mib'] = peak_mib(lambda path=path, ref=ref: ref(path))
            row['logtool_peak_mib'] = peak_mib(ours)
            line += f' {row["reference_peak_mib"]:8.1f} {row["logtool_peak_mib"]:8.1f}'
        print(line, flush=True)
        rows.append(row)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == '__main__':
    main()
