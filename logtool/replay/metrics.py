"""Replay metrics: tracking error and fidelity of a replayed signal against the logged one."""

from __future__ import annotations

import numpy as np

from logtool._typing import Float1D


def _valid(a: Float1D, b: Float1D | None = None) -> np.ndarray:
    ok = np.isfinite(a)
    return ok if b is None else ok & np.isfinite(b)


def rms(x: Float1D) -> float:
    """Root mean square of the finite samples (NaN if none)."""
    x = np.asarray(x, dtype=np.float64)
    ok = _valid(x)
    return float(np.sqrt(np.mean(x[ok] ** 2))) if ok.any() else float('nan')


def max_abs(x: Float1D) -> float:
    """Largest absolute finite sample (NaN if none)."""
    x = np.asarray(x, dtype=np.float64)
    ok = _valid(x)
    return float(np.max(np.abs(x[ok]))) if ok.any() else float('nan')


def r2(logged: Float1D, replayed: Float1D) -> float:
    """Coefficient of determination 1 - SS_res / SS_tot of replayed against logged.

    NaN when the logged signal is constant (no variance to explain) or has < 3 samples.
    """
    y, yh = np.asarray(logged, np.float64), np.asarray(replayed, np.float64)
    ok = _valid(y, yh)
    if ok.sum() < 3:
        return float('nan')
    y, yh = y[ok], yh[ok]
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    if ss_tot <= 1e-300:
        return float('nan')
    return 1.0 - float(np.sum((y - yh) ** 2)) / ss_tot


def nrmse(logged: Float1D, replayed: Float1D) -> float:
    """RMS of (replayed - logged) divided by the logged signal's range (max - min)."""
    y, yh = np.asarray(logged, np.float64), np.asarray(replayed, np.float64)
    ok = _valid(y, yh)
    if ok.sum() < 3:
        return float('nan')
    span = float(np.ptp(y[ok]))
    if span <= 1e-300:
        return float('nan')
    return float(np.sqrt(np.mean((yh[ok] - y[ok]) ** 2))) / span


def none_if_nan(x: float) -> float | None:
    """JSON-friendly: None for NaN/inf."""
    return None if not np.isfinite(x) else float(x)
