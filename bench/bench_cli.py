"""Whole-process CLI benchmark: what a user waits for, against the peers' own scripts, same run.

Usage: python bench/bench_cli.py [--repeat N] [--ulog FILE] [--dataflash FILE] [--json OUT]
       [--no-cold] [--no-padded]

Each case runs both commands of a pair alternately, --repeat times (default 7), and reports the
median wall and CPU (user + system) time of each, the medians of the per-pair ratios, and the
peak RSS [MB] of each process (os.wait4; CPU time is the steadier figure on a busy machine):
- `logtool --help` vs `python -c pass` (the interpreter alone);
- `logtool info --json` on a ULog vs pyulog's `ulog_info` on the same file;
- `logtool info --json` on a DataFlash log vs pymavlink's `mavlogdump.py -q` (every message);
- the import floor of `info --json` on a ULog: a process importing only the libraries it needs
  (numpy and json: the console script runs `info` without Typer, rich or pandas, see
  logtool/cli/info_core.py) vs `ulog_info` on the ULog: what `info` costs before it reads a byte.
Warm runs write bytecode once into a private PYTHONPYCACHEPREFIX and reuse it. The cold start
is `logtool info --json` on the ULog and on the DataFlash log with no bytecode at all
(PYTHONDONTWRITEBYTECODE, an empty prefix) and an empty NUMBA_CACHE_DIR, as right after an
install, then the same command warm. The padded case is `logtool info --json` on
the ULog followed by 1 GB of zeros (issue 15: imports in under 5 s).
Targets (issue 16): `--help` < 0.5 s; ULog `info --json` <= 1.0x ulog_info on a 4 MB ULog;
peak RSS of `info` < 100 MB on the largest shared ULog; DataFlash `info --json` <= 1.0x
`mavlogdump.py -q` with peak RSS < 100 MB on the shared .bin logs (--dataflash FILE).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / 'shared' / 'fixtures' / 'logs'
BIN = Path(sys.executable).parent
# What `logtool info --json` imports before reading a ULog: the floor of its time and memory.
FLOOR = 'import json, numpy'


# Warm runs: bytecode written once into a private cache and reused (this environment may set
# PYTHONDONTWRITEBYTECODE, which would make every run compile pandas & co. from source).
_TMP = Path(tempfile.mkdtemp(prefix='logtool-bench-cli-'))
WARM_ENV = {**{k: v for k, v in os.environ.items() if k != 'PYTHONDONTWRITEBYTECODE'},
            'PYTHONPYCACHEPREFIX': str(_TMP / 'pyc')}


def run(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float, float]:
    """Run a command to completion (output discarded); (wall [s], peak RSS [MB], CPU [s])."""
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=WARM_ENV if env is None else env, cwd=REPO)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode not in (0, 2):  # 2: a damaged log reported cleanly still counts
        msg = f'{cmd} exited {proc.returncode}'
        raise RuntimeError(msg)
    return wall, usage.ru_maxrss / 1024, usage.ru_utime + usage.ru_stime


def paired(ours: list[str], ref: list[str], repeat: int) -> dict[str, float]:
    """Alternate the two commands `repeat` times; medians of times, ratios and peak RSS."""
    run(ours)
    run(ref)  # warm the page cache and bytecode of both
    ours_runs, ref_runs = [], []
    for i in range(repeat):
        if i % 2 == 0:
            ours_runs.append(run(ours))
            ref_runs.append(run(ref))
        else:
            ref_runs.append(run(ref))
            ours_runs.append(run(ours))
    med = statistics.median
    return {'logtool_s': med(o[0] for o in ours_runs), 'reference_s': med(r[0] for r in ref_runs),
            'ratio': med(o[0] / r[0] for o, r in zip(ours_runs, ref_runs, strict=True)),
            'logtool_cpu_s': med(o[2] for o in ours_runs),
            'reference_cpu_s': med(r[2] for r in ref_runs),
            'cpu_ratio': med(o[2] / r[2] for o, r in zip(ours_runs, ref_runs, strict=True)),
            'logtool_rss_mb': med(o[1] for o in ours_runs),
            'reference_rss_mb': med(r[1] for r in ref_runs)}


def cold_start(cmd: list[str]) -> dict[str, float]:
    """A run with no bytecode and an empty numba cache, then the same command warm."""
    tmp = Path(tempfile.mkdtemp(prefix='logtool-cold-'))
    try:
        env = {**os.environ, 'PYTHONDONTWRITEBYTECODE': '1',
               'PYTHONPYCACHEPREFIX': str(tmp / 'pyc'), 'NUMBA_CACHE_DIR': str(tmp / 'numba')}
        cold, cold_rss, cold_cpu = run(cmd, env)
        warm, _, warm_cpu = run(cmd)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {'cold_s': cold, 'cold_cpu_s': cold_cpu, 'cold_rss_mb': cold_rss,
            'then_warm_s': warm, 'then_warm_cpu_s': warm_cpu}


def padded(logtool: list[str], ulog: Path) -> dict[str, float]:
    """`info --json` on the ULog followed by 1 GB of zeros (written to a temporary file)."""
    with tempfile.TemporaryDirectory(prefix='logtool-pad-') as tmp:
        path = Path(tmp) / 'padded.ulg'
        with path.open('wb') as fh:
            fh.write(ulog.read_bytes())
            zeros = bytes(64 << 20)
            for _ in range(16):
                fh.write(zeros)
        wall, rss, cpu = run([*logtool, 'info', '--json', str(path)])
    return {'logtool_s': wall, 'logtool_cpu_s': cpu, 'logtool_rss_mb': rss}


def main() -> None:
    """Run the cases and print one row each."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=7)
    parser.add_argument('--ulog', type=Path, default=SHARED / 'pyulog_sample.ulg')
    parser.add_argument('--dataflash', type=Path,
                        default=SHARED / 'danigitman_uavsysid_00000001.BIN')
    parser.add_argument('--json', type=Path, help='write the rows as JSON here')
    parser.add_argument('--no-cold', action='store_true', help='skip the cold-start run')
    parser.add_argument('--no-padded', action='store_true', help='skip the 1 GB padded ULog')
    args = parser.parse_args()
    logtool = [str(BIN / 'logtool')]
    cases = {
        'help': ([*logtool, '--help'], [sys.executable, '-c', 'pass']),
        'info_ulog': ([*logtool, 'info', '--json', str(args.ulog)],
                      [str(BIN / 'ulog_info'), str(args.ulog)]),
        'info_dataflash': ([*logtool, 'info', '--json', str(args.dataflash)],
                           [sys.executable, str(BIN / 'mavlogdump.py'), '-q',
                            str(args.dataflash)]),
        'import_floor': ([sys.executable, '-c', FLOOR], [str(BIN / 'ulog_info'), str(args.ulog)]),
    }
    rows: dict[str, dict[str, float]] = {}
    print(f'{"case":16s} {"logtool s":>9s} {"ref s":>7s} {"ratio":>6s} {"lt cpu":>7s} '
          f'{"ref cpu":>7s} {"ratio":>6s} {"lt MB":>6s} {"ref MB":>6s}   reference')
    for name, (ours, ref) in cases.items():
        path = Path(ours[-1]) if name != 'import_floor' else args.ulog
        if name != 'help' and not path.exists():
            print(f'{name:16s} skipped: {path} not found')
            continue
        row = paired(ours, ref, args.repeat)
        rows[name] = row
        print(f'{name:16s} {row["logtool_s"]:9.3f} {row["reference_s"]:7.3f} {row["ratio"]:6.2f} '
              f'{row["logtool_cpu_s"]:7.3f} {row["reference_cpu_s"]:7.3f} {row["cpu_ratio"]:6.2f} '
              f'{row["logtool_rss_mb"]:6.0f} {row["reference_rss_mb"]:6.0f}   '
              f'{" ".join(Path(c).name for c in ref[:3])}', flush=True)
    for name, log in (('ulog', args.ulog), ('dataflash', args.dataflash)):
        if args.no_cold or not log.exists():
            continue
        cold = cold_start([*logtool, 'info', '--json', str(log)])
        rows[f'cold_info_{name}'] = cold
        print(f'cold start: logtool info --json {log.name}: {cold["cold_s"]:.2f} s '
              f'({cold["cold_cpu_s"]:.2f} s CPU, {cold["cold_rss_mb"]:.0f} MB) with no bytecode '
              f'or numba cache, then {cold["then_warm_s"]:.2f} s ({cold["then_warm_cpu_s"]:.2f} s '
              'CPU) warm', flush=True)
    if not args.no_padded and args.ulog.exists():
        rows['info_ulog_padded_1gb'] = padded(logtool, args.ulog)
        print(f'padded: logtool info --json on {args.ulog.name} + 1 GB of zeros: '
              f'{rows["info_ulog_padded_1gb"]["logtool_s"]:.2f} s '
              f'({rows["info_ulog_padded_1gb"]["logtool_cpu_s"]:.2f} s CPU) '
              f'({rows["info_ulog_padded_1gb"]["logtool_rss_mb"]:.0f} MB peak RSS, '
              'file pages mapped)')
    shutil.rmtree(_TMP, ignore_errors=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == '__main__':
    main()
