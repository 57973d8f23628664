"""ULog decoding speed, in process: logtool's decoder and open_log vs pyulog (and px4-ulog).

Usage: python bench/bench_ulog.py [--repeat N] [--px4-ulog BIN] [--json OUT] [FILES...]
Default files: every .ulg in ../shared/fixtures/logs/ and the bundled sample. Times are the
best of --repeat runs after one warm-up, all in this process except px4-ulog:
- pyulog: `ULog(path)` (every topic decoded to numpy);
- decoder: `logtool.io.ulog_decoder.UlogFile` plus every topic's columns;
- open_log: `logtool.open_log` plus every topic's times and columns (canonical channels,
  messages and events included);
- px4-ulog (optional): the Rust crate's `full_parser::read_file`, best of --repeat in its own
  process, from a binary built as below and given with --px4-ulog:
    cargo new px4rs && cd px4rs && cargo add px4-ulog
    src/main.rs: for each path (args[2..]) print "<path> <best seconds of args[1] runs>" of
    `px4_ulog::full_parser::read_file(path)`; cargo build --release
Target (issue 16): open_log <= 0.5x pyulog on every shared ULog.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / 'shared' / 'fixtures' / 'logs'
sys.path.insert(0, str(REPO))


def best(fn: Callable[[], object], repeat: int) -> float:
    """Best of `repeat` runs [s] after one warm-up."""
    fn()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def px4_ulog_times(binary: Path | None, files: list[Path], repeat: int) -> dict[str, float]:
    """Best times [s] of the Rust px4-ulog full parser per file (empty without a binary)."""
    if binary is None:
        return {}
    out = subprocess.run([str(binary), str(repeat), *map(str, files)], capture_output=True,
                         text=True, check=True, timeout=600).stdout
    return {Path(line.split()[0]).name: float(line.split()[1]) for line in out.splitlines()}


def main() -> None:
    """Print one row per log: times and ratios to pyulog."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('files', nargs='*', type=Path)
    parser.add_argument('--repeat', type=int, default=5)
    parser.add_argument('--px4-ulog', type=Path, help='px4-ulog timing binary (see above)')
    parser.add_argument('--json', type=Path)
    args = parser.parse_args()
    from pyulog import ULog

    from logtool import LogImportWarning, open_log
    from logtool.io.ulog_decoder import UlogFile

    files = args.files or [*sorted(SHARED.glob('*.ulg')), REPO / 'fixtures' / 'sample.ulg']
    rust = px4_ulog_times(args.px4_ulog, files, args.repeat)
    print(f'{"file":50s} {"MB":>5s} {"pyulog":>7s} {"decoder":>7s} {"x":>5s} {"open_log":>8s} '
          f'{"x":>5s}' + (f' {"px4-ulog":>8s} {"dec/rs":>6s}' if rust else ''))
    rows = []
    for path in files:
        data = path.read_bytes()

        def ref(path: Path = path) -> None:
            with contextlib.redirect_stdout(io.StringIO()):
                ULog(str(path))

        def decoder(data: bytes = data) -> None:
            ulog = UlogFile(data)
            for topic in ulog.topics:
                ulog.columns(topic)

        def ours(path: Path = path) -> None:
            with warnings.catch_warnings():
                warnings.simplefilter('ignore', LogImportWarning)
                log = open_log(path)
            for key in log.topics:
                log.topics.times(key)
                log.topics.columns(key)

        t_ref, t_dec, t_ours = (best(fn, args.repeat) for fn in (ref, decoder, ours))
        row = {'file': path.name, 'size_mb': len(data) / 1e6, 'pyulog_s': t_ref,
               'decoder_s': t_dec, 'open_log_s': t_ours, 'decoder_ratio': t_dec / t_ref,
               'open_log_ratio': t_ours / t_ref}
        line = (f'{path.name[:50]:50s} {len(data) / 1e6:5.2f} {t_ref:7.3f} {t_dec:7.3f} '
                f'{t_dec / t_ref:5.2f} {t_ours:8.3f} {t_ours / t_ref:5.2f}')
        if path.name in rust:
            row['px4_ulog_s'] = rust[path.name]
            line += f' {rust[path.name]:8.3f} {t_dec / rust[path.name]:6.1f}'
        print(line, flush=True)
        rows.append(row)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == '__main__':
    main()
