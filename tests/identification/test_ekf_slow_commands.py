"""EKF on a flight whose motor commands are logged at 50 Hz while the controller ran at 250 Hz.

Holding each 50 Hz sample lags the command by 8 ms and hides what the controller did in
between; before the EKF interpolated the commands and took that as input noise, it ran T_m and
C_r to its x10 bound on such logs (fixtures/sample.ulg). The flight is logtool.sim's, written as
a real ULog and read back.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from identification import identify_airframe
from identification.ekf import _slow_commands
from identification.signals import FlightSignals
from logtool import open_log
from logtool.airframe import Airframe, load_airframe
from logtool.sim import SensorConfig, SimConfig, save_flight, simulate
from tests.conftest import REPO
from tests.identification.test_synthetic_flights import TOL

# the motor map's offset and vertical drag come out of a 50 Hz command log biased in both LS and
# EKF (errors in variables, ~ +6 % on w_b); for them only the stated uncertainty is checked
WITHIN_STDERR = ('w_b', 'C_d_z')


def _truth(frame: Airframe) -> dict[str, float]:
    out = {k: float(getattr(frame, k)) for k in ('c_T', 'c_M', 'C_r', 'w_b', 'T_m', 'J_xx',
                                                 'J_yy', 'C_d_x', 'C_d_y', 'C_d_z')}
    out['c_M_over_J_zz'] = out['c_M'] / float(frame.J_zz)  # type: ignore[arg-type]
    return out


@pytest.fixture(scope='module')
def slow_command_result(tmp_path_factory: pytest.TempPathFactory):
    frame = load_airframe(REPO / 'fixtures' / 'airframes' / 'fx450.toml')
    cfg = SimConfig(manoeuvre='identification', duration=60.0, seed=2, log_rate_hz=50.0,
                    slow_log_rate_hz=20.0,
                    sensors=SensorConfig(esc_rate_hz=100.0, est_rate_hz=20.0,
                                         battery_rate_hz=5.0))
    tmp: Path = tmp_path_factory.mktemp('slow_commands')
    path, _ = save_flight(simulate(frame, cfg), tmp / 'flight.ulg', groundtruth=False)
    log = open_log(path)
    t_mot = log.channels['motor'].index.to_numpy()
    assert np.median(np.diff(t_mot)) == pytest.approx(0.02, rel=0.01)  # 50 Hz commands
    owner = Airframe(frame.name, frame.mass, frame.rotors, J_zz=frame.J_zz)
    return identify_airframe(log, owner, method='both'), _truth(frame)


def test_ekf_converges_with_50hz_commands(slow_command_result) -> None:
    result, truth = slow_command_result
    ekf = result.ekf
    assert ekf is not None
    for name, tol in TOL.items():
        est = ekf[name]
        assert est.identifiable, f'{name}: {est.reason}'
        err = est.value - truth[name]
        assert abs(err) <= 3 * est.stderr, f'{name}: |{err:.3g}| > 3 x {est.stderr:.3g}'
        if name not in WITHIN_STDERR:
            assert abs(err) <= 2 * tol * truth[name], \
                f'{name}: {est.value:.5g} vs true {truth[name]:.5g}'


def _signals(t_cmd: np.ndarray, cmd: np.ndarray) -> FlightSignals:
    t = np.arange(0.0, 4.0, 0.004)
    z = np.zeros((len(t), 3))
    mot = pd.DataFrame({'m1': cmd}, index=pd.Index(t_cmd, name='t'))
    rate = 1.0 / float(np.median(np.diff(t_cmd)))
    return FlightSignals(t, 250.0, z, z, None, None, None, None, None, {'motor': rate},
                         raw={'motor': mot})


def test_slow_commands_interpolate_and_measure_the_unlogged_variation() -> None:
    rng = np.random.default_rng(0)
    t_cmd = np.arange(0.0, 4.0, 0.02)
    smooth = 0.5 + 0.1 * np.sin(2 * np.pi * 0.5 * t_cmd)
    cmd = smooth + 0.01 * rng.standard_normal(len(t_cmd))
    idx = np.arange(0, 1000)
    out = _slow_commands(_signals(t_cmd, cmd), idx, 0.004)
    assert out is not None
    sigma, v, h = out
    assert h == pytest.approx(0.02)
    grid = np.arange(1000) * 0.004
    assert np.allclose(sigma[:, 0], np.interp(grid, t_cmd, cmd))  # no hold, no lag
    assert v == pytest.approx(0.01**2, rel=0.3)  # the white part the log cannot interpolate
    fast = np.arange(0.0, 4.0, 0.004)
    assert _slow_commands(_signals(fast, np.full(len(fast), 0.5)), idx, 0.004) is None
