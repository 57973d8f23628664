"""EKF on a flight whose motor commands are logged at 50 Hz while the controller ran at 250 Hz.

Holding each 50 Hz sample lags the command by 8 ms and hides what the controller did in
between; the EKF interpolates commands logged slower than every third step
(identification.ekf_setup.commands_at). The flight is logtool.sim's, written as a real ULog
and read back.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from identification import identify_airframe
from identification.ekf_setup import commands_at
from identification.signals import FlightSignals
from logtool import open_log
from logtool.airframe import Airframe, load_airframe
from logtool.sim import SensorConfig, SimConfig, save_flight, simulate
from tests.conftest import REPO
from tests.identification.test_synthetic_flights import TOL

# what the EKF must determine on this flight (within 2x the LS tolerance and 3 of its own
# standard errors); the motor map comes out of a 50 Hz command log poorly determined: when the
# EKF identifies C_r, w_b or T_m all the same, the same bounds hold (never a confident wrong
# value). Drag is not checked (C_d_z is biased: a known weakness of the EKF's vertical drag,
# see /work/coord/s9/ekf_sweep.md).
CHECKED = ('c_T', 'c_M_over_J_zz', 'J_xx', 'J_yy')
IF_IDENTIFIED = ('C_r', 'w_b', 'T_m')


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
    for name in CHECKED + IF_IDENTIFIED:
        est = ekf[name]
        if name in IF_IDENTIFIED and not est.identifiable:
            continue
        assert est.identifiable, f'{name}: {est.reason}'
        err = est.value - truth[name]
        assert abs(err) <= 3 * est.stderr, f'{name}: |{err:.3g}| > 3 x {est.stderr:.3g}'
        assert abs(err) <= 2 * TOL[name] * truth[name], \
            f'{name}: {est.value:.5g} vs true {truth[name]:.5g}'


def _signals(t_cmd: np.ndarray, cmd: np.ndarray) -> FlightSignals:
    t = np.arange(0.0, 4.0, 0.004)
    z = np.zeros((len(t), 3))
    mot = pd.DataFrame({'m1': cmd}, index=pd.Index(t_cmd, name='t'))
    rate = 1.0 / float(np.median(np.diff(t_cmd)))
    return FlightSignals(t, 250.0, z, z, None, None, None, None, None, {'motor': rate},
                         raw={'motor': mot})


def test_slow_commands_are_interpolated_fast_ones_held() -> None:
    t_cmd = np.arange(0.0, 4.0, 0.02)
    cmd = 0.5 + 0.1 * np.sin(2 * np.pi * 0.5 * t_cmd)
    grid = np.arange(1000) * 0.004
    slow = commands_at(_signals(t_cmd, cmd), grid, 0.0, 0.004)
    # the mean over each 4 ms step of the line through the 50 Hz samples: no hold, no lag
    mid = np.interp(grid + 0.002, t_cmd, cmd)
    assert np.allclose(slow[:-5, 0], mid[:-5], atol=1e-6)
    fast = np.arange(0.0, 4.0, 0.004)
    held = commands_at(_signals(fast, 0.5 + 0.3 * np.sin(fast)), grid, 0.0, 0.004)
    assert np.allclose(held[:, 0], 0.5 + 0.3 * np.sin(fast)[:1000])
