"""Thrust-stand CSV through a mapping file: c_T with stderr, command-to-speed map, airframe TOML."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from identification.least_squares import IdentificationError
from identification.thrust_stand import fit_stand, stand_airframe
from logtool.airframe import airframe_from_dict, dump_airframe, load_airframe
from tests.conftest import REPO, fixture_log

MAPPING = REPO / 'identification' / 'stand_mappings' / 'imrclab_cf21.toml'


def _synthetic(tmp: Path, c_t: np.ndarray, seed: int = 1) -> Path:
    """A stand sweep of 4 rotors at one command with per-rotor speed spread, thrust in grams."""
    rng = np.random.default_rng(seed)
    pwm = np.repeat(np.arange(8000, 60001, 2000), 20).astype(float)
    rows = []
    gain = 1.0 + np.array([0.03, -0.02, 0.01, -0.03])
    for p in pwm:
        w = (2100.0 * p / 65535 + 440.0) * gain * (1 + 0.002 * rng.normal(size=4))
        thrust_g = (c_t @ w**2) / 0.00980665 + rng.normal() * 0.05 - 1.1
        rows.append([thrust_g, p, 3.8, *(w / 0.10471975511965977), 3.8, 1.0, 3.8])
    path = tmp / 'stand.csv'
    head = 'weight[g],pwm,vbat[V],rpm1,rpm2,rpm3,rpm4,v[V],i[A],p[W]'
    np.savetxt(path, np.array(rows), delimiter=',', header=head, comments='')
    return path


def test_synthetic_stand_truth(tmp_path: Path) -> None:
    c_t = np.full(4, 2.2e-8)
    res = fit_stand(_synthetic(tmp_path, c_t), MAPPING)
    assert abs(res.c_T / 2.2e-8 - 1) < 0.01
    assert abs(res.c_T - 2.2e-8) < 3 * res.c_T_se
    assert np.allclose(res.C_r, 2100.0 * (1 + np.array([0.03, -0.02, 0.01, -0.03])), rtol=0.01)
    assert res.tare == pytest.approx(-1.1 * 0.00980665, abs=2e-3)


def test_shared_stand_csv() -> None:
    csv = fixture_log('imrclab_cf21_thrust_stand_stock_prop.csv')
    res = fit_stand(csv, MAPPING)
    # measured: c_T 2.14e-8 +- 0.14e-8 N/(rad/s)^2, R^2 0.993 on 239 settled runs; published
    # Crazyflie 2.x values 2e-8..3.3e-8
    assert 1.9e-8 < res.c_T < 2.5e-8 and res.c_T_se / res.c_T < 0.15
    assert res.r2_thrust > 0.98 and res.n_runs > 100
    assert (res.r2_speed > 0.97).all() and np.all((res.C_r > 1500) & (res.C_r < 2800))
    # one command drives all four rotors: per-rotor c_T is not separable, and says so
    assert not res.c_T_rotor_separable.any() and 'not separable' in res.notes[0]
    frame = stand_airframe(res, load_airframe(REPO / 'fixtures/airframes/crazyflie21_owner.toml'))
    back = airframe_from_dict(tomllib.loads(dump_airframe(frame)))
    assert back.c_T == pytest.approx(res.c_T)
    assert back.extra['uncertainty']['c_T'] == pytest.approx(res.c_T_se)
    assert back.extra['thrust_stand']['provenance'] == 'thrust stand'


def test_bad_mapping_column(tmp_path: Path) -> None:
    bad = tmp_path / 'm.toml'
    bad.write_text(MAPPING.read_text().replace('weight[g]', 'nope'))
    with pytest.raises(IdentificationError, match='thrust column'):
        fit_stand(_synthetic(tmp_path, np.full(4, 2e-8)), bad)
