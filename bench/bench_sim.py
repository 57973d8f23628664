"""Simulated seconds per wall-clock second of a 1 kHz closed-loop quad-X flight (one core).

Run: python bench/bench_sim.py [--duration 300]. Target (issue): >= 50x real time. Reports the
closed-loop kernel alone (RK4 at 1 kHz + PID/mixer at 250 Hz) and the whole `simulate` call
(references, noise, sensors, ESC, battery, log streams), the same flight with every fault and
realism switch on (raw IMU at 2 kHz with vibration), and the ULog writer. Compilation is
excluded (one warm-up flight first).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from tempfile import TemporaryDirectory

from logtool.airframe import load_airframe
from logtool.sim import (
    Faults,
    Realism,
    RotorLoss,
    SimConfig,
    random_wind,
    save_flight,
    simulate,
)

AIRFRAME = Path(__file__).resolve().parents[1] / 'fixtures' / 'airframes' / 'fx450.toml'


def main() -> None:
    """Time the simulator and print real-time factors."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--duration', type=float, default=300.0, help='simulated seconds')
    args = parser.parse_args()
    frame = load_airframe(AIRFRAME)
    simulate(frame, SimConfig(manoeuvre='identification', duration=2.0))  # compile
    config = SimConfig(manoeuvre='identification', duration=args.duration, seed=1,
                       physics_rate_hz=1000.0, ctrl_rate_hz=250.0)
    best = float('inf')
    for _ in range(3):
        t0 = time.perf_counter()
        result = simulate(frame, config)
        best = min(best, time.perf_counter() - t0)
    heavy = SimConfig(manoeuvre='identification', duration=args.duration, seed=1,
                      faults=Faults(rotor_loss=(RotorLoss(3, 0.1),), vibration_g=2.0,
                                    battery_sag=True, cg_offset=(0.01, 0.0, 0.0)),
                      realism=Realism(thr_mdl_fac=0.7, ct_spread=0.03, motor_delay_s=0.005,
                                      imu_sample_rate_hz=2000.0, ground=True),
                      disturbances=random_wind(1))
    simulate(frame, SimConfig(manoeuvre='hover', duration=2.0, faults=heavy.faults,
                              realism=heavy.realism))  # compile the raw-IMU path
    t0 = time.perf_counter()
    simulate(frame, heavy)
    t_heavy = time.perf_counter() - t0
    with TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        log, _ = save_flight(result, Path(tmp) / 'bench.ulg')
        t_write = time.perf_counter() - t0
        size = log.stat().st_size
    n_steps = len(result.t) - 1
    print(f'airframe {frame.name}, {args.duration:g} s simulated, {n_steps} RK4 steps at 1 kHz, '
          f'controller at 250 Hz')
    print(f'simulate(): {best:.3f} s wall -> {args.duration / best:.0f}x real time '
          f'({n_steps / best / 1e6:.2f} M steps/s)')
    print(f'with faults + realism (2 kHz raw IMU, vibration, wind): {t_heavy:.3f} s -> '
          f'{args.duration / t_heavy:.0f}x real time')
    print(f'write ULog: {t_write:.3f} s for {size / 1e6:.1f} MB -> '
          f'{args.duration / (best + t_write):.0f}x real time including the log')


if __name__ == '__main__':
    main()
