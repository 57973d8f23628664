"""Time base: conversions and resampling."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from logtool.model import align, resample, to_seconds, uniform_grid


def _frame(t, **cols):
    return pd.DataFrame(cols, index=pd.Index(np.asarray(t, dtype=np.float64), name='t'))


def test_nanosecond_stamps_keep_precision() -> None:
    t0 = 1_491_811_772_754_506_653
    t = to_seconds(np.array([t0, t0 + 1, t0 + 10**9], dtype=np.int64), scale=1e-9, t0=t0)
    np.testing.assert_array_equal(t, [0.0, 1e-9, 1.0])


def test_linear_resample_is_exact_on_lines_and_nan_outside() -> None:
    f = _frame([0.0, 1.0, 2.0], y=[0.0, 10.0, 20.0])
    out = resample(f, np.array([-0.5, 0.25, 1.5, 2.5]))
    np.testing.assert_allclose(out['y'].to_numpy(), [np.nan, 2.5, 15.0, np.nan])


def test_previous_holds_commands() -> None:
    f = _frame([0.0, 1.0, 2.0], u=[1.0, 2.0, 3.0])
    out = resample(f, np.array([0.5, 1.0, 1.99]), method='previous')
    np.testing.assert_array_equal(out['u'].to_numpy(), [1.0, 2.0, 2.0])


def test_align_uses_common_span() -> None:
    a = _frame(np.linspace(0, 10, 101), x=np.linspace(0, 10, 101))
    b = _frame(np.linspace(2, 12, 11), y=np.linspace(2, 12, 11))
    out = align({'a': a, 'b': b}, rate_hz=10.0)
    assert out.index[0] == pytest.approx(2.0) and out.index[-1] == pytest.approx(10.0)
    np.testing.assert_allclose(out['a.x'].to_numpy(), out['b.y'].to_numpy())


def test_uniform_grid_includes_end() -> None:
    np.testing.assert_allclose(uniform_grid(0.0, 1.0, 4.0), [0, 0.25, 0.5, 0.75, 1.0])
