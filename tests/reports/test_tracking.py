"""Tracking metrics on signals with a known answer."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from reports.tracking import deconvolved_step, detect_steps, step_metrics, tracking_errors

RATE = 250.0


def _second_order(u: np.ndarray, wn: float, zeta: float) -> np.ndarray:
    sys = signal.cont2discrete(([wn**2], [1, 2 * zeta * wn, wn**2]), 1 / RATE)
    return signal.lfilter(sys[0].ravel(), sys[1], u)


def test_step_metrics_of_a_known_second_order_loop() -> None:
    t = np.arange(0, 4, 1 / RATE)
    sp = np.where(t >= 1.0, 1.0, 0.0)
    zeta, wn = 0.5, 20.0
    y = _second_order(sp, wn, zeta)
    steps = detect_steps(t, sp, min_size=0.5, hold=1.0)
    assert len(steps) == 1
    m = step_metrics(t, sp, y, *steps[0])
    assert m.t == pytest.approx(1.0 - 0.05, abs=0.06)
    assert m.overshoot == pytest.approx(np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2)), abs=0.02)
    assert m.rise_time == pytest.approx(1.8 / wn * 0.9, rel=0.35)  # textbook 10-90 % estimate
    assert 0.2 < m.settling_time < 4.5 / (zeta * wn) + 0.1


def test_ramp_is_not_a_step() -> None:
    t = np.arange(0, 4, 1 / RATE)
    assert detect_steps(t, t.copy(), min_size=0.5, hold=1.0) == []


def test_tracking_errors_wrap_angles() -> None:
    sp = np.array([np.radians(179.0), np.nan])
    y = np.array([np.radians(-179.0), 0.0])
    err = tracking_errors(sp, y, wrap=True)
    assert err['max_error'] == pytest.approx(np.radians(2.0))
    assert err['samples'] == 1


def test_deconvolution_recovers_a_first_order_response() -> None:
    rng = np.random.default_rng(0)
    n = int(60 * RATE)
    sp = signal.lfilter([0.05], [1, -0.95], rng.normal(size=n))  # band-limited excitation
    tau = 0.05
    a = np.exp(-1 / (RATE * tau))
    y = signal.lfilter([1 - a], [1, -a], sp) + 0.01 * rng.normal(size=n)
    est = deconvolved_step(sp, y, RATE, snr=1000.0)
    assert est is not None and est.windows > 20
    truth = 1 - np.exp(-est.t / tau)
    np.testing.assert_allclose(est.response[5:], truth[5:], atol=0.1)
    assert est.spread.mean() < 0.1


def test_deconvolution_refuses_a_flat_setpoint() -> None:
    sp = np.zeros(int(20 * RATE))
    assert deconvolved_step(sp, sp.copy(), RATE) is None
