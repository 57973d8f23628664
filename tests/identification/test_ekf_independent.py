"""The independent EKF on synthetic closed-loop flights with known truth (id_synthetic.py).

It recovers the parameters from physical priors alone (tolerances below: 1.5x the
least-squares ones of test_synthetic_flights), reads nothing from least squares (a wrong LS
result changes nothing), and gives its own verdicts: a hover-only flight leaves inertia, yaw
and drag not identifiable with the posterior's reason; no RPM, nothing.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from identification import identify_airframe
from identification.ekf import ekf_estimates
from identification.ekf_setup import commands_at, white_noise_std
from identification.segments import masks
from identification.signals import build_signals
from tests.identification.id_synthetic import FX450, synthetic_flight

EKF_TOL = {'c_T': 0.045, 'c_M_over_J_zz': 0.075, 'T_m': 0.15, 'J_xx': 0.15,
           'J_yy': 0.15}


@pytest.fixture(scope='module')
def flight():
    return synthetic_flight(FX450, duration=60.0, seed=3, rpm_hz=100.0)


def test_ekf_recovers_truth_from_priors(flight) -> None:
    result = identify_airframe(flight, FX450.airframe(known=('J_zz',)), method='both')
    ekf = result.ekf
    assert ekf is not None
    true = FX450.as_dict()
    for name, tol in EKF_TOL.items():
        est = ekf[name]
        assert est.identifiable, f'{name}: {est.reason}'
        assert est.method == 'ekf'
        err = est.value - true[name]
        assert abs(err) <= tol * true[name], f'{name}: {est.value:.5g} vs {true[name]:.5g}'
        assert abs(err) <= 4 * est.stderr, f'{name}: {err:.3g} > 4 x {est.stderr:.3g}'
    for name in ('C_d_x', 'C_d_y'):   # claimed where the posterior decides, then honestly
        est = ekf[name]
        if est.identifiable:
            assert abs(est.value - true[name]) <= 3 * est.stderr, name
        else:
            assert 'posterior std' in est.reason or 'bound' in est.reason, name
    assert not ekf['C_d_z'].identifiable and 'not claimed' in ekf['C_d_z'].reason
    for name in ('C_r', 'w_b'):   # claimed where the posterior decides, then honestly
        est = ekf[name]
        if est.identifiable:
            assert abs(est.value - true[name]) <= 3 * est.stderr, name
        else:
            assert 'posterior std' in est.reason, name
    assert 'physical priors' in (ekf['c_T'].note or '')
    assert ekf['c_M'].identifiable and ekf['c_M'].extra['provenance'] == 'combined'
    assert not ekf['J_zz'].identifiable  # c_M not in the file
    assert result.to_json()['parameters']['c_T']['ekf']['method'] == 'ekf'


def test_ekf_reads_nothing_from_least_squares(flight) -> None:
    """identify_airframe runs the EKF beside the least-squares fits (in a child process where
    one may): its estimates are ekf_estimates' on the same signals, which take no LS input."""
    frame = FX450.airframe(known=('J_zz',))
    sig = build_signals(flight, 4)
    alone = ekf_estimates(sig, masks(sig), frame)
    beside = identify_airframe(flight, frame, method='both').ekf
    for name, est in alone.items():
        assert est.value == beside[name].value and est.reason == beside[name].reason, name


def test_hover_only_verdicts_from_the_posterior() -> None:
    log = synthetic_flight(FX450, duration=30.0, seed=2, hover_only=True)
    ekf = identify_airframe(log, FX450.airframe(), method='ekf').parameters
    for name in ('J_xx', 'J_yy', 'c_M_over_J_zz', 'C_d_x', 'C_d_y'):
        assert not ekf[name].identifiable, f'{name}: {ekf[name].value}'
        assert 'posterior std' in ekf[name].reason or 'bound' in ekf[name].reason or (
            name.startswith('C_d') and 'not claimed' in ekf[name].reason)
    assert ekf['c_T'].identifiable  # hover alone gives m g = c_T sum w^2
    assert ekf['c_T'].value == pytest.approx(FX450.c_T, rel=0.03)


def test_without_rpm_nothing() -> None:
    log = synthetic_flight(FX450, duration=30.0, seed=4, with_rpm=False)
    ekf = identify_airframe(log, FX450.airframe(), method='both').ekf
    assert ekf is not None
    assert all(not e.identifiable and 'RPM' in e.reason for e in ekf.values())


def test_white_noise_floor_of_a_spectrum() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(20000) / 250.0
    x = np.sin(2 * np.pi * 2.0 * t) + 0.01 * rng.standard_normal(len(t))
    assert white_noise_std(x, 250.0) == pytest.approx(0.01, rel=0.1)


def test_commands_enter_in_proportion_to_a_fractional_delay(flight) -> None:
    sig = build_signals(flight, 4)
    t = sig.t[100:110]
    dt = 1.0 / sig.fs
    held = commands_at(sig, t, 0.0, dt)
    half = commands_at(sig, t, 0.5 * dt, dt)
    whole = commands_at(sig, t, dt, dt)
    assert np.allclose(half, 0.5 * (held + whole), atol=1e-12)


def test_fast_states_start_from_the_measurements_between_samples() -> None:
    """A segment's first step rarely holds an RPM or velocity sample: the rotor speeds start
    interpolated between RPM samples (they started at zero, and the first innovation of the
    whole hover speed ran the motor parameters off), and a velocity the log lacks there
    starts uncertain, not at a confident zero."""
    from identification.ekf import _Grid, _rotor_start, _velocity_start

    k = 10
    t = np.arange(k) * 0.004
    rpm = np.full((k, 2), np.nan)
    rpm[1], rpm[6] = (800.0, 900.0), (820.0, 880.0)
    tau = np.zeros(k)
    vel_grid = np.full((k, 3), np.nan)
    vel_grid[5] = (1.0, -2.0, 0.5)
    z3 = np.zeros((k, 3))
    g = _Grid(t, 0.004, z3, z3, z3, np.zeros((k, 3, 3)), rpm, tau, np.ones(k, bool),
              np.zeros(k, bool), True, np.zeros(k, bool), np.full((k, 3), np.nan), vel_grid)
    seg = np.array([[3, 9], [5, 9]])
    w0 = _rotor_start(g, seg)
    np.testing.assert_allclose(w0[0, :, 0], [808.0, 892.0])       # 2/5 of the way from 1 to 6
    np.testing.assert_allclose(w0[0, :, 1], [100.0, 100.0])       # (half the change)^2
    v0 = _velocity_start(g, seg)
    assert np.all(v0[0, :, 0] == 0.0) and np.all(v0[0, :, 1] >= 100.0)
    np.testing.assert_allclose(v0[1, :, 0], [1.0, -2.0, 0.5])
    assert np.all(v0[1, :, 1] == 0.0)


def test_rotor_only_segments_are_the_idle_and_the_take_off() -> None:
    """Armed on the ground with the rotors turning, and the flight before the first full
    segment (the take-off climb), run rotor-only after the flight segments."""
    from identification.ekf import _Grid, _rotor_segments

    k = 1000
    t = np.arange(k) * 0.01
    spin = (t >= 1.0) & (t < 3.0)          # idle on the ground, 2 s
    air = t >= 3.0                          # take-off at 3 s, level flight from 5 s
    z3 = np.zeros((k, 3))
    g = _Grid(t, 0.01, z3, z3, z3, np.zeros((k, 3, 3)), np.full((k, 4), np.nan), np.zeros(k),
              air, spin, True, np.zeros(k, bool), np.full((k, 3), np.nan),
              np.full((k, 3), np.nan))
    seg = np.array([[500, 1000]])
    rseg, labels = _rotor_segments(g, seg)
    assert rseg.tolist() == [[100, 500]]    # idle and climb: one run, cut at the flight
    assert labels[0].label.startswith('ekf-rotor 1.')


@pytest.mark.slow
def test_ekf_motor_map_takes_the_idle_and_the_take_off() -> None:
    """Sweep airframe .bin 2000 (50 Hz commands, 200 Hz RPM) flown as flown (idle on the
    ground, a climb, the sequence). From the level flight alone the EKF's C_r was 6.3 % off
    (thrust-curve factor 24 % off); with the idle and the climb run rotor-only, measured
    C_r +0.0002 % (before the idle was steady; w_b was then not claimed); sweep 20 + 20: C_r max
    1.30 / 1.25 %, was 3.75 / 6.31 %."""
    import sys

    from tests.conftest import REPO

    sys.path.insert(0, str(REPO / 'bench'))
    from sweep_identify import run_case

    rows = run_case('.bin', 2000, method='ekf')['rows']
    assert rows['C_r']['identified'] and abs(rows['C_r']['error']) <= 0.005, rows['C_r']
    assert abs(rows['C_r']['z']) <= 3.0, rows['C_r']


@pytest.mark.slow
def test_ekf_yaw_reads_the_rpm_at_the_roll_pitch_alignment() -> None:
    """Sweep airframe .bin 2021 (J_r/c_M 684 s, 200 Hz RPM, 100 Hz commands): the rotors'
    reaction torque dominates its yaw, so c_M/J_zz moves by ~20 % per ms of RPM-to-IMU
    alignment. Read at the global alignment (which also fits the body-z force) the EKF was
    +9.7 % off; at the roll/pitch one, as the least-squares yaw fit reads it, measured +2.1 %
    (z +1.6), and +4.8 % (z +1.2) since the flight logs its position and the filter starts
    from the local gravity there (the same airframe, its gravity drawn from a latitude)."""
    import sys

    from tests.conftest import REPO

    sys.path.insert(0, str(REPO / 'bench'))
    from sweep_identify import run_case

    rows = run_case('.bin', 2021, method='ekf')['rows']
    row = rows['c_M_over_J_zz']
    assert row['identified'] and abs(row['error']) <= 0.06, row
    assert abs(row['z']) <= 3.0, row


def test_rpm_shift_is_the_roll_pitch_alignment() -> None:
    """The EKF moves the RPM stream by the roll/pitch alignment's offset from the global one,
    and not at all where that one is undetermined."""
    import dataclasses

    from identification.ekf import _rpm_shift, _rpm_steps
    from identification.signals import FlightSignals

    t = np.arange(100) * 0.01
    raw = pd.DataFrame({'m1': np.arange(100.0)}, index=t + 0.0102)
    sig = FlightSignals(t=t, fs=100.0, gyro=np.zeros((100, 3)), accel=np.zeros((100, 3)),
                        R=None, vel_ned=None, v_body=None, sigma=None, omega=None, rates={},
                        rpm_delay=0.01, raw={'rotor_speed': raw}, rpm_delay_se=1e-4,
                        rpm_delay_attitude=(0.0095, 2e-4))
    assert _rpm_shift(sig) == pytest.approx(-0.0005)
    _, tau = _rpm_steps(sig, t, 0.01, _rpm_shift(sig))
    assert tau[10] == pytest.approx(0.0007)          # 10.2 ms stamp - 9.5 ms alignment
    undetermined = dataclasses.replace(sig, rpm_delay_attitude=(0.0095, math.inf))
    assert _rpm_shift(undetermined) == 0.0


def test_body_xy_specific_force_as_block_means() -> None:
    """x and y (drag, bias, wind only) enter as 10 Hz block means; z stays at every step."""
    from identification.ekf import ACC_XY_HZ, _block_xy

    rng = np.random.default_rng(5)
    dt = 0.004
    acc = rng.standard_normal((1000, 3))
    acc[3:20, 0] = np.nan   # a gap inside the first block
    out = _block_xy(acc, dt)
    k = round(1.0 / (ACC_XY_HZ * dt))
    assert np.isfinite(out[:, 0]).sum() == len(acc) // k
    assert out[k // 2, 0] == pytest.approx(np.nanmean(acc[:k, 0]))
    assert out[k + k // 2, 1] == pytest.approx(acc[k:2 * k, 1].mean())
    assert np.array_equal(out[:, 2], acc[:, 2])


def test_long_run_variance_tells_white_from_correlated() -> None:
    from identification.ekf import _long_run

    rng = np.random.default_rng(6)
    white = rng.standard_normal(20000)
    ar = np.zeros_like(white)
    for i in range(1, len(ar)):   # AR(1), rho 0.5: long-run / variance = 3
        ar[i] = 0.5 * ar[i - 1] + white[i]
    assert _long_run(white, 50) == pytest.approx(1.0, abs=0.1)
    assert _long_run(ar, 50) == pytest.approx(3.0, rel=0.15)
