"""Seeded fuzz corpus: mutated copies of the shared logs through `logtool info` (and `report`).

Every mutation runs in a forked child with a memory cap (RLIMIT_AS) and a timeout; outcomes per
format: ok (accepted), error (exit 2, one line), exit1, traceback, timeout, memory, plus
`duration` (accepted, duration beyond 2x the undamaged log's, no time issue) and `badjson`.

    python bench/fuzz_corpus.py --per-format 170 --report 110      # the full run (~1 h)
    python bench/fuzz_corpus.py --per-format 3 --formats ulog,mcap  # a quick slice

tests/logtool/io/test_fuzz_corpus.py runs a small slice of the same corpus in CI.
"""

from __future__ import annotations

import argparse
import collections
import json
import random
import shutil
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.logtool.io.fuzzlib import mutate, run_limited  # noqa: E402

LOGS = REPO.parent / 'shared' / 'fixtures' / 'logs'
MEM_BYTES = 4 << 30
INFO_TIMEOUT_S = 60.0
REPORT_TIMEOUT_S = 240.0


@dataclass(frozen=True)
class Target:
    """One format of the corpus: a source file (inside `folder` for a ROS2 bag), its kind."""

    label: str
    source: Path
    kind: str  # mutation family (fuzzlib.HUGE key)
    folder: Path | None = None  # ROS2 bag folder the mutated file goes back into


def targets() -> list[Target]:
    """The corpus formats, from the bundled sample and the shared logs (those present)."""
    mcap = LOGS / 'rotors_waypoint_example_ros2_mcap'
    sqlite = LOGS / 'rotors_waypoint_example_ros2_sqlite3'
    out = [Target('ulog', REPO / 'fixtures' / 'sample.ulg', 'ulog'),
           Target('ulog_px4', LOGS / 'px4tools_19_56_46.ulg', 'ulog'),
           Target('dataflash', LOGS / 'rrc_sitl_quadx_motorfail_m1.bin', 'dataflash'),
           Target('tlog', LOGS / 'danigitman_uavsysid_mav.tlog', 'tlog'),
           Target('px4log', LOGS / 'px4plot_sample.px4log', 'px4log'),
           Target('rosbag1', LOGS / 'ethz_mavsysid_jay_2017-04-10-10-09-32.bag', 'rosbag1'),
           Target('mcap', mcap / 'rotors_waypoint_example_ros2_mcap.mcap', 'mcap'),
           Target('ros2_mcap', mcap / 'rotors_waypoint_example_ros2_mcap.mcap', 'mcap', mcap),
           Target('ros2_sqlite', sqlite / 'rotors_waypoint_example_ros2_sqlite3.db3', 'sqlite',
                  sqlite),
           Target('ros2_yaml', sqlite / 'metadata.yaml', 'yaml', sqlite),
           Target('csv', LOGS / 'crazypad_E9_normal_log00.csv', 'csv')]
    return [t for t in out if t.source.exists()]


def place(target: Target, data: bytes, where: Path) -> Path:
    """Write mutated bytes where the reader finds them; return the path to open."""
    if target.folder is None:
        path = where / target.source.name
        path.write_bytes(data)
        return path
    bag = where / target.folder.name
    bag.mkdir()
    for item in target.folder.iterdir():
        dest = bag / item.name
        if item.name == target.source.name:
            dest.write_bytes(data)
        else:
            shutil.copyfile(item, dest)
    return bag


def _invoke(args: list[str]) -> dict:
    """Run the CLI in this (child) process; re-raise what escapes it (a traceback)."""
    from typer.testing import CliRunner

    from logtool.cli import app

    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        result = CliRunner().invoke(app, args)
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception.with_traceback(result.exc_info[2])
    stderr = getattr(result, 'stderr', '') if result.exit_code else ''
    return {'code': result.exit_code, 'stdout': result.stdout, 'stderr': stderr}


def _strict_json(text: str) -> object:
    def bad(token: str) -> object:
        msg = f'non-JSON token {token}'
        raise ValueError(msg)
    return json.loads(text, parse_constant=bad)


def info_case(path: Path) -> str:
    """Child body: `info --json` outcome as a JSON line."""
    res = _invoke(['info', str(path), '--json'])
    out = {'code': res['code'], 'stderr': res['stderr'].strip().splitlines()[:3]}
    if res['code'] == 0:
        try:
            summary = _strict_json(res['stdout'])
        except ValueError as err:
            out['badjson'] = str(err)
        else:
            out['duration'] = summary['duration_s']
            out['issues'] = summary['issues']
    return json.dumps(out)


def report_case(path: Path, work: Path) -> str:
    """Child body: `report --json --md` outcome as a JSON line."""
    html = work / 'r.html'
    res = _invoke(['report', str(path), '-q', '--json', '--md', '-o', str(html)])
    out = {'code': res['code'], 'stderr': res['stderr'].strip().splitlines()[:3]}
    if res['code'] == 0:
        try:
            _strict_json(html.with_suffix('.json').read_text())
        except ValueError as err:
            out['badjson'] = str(err)
    return json.dumps(out)


def classify(outcome: str, text: str, base_duration: float) -> tuple[str, dict]:
    """Map a child's result to one outcome label."""
    if outcome != 'ok':
        return outcome, {'detail': text}
    res = json.loads(text)
    if 'badjson' in res:
        return 'badjson', res
    if res['code'] == 2:
        return 'error', res
    if res['code'] != 0:
        return f'exit{res["code"]}', res
    duration = res.get('duration')
    if duration is not None and duration > 2 * base_duration + 1e-6 and not any(
            'time' in i for i in res.get('issues', [])):
        return 'duration', res
    return 'ok', res


def warm(targets_: list[Target]) -> dict[str, float]:
    """Open each undamaged log once in the parent (loads the numba caches for the children)."""
    from logtool import open_log

    base = {}
    for t in targets_:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            path = t.folder if t.folder is not None else t.source
            try:
                base[t.label] = open_log(path).duration
            except Exception:  # a format logtool does not read yet
                base[t.label] = float('inf')
    return base


def run(per_format: int, n_report: int, seed: int, formats: set[str] | None,
        keep: Path | None, quiet: bool = False, show_errors: bool = False) -> dict:
    """Run the corpus; return counts per format and outcome, failures and report outcomes."""
    chosen = [t for t in targets() if formats is None or t.label in formats]
    base = warm(chosen)
    counts: dict[str, collections.Counter] = {}
    failures, accepted = [], []
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix='fuzz-') as tmp:
        for target in chosen:
            data = target.source.read_bytes()
            counts[target.label] = collections.Counter()
            for i in range(per_format):
                op, mutated = mutate(data, target.kind, random.Random(f'{target.label}-{seed}-{i}'))
                where = Path(tmp) / f'{target.label}-{i}'
                where.mkdir()
                path = place(target, mutated, where)
                outcome, text = run_limited(lambda p=path: info_case(p), timeout_s=INFO_TIMEOUT_S,
                                            mem_bytes=MEM_BYTES)
                label, res = classify(outcome, text, base[target.label])
                counts[target.label][label] += 1
                case = {'format': target.label, 'i': i, 'op': op, 'outcome': label, **res}
                if label not in ('ok', 'error'):
                    failures.append(case)
                    if keep is not None:
                        keep.mkdir(parents=True, exist_ok=True)
                        shutil.copytree(where, keep / where.name, dirs_exist_ok=True)
                    if not quiet:
                        print(json.dumps(case)[:600], flush=True)
                elif label == 'ok':
                    accepted.append((target, i))
                elif show_errors:
                    print(target.label, op, i, res.get('stderr'), flush=True)
                shutil.rmtree(where)
        info_s = time.monotonic() - started
        reports: collections.Counter = collections.Counter()
        report_failures = []
        pick = random.Random(seed)
        for target, i in pick.sample(accepted, min(n_report, len(accepted))):
            op, mutated = mutate(target.source.read_bytes(), target.kind,
                                 random.Random(f'{target.label}-{seed}-{i}'))
            where = Path(tmp) / f'report-{target.label}-{i}'
            where.mkdir()
            path = place(target, mutated, where)
            outcome, text = run_limited(lambda p=path, w=where: report_case(p, w),
                                        timeout_s=REPORT_TIMEOUT_S, mem_bytes=MEM_BYTES)
            label, res = classify(outcome, text, float('inf'))
            reports[f'{target.label}:{label}'] += 1
            if label not in ('ok', 'error'):
                case = {'format': target.label, 'i': i, 'op': op, 'outcome': label, **res}
                report_failures.append(case)
                if not quiet:
                    print('report', json.dumps(case)[:600], flush=True)
            shutil.rmtree(where)
    return {'info': {k: dict(v) for k, v in counts.items()}, 'info_failures': failures,
            'info_seconds': round(info_s, 1), 'report': dict(reports),
            'report_failures': report_failures,
            'seconds': round(time.monotonic() - started, 1)}


def main() -> None:
    """Command line: run the corpus and print the counts as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--per-format', type=int, default=140)
    parser.add_argument('--report', type=int, default=110)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--formats', default=None, help='comma-separated labels')
    parser.add_argument('--keep', type=Path, default=None, help='copy failing variants here')
    parser.add_argument('--out', type=Path, default=None, help='write the result JSON here')
    parser.add_argument('--show-errors', action='store_true', help='print each exit-2 line')
    args = parser.parse_args()
    result = run(args.per_format, args.report, args.seed,
                 set(args.formats.split(',')) if args.formats else None, args.keep,
                 show_errors=args.show_errors)
    text = json.dumps(result, indent=1)
    if args.out:
        args.out.write_text(text)
    print(json.dumps({k: result[k] for k in ('info', 'report', 'info_seconds', 'seconds')},
                     indent=1))


if __name__ == '__main__':
    main()
