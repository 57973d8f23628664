"""Ground truth from logtool.sim: identification manoeuvre, sensor noise, ESC RPM at 50-200 Hz,
several random airframes, written as real ULog / DataFlash files and read back with open_log."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from identification import identify_airframe
from logtool import open_log
from logtool.airframe import Airframe
from logtool.model import FlightLog
from logtool.sim import SensorConfig, SimConfig, save_flight, simulate
from tests.conftest import REPO
from tests.identification.id_synthetic import random_truth
from tests.identification.test_synthetic_flights import TOL

FX450 = REPO / 'fixtures' / 'airframes' / 'fx450.toml'


def _full_airframe(seed: int) -> Airframe:
    t = random_truth(np.random.default_rng(seed))
    return dataclasses.replace(t.airframe(), name=f'random-{seed}', J_xx=t.J[0], J_yy=t.J[1],
                               J_zz=t.J[2], c_T=t.c_T, c_M=t.c_M, C_r=t.C_r, w_b=t.w_b,
                               T_m=t.T_m, C_d_x=t.C_d[0], C_d_y=t.C_d[1], C_d_z=t.C_d[2],
                               J_r=0.0)


def _fly(frame: Airframe, tmp: Path, *, seed: int, esc_hz: float, manoeuvre: str = 'identification',
         duration: float = 90.0, suffix: str = '.ulg') -> FlightLog:
    cfg = SimConfig(manoeuvre=manoeuvre, duration=duration, seed=seed,
                    sensors=SensorConfig(esc_rate_hz=esc_hz))
    path, _ = save_flight(simulate(frame, cfg), tmp / f'flight{suffix}', groundtruth=False)
    return open_log(path)


def _owner(frame: Airframe) -> Airframe:
    """What an owner knows: mass, rotors, and here J_zz (to separate c_M from c_M/J_zz)."""
    return Airframe(frame.name, frame.mass, frame.rotors, J_zz=frame.J_zz)


def _truth(frame: Airframe) -> dict[str, float]:
    out = {k: getattr(frame, k) for k in ('c_T', 'c_M', 'C_r', 'w_b', 'T_m', 'J_xx', 'J_yy',
                                          'J_zz', 'C_d_x', 'C_d_y', 'C_d_z')}
    out['c_M_over_J_zz'] = frame.c_M / frame.J_zz  # type: ignore[operator]
    return out


def _unclaimed(name: str):
    from identification.estimate import not_identifiable
    return not_identifiable(name, 'checked against its stated errors instead')


def _check(params: dict, truth: dict[str, float], scale: float, *, sigma: bool, label: str,
           optional: tuple[str, ...] = ()) -> None:
    """Every parameter within scale x TOL (and 3 sigma); an `optional` one may instead be
    reported not identifiable, with its reason, but never as a wrong value."""
    for name, tol in TOL.items():
        est = params[name]
        if name in optional and not est.identifiable:
            assert est.reason, f'{label} {name}: not identifiable without a reason'
            continue
        assert est.identifiable, f'{label} {name}: {est.reason}'
        err = est.value - truth[name]
        assert abs(err) <= scale * tol * truth[name], \
            f'{label} {name}: {est.value:.5g} vs true {truth[name]:.5g}'
        if sigma:
            assert abs(err) <= 3 * est.stderr, f'{label} {name}: |{err:.3g}| > 3 x {est.stderr:.3g}'


CASES = [('fx450', None, 100.0, 1, '.ulg'), ('random-21', 21, 50.0, 2, '.ulg'),
         ('random-22', 22, 200.0, 3, '.ulg'), ('random-23', 23, 100.0, 4, '.bin')]


@pytest.mark.parametrize(('label', 'draw', 'esc_hz', 'seed', 'suffix'), CASES,
                         ids=[c[0] for c in CASES])
def test_simulated_flight_truth(tmp_path: Path, label: str, draw: int | None, esc_hz: float,
                                seed: int, suffix: str) -> None:
    from logtool.airframe import load_airframe
    frame = load_airframe(FX450) if draw is None else _full_airframe(draw)
    # fx450 flies the documented 90 s command; the random airframes one 60 s sequence
    log = _fly(frame, tmp_path, seed=seed, esc_hz=esc_hz, suffix=suffix,
               duration=90.0 if draw is None else 60.0)
    method = 'both'
    result = identify_airframe(log, _owner(frame), method=method)
    truth = _truth(frame)
    # drag with the wind unknown per segment: separable only where the airspeed changes enough
    drag = ('C_d_x', 'C_d_y', 'C_d_z')
    # z drag is claimed only at <= 7.5 % stated error (random-23: 0.0118 +- 9 % is not claimed)
    _check(result.parameters, truth, 1.0, sigma=True, label=f'{label} ls', optional=drag)
    if result.ekf is not None:
        # the independent EKF claims what its posterior decides, never a wrong value
        # (drag on x / y within 2x the tolerance and 3 stderr where claimed); it estimates
        # but does not claim z drag (identification.ekf_verdicts); its motor map
        # is claimed with the errors its thrust-curve factor leaves (w_b, an extrapolation
        # to zero command, up to 10 %), so it is held to its stated errors only
        motor = {k: result.ekf[k] for k in ('C_r', 'w_b')}
        _check({**result.ekf, **{k: _unclaimed(k) for k in motor}}, truth, 2.0, sigma=True,
               label=f'{label} ekf', optional=(*drag, 'C_r', 'w_b', 'T_m'))
        assert all(result.ekf[n].identifiable for n in ('c_T', 'J_xx', 'J_yy'))
        for name, est in motor.items():
            assert (abs(est.value - truth[name]) <= 3 * est.stderr if est.identifiable
                    else bool(est.reason)), f'{label} ekf {name}'
        assert not result.ekf['C_d_z'].identifiable and result.ekf['C_d_z'].reason
    assert result.alignment['rpm_behind_imu_s'] == pytest.approx(0.01, abs=0.004)  # ESC delay
    assert not result.parameters['J_zz'].identifiable  # needs c_M, which the owner lacks


def test_simulated_hover_cannot_give_inertia(tmp_path: Path) -> None:
    frame = _full_airframe(24)
    log = _fly(frame, tmp_path, seed=5, esc_hz=100.0, manoeuvre='hover', duration=30.0)
    result = identify_airframe(log, _owner(frame))
    for name in ('J_xx', 'J_yy', 'c_M_over_J_zz'):
        est = result.parameters[name]
        assert not est.identifiable and est.value is None
        assert est.reason
    assert result.parameters['c_T'].value == pytest.approx(frame.c_T, rel=0.03)


def test_simulated_flight_without_rpm_cannot_give_motor(tmp_path: Path) -> None:
    frame = _full_airframe(25)
    log = _fly(frame, tmp_path, seed=6, esc_hz=100.0, duration=60.0)
    log = dataclasses.replace(log, channels={k: v for k, v in log.channels.items()
                                             if k != 'rotor_speed'})
    result = identify_airframe(log, _owner(frame))
    for name in ('C_r', 'w_b', 'T_m'):
        est = result.parameters[name]
        assert not est.identifiable and 'RPM' in est.reason
    assert result.throttle_map is not None
    assert result.throttle_map.th2s == pytest.approx(1 / (4 * frame.C_r**2 * frame.c_T), rel=0.1)


def test_ekf_finds_its_delay_with_slow_rpm(tmp_path: Path) -> None:
    """50 Hz RPM, no transport delay, every command logged. The EKF's delay had landed 10 ms
    late (T_m -20.6 % off, stated 5 %): its rotor states started at zero where a segment began
    between RPM samples, and the first innovation ran the motor parameters off. Now the delay
    comes out at 0 and T_m within 0.5 %; the stated delay error is the ESC hold's."""
    import re

    frame = _full_airframe(21)
    log = _fly(frame, tmp_path, seed=7, esc_hz=50.0, duration=60.0)
    result = identify_airframe(log, _owner(frame), method='both')
    assert result.ekf is not None
    _check(result.ekf, _truth(frame), 2.0, sigma=True, label='random-21 seed 7 ekf',
           optional=('C_d_x', 'C_d_y', 'C_d_z', 'C_r', 'w_b'))
    got = re.search(r'delay ([\d.]+) \+- ([\d.]+) ms', result.ekf['c_T'].note)
    assert got is not None
    delay, sd = float(got[1]), float(got[2])
    assert abs(delay) <= 2 * sd and sd == pytest.approx(1e3 / 250 / 12**0.5, abs=0.05)
    assert result.ekf['T_m'].value == pytest.approx(frame.T_m, rel=0.02)
