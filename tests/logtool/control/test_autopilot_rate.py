"""PX4 RateControl and ArduPilot AC_PID kernels: gain reading, law, limits, filters."""

from __future__ import annotations

import numpy as np
import pytest

from logtool.control.ardupilot_rate import ArdupilotRateController, ArdupilotRateParams
from logtool.control.px4_rate import Px4RateController, Px4RateParams

PX4 = {'MC_ROLLRATE_P': 0.15, 'MC_ROLLRATE_I': 0.2, 'MC_ROLLRATE_D': 0.003,
       'MC_ROLLRATE_FF': 0.01, 'MC_ROLLRATE_K': 2.0, 'MC_PITCHRATE_P': 0.1,
       'MC_PITCHRATE_I': 0.0, 'MC_PITCHRATE_D': 0.0, 'MC_PITCHRATE_FF': 0.0,
       'MC_PITCHRATE_K': 1.0, 'MC_YAWRATE_P': 0.2, 'MC_YAWRATE_I': 0.1, 'MC_YAWRATE_D': 0.0,
       'MC_YAWRATE_FF': 0.0, 'MC_YAWRATE_K': 1.0, 'MC_RR_INT_LIM': 0.05, 'MC_PR_INT_LIM': 0.3,
       'MC_YR_INT_LIM': 0.3, 'IMU_DGYRO_CUTOFF': 30.0}


def test_px4_gains_scale_pid_by_k_but_not_ff() -> None:
    p = Px4RateParams.from_parameters(PX4)
    np.testing.assert_allclose(p.gains[:, 0], [0.3, 0.4, 0.006, 0.01])
    assert p.generation == 'v1.12+'
    legacy = Px4RateParams.from_parameters({k: v for k, v in PX4.items()
                                            if not k.endswith('_K') and 'IMU' not in k})
    assert legacy.generation == 'legacy'
    np.testing.assert_allclose(legacy.gains[:, 0], [0.15, 0.2, 0.003, 0.01])
    with pytest.raises(ValueError, match='MC_ROLLRATE_P'):
        Px4RateParams.from_parameters({'ATC_RAT_RLL_P': 0.1})


def test_px4_law_terms_integrator_limit_and_i_factor() -> None:
    ctrl = Px4RateController(Px4RateParams.from_parameters(PX4))
    n, dt = 2000, 0.004
    t = np.arange(n) * dt
    w = np.zeros((n, 3))
    sp = np.zeros((n, 3))
    sp[:, 0] = 0.5                                   # constant roll-rate error 0.5 rad/s
    wdot = np.zeros((n, 3))
    wdot[:, 0] = 1.0
    out = ctrl.run(w, sp, t, wdot=wdot)
    np.testing.assert_allclose(out['p'][:, 0], 0.3 * 0.5)
    np.testing.assert_allclose(out['d'][:, 0], -0.006)
    i_factor = 1 - (0.5 / np.radians(400)) ** 2
    np.testing.assert_allclose(out['i'][1, 0], 0.4 * i_factor * 0.5 * dt)
    assert out['i'][:, 0].max() == pytest.approx(0.05)  # MC_RR_INT_LIM clamps
    np.testing.assert_allclose(out['torque'][-1, 0], 0.15 + 0.05 - 0.006 + 0.01 * 0.5)
    frozen = ctrl.run(w, sp, t, wdot=wdot, freeze=np.ones(n, dtype=bool))
    assert np.all(frozen['i'] == 0.0)


def test_px4_yaw_torque_lowpass() -> None:
    ctrl = Px4RateController(Px4RateParams.from_parameters({**PX4, 'MC_YAW_TQ_CUTOFF': 2.0,
                                                            'MC_YAWRATE_I': 0.0}))
    n, dt = 500, 0.004
    sp = np.zeros((n, 3))
    sp[100:, 2] = 1.0
    out = ctrl.run(np.zeros((n, 3)), sp, np.arange(n) * dt, wdot=np.zeros((n, 3)))
    yaw = out['torque'][:, 2]
    k63 = 100 + np.argmax(yaw[100:] > 0.632 * yaw[-1] * 0.999)
    assert (k63 - 100) * dt == pytest.approx(1 / (2 * np.pi * 2.0), abs=3 * dt)


def test_px4_formed_derivative_skips_filter_above_nyquist() -> None:
    ctrl = Px4RateController(Px4RateParams.from_parameters(PX4))
    t = np.arange(100) * 0.02                        # 50 Hz log, 30 Hz cut-off > Nyquist
    w = np.column_stack([t**2, t, np.zeros_like(t)])
    d = ctrl.derivative(w, np.full(100, 0.02))
    np.testing.assert_allclose(d[1:, 1], 1.0)
    np.testing.assert_allclose(d[2:, 0], 2 * t[2:] - 0.02)


AP = {'ATC_RAT_RLL_P': 0.135, 'ATC_RAT_RLL_I': 0.135, 'ATC_RAT_RLL_D': 0.0036,
      'ATC_RAT_RLL_FF': 0.0, 'ATC_RAT_RLL_IMAX': 0.5, 'ATC_RAT_RLL_FLTT': 0.0,
      'ATC_RAT_RLL_FLTE': 0.0, 'ATC_RAT_RLL_FLTD': 0.0,
      'ATC_RAT_PIT_P': 0.135, 'ATC_RAT_PIT_I': 0.135, 'ATC_RAT_PIT_D': 0.0036,
      'ATC_RAT_PIT_FILT': 20.0, 'ATC_RAT_YAW_P': 0.18, 'ATC_RAT_YAW_I': 0.018,
      'ATC_RAT_YAW_IMAX': 0.01, 'ATC_RAT_YAW_FF': 0.1}


def test_ardupilot_params_and_legacy_filt() -> None:
    p = ArdupilotRateParams.from_parameters(AP)
    np.testing.assert_allclose(p.filters[:, 1], [0.0, 20.0, 20.0])   # 3.x FILT -> FLTE, FLTD
    np.testing.assert_allclose(p.imax, [0.5, 0.5, 0.01])


def test_ardupilot_unfiltered_pid_matches_closed_form() -> None:
    ctrl = ArdupilotRateController(ArdupilotRateParams.from_parameters(AP))
    n, dt = 400, 0.0025
    t = np.arange(n) * dt
    target = np.column_stack([np.sin(t), np.zeros(n), np.full(n, 2.0)])
    rate = np.zeros((n, 3))
    out = ctrl.run(rate, target, t)
    e = target[:, 0]
    np.testing.assert_allclose(out['p'][:, 0], 0.135 * e)
    np.testing.assert_allclose(out['d'][1:, 0], 0.0036 * np.diff(e) / dt)
    np.testing.assert_allclose(out['i'][:, 0], 0.135 * np.cumsum(e) * dt, rtol=1e-12)
    assert out['i'][:, 2].max() == pytest.approx(0.01)            # IMAX clamps
    np.testing.assert_allclose(out['ff'][:, 2], 0.1 * 2.0)


def test_ardupilot_aliased_gain_between_p_and_the_d_asymptote() -> None:
    from logtool.control.ardupilot_rate import aliased_gain

    p = ArdupilotRateParams.from_parameters({**AP, 'ATC_RAT_RLL_FLTD': 20.0,
                                             'INS_GYRO_FILTER': 20.0, 'SCHED_LOOP_RATE': 400})
    weighted, lo, hi = aliased_gain(p, 4.9)
    asymptote = 0.135 + 0.0036 * 2 * np.pi * 20.0
    assert 0.135 < lo[0] < weighted[0] < hi[0] < asymptote
    # the loop's Nyquist: the filtered difference gives 2 alpha / (dt (2 - alpha))
    a = 0.0025 / (0.0025 + 1 / (2 * np.pi * 20.0))
    assert hi[0] == pytest.approx(0.135 + 0.0036 * 2 * a / (0.0025 * (2 - a)), rel=1e-6)
    assert weighted[2] == pytest.approx(0.18) == hi[2]            # no D, no error filter: KP
    np.testing.assert_array_equal(p.decimated_axes(10.0), [True, False, False])  # FILT on pitch


def test_ardupilot_slow_state_filter_recovers_offset_and_gain() -> None:
    """A known random-walk integrator plus g x aliased error plus noise: the a priori
    estimates recover g within 5 % and track the integrator within 0.01."""
    from logtool.replay.ardupilot_fidelity import track_slow_states

    rng = np.random.default_rng(3)
    n = 3000
    integ = np.cumsum(rng.normal(0, 0.002, n)) + 0.05
    h = rng.normal(0, 0.1, n)
    y = integ + 0.42 * h + rng.normal(0, 0.02, n)
    active = np.ones(n, bool)
    active[:5] = False
    st = track_slow_states(y, h, np.zeros(n), active, 0.002 ** 2, 0.02 ** 2, 0.3, 0.1 ** 2,
                           0.05 ** 2)
    assert st[-1, 1] == pytest.approx(0.42, rel=0.05)
    assert np.sqrt(np.mean((st[500:, 0] - integ[500:]) ** 2)) < 0.01
    assert np.all(st[:5, 0] == 0.0)                              # held at 0 on the ground


def test_px4_derivative_holds_over_repeated_time_stamps() -> None:
    # a shuffled log repeats time stamps (dt = 0): the derivative stays finite
    from logtool.control.px4_rate import lowpass2_derivative

    w = np.cumsum(np.ones((50, 3)), axis=0)
    dts = np.full(50, 0.004)
    dts[10] = 0.0
    for filter_rate in (True, False):
        d = lowpass2_derivative(w, dts, np.empty(0), filter_rate)
        assert np.all(np.isfinite(d)) and d[10, 0] == d[9, 0]


def test_ardupilot_quad_x_mixer_factors_and_limits() -> None:
    from logtool.control.ardupilot_mixer import frame_factors, limits_from_log

    f = frame_factors({'FRAME_CLASS': 1, 'FRAME_TYPE': 1})
    assert f is not None
    # motor 1 front-right CCW: roll -0.5, pitch +0.5, yaw +0.5 (AP_MotorsMatrix, normalised)
    np.testing.assert_allclose(f[:, 0], [-0.5, 0.5, 0.5], atol=1e-12)
    # hexa X: motor 1 at 90 deg (right) CW, motor 5 at 30 deg CCW; roll's largest is 1 -> 0.5
    h = frame_factors({'FRAME_CLASS': 2, 'FRAME_TYPE': 1})
    assert h is not None and h.shape == (3, 6)
    np.testing.assert_allclose(h[:, 0], [-0.5, 0.0, -0.5], atol=1e-12)
    np.testing.assert_allclose(h[:, 4], [-0.25, 0.5, 0.5], atol=1e-12)
    assert frame_factors({'FRAME': 1}) is None                   # Copter 3.4: needs the count
    np.testing.assert_allclose(frame_factors({'FRAME': 1}, 4), f)
    assert frame_factors({'FRAME_CLASS': 7, 'FRAME_TYPE': 0}) is None      # tricopter
    params = {'FRAME_CLASS': 1, 'FRAME_TYPE': 1, 'ATC_THR_MIX_MAX': 0.5,
              'ATC_THR_MIX_MIN': 0.1, 'MOT_THST_HOVER': 0.35, 'MOT_YAW_HEADROOM': 200}
    rpy = np.array([[0.0, 0.0, 0.0],      # nothing asked
                    [0.3, 0.0, 0.0],      # fits around a 0.35 throttle
                    [1.5, 0.0, 0.0],      # roll span > 1: roll/pitch (and all, scaled)
                    [0.0, 0.0, 0.8],      # yaw beyond the 0.7 room left at 0.35 throttle
                    [0.0, 0.0, 0.15]])    # yaw within the 0.2 headroom
    lim = limits_from_log(params, rpy, np.full(5, 0.35), np.ones(5, bool))
    assert lim is not None
    np.testing.assert_array_equal(lim, [[False, False, False], [False, False, False],
                                        [True, True, True], [False, False, True],
                                        [False, False, False]])


def test_ardupilot_limit_lets_the_integrator_only_shrink() -> None:
    ctrl = ArdupilotRateController(ArdupilotRateParams.from_parameters(AP))
    n, dt = 200, 0.0025
    t = np.arange(n) * dt
    target = np.column_stack([np.ones(n), np.zeros(n), np.zeros(n)])
    limit = np.zeros((n, 3), bool)
    limit[100:, 0] = True
    out = ctrl.run(np.zeros((n, 3)), target, t, limit=limit)
    i = out['i'][:, 0]
    assert i[99] > 0 and np.all(i[100:] == i[99])                  # error > 0, I > 0: frozen
    out = ctrl.run(np.column_stack([np.full(n, 2.0), np.zeros((n, 2))]), target, t,
                   limit=np.ones((n, 3), bool))
    assert np.all(out['i'][:, 0] == 0.0)                           # from 0 it cannot start


def test_rate_gains_name_their_law() -> None:
    from logtool.control.pid import RateGains

    with pytest.raises(ValueError, match="law must be one of"):
        RateGains(kp=(1, 1, 1), ki=(0, 0, 0), kd=(0, 0, 0), law='pid')
