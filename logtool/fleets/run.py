"""Run the per-flight analysis of many logs on Dask, cache rows by file hash, write the outputs.

Outputs in OUT/: fleet.parquet (one row per input, logtool.fleets.rows.COLUMNS), drift.parquet
(one row per vehicle and quantity, logtool.fleets.drift), fleet.html, and cache/<sha256>.json (a
row per analysed file: re-running on a folder with new logs analyses only the new ones).
"""

from __future__ import annotations

import glob
import json
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from logtool.errors import ConfigError
from logtool.fleets.identity import load_names, name_for
from logtool.fleets.rows import COLUMNS, ROW_VERSION, analyse_row, empty_row, file_hash

Progress = Callable[[int, int, str], None]


def expand(inputs: Iterable[Path | str]) -> list[Path]:
    """Files (and ROS2 bag folders) of DIRs (recursively) and GLOBs, in a stable order."""
    out: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            out += _walk(p)
        elif p.exists():
            out.append(p)
        else:
            hits = sorted(glob.glob(str(item), recursive=True))
            if not hits:
                msg = f'{item}: no such file, folder or matching path'
                raise ConfigError(msg)
            for h in hits:
                out += _walk(Path(h)) if Path(h).is_dir() else [Path(h)]
    seen: set[str] = set()
    unique = []
    for p in out:
        if str(p) not in seen:
            seen.add(str(p))
            unique.append(p)
    return unique


def _walk(folder: Path) -> list[Path]:
    if (folder / 'metadata.yaml').exists():
        return [folder]   # a ROS2 bag is one log
    out: list[Path] = []
    for p in sorted(folder.iterdir()):
        if p.name.startswith('.'):
            continue
        out += _walk(p) if p.is_dir() else [p]
    return out


def _cache_path(cache: Path, sha: str, options: str) -> Path:
    return cache / f'{sha}-{options}.json'


def fleet(paths: Iterable[Path | str], out: Path | str | None = None, *,
          scheduler: str | None = None, workers: int | None = None,
          names: Path | str | Mapping[str, str] | None = None, mapping: Path | str | None = None,
          airframe: Path | str | None = None, identify: bool = False,
          progress: Progress | None = None, client: Any = None) -> pd.DataFrame:
    """Analyse every log on Dask and return the fleet table (one row per input).

    Args:
        paths: Log files, folders (walked recursively) or glob patterns.
        out: Folder for fleet.parquet, drift.parquet, fleet.html and the row cache; None: no
            files and no cache.
        scheduler: Address of a running Dask scheduler; None: a LocalCluster.
        workers: LocalCluster worker processes (default 2, one thread each).
        names: TOML file (or mapping) of path patterns -> vehicle names, overriding the log's
            own identity.
        mapping: Mapping TOML for CSV/Parquet logs (default: <log>.mapping.toml beside each).
        airframe: Owner's airframe TOML used for every log (one-vehicle fleets).
        identify: Also run airframe identification per log (slow; standard errors in
            `identified`).
        progress: Called (done, total, path) as each log finishes.
        client: An existing dask.distributed Client to use (tests, notebooks).

    Returns:
        The table; attrs['drift'] (per vehicle and quantity), attrs['findings'] (drift) and
        attrs['analysed'] (how many logs this run analysed; the others came from the cache).
    """
    files = expand(paths)
    table_names = dict(names) if isinstance(names, Mapping) else load_names(names)
    opts = f'v{ROW_VERSION}{"i" if identify else ""}' + (
        f'm{file_hash(Path(mapping))[:8]}' if mapping else '') + (
        f'a{file_hash(Path(airframe))[:8]}' if airframe else '')
    cache = Path(out) / 'cache' if out is not None else None
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
    rows: dict[int, dict[str, Any]] = {}
    todo: list[tuple[int, str, str]] = []
    for i, p in enumerate(files):
        try:
            sha = file_hash(p)
        except OSError as err:
            rows[i] = empty_row(str(p), '') | {'error': f'{type(err).__name__}: {err}'}
            continue
        hit = _cache_path(cache, sha, opts) if cache is not None else None
        if hit is not None and hit.exists():
            rows[i] = json.loads(hit.read_text(encoding='utf-8')) | {'file': str(p)}
        else:
            todo.append((i, str(p), sha))
    done = len(rows)
    if progress:
        for i in sorted(rows):
            progress(done, len(files), rows[i]['file'])
    if todo:
        for i, row in _run(todo, scheduler, workers, client, mapping, airframe, identify):
            rows[i] = row
            done += 1
            if cache is not None and row['sha256']:
                _cache_path(cache, row['sha256'], opts).write_text(json.dumps(row),
                                                                  encoding='utf-8')
            if progress:
                progress(done, len(files), row['file'])
    for row in rows.values():
        own = name_for(row['file'], table_names)
        if own is not None:
            row['vehicle'], row['vehicle_source'] = own, 'vehicle-name file'
    table = pd.DataFrame([rows[i] for i in sorted(rows)], columns=list(COLUMNS))
    table = finish(table, out)
    table.attrs['analysed'] = len(todo)   # logs analysed in this run (the rest came from cache)
    return table


MALLOC_TRIM = str(256 * 2**20)   # [bytes]


def local_cluster(workers: int) -> Any:
    """A LocalCluster of `workers` single-thread worker processes, no dashboard.

    Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, which returns every freed
    numpy/pandas buffer to the system and maps it in again: the per-flight analysis (many
    medium arrays) ran 2.5x slower in a worker than in a plain loop on this machine. The threshold
    is raised to 256 MiB for the workers started here; the workers' statistical profiler (a
    stack sample every 10 ms, for the dashboard) is off.
    """
    import dask
    from dask.distributed import LocalCluster

    key = 'distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_'
    with dask.config.set({key: MALLOC_TRIM, 'distributed.worker.profile.enabled': False}):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            dashboard_address=None)


def _run(todo: list[tuple[int, str, str]], scheduler: str | None, workers: int | None,
         client: Any, mapping: Path | str | None, airframe: Path | str | None,
         identify: bool) -> Iterable[tuple[int, dict[str, Any]]]:
    from dask.distributed import Client, as_completed

    own = None
    if client is None:
        if scheduler:
            client = own = Client(scheduler)
        else:
            client = own = Client(local_cluster(workers or 2))
    try:
        futures = {client.submit(analyse_row, path, sha, key=f'logtool-row-{sha}-{i}',
                                 mapping=str(mapping) if mapping else None,
                                 airframe=str(airframe) if airframe else None,
                                 identify=identify): i for i, path, sha in todo}
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                row = fut.result()
            except Exception as err:
                _, path, sha = next(t for t in todo if t[0] == i)
                row = empty_row(path, sha) | {'error': f'{type(err).__name__}: {err}'[:500]}
            yield i, row
    finally:
        if own is not None:
            cluster = getattr(own, 'cluster', None)
            own.close()
            if cluster is not None:
                cluster.close()


def finish(table: pd.DataFrame, out: Path | str | None) -> pd.DataFrame:
    """Drift per vehicle, and the Parquet/HTML outputs when `out` is given."""
    from logtool.fleets.drift import drift_findings, vehicle_drift

    drift = vehicle_drift(table) if len(table) else pd.DataFrame()
    found = drift_findings(drift) if len(drift) else []
    table.attrs['drift'] = drift
    table.attrs['findings'] = found
    if out is not None:
        from logtool.fleets.html import render

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        plain = table.copy()
        plain.attrs = {}
        plain.to_parquet(out / 'fleet.parquet', index=False)
        d = drift.copy()
        d.attrs = {}
        d.to_parquet(out / 'drift.parquet', index=False)
        (out / 'fleet.html').write_text(render(table, drift, found), encoding='utf-8')
    return table
