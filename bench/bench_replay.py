"""Controller steps per second per stack over a 10-minute 1 kHz signal (600 000 steps).

Run: python bench/bench_replay.py. Targets (issue): >= 1e6 steps/s for HOD/CFO/MCC, LESO/LADRC
and PID; >= 2e5 for INDI with priority allocation. Compilation is excluded (warm-up first).
The 'closed loop' rows are whole what-if flights (one tick = controller on 3 axes, observer
update, quad-X mixer, 4 plant sub-steps), logtool.replay.whatif.fly.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from logtool.control.ardupilot_rate import ArdupilotRateController, ArdupilotRateParams
from logtool.control.cfo import Cfo2, Cfo3
from logtool.control.hod import Hod
from logtool.control.indi import IndiRate
from logtool.control.ladrc import Ladrc, Leso
from logtool.control.mcc import Mcc3, table6_channel
from logtool.control.pid import CascadeGains, RateGains, VelocityGains
from logtool.control.px4_rate import Px4RateController, Px4RateParams
from logtool.replay.inputs import ReplayInputs
from logtool.replay.model_stacks import pid_rate_loop
from logtool.replay.plant import RatePlant
from logtool.replay.whatif import fly

FS = 1000.0
N = int(600 * FS)
DT = 1.0 / FS


def _signals(n: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    t = np.arange(n) * DT
    ref = 0.2 * np.sign(np.sin(0.5 * t)) + 0.01 * rng.standard_normal(n)
    y = 0.2 * np.sin(0.5 * t) + 0.005 * rng.standard_normal(n)
    w = np.column_stack([np.cos(t), np.sin(2 * t), 0.3 * np.cos(0.7 * t)])
    w += 0.05 * rng.standard_normal((n, 3))
    return {'t': t, 'ref': ref, 'y': y, 'yd': np.gradient(y, DT), 'u': 0.01 * ref, 'w': w,
            'wsp': 1.2 * np.sign(w), 'fan': np.full(n, 800.0)}


def _stacks(s: dict[str, np.ndarray]) -> dict[str, Callable[[], object]]:
    hod3, hod2 = Hod.from_bandwidth(10.0, 3), Hod.from_bandwidth(5.0, 2)
    cfo3, cfo2 = Cfo3.from_bandwidth(2.3, 256.0), Cfo2.from_bandwidth(6.0, 170.0)
    mcc3 = table6_channel('FX450', 'roll')
    mcc2 = table6_channel('FX450', 'yaw')
    assert isinstance(mcc3, Mcc3)
    leso = Leso(40.0, 47.0)
    ladrc = Ladrc.from_bandwidth(40.0, 10.0, 47.0, 50.0, 0.005)
    pid_g = CascadeGains(VelocityGains(mass=1.0, f_max=20.0),
                         RateGains((0.05,) * 3, (0.05,) * 3, (0.001,) * 3)).pack()
    px4 = Px4RateController(Px4RateParams.from_parameters(
        {'MC_ROLLRATE_P': 0.15, 'MC_ROLLRATE_I': 0.2, 'MC_ROLLRATE_D': 0.003,
         'MC_ROLLRATE_K': 1.0, 'IMU_DGYRO_CUTOFF': 30.0}))
    ap = ArdupilotRateController(ArdupilotRateParams.from_parameters(
        {'ATC_RAT_RLL_P': 0.135, 'ATC_RAT_RLL_I': 0.135, 'ATC_RAT_RLL_D': 0.0036,
         'ATC_RAT_RLL_FLTE': 0.0, 'ATC_RAT_RLL_FLTD': 20.0}))
    indi = IndiRate(feedback_in_nu=True, k_omega=(3.0, 3.0, 1.8))
    indi_pinv = IndiRate(feedback_in_nu=True, k_omega=(3.0, 3.0, 1.8), priority=False)
    w, wsp = s['w'], s['wsp']
    return {
        'HOD 3rd order': lambda: hod3.run(s['ref'], DT),
        'HOD 2nd order': lambda: hod2.run(s['ref'], DT),
        'CFO 3rd order': lambda: cfo3.run(s['y'], s['yd'], s['u'], DT),
        'CFO 2nd order': lambda: cfo2.run(s['yd'], s['u'], DT),
        'MCC 3rd order (HOD3+CFO3+law)': lambda: mcc3.run(s['ref'], s['y'], s['yd'], DT),
        'MCC 2nd order (HOD2+CFO2+law)': lambda: mcc2.run(s['ref'], s['yd'], DT),
        'LESO': lambda: leso.run(s['y'], s['u'], DT),
        'LADRC (TD+LESO+LSEF)': lambda: ladrc.run(s['ref'], s['y'], DT),
        'PID rate, 3 axes (002)': lambda: pid_rate_loop(pid_g, w, wsp, DT),
        'PX4 rate, 3 axes': lambda: px4.run(w, wsp, s['t']),
        'ArduPilot AC_PID, 3 axes': lambda: ap.run(w, wsp, s['t']),
        'INDI + priority LP, 3 axes': lambda: indi.run(w, wsp, s['fan'], s['fan'], DT),
        'INDI + pseudo-inverse, 3 axes': lambda: indi_pinv.run(w, wsp, s['fan'], s['fan'], DT),
        **_closed_loops(s),
    }


def _closed_loops(s: dict[str, np.ndarray]) -> dict[str, Callable[[], object]]:
    """What-if flights (logtool.replay.whatif): stack + observer + quad-X mixer + plant."""
    n = len(s['t'])
    plant = RatePlant(np.array([250.0, 230.0, 20.0]), np.full(3, 0.012), np.full(3, 0.04))
    inputs = ReplayInputs(s['t'], {'rate_setpoint': 0.3 * np.sign(s['w']), 'gyro': s['w'],
                                   'thrust_setpoint': np.tile([0.0, 0.0, -0.6], (n, 1))},
                          {}, {}, 'px4')
    dist = 0.5 * s['w']
    known = np.zeros((n, 3))
    px4 = Px4RateParams.from_parameters(
        {'MC_ROLLRATE_P': 0.15, 'MC_ROLLRATE_I': 0.2, 'MC_ROLLRATE_D': 0.003,
         'MC_ROLLRATE_K': 1.0, 'IMU_DGYRO_CUTOFF': 30.0})
    out: dict[str, Callable[[], object]] = {}
    for stack in ('px4', 'pid', 'mcc', 'ladrc', 'mc-ladrc', 'indi'):
        label = 'INDI + quad-X allocation' if stack == 'indi' else stack
        out[f'closed loop {label}, 3 axes'] = (
            lambda st=stack: fly(st, inputs, plant, dist, known, px4 if st == 'px4' else None))
    return out


def main() -> None:
    """Warm up every kernel, then time each stack over N steps (best of 3)."""
    for fn in _stacks(_signals(1000)).values():
        fn()
    stacks = _stacks(_signals(N))
    print(f'{N} steps (10 min at {FS:.0f} Hz), best of 3')
    for name, fn in stacks.items():
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - t0)
        print(f'{name:34s} {N / best:12.3e} steps/s  ({best * 1e3:7.1f} ms)')


if __name__ == '__main__':
    main()
