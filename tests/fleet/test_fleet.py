"""logtool fleet: every shared log plus 30 simulated flights of three vehicles (one with a rotor
losing thrust flight by flight) on a two-worker LocalCluster; cache, error rows, Parquet without
logtool, the fleet page; drift and identity units."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from logtool.fleets import fleet
from logtool.fleets.drift import change_point, trend, vehicle_drift
from logtool.fleets.identity import load_names, name_for
from tests.conftest import FIXTURE_LOGS
from tests.fleet.simfleet import DRIFT_MOTOR, DRIFT_VEHICLE, fleet_folder

NOT_LOGS = {'README.md', 'manifest.json'}   # the shared folder's non-log files


@pytest.fixture(scope='module')
def client():
    from dask.distributed import Client

    from logtool.fleets.run import local_cluster

    cluster = local_cluster(2)
    with Client(cluster) as c:
        yield c
    cluster.close()


@pytest.mark.slow
def test_fleet_on_shared_logs_and_a_drifting_simulated_fleet(tmp_path, client) -> None:
    if not FIXTURE_LOGS.is_dir():
        pytest.skip('shared fixture logs absent')
    sim, names = fleet_folder(tmp_path)
    out = tmp_path / 'out'
    seen: list[str] = []
    table = fleet([FIXTURE_LOGS, sim], out, names=names, client=client,
                  progress=lambda done, total, path: seen.append(path))
    inputs = [p for p in FIXTURE_LOGS.iterdir() if not p.name.startswith('.')]
    assert len(table) == len(inputs) + 30 == len(seen)
    errors = {Path(f).name for f in table.loc[table['error'].notna(), 'file']}
    assert errors == NOT_LOGS
    found = table.attrs['findings']
    drift = [f for f in found if f['code'] == 'motor_drift']
    assert [(f['vehicle'], f['motor']) for f in drift] == [(f'vehicle-{DRIFT_VEHICLE}',
                                                            DRIFT_MOTOR)]
    d = table.attrs['drift']
    assert not d[d['vehicle'].isin(['vehicle-A', 'vehicle-C'])]['drift'].any()
    # the Parquet table reads without logtool (pyarrow; DuckDB reads the same file)
    code = ('import sys, pyarrow.parquet as pq; t = pq.read_table(sys.argv[1]).to_pandas(); '
            'assert "logtool" not in sys.modules; print(len(t), t["sha256"].nunique())')
    res = subprocess.run([sys.executable, '-c', code, str(out / 'fleet.parquet')],
                         capture_output=True, text=True, check=True, cwd='/')
    assert res.stdout.split()[0] == str(len(table))
    html = (out / 'fleet.html').read_text(encoding='utf-8')
    assert f'vehicle-{DRIFT_VEHICLE}: motor {DRIFT_MOTOR}' in html and '<script' not in html
    # a new log in the folder: only it is analysed, the rest comes from the cache
    shutil.copy(sim / 'A_00.ulg', sim / 'A_10.ulg')
    again = fleet([FIXTURE_LOGS, sim], out, names=names, client=client)
    assert len(again) == len(table) + 1 and again.attrs['analysed'] == 0   # same hash: cached
    (sim / 'new.ulg').write_bytes(b'not a flight log')
    third = fleet([sim], out, names=names, client=client)
    assert third.attrs['analysed'] == 1 and third['error'].notna().sum() == 1


def test_drift_trend_flags_a_slope_and_not_noise() -> None:
    rng = np.random.default_rng(1)
    noise = rng.normal(0, 0.01, 10)
    assert trend(0.5 + noise, np.full(10, 0.01))['p'] > 0.01
    t = trend(0.5 + 0.005 * np.arange(10) + noise / 5, np.full(10, 0.002))
    assert t['p'] < 1e-4 and abs(t['slope'] - 0.005) < 0.001
    k, tk = change_point(np.r_[np.zeros(6), np.ones(4)] + noise)
    assert k == 6 and tk > 10


def test_vehicle_drift_floor_and_identity_names(tmp_path) -> None:
    rows = pd.DataFrame({'file': [f'f{k}' for k in range(8)], 'error': None, 'vehicle': 'v',
                         'start_time': None, 'hover_command': 0.5 + 0.0001 * np.arange(8),
                         'hover_command_se': 1e-5, 'motor_share': [[0.0] * 4] * 8,
                         'motor_share_se': [[1e-3] * 4] * 8})
    d = vehicle_drift(rows)
    assert not d['drift'].any()   # significant but far below the 3 % floor
    names = tmp_path / 'names.toml'
    names.write_text('[vehicles]\n"logs/v7/*.ulg" = "vehicle-7"\n"x.bin" = "vehicle-3"\n')
    table = load_names(names)
    assert name_for('logs/v7/a.ulg', table) == 'vehicle-7'
    assert name_for('/data/x.bin', table) == 'vehicle-3' and name_for('y.bin', table) is None


def test_fleet_cli_rows_errors_and_page(tmp_path) -> None:
    from typer.testing import CliRunner

    from logtool.cli import app
    from logtool.sim.random_frames import random_airframe
    from tests.compare.simflights import fly

    logs = tmp_path / 'logs'
    logs.mkdir()
    fly(logs / 'a.ulg', random_airframe(3), seed=1, duration=8.0)
    (logs / 'a.truth.json').unlink()
    (logs / 'notes.txt').write_text('not a log')
    out = tmp_path / 'out'
    res = CliRunner().invoke(app, ['fleet', str(logs), '-o', str(out), '--workers', '1', '-q'])
    assert res.exit_code == 0, res.output
    table = pd.read_parquet(out / 'fleet.parquet')
    assert len(table) == 2 and table['error'].notna().sum() == 1
    assert table.loc[table['error'].isna(), 'hover_command'].between(0.2, 0.8).all()
    assert (out / 'fleet.html').exists()
    res = CliRunner().invoke(app, ['fleet', str(tmp_path / 'nothing*'), '-o', str(out)])
    assert res.exit_code == 2 and 'Traceback' not in res.output
