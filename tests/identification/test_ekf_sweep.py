"""Sweep of the independent EKF against least squares on random airframes (run by hand).

`nice -n 10 python -m tests.identification.test_ekf_sweep [--cases N] [--out TABLE.md]` flies
N random airframes per format (ULog seeds 101.., DataFlash seeds 201..) with
logtool.sim.random_frames' realism (rotor inertia, thrust curve, c_T spread, motor delay, 1 kHz
IMU) and wind with gusts, identifies each with method='both' and writes the table: per
parameter the |error| median / p90 / max, the share within the tolerance (LS 1x, EKF 1.5x), the
95 % interval coverage and the correlation of the EKF's errors with the LS errors.
The pytest entry (marked slow) runs 3 cases per format and checks the EKF identifies c_T.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

TOL = {'C_r': 0.01, 'w_b': 0.01, 'c_T': 0.02, 'c_M_over_J_zz': 0.03, 'J_xx': 0.05,
       'J_yy': 0.05, 'T_m': 0.10, 'C_d_x': 0.15, 'C_d_y': 0.15, 'C_d_z': 0.15}
EKF_FACTOR = 1.5


def fly_case(suffix: str, seed: int, folder: Path) -> dict[str, dict[str, list[float] | None]]:
    """Fly and identify one random airframe; {'ls'|'ekf': {name: [rel error, rel stderr]}}."""
    from identification import identify_airframe
    from logtool import open_log
    from logtool.airframe import Airframe
    from logtool.sim import SensorConfig, SimConfig, save_flight, simulate
    from logtool.sim.random_frames import random_airframe, random_realism, random_wind

    fr = random_airframe(seed)
    path = folder / f'f{seed}{suffix}'
    if not path.exists():
        cfg = SimConfig(manoeuvre='identification', duration=60.0, seed=seed,
                        sensors=SensorConfig(esc_rate_hz=100.0), realism=random_realism(seed),
                        disturbances=random_wind(seed))
        save_flight(simulate(fr, cfg), path, groundtruth=False)
    res = identify_airframe(open_log(path), Airframe(fr.name, fr.mass, fr.rotors, J_zz=fr.J_zz),
                            method='both')
    truth = {k: float(getattr(fr, k)) for k in TOL if k != 'c_M_over_J_zz'}
    truth['c_M_over_J_zz'] = float(fr.c_M) / float(fr.J_zz)  # type: ignore[arg-type]
    out: dict[str, dict[str, list[float] | None]] = {}
    for method, params in (('ls', res.parameters), ('ekf', res.ekf or {})):
        out[method] = {}
        for name, true in truth.items():
            est = params.get(name)
            out[method][name] = ([est.value / true - 1.0, est.stderr / abs(true)]
                                 if est is not None and est.identifiable else None)
    return out


def _stats(errs: list[float], ses: list[float], tol: float, n: int) -> str:
    if not errs:
        return f'0/{n} | - | - | - | - | -'
    a = np.abs(np.array(errs))
    cover = np.mean(a <= 1.96 * np.array(ses))
    return (f'{len(a)}/{n} | {100 * np.median(a):.2f} | {100 * np.percentile(a, 90):.2f} | '
            f'{100 * a.max():.2f} | {np.sum(a <= tol)}/{n} | {100 * cover:.0f} %')


def table(rows: list[dict[str, dict[str, list[float] | None]]]) -> str:
    """Markdown table of the sweep results."""
    n = len(rows)
    lines = ['| parameter | method | identified | median % | p90 % | max % | within tol | '
             '95 % coverage | r(EKF, LS) |', '|---|---|---|---|---|---|---|---|---|']
    for name, tol in TOL.items():
        pairs = [(r['ls'][name], r['ekf'][name]) for r in rows
                 if r['ls'][name] is not None and r['ekf'][name] is not None]
        corr = (float(np.corrcoef([p[0][0] for p in pairs], [p[1][0] for p in pairs])[0, 1])
                if len(pairs) >= 3 else math.nan)
        for method, factor in (('LS', 1.0), ('EKF', EKF_FACTOR)):
            got = [r[method.lower()][name] for r in rows]
            ok = [g for g in got if g is not None]
            stats = _stats([g[0] for g in ok], [g[1] for g in ok], factor * tol, n)
            c = f'{corr:+.2f} (n={len(pairs)})' if method == 'EKF' and math.isfinite(corr) else ''
            lines.append(f'| {name} (tol {100 * factor * tol:g} %) | {method} | {stats} | {c} |')
    return '\n'.join(lines)


def sweep(cases: int, folder: Path) -> list[dict[str, dict[str, list[float] | None]]]:
    """Run `cases` airframes per format."""
    specs = [('.ulg', 101 + i) for i in range(cases)] + [('.bin', 201 + i) for i in range(cases)]
    return [fly_case(suffix, seed, folder) for suffix, seed in specs]


@pytest.mark.slow
def test_ekf_sweep_small(tmp_path: Path) -> None:
    rows = sweep(3, tmp_path)
    assert all(r['ekf']['c_T'] is not None for r in rows)
    errs = np.abs([r['ekf']['c_T'][0] for r in rows])  # type: ignore[index]
    assert errs.max() <= EKF_FACTOR * TOL['c_T'], errs


def main() -> None:
    """Command line: run the sweep and write the table (and the raw rows as JSON beside it)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--cases', type=int, default=10)
    ap.add_argument('--out', type=Path, default=None)
    ap.add_argument('--cache', type=Path, default=None, help='folder to keep the flights in')
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.cache or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        rows = sweep(args.cases, folder)
    text = table(rows)
    print(text)
    if args.out:
        args.out.write_text(text + '\n')
        args.out.with_suffix('.json').write_text(json.dumps(rows))


if __name__ == '__main__':
    main()
