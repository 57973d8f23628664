"""Telemetry traps: wrong pole count against the IMU vibration peak, echoed RPM, slow logging."""

from __future__ import annotations

import dataclasses

import numpy as np

from identification import identify_airframe
from identification.segments import masks
from identification.signals import build_signals
from identification.telemetry import logging_rates, pole_count, rpm_echo
from logtool.model import FlightLog
from tests.identification.id_synthetic import FX450, Truth, synthetic_flight

# big slow props: hover at ~450 rad/s (72 Hz), so 14/12 x that stays below the 125 Hz Nyquist
SLOW = Truth(2.125, (0.0211, 0.0219, 0.0366), 2.6e-5, 4.2e-7, 600.0, 100.0, 0.06,
             (0.0101, 0.0101, 0.0101), 0.225)


def _with_vibration(log: FlightLog, ratio: float) -> FlightLog:
    """Add a rotor-vibration line at `ratio` x the true rotor frequency to the accelerometer."""
    acc = log.channels['accel'].copy()
    rs = log.channels['rotor_speed']
    t = acc.index.to_numpy()
    w = np.interp(t, rs.index.to_numpy(), rs.mean(axis=1).to_numpy())
    phase = np.cumsum(w * ratio) * np.gradient(t)
    acc['x'] += 0.8 * np.sin(phase)
    acc['y'] += 0.8 * np.cos(phase)
    return dataclasses.replace(log, channels={**log.channels, 'accel': acc})


def test_wrong_pole_count_is_flagged() -> None:
    # a 12-pole setting on a 14-pole motor reports rpm x 12/14: the vibration sits at 14/12 x
    base = synthetic_flight(SLOW, duration=20.0, seed=1, hover_only=True, rpm_hz=100.0)
    bad = _with_vibration(base, 14.0 / 12.0)
    sig = build_signals(bad, 4)
    finding = pole_count(sig, masks(sig).hover)
    assert finding is not None and finding.code == 'pole_count_suspect' and finding.blocks_rpm
    ratio = float(finding.detail.split('(ratio ')[1].split(')')[0])
    assert abs(ratio - 14.0 / 12.0) < 0.01
    result = identify_airframe(bad, SLOW.airframe())
    assert not result.parameters['c_T'].identifiable
    assert 'pole-count' in result.parameters['c_T'].reason


def test_correct_pole_count_passes() -> None:
    good = _with_vibration(synthetic_flight(SLOW, duration=20.0, seed=1, hover_only=True), 1.0)
    sig = build_signals(good, 4)
    assert pole_count(sig, masks(sig).hover) is None
    quiet = synthetic_flight(SLOW, duration=20.0, seed=1, hover_only=True)
    sig = build_signals(quiet, 4)
    finding = pole_count(sig, masks(sig).hover)
    assert finding is not None and finding.code == 'pole_count_unchecked'


def test_real_motor_rpm_is_not_an_echo_and_rates_are_fine() -> None:
    log = synthetic_flight(FX450, duration=30.0, seed=2)
    sig = build_signals(log, 4)
    assert rpm_echo(sig, masks(sig).in_air) is None
    assert logging_rates(sig) == []


def test_pole_count_unchecked_states_the_rate_test_it_applies() -> None:
    """FX450 hovers near 109 Hz rotor frequency; a 250 Hz IMU is below 2.7x that (294 Hz) while
    the rotor line is under the 125 Hz Nyquist: the text states the real test, not 'above'."""
    log = synthetic_flight(FX450, duration=20.0, seed=1, hover_only=True)
    sig = build_signals(log, 4)
    finding = pole_count(sig, masks(sig).hover)
    assert finding is not None and finding.code == 'pole_count_unchecked'
    assert 'is below 2.7x the rotor frequency' in finding.detail, finding.detail
    assert 'above the IMU Nyquist' not in finding.detail
