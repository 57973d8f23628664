"""Thrust-stand data as identification input: c_T per rotor and the command-to-speed map.

A CSV of static thrust-stand samples (thrust, command, rotor speeds, voltage) is read through a
mapping TOML (see identification/stand_mappings/) that names the columns, their scales to SI and
whether the measured thrust is the whole vehicle's ("total") or one rotor's ("per_rotor").
The samples are grouped into runs of constant command; the last half of each run (the rotors
have settled) is averaged, so transients after a step do not bias the fits. On the run means:

    T = c_T sum_i w_i^2 + b          (common c_T; b is the load-cell tare)
    T = sum_i c_T,i w_i^2 + b        (per rotor; determined only as far as the rotor speeds differ)
    w_i = C_r,i sigma + w_b,i        (command-to-speed map, sigma = command / full scale)

all with HAC standard errors (`least_squares.fit`). A per-rotor c_T whose relative standard
error exceeds MAX_REL_SE is reported as not separable (rotors driven by one command have
collinear speeds) and the common c_T stands for every rotor. The result is written as an airframe
TOML ([propulsion] c_T, C_r, w_b, their [uncertainty], the per-rotor values in [thrust_stand])
that flight-log identification can use as a prior or compare with.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from identification.least_squares import IdentificationError, fit
from logtool.airframe import Airframe, dump_airframe, load_airframe

MAX_REL_SE = 0.15
MIN_RUN_SAMPLES = 2


@dataclass(frozen=True, slots=True)
class StandFit:
    """Thrust-stand identification (SI units; stderr one sigma, HAC).

    Attributes:
        c_T, c_T_se: Common thrust coefficient [N/(rad/s)^2] and its stderr.
        c_T_rotor, c_T_rotor_se: Per-rotor regression, shape (N,) (NaN stderr: not separable).
        c_T_rotor_separable: Whether each per-rotor value is determined (rel. stderr <= 15 %).
        C_r, C_r_se, w_b, w_b_se: Command-to-speed map per rotor, shape (N,) [rad/s].
        tare, r2_thrust, r2_speed: Thrust intercept [N], R^2 of the thrust and speed fits.
        n_runs: Constant-command runs used; n_samples: CSV rows read.
        mapping: Name of the mapping.
    """

    c_T: float
    c_T_se: float
    c_T_rotor: np.ndarray
    c_T_rotor_se: np.ndarray
    c_T_rotor_separable: np.ndarray
    C_r: np.ndarray
    C_r_se: np.ndarray
    w_b: np.ndarray
    w_b_se: np.ndarray
    tare: float
    r2_thrust: float
    r2_speed: np.ndarray
    n_runs: int
    n_samples: int
    mapping: str
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-ready dictionary (NaN -> None)."""
        def clean(v: Any) -> Any:
            if isinstance(v, np.ndarray):
                return [clean(x) for x in v.tolist()]
            if isinstance(v, float):
                return v if math.isfinite(v) else None
            return v
        return {f.name: clean(getattr(self, f.name)) for f in dataclasses.fields(self)}


def _column(frame: Any, spec: dict[str, Any], what: str) -> np.ndarray:
    col = spec.get('column')
    if col not in frame.columns:
        msg = f'thrust-stand mapping: {what} column {col!r} is not in the CSV'
        raise IdentificationError(msg)
    return frame[col].to_numpy(dtype=np.float64) * float(spec.get('scale', 1.0))


def read_stand(csv: Path | str, mapping: dict[str, Any]) -> dict[str, np.ndarray]:
    """Return thrust [N], sigma [0, 1], rotor speeds (n, N) [rad/s] (and voltage [V]) by mapping."""
    import pandas as pd
    try:
        frame = pd.read_csv(csv)
    except (OSError, ValueError) as err:
        msg = f'{csv}: cannot read thrust-stand CSV: {err}'
        raise IdentificationError(msg) from err
    rs = mapping.get('rotor_speed', {})
    names = [rs.get('pattern', 'rpm{n}').format(n=i + 1) for i in range(int(rs.get('count', 1)))]
    missing = [c for c in names if c not in frame.columns]
    if missing:
        msg = f'thrust-stand mapping: rotor-speed columns {missing} are not in the CSV'
        raise IdentificationError(msg)
    cmd = mapping.get('command', {})
    out = {'thrust': _column(frame, mapping.get('thrust', {}), 'thrust'),
           'sigma': _column(frame, cmd, 'command') / float(cmd.get('full_scale', 1.0)),
           'omega': frame[names].to_numpy(dtype=np.float64) * float(rs.get('scale', 1.0))}
    if 'voltage' in mapping:
        out['voltage'] = _column(frame, mapping['voltage'], 'voltage')
    return out


def run_means(sigma: np.ndarray, *cols: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Average the settled last half of each run of constant command; return (sigma, cols)."""
    edges = np.r_[0, np.nonzero(np.diff(sigma))[0] + 1, len(sigma)]
    keep = [(a + (b - a) // 2, b) for a, b in itertools.pairwise(edges)
            if b - a >= 2 * MIN_RUN_SAMPLES]
    s = np.array([sigma[a] for a, _ in keep])
    return s, [np.array([np.mean(c[a:b], axis=0) for a, b in keep]) for c in cols]


def fit_stand(csv: Path | str, mapping_path: Path | str) -> StandFit:
    """Fit c_T (common and per rotor) and the command-to-speed map from a thrust-stand CSV.

    Raises:
        IdentificationError: Unreadable CSV or mapping, missing columns, too few runs.
    """
    try:
        mapping = tomllib.loads(Path(mapping_path).read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        msg = f'{mapping_path}: cannot read thrust-stand mapping: {err}'
        raise IdentificationError(msg) from err
    raw = read_stand(csv, mapping)
    sigma, (thrust, omega) = run_means(raw['sigma'], raw['thrust'], raw['omega'])
    spinning = np.all(omega > 0.05 * np.max(omega), axis=1) & (sigma > 0)
    n_rot = omega.shape[1]
    if spinning.sum() < n_rot + 3:
        msg = f'thrust stand: only {int(spinning.sum())} runs with all rotors spinning'
        raise IdentificationError(msg)
    thrust, omega, sigma = thrust[spinning], omega[spinning], sigma[spinning]
    w2 = omega**2
    per_rotor = mapping.get('thrust_is', 'total') == 'per_rotor'
    w2_sum = w2[:, 0] if per_rotor else w2.sum(axis=1)
    common = fit(np.c_[w2_sum, np.ones(len(sigma))], thrust, ('c_T', 'tare'))
    c_T, c_T_se = common['c_T']
    notes = []
    if per_rotor or n_rot == 1:
        ct_r, ct_se = np.full(n_rot, c_T), np.full(n_rot, c_T_se)
    else:
        per = fit(np.c_[w2, np.ones(len(sigma))], thrust,
                  (*(f'c_T{i + 1}' for i in range(n_rot)), 'tare'))
        ct_r, ct_se = per.theta[:n_rot], per.stderr[:n_rot]
    separable = (ct_r > 0) & (ct_se <= MAX_REL_SE * np.abs(ct_r))
    if not separable.all():
        notes.append('per-rotor c_T not separable for rotors '
                     f'{[int(i) + 1 for i in np.nonzero(~separable)[0]]}: one command drives every '
                     'rotor, so their speeds are nearly collinear; the common c_T stands for them')
    C_r, C_r_se, w_b, w_b_se, r2s = (np.empty(n_rot) for _ in range(5))
    for i in range(n_rot):
        m = fit(np.c_[sigma, np.ones(len(sigma))], omega[:, i], ('C_r', 'w_b'))
        (C_r[i], C_r_se[i]), (w_b[i], w_b_se[i]) = m['C_r'], m['w_b']
        r2s[i] = m.quality.r2
    return StandFit(float(c_T), float(c_T_se), ct_r, ct_se, separable, C_r, C_r_se, w_b, w_b_se,
                    float(common['tare'][0]), float(common.quality.r2), r2s, len(sigma),
                    len(raw['sigma']), str(mapping.get('name', Path(mapping_path).stem)),
                    notes)


def stand_airframe(res: StandFit, base: Airframe) -> Airframe:
    """Return `base` with c_T, C_r, w_b from the stand, stderrs in [uncertainty], per rotor in
    [thrust_stand] (provenance 'thrust stand')."""
    unc = {**dict(base.extra.get('uncertainty', {})), 'c_T': res.c_T_se,
           'C_r': float(np.sqrt(np.mean(res.C_r_se**2))),
           'w_b': float(np.sqrt(np.mean(res.w_b_se**2)))}
    d = res.to_dict()
    table = {k: d[k] for k in ('c_T_rotor', 'C_r', 'C_r_se', 'w_b', 'w_b_se', 'r2_speed')}
    table['c_T_rotor_se'] = [x if x is not None else float('nan') for x in d['c_T_rotor_se']]
    table.update(c_T_rotor_separable=[bool(x) for x in res.c_T_rotor_separable],
                 tare_N=res.tare, r2_thrust=res.r2_thrust, n_runs=res.n_runs,
                 mapping=res.mapping, provenance='thrust stand')
    table = {k: v for k, v in table.items() if not (isinstance(v, float) and math.isnan(v))}
    extra = {**base.extra, 'uncertainty': unc, 'thrust_stand': table}
    return dataclasses.replace(base, c_T=res.c_T, C_r=float(np.mean(res.C_r)),
                               w_b=float(np.mean(res.w_b)), extra=extra)


def main(argv: list[str] | None = None) -> int:
    """python -m identification.thrust_stand CSV MAPPING [-o OUT.toml] [--airframe BASE.toml]."""
    import argparse
    import json
    import sys
    ap = argparse.ArgumentParser(prog='python -m identification.thrust_stand')
    ap.add_argument('csv')
    ap.add_argument('mapping')
    ap.add_argument('-o', '--output')
    ap.add_argument('--airframe')
    a = ap.parse_args(argv)
    try:
        res = fit_stand(a.csv, a.mapping)
        base_path = a.airframe or tomllib.loads(Path(a.mapping).read_text()).get('airframe')
        if a.output:
            if not base_path:
                print('error: no base airframe (--airframe or mapping "airframe")',
                      file=sys.stderr)
                return 2
            Path(a.output).write_text(dump_airframe(stand_airframe(res,
                                                                   load_airframe(base_path))))
    except Exception as err:  # one clear line, exit 2
        print(f'error: {err}', file=sys.stderr)
        return 2
    print(json.dumps(res.to_dict(), indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
