"""Report speed: a 10-minute simulated flight through `logtool report`, in process, warm.

Usage: python bench/bench_report.py [--minutes M] [--keep DIR] [--no-profile] [--json OUT]
       [--pstats FILE] [--stages N] [--process N]
Simulates the identification manoeuvre on the fx450 fixture airframe with logtool.sim (as
bench_identify does), writes it as ULog with the owner's airframe file (mass and rotors only),
then runs `logtool report LOG --airframe A.toml --json --md -q` in this process: a first run
(imports, numba kernels), a timed warm run (wall and CPU), N warm runs with a CPU timer around
each stage (no profiler: the per-stage table to quote), and a profiled run whose cProfile
cumulative times give shares and call counts (cProfile inflates Python-heavy loops ~2.5x;
stages nest: identification holds LS and EKF, the sections hold their figures). Pinned to one
core where the OS allows (so the identification runs in this process, not in a child beside
it), BLAS on one thread. Then the same command as N whole processes (`python -m logtool report
...`, warm bytecode and numba caches; median wall and CPU) on all the CPUs this bench was given
(the identification in a child beside the rest, logtool.background) and, alternately, on one:
what a user waits for, start-up (imports, numba's first dispatch, cached kernels) included.
Target (issue 16): a 10-minute log's report in < 5 s warm.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
TARGET_S = 5.0

# (label, module path suffix, function name): cumulative time of each, from the profile
STAGES = (
    ('import (open_log)', 'logtool/cli/inspect.py', 'load'),
    ('analyse (all)', 'logtool/analysis/analysis.py', 'analyse'),
    ('  flight phases', 'logtool/analysis/context.py', 'flight_phases'),
    ('  identification (LS + EKF)', 'logtool/analysis/runs.py', 'run_identification'),
    ('    EKF', 'identification/ekf.py', 'ekf_estimates'),
    ('  detectors', 'logtool/analysis/analysis.py', 'detect'),
    ('  replays (open + closed loop)', 'logtool/analysis/runs.py', 'run_replays'),
    ('  loop tracking', 'logtool/analysis/model_tracking.py', 'tracking_loops'),
    ('  tuning plan', 'logtool/tuning/plan.py', 'tuning_plan'),
    ('  what-if', 'logtool/replay/whatif.py', 'what_if'),
    ('  LS (least_squares_estimates)', 'identification/airframe_id.py', 'least_squares_estimates'),
    ('  noise spectra', 'logtool/analysis/model_noise.py', 'noise_spectra'),
    ('sections (all)', 'reports/build.py', 'build_report'),
    ('  summary', 'reports/sections/summary.py', 'build'),
    ('  tracking', 'reports/sections/tracking.py', 'build'),
    ('  noise', 'reports/sections/noise.py', 'build'),
    ('  actuators', 'reports/sections/actuators.py', 'build'),
    ('  identification', 'reports/sections/identification.py', 'build'),
    ('  controller', 'reports/sections/controller.py', 'build'),
    ('  replay', 'reports/sections/replay.py', 'build'),
    ('figures (to_svg, all sections)', 'reports/figures.py', 'to_svg'),
    ('render HTML', 'reports/html.py', 'render_html'),
    ('render Markdown', 'reports/markdown.py', 'render_markdown'),
)
# functions whose call counts show repeated work
WATCH = (
    ('logtool/tuning/plan.py', 'tuning_plan'), ('logtool/tuning/plant.py', 'rate_model'),
    ('logtool/tuning/validate.py', 'validate_closed_loop'),
    ('logtool/tuning/recommend.py', 'recommend'),
    ('identification/airframe_id.py', 'identify_airframe'),
    ('identification/airframe_id.py', 'least_squares_estimates'),
    ('identification/ekf.py', 'ekf_estimates'),
    ('logtool/replay/whatif.py', 'what_if'), ('logtool/replay/whatif.py', 'fly'),
    ('logtool/replay/engine.py', 'run_open_loop'),
    ('logtool/replay/plant.py', 'identify_rate_plant'),
    ('logtool/model/timebase.py', 'resample'), ('logtool/model/timebase.py', 'align'),
    ('logtool/model/timebase.py', 'uniform_grid'),
    ('logtool/dsp/spectral.py', 'welch'),
    ('logtool/dsp/spectral.py', 'spectrogram'),
    ('logtool/model/flightlog.py', 'channel'),
    ('matplotlib/figure.py', 'savefig'),
)


# unprofiled stages: (module, name looked up at the call, label); wrapped around one warm run
TIMED = (
    ('logtool.cli.report', 'load', 'import (open_log; topics decode lazily, part lands later)'),
    ('reports.build', 'analyse', 'analyse (all)'),
    ('logtool.analysis.analysis', 'flight_phases', '  flight phases'),
    ('logtool.analysis.analysis', 'run_identification', '  identification'),
    ('identification.airframe_id', 'build_signals', '    signals (grid, RPM delay)'),
    ('identification.signals', 'rpm_imu_delays', '      RPM-to-IMU delay'),
    ('identification.airframe_id', 'masks', '    masks'),
    ('identification.airframe_id', 'least_squares_estimates', '    LS (least_squares_estimates)'),
    ('identification.airframe_id', 'fit_motor', '      motor map (fit_motor)'),
    ('identification.airframe_id', 'fit_thrust', '      thrust (fit_thrust)'),
    ('identification.airframe_id', 'fit_yaw', '      yaw (fit_yaw)'),
    ('identification.airframe_id', 'fit_roll_pitch', '      roll/pitch (fit_roll_pitch)'),
    ('identification.airframe_id', 'fit_drag', '      drag (fit_drag)'),
    ('identification.ekf', 'ekf_estimates', '    EKF (ekf_estimates)'),
    ('logtool.analysis.analysis', 'detect', '  detectors'),
    ('logtool.analysis.analysis', 'tracking_loops', '  loop tracking'),
    ('logtool.analysis.analysis', 'noise_spectra', '  noise spectra'),
    ('logtool.tuning.plan', 'tuning_plan', '  tuning plan'),
    ('logtool.analysis.analysis', 'controller_settings', '  controller settings'),
    ('logtool.analysis.analysis', 'run_what_if', '  what-if'),
    ('logtool.analysis.analysis', 'run_replays', '  replays (open and closed loop)'),
    ('logtool.cli.report', 'build_report', 'build_report (analyse + sections)'),
    *((f'reports.sections.{name}', 'to_svg', 'figures (to_svg)')
      for name in ('summary', 'tracking', 'noise', 'actuators', 'identification', 'replay',
                   'replay_whatif')),
    ('logtool.cli.report', 'render_html', 'render HTML'),
    ('logtool.cli.report', 'render_markdown', 'render Markdown'),
)


def timed_stages(cli: list[str]) -> tuple[float, list[tuple[str, int, float]]]:
    """One warm run with each TIMED function wrapped (CPU clock, no profiler): the report's
    CPU seconds and (label, calls, CPU s) per stage; stages nest like STAGES."""
    import importlib

    spent: dict[str, list[float]] = {}
    saved = []

    def wrapper(func, label):
        def timed(*args, **kwargs):
            c0 = time.process_time()
            try:
                return func(*args, **kwargs)
            finally:
                spent.setdefault(label, []).append(time.process_time() - c0)
        return timed

    for module, name, label in TIMED:
        try:
            mod = importlib.import_module(module)
        except ImportError:
            continue
        if hasattr(mod, name):
            saved.append((mod, name, getattr(mod, name)))
            setattr(mod, name, wrapper(getattr(mod, name), label))
    try:
        _, cpu = run_report(cli)
    finally:
        for mod, name, func in saved:
            setattr(mod, name, func)
    order = list(dict.fromkeys(label for _m, _n, label in TIMED))
    return cpu, [(label, len(spent[label]), sum(spent[label])) for label in order
                 if label in spent]


def simulate_log(folder: Path, minutes: float) -> tuple[Path, Path]:
    """The simulated flight (ULog) and the owner's airframe file (mass and rotors) in folder."""
    from logtool.airframe import Airframe, dump_airframe, load_airframe
    from logtool.sim import SimConfig, save_flight, simulate

    frame = load_airframe(REPO / 'fixtures' / 'airframes' / 'fx450.toml')
    owner = folder / 'owner.toml'
    path = folder / 'flight.ulg'
    if not path.exists():
        result = simulate(frame, SimConfig(manoeuvre='identification',
                                           duration=60.0 * minutes, seed=1))
        save_flight(result, path, groundtruth=False)
    owner.write_text(dump_airframe(Airframe(frame.name, frame.mass, frame.rotors)))
    return path, owner


def run_report(args: list[str]) -> tuple[float, float]:
    """Run `logtool report ARGS` in this process; (wall, CPU) seconds."""
    from typer.testing import CliRunner

    from logtool.cli import app

    w0, c0 = time.perf_counter(), time.process_time()
    result = CliRunner().invoke(app, args, catch_exceptions=False)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    if result.exit_code != 0:
        msg = f'logtool report failed ({result.exit_code}): {result.output}'
        raise SystemExit(msg)
    return wall, cpu


def run_processes(args: list[str], n: int, cpus: set[int]
                  ) -> dict[str, list[tuple[float, float]]]:
    """Run `python -m logtool ARGS` n times as whole processes on the CPUs `cpus` (the
    identification runs in a child beside the rest where there are two) and, alternately,
    on one of them; {'all'|'one': [(wall, CPU of the child and its children) s]}."""
    import subprocess

    out: dict[str, list[tuple[float, float]]] = {'all': [], 'one': []}
    for _ in range(n):
        for key, use in (('all', cpus), ('one', {min(cpus)})):
            r0 = os.times()
            w0 = time.perf_counter()
            proc = subprocess.run([sys.executable, '-m', 'logtool', *args], capture_output=True,
                                  text=True, check=False, cwd=REPO,
                                  preexec_fn=(lambda use=use: os.sched_setaffinity(0, use))
                                  if hasattr(os, 'sched_setaffinity') else None)
            wall = time.perf_counter() - w0
            r1 = os.times()
            if proc.returncode != 0:
                msg = f'logtool report failed ({proc.returncode}): {proc.stderr[-2000:]}'
                raise SystemExit(msg)
            out[key].append((wall, (r1.children_user - r0.children_user)
                             + (r1.children_system - r0.children_system)))
    return out


def stage_table(stats: pstats.Stats) -> list[tuple[str, int, float]]:
    """(label, calls, cumulative s) per stage present in the profile."""
    wanted = {(suffix, name) for _label, suffix, name in STAGES} | set(WATCH)
    by_key: dict[tuple[str, str], tuple[int, float]] = {}
    svg_by_file: dict[str, tuple[int, float]] = {}
    for (file, _line, func), (_cc, nc, _tt, ct, callers) in stats.stats.items():  # type: ignore[attr-defined]
        file = file.replace(os.sep, '/')
        for suffix, name in wanted:
            if func == name and file.endswith(suffix):
                n0, c0 = by_key.get((suffix, name), (0, 0.0))
                by_key[(suffix, name)] = (n0 + nc, c0 + ct)
        if func == 'to_svg' and file.endswith('reports/figures.py'):
            for (cfile, _cl, _cf), (_ccc, cnc, _ctt, cct) in callers.items():
                where = cfile.replace(os.sep, '/').rsplit('/', 1)[-1]
                n0, c0 = svg_by_file.get(where, (0, 0.0))
                svg_by_file[where] = (n0 + cnc, c0 + cct)
    rows = [(label, *by_key[(suffix, name)]) for label, suffix, name in STAGES
            if (suffix, name) in by_key]
    rows += [(f'  figures drawn in {where}', *v) for where, v in sorted(svg_by_file.items())]
    rows += [(f'[calls] {suffix}:{name}', *by_key[(suffix, name)]) for suffix, name in WATCH
             if (suffix, name) in by_key]
    return rows


def top_functions(stats: pstats.Stats, n: int = 25) -> list[tuple[str, int, float, float]]:
    """The n functions with the most own time: (where, calls, own s, cumulative s)."""
    rows = []
    for (file, line, func), (_cc, nc, tt, ct, _callers) in stats.stats.items():  # type: ignore[attr-defined]
        where = file.replace(os.sep, '/')
        for cut in ('/site-packages/', str(REPO) + '/'):
            if cut in where:
                where = where.split(cut, 1)[1]
        rows.append((f'{where}:{line}({func})', nc, tt, ct))
    return sorted(rows, key=lambda r: -r[2])[:n]


def main() -> int:
    """Run the benchmark; print the stage table and return 1 if the target is missed."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=10.0)
    parser.add_argument('--keep', type=Path, default=None,
                        help='Folder to keep (and reuse) the simulated log in.')
    parser.add_argument('--no-profile', action='store_true')
    parser.add_argument('--json', type=Path, default=None)
    parser.add_argument('--pstats', type=Path, default=None,
                        help='Also save the profile (pstats file) here.')
    parser.add_argument('--stages', type=int, default=1, metavar='N',
                        help='Warm runs with unprofiled per-stage CPU timers (the table takes '
                             'each stage\'s minimum over them; 0: none).')
    parser.add_argument('--process', type=int, default=3, metavar='N',
                        help='Whole-process runs of the same command (median; 0: none).')
    args = parser.parse_args()
    cpus = set(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else {0}
    if hasattr(os, 'sched_setaffinity'):
        os.sched_setaffinity(0, {min(cpus)})
    for var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
        os.environ.setdefault(var, '1')
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        path, owner = simulate_log(folder, args.minutes)
        t_sim = time.perf_counter() - t0
        size = path.stat().st_size / 2**20
        cli = ['report', str(path), '--airframe', str(owner), '-o', str(Path(tmp) / 'r.html'),
               '--json', '--md', '-q']
        first = run_report(cli)
        warm = run_report(cli)
        html = (Path(tmp) / 'r.html').read_text(encoding='utf-8')
        timed: dict[str, tuple[int, float]] = {}
        timed_cpu = []
        for _ in range(args.stages):
            cpu, got = timed_stages(cli)
            timed_cpu.append(cpu)
            for label, calls, sec in got:
                timed[label] = (calls, min(sec, timed.get(label, (0, sec))[1]))
        procs = run_processes(cli, args.process, cpus) if args.process > 0 else {}
        figures = html.count('<figure>')
        html_mib = len(html.encode()) / 2**20
        rows: list[tuple[str, int, float]] = []
        top: list[tuple[str, int, float, float]] = []
        prof_cpu = float('nan')
        if not args.no_profile:
            prof = cProfile.Profile(time.process_time)
            c0 = time.process_time()
            prof.enable()
            run_report(cli)
            prof.disable()
            prof_cpu = time.process_time() - c0
            stats = pstats.Stats(prof)
            if args.pstats:
                stats.dump_stats(args.pstats)
            rows, top = stage_table(stats), top_functions(stats)
    print(f'{args.minutes:g}-minute simulated log ({size:.1f} MiB, simulated in {t_sim:.1f} s); '
          f'report: first run {first[0]:.2f} s wall / {first[1]:.2f} s CPU, warm '
          f'{warm[0]:.2f} s wall / {warm[1]:.2f} s CPU (target < {TARGET_S:g} s); '
          f'{figures} figures, HTML {html_mib:.2f} MiB')
    proc_wall = statistics.median(w for w, _ in procs['all']) if procs else float('nan')
    for key, what in (('all', f'{len(cpus)} CPU'), ('one', '1 CPU')):
        if procs:
            runs = procs[key]
            print(f'whole process (python -m logtool report ..., warm caches) on {what}, median '
                  f'of {len(runs)}: {statistics.median(w for w, _ in runs):.2f} s wall / '
                  f'{statistics.median(c for _, c in runs):.2f} s CPU (runs '
                  f'{", ".join(f"{w:.2f}" for w, _ in runs)} s; target < {TARGET_S:g} s)')
    if timed:
        print(f'\nStages, unprofiled (CPU s, minimum of {args.stages} warm runs of '
              f'{min(timed_cpu):.2f}-{max(timed_cpu):.2f} s CPU; nested):')
        print(f'| {"stage":<58} | {"calls":>6} | {"CPU s":>7} |')
        print(f'|{"-" * 60}|{"-" * 8}|{"-" * 9}|')
        for label, (calls, sec) in timed.items():
            print(f'| {label:<58} | {calls:>6} | {sec:>7.2f} |')
    if rows:
        print(f'\nStages (profiled warm run, {prof_cpu:.2f} s CPU under cProfile; nested):')
        print(f'| {"stage":<58} | {"calls":>6} | {"CPU s":>7} |')
        print(f'|{"-" * 60}|{"-" * 8}|{"-" * 9}|')
        for label, calls, cum in rows:
            print(f'| {label:<58} | {calls:>6} | {cum:>7.2f} |')
        print('\nTop functions by own time:')
        print(f'| {"function":<78} | {"calls":>8} | {"own s":>6} | {"cum s":>6} |')
        for where, calls, tt, ct in top:
            print(f'| {where[-78:]:<78} | {calls:>8} | {tt:>6.2f} | {ct:>6.2f} |')
    if args.json:
        args.json.write_text(json.dumps({
            'minutes': args.minutes, 'log_mib': round(size, 2), 'first_wall_s': first[0],
            'first_cpu_s': first[1], 'warm_wall_s': warm[0], 'warm_cpu_s': warm[1],
            'figures': figures, 'html_mib': html_mib, 'target_s': TARGET_S,
            'process_cpus': len(cpus),
            'process_wall_s': [w for w, _ in procs.get('all', [])],
            'process_cpu_s': [c for _, c in procs.get('all', [])],
            'process_one_cpu_wall_s': [w for w, _ in procs.get('one', [])],
            'stages_unprofiled': [{'stage': k.strip(), 'calls': n, 'cpu_s': c}
                                  for k, (n, c) in timed.items()],
            'stages': [{'stage': s.strip(), 'calls': n, 'cpu_s': c} for s, n, c in rows],
            'top': [{'function': w, 'calls': n, 'own_s': t, 'cum_s': c} for w, n, t, c in top]},
            indent=2))
    return 0 if warm[0] < TARGET_S and not proc_wall >= TARGET_S else 1


if __name__ == '__main__':
    raise SystemExit(main())
