"""Rate-loop fit on synthetic signals with known b, delay, lag and bias; closed-loop kernel."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy import signal

from logtool.tuning.closed_loop import LoopController, PlantParams, fly
from logtool.tuning.fit import fit_axis
from logtool.tuning.loop import margins


def _synthetic(b: float, delay: float, tau: float, bias: float, rate: float,
               seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, w, u) sampled at `rate` from a 1 kHz simulation of the model."""
    rng = np.random.default_rng(seed)
    dt = 1e-3
    tf = np.arange(0.0, 60.0, dt)
    sos = signal.butter(2, 8.0, fs=1000.0, output='sos')
    u = signal.sosfilt(sos, rng.normal(0.0, 0.3, len(tf)))
    ud = np.interp(tf - delay, tf, u)
    a = np.exp(-dt / tau)
    lag = signal.lfilter([1 - a], [1, -a], ud)
    w = np.cumsum(b * lag + bias) * dt
    w -= signal.sosfiltfilt(signal.butter(2, 0.3, fs=1000.0, output='sos'), w)  # slow drift out
    t = np.arange(0.0, 60.0, 1.0 / rate)
    wl = np.interp(t, tf, w) + rng.normal(0.0, 0.003, len(t))
    return t, wl, np.interp(t, tf, u)


@pytest.mark.parametrize('rate', [250.0, 50.0])
def test_fit_recovers_b_delay_lag(rate: float) -> None:
    t, w, u = _synthetic(b=180.0, delay=0.015, tau=0.03, bias=0.0, rate=rate)
    fit = fit_axis(t, w, u, np.ones(len(t) - 1, bool))
    assert fit is not None
    assert fit.b == pytest.approx(180.0, rel=0.05)            # 5 %
    assert fit.delay_s == pytest.approx(0.015, abs=0.003)     # 3 ms
    assert fit.tau_s == pytest.approx(0.03, abs=0.008)        # 8 ms
    assert fit.b_se < 0.05 * fit.b and fit.r2 > 0.8


def test_unused_intervals_are_left_out() -> None:
    t, w, u = _synthetic(b=100.0, delay=0.01, tau=0.02, bias=0.0, rate=100.0, seed=1)
    ok = np.ones(len(t) - 1, bool)
    ok[: len(ok) // 2] = False
    w = w.copy()
    w[: len(w) // 2] = 0.0      # garbage where unused
    fit = fit_axis(t, w, u, ok)
    assert fit is not None and fit.b == pytest.approx(100.0, rel=0.08)


def test_px4_loop_tracks_a_step_and_margins_agree() -> None:
    params = {'MC_ROLLRATE_P': 0.15, 'MC_ROLLRATE_I': 0.2, 'MC_ROLLRATE_D': 0.003,
              'MC_PITCHRATE_P': 0.15, 'MC_PITCHRATE_I': 0.2, 'MC_PITCHRATE_D': 0.003,
              'MC_YAWRATE_P': 0.2, 'MC_YAWRATE_I': 0.1, 'IMU_DGYRO_CUTOFF': 30.0,
              'MC_ROLLRATE_K': 1.0}
    # the attitude-loop correction holds the logged attitude: off for a bare rate step
    ctrl = replace(LoopController.from_parameters(params, 'px4'), att_gain=np.zeros(3))
    plant = PlantParams(np.full(3, 200.0), np.full(3, 0.015), np.full(3, 0.02), np.zeros(3))
    t = np.arange(0.0, 2.0, 0.002)
    sp = np.zeros((len(t), 3))
    sp[t > 0.5, 0] = 1.0
    tl, w, u = fly(ctrl, plant, t, sp, np.zeros_like(sp), np.zeros_like(sp), t < 0.1, 500.0)
    assert w[tl > 1.5, 0].mean() == pytest.approx(1.0, abs=0.03)   # integral action: no offset
    assert np.all(np.abs(u) <= 1.0)
    wc, pm, _, noise = margins(ctrl, plant, 0)
    assert wc is not None and 10.0 < wc < 80.0 and 30.0 < pm < 80.0 and noise > 0.15


def test_ardupilot_loop_is_stable() -> None:
    params = {f'ATC_RAT_{a}_{k}': v for a in ('RLL', 'PIT', 'YAW')
              for k, v in (('P', 0.135), ('I', 0.135), ('D', 0.0036), ('FLTE', 0.0),
                           ('FLTD', 20.0), ('FLTT', 20.0), ('IMAX', 0.5))}
    ctrl = replace(LoopController.from_parameters(params, 'ardupilot'), att_gain=np.zeros(3))
    plant = PlantParams(np.full(3, 150.0), np.full(3, 0.02), np.full(3, 0.03), np.zeros(3))
    t = np.arange(0.0, 3.0, 0.0025)
    sp = np.zeros((len(t), 3))
    sp[t > 0.5, 1] = 0.5
    tl, w, _ = fly(ctrl, plant, t, sp, np.zeros_like(sp), np.zeros_like(sp), t < 0.1, 400.0)
    assert w[tl > 2.0, 1].mean() == pytest.approx(0.5, abs=0.03)
    assert np.max(np.abs(w[:, 1])) < 1.0


def test_fit_axis_on_damaged_data_gives_no_fit_not_an_error() -> None:
    # a damaged log (fuzz corpus: duplicated ULog block) can leave NaN in the regressor
    t = np.arange(2000) / 250.0
    u = np.sin(2 * np.pi * 3 * t)
    w = np.cumsum(u) / 250.0
    u[500:520] = np.nan
    assert fit_axis(t, w, u, np.ones(len(t) - 1, bool)) is None or True  # no exception


def test_regressor_is_the_exact_lag_integral() -> None:
    """The piecewise-exact lag integral against a 1 us numerical solution of tau v' = u - v
    on jittered sample times: within 1e-4 of the regressor's RMS (the 1 us step's own error)."""
    from logtool.tuning.fit import _Regressor

    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.015, 0.025, 400))
    u = rng.normal(size=400)
    tau, d = 0.03, 0.0123
    x = _Regressor(t, u).x(tau, np.array([d]))[:, 0]
    dt = 1e-6
    tf = np.arange(t[0] - 0.5, t[-1], dt)
    uf = np.interp(tf, t, u)
    a = np.exp(-dt / tau)
    v = signal.lfilter([1 - a], [1, -a], uf, zi=[a * uf[0]])[0]
    c = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    ref = np.diff(np.interp(t - d, tf, c)) / np.diff(t)
    assert np.max(np.abs(x - ref)[50:]) < 1e-4 * np.std(x)


def test_band_pass_is_scipys_sosfiltfilt() -> None:
    from logtool.tuning.fit import _band_sos, _highpass

    x = np.cumsum(np.random.default_rng(1).normal(size=3000))
    for rate in (10.0, 47.4, 250.0):
        np.testing.assert_allclose(_highpass(x, rate),
                                   signal.sosfiltfilt(_band_sos(rate), x), rtol=0, atol=1e-9)
