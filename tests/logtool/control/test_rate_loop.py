"""The one rate-loop kernel (logtool.control.rate_loop): hold, delay line, both callers agree."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from logtool.control.px4_rate import Px4RateParams
from logtool.control.rate_loop import KIND_PX4, N_CP, fly_rate_loop
from logtool.replay.inputs import ReplayInputs
from logtool.replay.plant import RatePlant
from logtool.replay.whatif import fly as whatif_fly
from logtool.tuning.closed_loop import LoopController, PlantParams
from logtool.tuning.closed_loop import fly as tuning_fly

PX4 = {'MC_ROLLRATE_P': 0.15, 'MC_ROLLRATE_I': 0.2, 'MC_ROLLRATE_D': 0.003,
       'MC_ROLLRATE_K': 1.0, 'MC_PITCHRATE_P': 0.15, 'MC_PITCHRATE_I': 0.2,
       'MC_PITCHRATE_D': 0.003, 'MC_PITCHRATE_K': 1.0, 'IMU_DGYRO_CUTOFF': 30.0}


def _open_loop(n: int, dk: np.ndarray, u: np.ndarray, hold: np.ndarray,
               w_log: np.ndarray) -> np.ndarray:
    """Kernel with a feed-forward-only PX4 controller (K_ff = 1, setpoint u): b = 1, no lag."""
    z3, zn = np.zeros(3), np.zeros((n, 3))
    ff = np.zeros((4, 3))
    ff[3] = 1.0
    return fly_rate_loop(KIND_PX4, 0.01, 1, u, zn, zn, zn, np.zeros(n), z3, np.ones(3),
                         np.zeros(3), dk, 1.0, False, np.zeros((4, 4)), np.zeros(4),
                         ff, z3, False, 0.0, np.empty(0), False,
                         np.zeros((4, 3)), np.zeros((3, 3)), z3, np.zeros(64),
                         np.zeros((3, N_CP)), np.array([1.0, 0.0, 0.0, 1.0, 0.0]), hold,
                         w_log, zn, zn, z3)


def test_hold_follows_the_logged_rate_and_the_delay_is_fractional() -> None:
    """On hold the rate is the logged one (exact); a command step at tick 1 reaches the plant
    at tick 1, 3 (delay 2 ticks) or half at tick 3 and fully at 4 (delay 2.5 ticks)."""
    n = 12
    w_log = np.tile(np.arange(n, dtype=float)[:, None], (1, 3))
    hold = np.ones(n, bool)
    out = _open_loop(n, np.zeros(3), np.zeros((n, 3)), hold, w_log)
    assert np.array_equal(out[:, :3], w_log)
    hold = np.zeros(n, bool)
    hold[0] = True                      # start from the logged state (command 0)
    u = np.ones((n, 3))
    u[0] = 0.0
    out = _open_loop(n, np.array([0.0, 2.0, 2.5]), u, hold, np.zeros((n, 3)))
    dw = np.diff(out[:, :3], axis=0) / 0.01
    assert dw[0, 0] == 0.0 and np.allclose(dw[1:, 0], 1.0)       # no delay
    assert np.allclose(dw[:3, 1], 0.0) and np.allclose(dw[3:, 1], 1.0)
    assert np.allclose(dw[:3, 2], 0.0) and np.isclose(dw[3, 2], 0.5)
    assert np.allclose(dw[4:, 2], 1.0)


def test_tuning_and_whatif_fly_the_same_loop() -> None:
    """Same PX4 gains and plant, no disturbance, no mixer: the tuning validation's fly (1 plant
    step per tick) and the what-if fly (4 sub-steps) agree within 2 % of the setpoint RMS."""
    rate = 250.0
    t = np.arange(0.0, 4.0, 1.0 / rate)
    sp = np.zeros((len(t), 3))
    sp[:, 0] = 0.5 * np.sign(np.sin(2 * np.pi * 1.0 * t))
    sp[:, 1] = 0.3 * np.sin(2 * np.pi * 0.7 * t)
    b, delay, tau = np.array([200.0, 180.0, 20.0]), np.full(3, 0.012), np.full(3, 0.03)
    ctrl = replace(LoopController.from_parameters(PX4, 'px4'), att_gain=np.zeros(3))
    zeros = np.zeros_like(sp)
    tl, w_tuning, _ = tuning_fly(ctrl, PlantParams(b, delay, tau, np.zeros(3)), t, sp, zeros,
                                 zeros, np.zeros(len(t), bool), rate)
    inputs = ReplayInputs(t, {'rate_setpoint': sp, 'gyro': zeros}, {}, {}, 'px4')
    w_whatif, _, _, _ = whatif_fly('px4', inputs, RatePlant(b, delay, tau), zeros, zeros,
                                   Px4RateParams.from_parameters(PX4), mixer=False)
    m = len(tl)
    for j in (0, 1):
        err = np.sqrt(np.mean((w_tuning[:, j] - w_whatif[:m, j]) ** 2))
        assert err <= 0.02 * np.sqrt(np.mean(sp[:m, j] ** 2)), (j, err)
        track = np.sqrt(np.mean((w_tuning[m // 2:, j] - sp[m // 2:m, j]) ** 2))
        assert track <= 0.7 * np.sqrt(np.mean(sp[m // 2:m, j] ** 2))    # it moves with sp
