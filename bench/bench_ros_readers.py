"""ROS reader speed: logtool.open_log vs rosbags' own read + deserialise, same run, as ratios.

Usage: python bench/bench_ros_readers.py [--repeat N] [--json OUT] [PATHS...]
Default paths: the ROS1 bags, ROS2 bag folders and the standalone .mcap in
../shared/fixtures/logs/. Reference for bags and folders: rosbags AnyReader iterating
reader.messages() and calling reader.deserialize(raw, conn.msgtype) on every message. For the
standalone .mcap the references are rosbags on the ROS2 folder holding it and mcap +
mcap-ros2-support decoding every message. Times are the best of --repeat runs after one
warm-up; 'first' is the warm-up run of each (typestores and caches cold for that file).
Target (issue): ratio <= 1.5 for ROS1 bags.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / 'shared' / 'fixtures' / 'logs'
sys.path.insert(0, str(REPO))
DEFAULT = ['ethz_mavsysid_jay_2017-04-10-10-09-32.bag', 'rotors_waypoint_example.bag',
           'rotors_waypoint_example_ros2_sqlite3', 'rotors_waypoint_example_ros2_mcap',
           'rotors_waypoint_example_ros2_mcap/rotors_waypoint_example_ros2_mcap.mcap']


def ref_rosbags(path: Path) -> int:
    """Read and deserialise every message with rosbags; return the message count."""
    from rosbags.highlevel import AnyReader
    n = 0
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            n += 1
    return n


def ref_mcap_ros2(path: Path) -> int:
    """Decode every message of an MCAP file with mcap-ros2-support; return the count."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    n = 0
    with path.open('rb') as fh:
        for _ in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            n += 1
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
    """Print one row per (path, reference)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('paths', nargs='*', type=Path)
    parser.add_argument('--repeat', type=int, default=5)
    parser.add_argument('--json', type=Path, help='write the rows as JSON here')
    args = parser.parse_args()
    from logtool import LogImportWarning, open_log

    paths = args.paths or [SHARED / p for p in DEFAULT if (SHARED / p).exists()]
    rows = []
    print(f'{"path":44s} {"reference":18s} {"ref s":>7s} {"ours s":>7s} {"ratio":>6s} '
          f'{"first ref":>9s} {"first ours":>10s}')
    for path in paths:
        def ours(path: Path = path) -> None:
            with warnings.catch_warnings():
                warnings.simplefilter('ignore', LogImportWarning)
                open_log(path)

        refs: list[tuple[str, Callable[[], object]]] = []
        if path.suffix == '.mcap':
            refs.append(('rosbags(folder)', lambda path=path: ref_rosbags(path.parent)))
            refs.append(('mcap-ros2', lambda path=path: ref_mcap_ros2(path)))
        else:
            refs.append(('rosbags', lambda path=path: ref_rosbags(path)))
        first_ours, t_ours = timed(ours, args.repeat)
        for name, ref in refs:
            first_ref, t_ref = timed(ref, args.repeat)
            row = {'path': str(path.relative_to(SHARED) if path.is_relative_to(SHARED)
                               else path),
                   'reference': name, 'reference_s': t_ref, 'logtool_s': t_ours,
                   'ratio': t_ours / t_ref, 'first_reference_s': first_ref,
                   'first_logtool_s': first_ours}
            rows.append(row)
            print(f'{row["path"][-44:]:44s} {name:18s} {t_ref:7.3f} {t_ours:7.3f} '
                  f'{row["ratio"]:6.2f} {first_ref:9.3f} {first_ours:10.3f}', flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == '__main__':
    main()
