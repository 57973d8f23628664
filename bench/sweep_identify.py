"""Least-squares identification sweep over random airframes with the realism switched on.

Usage: nice -n 10 python bench/sweep_identify.py [--n 20] [--duration 88] [--jobs 2]
       [--method ls] [--thr-mdl-fac F] [--esc-rate HZ] [--manoeuvre M] [--out TABLE.md]
       [--json OUT]

Per format (ULog and DataFlash) `--n` random quad-X airframes (logtool.sim.random_frames) fly the
identification flight as flown (`identification_flight`: 1.5 s at the armed idle on the
ground, the 1.5 s take-off throttle slew, a 3 s climb, the 73 s identification sequence, a 5 s
descent, the land detector's 1.5 s and the idle to the end; `--manoeuvre
identification_takeoff` ends in the air, `identification` starts hovering) with rotor
inertia, thrust curve, c_T spread, motor delay, 1 kHz IMU, wind with gusts and turbulence,
blade-pass vibration and logging drawn in 50-250 Hz. Each case reports, per parameter, the
relative error against the truth the simulator used and whether the 95 % interval (1.96
stderr) covers it; the table gives median / p90 / max |error|, the share within the issue-13
tolerance and the coverage.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

# issue 13 tolerances (relative), reached in >= 90 % of cases
TOLERANCE = {'C_r': 0.01, 'w_b': 0.01, 'c_T': 0.02, 'c_M_over_J_zz': 0.03, 'J_xx': 0.05,
             'J_yy': 0.05, 'T_m': 0.10, 'C_d_x': 0.15, 'C_d_y': 0.15, 'C_d_z': 0.15}
FORMATS = ('.ulg', '.bin')
SEED_BASE = {'.ulg': 1000, '.bin': 2000}


def case_settings(suffix: str, seed: int, duration: float,
                  thr_mdl_fac: float | None = None,
                  manoeuvre: str = 'identification_flight',
                  esc_rate_hz: float | None = None) -> tuple[Any, Any]:
    """Return (airframe, SimConfig) of one sweep case: every realism switch on, rates drawn
    (`thr_mdl_fac`: a fixed motor thrust curve instead of the drawn one; `esc_rate_hz`: the
    ESC RPM at that rate instead of the drawn one, the other draws unchanged)."""
    from dataclasses import replace

    from logtool.sim import SensorConfig, SimConfig
    from logtool.sim.faults import Faults
    from logtool.sim.random_frames import random_airframe, random_realism, random_wind

    rng = np.random.default_rng([seed, 13])
    frame = random_airframe(seed)
    log_rate = float(rng.choice([50.0, 100.0, 125.0, 250.0]))
    esc_rate = float(rng.choice([50.0, 100.0, 200.0]))
    imu_rate = float(rng.choice([125.0, 250.0]))
    sensors = SensorConfig(imu_rate_hz=imu_rate,
                           esc_rate_hz=esc_rate if esc_rate_hz is None else esc_rate_hz)
    realism = random_realism(seed)
    if thr_mdl_fac is not None:
        realism = replace(realism, thr_mdl_fac=thr_mdl_fac)
    cfg = SimConfig(manoeuvre=manoeuvre, duration=duration, seed=seed,
                    log_rate_hz=log_rate, sensors=sensors, realism=realism,
                    disturbances=random_wind(seed),
                    faults=Faults(vibration_g=float(rng.uniform(0.5, 2.0))))
    return frame, cfg


def truth_of(frame: Any, result: Any) -> dict[str, float]:
    """True values of the swept parameters (c_T: the trimmed hover's, which is what sum w_i^2
    determines, logtool.sim.flight.trimmed_hover_c_t. Against the rotors' arithmetic mean the
    LS c_T was 0.03-0.05 % low on average, up to 0.32 %, at z down to -10.7; against their
    harmonic mean, the equal-share value, +0.015 % on average, up to +0.18 % at z 5.4, 95 %
    coverage 89 % on 100 ULog flights: the yaw balance does not let the rotors share equally)."""
    c_t = float(result.truth['c_T_trimmed_hover'])
    return {'C_r': frame.C_r, 'w_b': frame.w_b, 'c_T': c_t,
            'c_M_over_J_zz': frame.c_M / frame.J_zz, 'J_xx': frame.J_xx, 'J_yy': frame.J_yy,
            'T_m': frame.T_m, 'C_d_x': frame.C_d_x, 'C_d_y': frame.C_d_y,
            'C_d_z': frame.C_d_z}


def run_case(suffix: str, seed: int, duration: float = 88.0, method: str = 'ls',
             thr_mdl_fac: float | None = None,
             manoeuvre: str = 'identification_flight',
             esc_rate_hz: float | None = None) -> dict[str, Any]:
    """Simulate, save, open and identify one case; return its settings and per-parameter rows."""
    from identification import identify_airframe
    from logtool import open_log
    from logtool.airframe import Airframe
    from logtool.sim import save_flight, simulate

    frame, cfg = case_settings(suffix, seed, duration, thr_mdl_fac, manoeuvre, esc_rate_hz)
    result = simulate(frame, cfg)
    with tempfile.TemporaryDirectory() as d:
        path, _ = save_flight(result, Path(d) / f'f{suffix}', groundtruth=False)
        owner = Airframe(frame.name, frame.mass, frame.rotors, J_zz=frame.J_zz)
        ident = identify_airframe(open_log(path), owner, method=method)
    rows: dict[str, Any] = {}
    params = ident.parameters
    for name, true in truth_of(frame, result).items():
        est = params.get(name)
        if est is None or not est.identifiable:
            rows[name] = {'identified': False, 'reason': est.reason if est else 'missing'}
            continue
        err = float(est.value) / true - 1.0
        z = (float(est.value) - true) / float(est.stderr) if est.stderr else math.inf
        rows[name] = {'identified': True, 'error': err, 'z': z}
    return {'format': suffix, 'seed': seed, 'log_rate_hz': cfg.log_rate_hz,
            'esc_rate_hz': cfg.sensors.esc_rate_hz, 'imu_rate_hz': cfg.sensors.imu_rate_hz,
            'thr_mdl_fac': cfg.realism.thr_mdl_fac, 'rows': rows}


def _one(args: tuple[str, int, float, str, float | None, str, float | None]) -> dict[str, Any]:
    try:
        return run_case(*args)
    except Exception as err:  # a failed case is a row of the table
        return {'format': args[0], 'seed': args[1], 'error': f'{type(err).__name__}: {err}',
                'rows': {}}


EKF_TOLERANCE_SCALE = 1.5   # issue 13: the EKF within 1.5x the least-squares tolerances


def summarise(cases: list[dict[str, Any]], scale: float = 1.0) -> list[dict[str, Any]]:
    """Per format and parameter: n, identified, median / p90 / max |error|, within (the
    tolerance times `scale`), coverage."""
    out = []
    for suffix in FORMATS:
        sub = [c for c in cases if c['format'] == suffix]
        for name, tol in ((k, v * scale) for k, v in TOLERANCE.items()):
            got = [c['rows'][name] for c in sub if c['rows'].get(name, {}).get('identified')]
            a = np.abs([g['error'] for g in got])
            z = np.abs([g['z'] for g in got])
            out.append({'format': suffix, 'parameter': name, 'n': len(sub),
                        'identified': len(got),
                        'median': float(np.median(a)) if len(a) else None,
                        'p90': float(np.percentile(a, 90)) if len(a) else None,
                        'max': float(a.max()) if len(a) else None,
                        'within': float(np.mean(a <= tol)) if len(a) else None,
                        'coverage': float(np.mean(z <= 1.96)) if len(z) else None,
                        'tolerance': tol})
    return out


def markdown(summary: list[dict[str, Any]], cases: list[dict[str, Any]], args: Any) -> str:
    """The sweep table in Markdown."""
    def pct(x: float | None) -> str:
        return '-' if x is None else f'{100 * x:.2f} %'

    curve = '0.5-1' if args.thr_mdl_fac is None else f'{args.thr_mdl_fac:g}'
    esc = '50/100/200 Hz' if args.esc_rate is None else f'{args.esc_rate:g} Hz'
    lines = [f'# LS identification sweep ({args.n} airframes per format, {args.duration:g} s '
             f'{args.manoeuvre} flight, method {args.method})', '',
             f'Realism on in every case: rotor inertia, thrust curve (THR_MDL_FAC {curve}), c_T '
             'spread 1-4 %, motor delay 0-10 ms, 1 kHz raw IMU, wind up to 4 m/s with gust and '
             'turbulence, blade-pass vibration 0.5-2 g; motor/rate logging drawn from 50, 100, '
             f'125, 250 Hz, ESC RPM {esc}, IMU 125/250 Hz. Owner file: mass, rotors, J_zz.',
             '', '| format | parameter | identified | median | p90 | max | within tol (tol) | '
             '95 % coverage |', '|---|---|---|---|---|---|---|---|']
    lines.extend(f"| {r['format']} | {r['parameter']} | {r['identified']}/{r['n']} | "
                 f"{pct(r['median'])} | {pct(r['p90'])} | {pct(r['max'])} | "
                 f"{pct(r['within'])} ({100 * r['tolerance']:g} %) | {pct(r['coverage'])} |"
                 for r in summary)
    failed = [c for c in cases if 'error' in c]
    if failed:
        lines += ['', 'Failed cases:', *[f"- {c['format']} seed {c['seed']}: {c['error']}"
                                          for c in failed]]
    return '\n'.join(lines) + '\n'


def main() -> int:
    """Run the sweep and write the Markdown table (and optionally the raw JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--n', type=int, default=20)
    parser.add_argument('--duration', type=float, default=88.0)
    parser.add_argument('--manoeuvre', default='identification_flight',
                        help='identification_flight (armed on the ground, take-off, the sequence, '
                             'landing), identification_takeoff (ends in the air) or '
                             'identification (starts hovering)')
    parser.add_argument('--jobs', type=int, default=2)
    parser.add_argument('--method', default='ls', choices=('ls', 'ekf', 'both'))
    parser.add_argument('--out', type=Path, default=None)
    parser.add_argument('--json', type=Path, default=None)
    parser.add_argument('--thr-mdl-fac', type=float, default=None,
                        help='fixed motor thrust curve (1: affine speed map) instead of 0.5-1')
    parser.add_argument('--esc-rate', type=float, default=None,
                        help='ESC RPM rate [Hz] instead of the drawn 50/100/200 (real ESC '
                             'telemetry is often logged at 3-25 Hz)')
    args = parser.parse_args()
    jobs = [(s, SEED_BASE[s] + i, args.duration, args.method, args.thr_mdl_fac, args.manoeuvre,
             args.esc_rate) for s in FORMATS for i in range(args.n)]
    if args.jobs > 1:
        from multiprocessing import get_context
        with get_context('spawn').Pool(args.jobs) as pool:
            cases = pool.map(_one, jobs, chunksize=1)
    else:
        cases = [_one(j) for j in jobs]
    summary = summarise(cases, EKF_TOLERANCE_SCALE if args.method == 'ekf' else 1.0)
    text = markdown(summary, cases, args)
    print(text)
    if args.out:
        args.out.write_text(text)
    if args.json:
        args.json.write_text(json.dumps({'cases': cases, 'summary': summary}, indent=1,
                                        default=str))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
