"""Weighted least squares: values, honest standard errors, conditioning, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from identification.least_squares import IdentificationError, effective_samples, fit


def test_recovers_linear_model_with_calibrated_stderr() -> None:
    rng = np.random.default_rng(0)
    z = []
    for _ in range(200):
        x = rng.uniform(-1, 1, 400)
        y = 3.0 * x - 0.5 + rng.normal(0, 0.2, 400)
        res = fit(np.c_[x, np.ones_like(x)], y, ('a', 'b'))
        a, se = res['a']
        z.append((a - 3.0) / se)
    z = np.asarray(z)
    assert abs(np.mean(z)) < 0.25
    assert 0.8 < np.std(z) < 1.2  # stderr neither too small nor too large
    assert res.quality.r2 > 0.9
    assert res.quality.rms == pytest.approx(0.2, rel=0.15)


def test_correlated_residuals_inflate_stderr() -> None:
    rng = np.random.default_rng(1)
    white = rng.normal(0, 1, 5000)
    coloured = np.convolve(white, np.ones(25) / 5.0, mode='same')  # strongly autocorrelated
    assert effective_samples(white) > 3000
    assert effective_samples(coloured) < 500
    x = np.linspace(0, 1, 5000)
    z = []
    for seed in range(60):
        e = np.convolve(np.random.default_rng(seed).normal(0, 1, 5000), np.ones(25) / 5.0, 'same')
        res = fit(np.c_[x, np.ones_like(x)], 2 * x + e, ('a', 'b'))
        z.append((res['a'][0] - 2.0) / res['a'][1])
    assert np.std(z) < 1.6  # without the n_eff correction this is ~5


def test_condition_number_flags_collinear_columns() -> None:
    x = np.linspace(0, 1, 100)
    good = fit(np.c_[x, np.ones_like(x)], x, ('a', 'b'))
    bad = fit(np.c_[x, x + 1e-9 * np.sin(40 * x), np.ones_like(x)], x, ('a', 'b', 'c'))
    assert good.quality.condition < 10
    assert bad.quality.condition > 1e6


def test_weights_downweight_outliers() -> None:
    x = np.linspace(0, 1, 50)
    y = 2 * x
    y[10] = 100.0
    w = np.ones(50)
    w[10] = 0.0
    assert fit(x[:, None], y, ('a',), weights=w)['a'][0] == pytest.approx(2.0)


def test_rejects_too_few_samples_and_nan() -> None:
    with pytest.raises(IdentificationError, match='more samples'):
        fit(np.ones((2, 2)), np.ones(2), ('a', 'b'))
    with pytest.raises(IdentificationError, match='non-finite'):
        fit(np.c_[np.arange(5.0), [1, 2, np.nan, 4, 5]], np.arange(5.0), ('a', 'b'))
