"""Paper 001's yaw disturbance test (Fig. 7) in shape: MC-LADRC < LADRC < PID."""

from __future__ import annotations

import numpy as np
import pytest

from logtool.replay.yaw_experiment import (
    FIG6_SETTLING_S,
    paper_bandwidth,
    step_settling_time,
    yaw_disturbance_test,
)


@pytest.mark.parametrize('controller', ['pid', 'ladrc'])
def test_bandwidths_reproduce_fig6_settling_times(controller: str) -> None:
    w = paper_bandwidth(controller)
    assert step_settling_time(controller, w) == pytest.approx(FIG6_SETTLING_S[controller],
                                                              abs=0.01)


@pytest.mark.parametrize('j_z', [4.0, 20.0])
@pytest.mark.parametrize('seed', [0, 1])
def test_yaw_disturbance_ordering_matches_paper(j_z: float, seed: int) -> None:
    res = {c: yaw_disturbance_test(c, j_z=j_z, seed=seed) for c in ('mc-ladrc', 'ladrc', 'pid')}
    peaks = [res[c].peak_deg for c in ('mc-ladrc', 'ladrc', 'pid')]
    recov = [res[c].recovery_s for c in ('mc-ladrc', 'ladrc', 'pid')]
    assert peaks[0] < peaks[1] < peaks[2], peaks
    assert recov[0] < recov[1] < recov[2], recov
    # the known nozzle torque is cancelled up to the actuator lag: a fraction of LADRC's peak
    assert res['mc-ladrc'].peak_deg < 0.3 * res['ladrc'].peak_deg


def test_without_the_disturbance_nothing_separates_mc_from_plain_ladrc() -> None:
    a = yaw_disturbance_test('mc-ladrc', w0=0.0, omega_c=3.0)
    b = yaw_disturbance_test('ladrc', w0=0.0, omega_c=3.0)
    np.testing.assert_allclose(a.psi, b.psi)
    with pytest.raises(ValueError, match='unknown controller'):
        yaw_disturbance_test('lqr')
