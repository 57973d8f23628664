"""ULog decoding speed, in process: logtool's decoder and open_log vs pyulog (and px4-ulog).

Usage: python bench/bench_ulog.py [--repeat N] [--cold] [--baseline REV] [--px4-ulog BIN]
                                  [--json OUT] [FILES...]
Default files: every .ulg in ../shared/fixtures/logs/ and the bundled sample. Times are CPU
times of this process (time.process_time: steadier than wall time on a shared machine), after
one warm-up, as paired runs: each repetition runs the three cases in turn (rotating which goes
first); the table shows the median time of each and the median of the per-repetition ratios
to pyulog. All in this process except px4-ulog:
- pyulog: `ULog(path)` (every topic decoded to numpy);
- decoder: `logtool.io.ulog_decoder.UlogFile` plus every topic's columns;
- open_log: `logtool.open_log` plus every topic's times and columns (canonical channels,
  messages and events included);
- baseline (optional): the decoder of git revision --baseline (its ulog_decoder.py and the
  ulog_*.py modules beside it, loaded under another name), as `decoder`, and open_log with
  that decoder in place of this one (`base open`): before/after pairs;
- px4-ulog (optional): the Rust crate's `full_parser::read_file` (px4-ulog 0.6.1), best of
  --repeat in its own process, from the binary in bench/px4ulog/:
    cargo build --release --manifest-path bench/px4ulog/Cargo.toml
    python bench/bench_ulog.py --px4-ulog bench/px4ulog/target/release/px4ulog_bench
--cold adds `cold open` (and `base cold` with --baseline): open_log after clearing the decoder's
process-wide format caches (parsed FORMAT messages, layouts and data sizes shared by logs of one
firmware; untimed), as a first load in a fresh process meets them.
Target (issue 16): open_log <= 0.5x pyulog on every shared ULog.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / 'shared' / 'fixtures' / 'logs'
sys.path.insert(0, str(REPO))


def paired(fns: list[Callable[[], object]], repeat: int,
           before: list[Callable[[], object] | None] | None = None
           ) -> tuple[list[float], list[float]]:
    """Median CPU time [s] of each function and median ratio of each to the first, over
    `repeat` rounds that run them all in turn (the first to run rotates), after one warm-up;
    `before[i]` (untimed) runs before each call of function i."""
    for fn in fns:
        fn()
    times: list[list[float]] = [[] for _ in fns]
    for r in range(repeat):
        for j in range(len(fns)):
            i = (j + r) % len(fns)
            if before and before[i] is not None:
                before[i]()
            start = time.process_time()
            fns[i]()
            times[i].append(time.process_time() - start)
    med = statistics.median
    ratios = [med(a / b for a, b in zip(ts, times[0], strict=True)) if min(times[0]) > 0
              else float('nan') for ts in times]
    return [med(ts) for ts in times], ratios


def clear_caches(module: object) -> None:
    """Empty the process-wide format caches of a decoder module (and its ulog_format)."""
    for mod in (module, sys.modules.get(module.__name__.replace('ulog_decoder', 'ulog_format'))):
        for name in ('_SHARED', '_PARSED'):
            cache = getattr(mod, name, None)
            if isinstance(cache, dict):
                cache.clear()


def baseline_decoder(rev: str) -> type:
    """`UlogFile` of the decoder at git revision `rev`, loaded as package `ulog_baseline`."""
    listed = subprocess.run(['git', '-C', str(REPO), 'ls-tree', '--name-only', rev,
                             'logtool/io/'], capture_output=True, text=True, check=True).stdout
    folder = Path(tempfile.mkdtemp()) / 'ulog_baseline'
    folder.mkdir()
    (folder / '__init__.py').write_text('')
    for path in listed.split():
        name = Path(path).name
        if name.startswith('ulog_') and name.endswith('.py'):
            code = subprocess.run(['git', '-C', str(REPO), 'show', f'{rev}:{path}'],
                                  capture_output=True, text=True, check=True).stdout
            (folder / name).write_text(code.replace('logtool.io.ulog_', 'ulog_baseline.ulog_'))
    sys.path.insert(0, str(folder.parent))
    from ulog_baseline.ulog_decoder import UlogFile  # type: ignore[import-not-found]

    return UlogFile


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
    parser.add_argument('--baseline', help='git revision whose decoder to time beside')
    parser.add_argument('--cold', action='store_true',
                        help='clear the format caches before each logtool call')
    parser.add_argument('--json', type=Path)
    args = parser.parse_args()
    from pyulog import ULog

    from logtool import LogImportWarning, open_log
    from logtool.io import ulog as reader
    from logtool.io.ulog_decoder import UlogFile

    files = args.files or [*sorted(SHARED.glob('*.ulg')), REPO / 'fixtures' / 'sample.ulg']
    rust = px4_ulog_times(args.px4_ulog, files, args.repeat)
    old = baseline_decoder(args.baseline) if args.baseline else None
    print(f'{"file":50s} {"MB":>5s} {"pyulog":>7s} {"decoder":>7s} {"x":>5s} {"open_log":>8s} '
          f'{"x":>5s}' + (f' {"baseline":>8s} {"x":>5s} {"base open":>9s} {"x":>5s}' if old else '')
          + (f' {"cold open":>8s} {"x":>5s}' if args.cold else '')
          + (f' {"base cold":>9s} {"x":>5s}' if args.cold and old else '')
          + (f' {"px4-ulog":>8s} {"dec/rs":>6s}' if rust else ''))
    rows = []
    for path in files:
        data = path.read_bytes()

        def ref(path: Path = path) -> None:
            with contextlib.redirect_stdout(io.StringIO()):
                ULog(str(path))

        def decoder(data: bytes = data, cls: type = UlogFile) -> None:
            ulog = cls(data)
            for topic in ulog.topics:
                ulog.columns(topic)

        def ours(path: Path = path, cls: type = UlogFile) -> None:
            reader.UlogFile = cls
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter('ignore', LogImportWarning)
                    log = open_log(path)
                for key in log.topics:
                    log.topics.times(key)
                    log.topics.columns(key)
            finally:
                reader.UlogFile = UlogFile

        cases = [ref, decoder, ours]
        if old is not None:
            cases.append(lambda data=data: decoder(data, old))
            cases.append(lambda path=path: ours(path, old))
        before: list[Callable[[], object] | None] = [None] * len(cases)
        if args.cold:  # open_log again after clearing the caches (untimed: a first load has
            # nothing to free), and the baseline's
            cases.append(ours)
            before.append(lambda: clear_caches(sys.modules[UlogFile.__module__]))
            if old is not None:
                cases.append(lambda path=path: ours(path, old))
                before.append(lambda: clear_caches(sys.modules[old.__module__]))
        times, ratios = paired(cases, args.repeat, before)
        (t_ref, t_dec, t_ours), (_, r_dec, r_ours) = times[:3], ratios[:3]
        row = {'file': path.name, 'size_mb': len(data) / 1e6, 'pyulog_s': t_ref,
               'decoder_s': t_dec, 'open_log_s': t_ours, 'decoder_ratio': r_dec,
               'open_log_ratio': r_ours}
        line = (f'{path.name[:50]:50s} {len(data) / 1e6:5.2f} {t_ref:7.3f} {t_dec:7.3f} '
                f'{r_dec:5.2f} {t_ours:8.3f} {r_ours:5.2f}')
        if old is not None:
            row |= {'baseline_s': times[3], 'baseline_ratio': ratios[3],
                    'baseline_open_log_s': times[4], 'baseline_open_log_ratio': ratios[4]}
            line += f' {times[3]:8.3f} {ratios[3]:5.2f} {times[4]:9.3f} {ratios[4]:5.2f}'
        if args.cold:
            k = 5 if old is not None else 3
            row |= {'cold_open_log_s': times[k], 'cold_open_log_ratio': ratios[k]}
            line += f' {times[k]:8.3f} {ratios[k]:5.2f}'
            if old is not None:
                row |= {'baseline_cold_open_log_s': times[6],
                        'baseline_cold_open_log_ratio': ratios[6]}
                line += f' {times[6]:9.3f} {ratios[6]:5.2f}'
        if path.name in rust:
            row['px4_ulog_s'] = rust[path.name]
            line += f' {rust[path.name]:8.3f} {t_dec / rust[path.name]:6.1f}'
        print(line, flush=True)
        rows.append(row)
    dec = [r['decoder_ratio'] for r in rows]
    base = [r['baseline_ratio'] for r in rows if 'baseline_ratio' in r]
    print(f'decoder / pyulog: median {statistics.median(dec):.2f}x, range {min(dec):.2f}-'
          f'{max(dec):.2f}x; <= 0.5x on {sum(r <= 0.5 for r in dec)} of {len(dec)}'
          + (f' (baseline {args.baseline}: median {statistics.median(base):.2f}x, range '
             f'{min(base):.2f}-{max(base):.2f}x)' if base else ''))
    ratios = [r['open_log_ratio'] for r in rows]
    base = [r['baseline_open_log_ratio'] for r in rows if 'baseline_open_log_ratio' in r]
    print(f'open_log / pyulog: median {statistics.median(ratios):.2f}x, range '
          f'{min(ratios):.2f}-{max(ratios):.2f}x; <= 0.5x on {sum(r <= 0.5 for r in ratios)} of '
          f'{len(ratios)} logs (target: all)'
          + (f' (baseline {args.baseline}: median {statistics.median(base):.2f}x, range '
             f'{min(base):.2f}-{max(base):.2f}x; <= 0.5x on {sum(r <= 0.5 for r in base)})'
             if base else ''))
    for col, label in (('cold_open_log_ratio', 'cold open_log'),
                       ('baseline_cold_open_log_ratio', f'baseline {args.baseline} cold open_log')):
        cold = [r[col] for r in rows if col in r]
        if cold:
            print(f'{label} / pyulog: median {statistics.median(cold):.2f}x, range '
                  f'{min(cold):.2f}-{max(cold):.2f}x; <= 0.5x on {sum(r <= 0.5 for r in cold)} '
                  f'of {len(cold)} logs')
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == '__main__':
    main()
