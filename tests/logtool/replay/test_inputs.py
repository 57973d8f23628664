"""ReplayInputs: the gyro clock, zero-order hold of setpoints, interpolation of states."""

from __future__ import annotations

import numpy as np
import pandas as pd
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


def test_topic_at_samples_places_each_message_on_its_input_sample() -> None:
    from logtool.replay.inputs import topic_at_samples

    t = np.arange(0.0, 1.0, 0.004)
    ts = t[[10, 60, 110, 160]] + 0.0003                  # input sample stamps (jittered)
    frame = pd.DataFrame({'timestamp_sample': ts, 'u': [1.0, 2.0, 3.0, 4.0]},
                         index=pd.Index(ts + 0.002, name='t'))
    log = FlightLog(SourceInfo('ulog', 'synthetic'), {'out': frame})
    got = topic_at_samples(log, 'out', ['u'], t, time_field='timestamp_sample')
    assert got is not None
    np.testing.assert_array_equal(np.flatnonzero(np.isfinite(got[:, 0])), [10, 60, 110, 160])
    np.testing.assert_array_equal(got[[10, 60, 110, 160], 0], [1, 2, 3, 4])
    # without the input stamp: the last sample at or before the message
    late = topic_at_samples(log, 'out', ['u'], t)
    assert late is not None and np.flatnonzero(np.isfinite(late[:, 0])).tolist() == [
        10, 60, 110, 160]


def test_attitude_error_integral_is_the_rate_integral() -> None:
    """A constant body rate about a tilted axis: the attitude increments equal w dt, so the
    error integral of a target equal to the rate is ~0 (and = dt x target - w dt otherwise)."""
    from logtool.model.frames import quat_multiply, quat_to_euler
    from logtool.replay.ardupilot_fidelity import attitude_error_integral

    dt, n = 0.1, 50
    w = np.array([0.3, -0.2, 0.5])                       # rad/s, body
    ang = np.linalg.norm(w) * dt
    dq = np.r_[np.cos(ang / 2), np.sin(ang / 2) * w / np.linalg.norm(w)]
    q = np.zeros((n, 4))
    q[0] = [np.cos(0.1), np.sin(0.1), 0.0, 0.0]
    for k in range(1, n):
        q[k] = quat_multiply(q[k - 1][None, :], dq[None, :])[0]
    t = np.arange(n) * dt
    eul = quat_to_euler(q)
    log = FlightLog(SourceInfo('dataflash', 'synthetic', autopilot='ardupilot'), {},
                    channels={'euler': make_channel('euler', t, {
                        'roll': eul[:, 0], 'pitch': eul[:, 1], 'yaw': eul[:, 2]})})
    ei = attitude_error_integral(log, t, np.tile(w, (n, 1)))
    assert ei is not None
    np.testing.assert_allclose(ei, 0.0, atol=1e-9)
    ei2 = attitude_error_integral(log, t, np.zeros((n, 3)))
    np.testing.assert_allclose(ei2[1:], np.tile(-w * dt, (n - 1, 1)), atol=1e-9)
