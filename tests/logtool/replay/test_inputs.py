"""ReplayInputs: the gyro clock, zero-order hold of setpoints, interpolation of states."""

from __future__ import annotations

import numpy as np
import pytest

from logtool.model import FlightLog, SourceInfo
from logtool.model.channels import make_channel
from logtool.replay import ReplayInputError, ReplayInputs, run_open_loop


def _log(**params: float) -> FlightLog:
    tg = np.arange(0.0, 2.0, 0.004)                     # gyro at 250 Hz
    ts = np.arange(0.102, 1.9, 0.05)                    # setpoints at 20 Hz, shorter span
    gyro = make_channel('gyro', tg, {'x': tg, 'y': 0 * tg, 'z': 0 * tg})
    sp = make_channel('rate_setpoint', ts, {'x': np.arange(len(ts), dtype=float),
                                            'y': 0 * ts, 'z': 0 * ts})
    return FlightLog(SourceInfo('ulog', 'synthetic', autopilot='px4'), {},
                     parameters=params, channels={'gyro': gyro, 'rate_setpoint': sp})


def test_grid_is_gyro_clock_over_common_span_with_hold_and_interp() -> None:
    inp = ReplayInputs.from_log(_log(), ('rate_setpoint',))
    assert inp.t[0] >= 0.102 and inp.t[-1] <= 1.852 + 1e-9
    assert np.allclose(np.diff(inp.t), 0.004)
    np.testing.assert_allclose(inp['gyro'][:, 0], inp.t)          # linear: exact on a ramp
    k = np.floor((inp.t - 0.102) / 0.05)
    np.testing.assert_allclose(inp['rate_setpoint'][:, 0], k)     # zero-order hold
    uni = ReplayInputs.uniform(_log(), ('rate_setpoint',), 100.0)
    np.testing.assert_allclose(np.diff(uni.t), 0.01)


def test_missing_channel_and_no_overlap() -> None:
    with pytest.raises(ReplayInputError, match='euler'):
        ReplayInputs.from_log(_log(), ('euler',))
    with pytest.raises(ReplayInputError, match='rate_setpoint'):
        run_open_loop(FlightLog(SourceInfo('ulog', 'x'), {}, channels={
            'gyro': make_channel('gyro', np.arange(3.0), {'x': np.zeros(3), 'y': np.zeros(3),
                                                        'z': np.zeros(3)})}), 'px4')


def test_px4_replay_on_synthetic_log_is_the_law() -> None:
    """P only (I = D = FF = 0): torque = P (sp - w) on every sample of the grid."""
    log = _log(MC_ROLLRATE_P=0.2, MC_ROLLRATE_I=0.0, MC_ROLLRATE_D=0.0, MC_ROLLRATE_K=1.0,
               IMU_DGYRO_CUTOFF=30.0)
    res = run_open_loop(log, 'px4')
    inp = ReplayInputs.from_log(log, ('rate_setpoint',))
    np.testing.assert_allclose(res.outputs['torque_x'],
                               0.2 * (inp['rate_setpoint'][:, 0] - inp['gyro'][:, 0]))
    assert res.metrics()['roll']['fidelity_r2'] is None            # nothing logged to compare
