"""NaN-aware statistics that return NaN for empty or all-NaN input, without warnings."""

from __future__ import annotations

import warnings

import numpy as np


def nan_median(values: object, axis: int | None = None) -> np.ndarray | float:
    """Median ignoring NaN; NaN where nothing is finite."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)  # all-NaN slices: NaN is the answer
        return np.nanmedian(np.asarray(values, dtype=np.float64), axis=axis)


def nan_mean(values: object, axis: int | None = None) -> np.ndarray | float:
    """Mean ignoring NaN; NaN where nothing is finite."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)  # empty slices: NaN is the answer
        return np.nanmean(np.asarray(values, dtype=np.float64), axis=axis)
