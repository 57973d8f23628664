"""Yaw with rotor inertia (truth from logtool.sim, J_r != 0), provenance of combined values, HAC."""

from __future__ import annotations

import numpy as np
import pytest

from identification import identify_airframe
from identification.least_squares import fit
from logtool import open_log
from logtool.airframe import Airframe
from logtool.sim import SensorConfig, SimConfig, save_flight, simulate
from logtool.sim.random_frames import random_airframe


@pytest.fixture(scope='module')
def jr_result(tmp_path_factory: pytest.TempPathFactory):
    frame = random_airframe(2)   # J_r from the propeller size (rotor_inertia=True)
    cfg = SimConfig(manoeuvre='identification', duration=60.0, seed=2,
                    sensors=SensorConfig(esc_rate_hz=100.0))
    path, _ = save_flight(simulate(frame, cfg), tmp_path_factory.mktemp('jr') / 'f.ulg',
                          groundtruth=False)
    owner = Airframe(frame.name, frame.mass, frame.rotors, J_zz=frame.J_zz,
                     extra={'uncertainty': {'J_zz': 0.04 * frame.J_zz}})
    return frame, identify_airframe(open_log(path), owner, method='ls')


def test_yaw_with_rotor_reaction_torque(jr_result) -> None:
    frame, res = jr_result
    p = res.parameters
    ratio = p['c_M_over_J_zz']
    assert ratio.identifiable, ratio.reason
    assert ratio.fit.r2 > 0.9                                    # measured 0.993
    assert abs(ratio.value / (frame.c_M / frame.J_zz) - 1) < 0.03   # measured +0.85 %
    jr = p['J_r_over_J_zz']
    assert jr.identifiable, jr.reason
    assert abs(jr.value / (frame.J_r / frame.J_zz) - 1) < 0.10      # measured -0.89 %
    assert abs(p['J_r'].value / frame.J_r - 1) < 0.10


def test_combined_provenance_propagates_file_uncertainty(jr_result) -> None:
    _, res = jr_result
    p = res.parameters
    c_M = p['c_M']
    assert c_M.extra['provenance'] == 'combined'
    assert p['c_M_over_J_zz'].extra['provenance'] == 'identified'
    assert c_M.stderr / c_M.value >= 0.04                   # J_zz's 4 % is in c_M's stderr
    assert 'airframe file' in c_M.note
    doc = res.to_json()['parameters']
    assert doc['c_M']['provenance'] == 'combined'
    assert doc['c_M']['provenance_detail']['file_stderr_source'] == \
        'the airframe file [uncertainty]'
    assert not p['J_zz'].identifiable                       # no c_M in the file


def test_hac_covers_correlated_residuals() -> None:
    """AR(1) errors (rho 0.95) on a slow regressor: the 95 % interval covers in ~95 % of draws."""
    rng = np.random.default_rng(5)
    n, hits, trials = 4000, 0, 200
    x = np.sin(np.arange(n) * 2 * np.pi / 400.0)
    for _ in range(trials):
        e = np.empty(n)
        e[0] = rng.normal()
        w = rng.normal(size=n) * np.sqrt(1 - 0.95**2)
        for i in range(1, n):
            e[i] = 0.95 * e[i - 1] + w[i]
        res = fit(np.c_[x, np.ones(n)], 2.0 * x + 0.3 * e, ('k', 'bias'))
        k, ke = res['k']
        hits += abs(k - 2.0) <= 1.96 * ke
    assert 0.85 <= hits / trials <= 0.995


def test_provenance_in_toml_and_markdown(jr_result) -> None:
    import tomllib

    from identification.outputs import airframe_toml, markdown_table
    from logtool.airframe import airframe_from_dict
    frame, res = jr_result
    owner = Airframe(frame.name, frame.mass, frame.rotors, J_zz=frame.J_zz)
    text = airframe_toml(owner, res.parameters, res.derived)
    back = airframe_from_dict(tomllib.loads(text))
    prov = back.extra['identification']
    assert prov['c_M_provenance'] == 'combined'
    assert prov['c_M_over_J_zz_provenance'] == 'identified'
    assert back.J_r == pytest.approx(res.parameters['J_r'].value)
    md = markdown_table(owner, res.parameters, res.derived)
    assert 'combined (× airframe file)' in md and 'ls: identified' in md
