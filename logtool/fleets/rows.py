"""One fleet-table row per log: the per-flight analysis flattened, or the error that stopped it.

Columns are plain (text, float, int, lists of text/float) so pandas, pyarrow and DuckDB read the
Parquet table without logtool. Quantities with an uncertainty carry a `_se` column (standard error
from the block bootstrap over steady windows, logtool.comparison.windows).
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from logtool.errors import LogImportWarning

ROW_VERSION = 1   # bump when the row layout or a measurement changes: the cache is keyed by it
COLUMNS = ('file', 'sha256', 'error', 'vehicle', 'vehicle_source', 'start_time', 'duration_s',
           'in_air_s', 'format', 'autopilot', 'software', 'hardware', 'n_motors', 'findings',
           'steady_basis', 'steady_s', 'voltage_v', 'hover_command', 'hover_command_se',
           'thrust_per_command', 'thrust_per_command_se', 'motor_share', 'motor_share_se',
           'vibration_m_s2', 'clips', 'overshoot_roll', 'overshoot_pitch', 'overshoot_yaw',
           'rise_time_roll_s', 'rise_time_pitch_s', 'rise_time_yaw_s', 'identified',
           'analysis_s')


def file_hash(path: Path) -> str:
    """sha256 of a file, or of a folder's files (names and contents, sorted)."""
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob('*') if p.is_file()) if path.is_dir() else [path]
    for p in files:
        if path.is_dir():
            h.update(p.relative_to(path).as_posix().encode())
        with p.open('rb') as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b''):
                h.update(chunk)
    return h.hexdigest()


def empty_row(path: str, sha: str) -> dict[str, Any]:
    """A row with every column, all unknown."""
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(file=path, sha256=sha, findings=[], motor_share=[], motor_share_se=[])
    return row


def _num(v: Any) -> float | None:
    return float(v) if isinstance(v, int | float) and math.isfinite(v) else None


def analyse_row(path: str, sha: str, *, mapping: str | None = None,
                airframe: str | None = None, identify: bool = False) -> dict[str, Any]:
    """Open and analyse one log into a row; any failure becomes the row's `error`."""
    import time

    t0 = time.perf_counter()
    row = empty_row(path, sha)
    try:
        row.update(_analyse(path, mapping, airframe, identify))
    except Exception as err:
        row['error'] = f'{type(err).__name__}: {err}'.splitlines()[0][:500]
    row['analysis_s'] = time.perf_counter() - t0
    return row


def pack_reference(log: Any) -> float | None:
    """The pack's full voltage [V]: the cell count from the parameters, else estimated from the
    highest logged voltage (cells = ceil(V_max / 4.25 V)) x 4.2 V, so one vehicle's flights share
    one reference (a log's own median voltage would hide a tired pack); None without a voltage."""
    from logtool.model.battery import CELL_FULL_V, MIN_VALID_V, reference_voltage

    if not log.has('battery'):
        return None
    ref = reference_voltage(log)
    if ref is None or not ref[1].startswith('median'):
        return None if ref is None else ref[0]
    v = log.channel('battery')['voltage'].to_numpy(np.float64)
    v = v[np.isfinite(v) & (v > MIN_VALID_V)]
    return float(math.ceil(v.max() / 4.25) * CELL_FULL_V) if len(v) else None


def _analyse(path: str, mapping: str | None, airframe: str | None,
             identify: bool) -> dict[str, Any]:
    from logtool.analysis import analyse
    from logtool.analysis.context import Flight
    from logtool.analysis.thrust_curve import thrust_curve
    from logtool.comparison.balance import shares, signatures
    from logtool.comparison.windows import (
        MIN_STEADY_S,
        NotDeterminable,
        bootstrap_means,
        hover_seconds,
        windows,
    )
    from logtool.fleets.identity import vehicle_identity
    from logtool.io import open_log

    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path, mapping=mapping)
    a = analyse(log, airframe=airframe, identify=identify, replay=False)
    src = log.source
    ident, where = vehicle_identity(log)
    out: dict[str, Any] = {
        'vehicle': ident, 'vehicle_source': where,
        'start_time': src.start_time.isoformat() if src.start_time is not None else None,
        'duration_s': _num(log.duration), 'in_air_s': _num(a.phases.in_air_s) if a.phases else None,
        'format': src.format, 'autopilot': src.autopilot, 'software': src.software,
        'hardware': src.hardware, 'findings': sorted(a.codes())}
    vib = a.noise.get('vibration') or {}
    out['vibration_m_s2'] = _num(vib.get('level_m_s2'))
    out['clips'] = int(vib['clips']) if isinstance(vib.get('clips'), int | float) else None
    for axis, est in (a.tracking.get('rate') or {}).items():
        if isinstance(est, dict) and est.get('plausible'):
            out[f'overshoot_{axis}'] = _num(est.get('overshoot'))
            out[f'rise_time_{axis}_s'] = _num(est.get('rise_time_s'))
    ident_res = a.identification
    if ident_res is not None:
        out['identified'] = json.dumps({'error': ident_res} if isinstance(ident_res, str)
                                       else ident_res.to_json(), default=str)
    fl = Flight(log, a.phases, airframe=a.model)
    if not fl.has_motors:
        return out
    out['n_motors'] = int(fl.motor.shape[1])
    try:
        w = windows(fl, hover_only=hover_seconds(fl) >= MIN_STEADY_S, v_ref=pack_reference(log))
    except NotDeterminable as err:
        out['steady_basis'] = f'not determinable: {err}'
        return out
    boot = bootstrap_means(w)
    mean = w.means.mean(axis=0)
    out.update(steady_basis=f'{w.basis}, {w.normalised}', steady_s=w.seconds,
               voltage_v=_num(w.voltage))
    share = mean / mean.mean() - 1.0
    share_b = boot / boot.mean(axis=1, keepdims=True) - 1.0
    out['motor_share'] = share.tolist()
    out['motor_share_se'] = share_b.std(axis=0, ddof=1).tolist()
    if fl.rotors is not None:
        g = signatures(fl.rotors)
        c, _ = shares(g, mean)
        cb, _ = shares(g, boot)
    else:
        c, cb = float(mean.mean()), boot.mean(axis=1)
    # thrust per unit command at hover [1 / f(c)], the weight taken as constant
    curve = thrust_curve(fl.airframe, log, fl.limits)
    tpc = 1.0 / float(curve.ratio(float(c), 1.0))
    tpc_b = 1.0 / curve.ratio(np.asarray(cb), 1.0)
    out.update(hover_command=float(c), hover_command_se=float(np.std(cb, ddof=1)),
               thrust_per_command=float(tpc), thrust_per_command_se=float(np.std(tpc_b, ddof=1)))
    return out
