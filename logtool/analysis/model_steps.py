"""Tracking metrics: errors, step-response metrics from detected steps, and the step response
estimated by Wiener deconvolution where the log has no clean steps.

Pure numpy on uniform-grid arrays; logtool.analysis.model_tracking and the tracking detector
call these.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from logtool._typing import Float1D


@dataclass(frozen=True, slots=True)
class StepMetrics:
    """One detected setpoint step and the response to it.

    Attributes:
        t: Time of the step [s].
        size: Setpoint change [loop unit].
        rise_time: 10 % -> 90 % rise time [s] (NaN if never reached).
        overshoot: Peak overshoot as a fraction of the step (0.1 = 10 %).
        settling_time: Time to stay within 5 % of the step [s] (NaN if it never settles).
    """

    t: float
    size: float
    rise_time: float
    overshoot: float
    settling_time: float


@dataclass(frozen=True, slots=True)
class StepEstimate:
    """Step response estimated by deconvolution over many windows.

    Attributes:
        t: Time after the step [s], shape (m,).
        response: Mean step response to a unit setpoint step, shape (m,).
        spread: Standard error of the mean response (std across windows / sqrt(windows)),
            shape (m,): the confidence band.
        windows: Number of windows that had enough input excitation.
    """

    t: Float1D
    response: Float1D
    spread: Float1D
    windows: int


def tracking_errors(sp: Float1D, y: Float1D, *, wrap: bool = False) -> dict[str, float]:
    """RMS and peak of the tracking error sp - y over the samples where both are finite."""
    err = sp - y
    if wrap:  # angles: the error of 359 deg vs 1 deg is 2 deg
        err = (err + np.pi) % (2 * np.pi) - np.pi
    err = err[np.isfinite(err)]
    if len(err) == 0:
        return {'rms_error': float('nan'), 'max_error': float('nan'), 'samples': 0}
    return {'rms_error': float(np.sqrt(np.mean(err**2))), 'max_error': float(np.abs(err).max()),
            'samples': len(err)}


def detect_steps(t: Float1D, sp: Float1D, *, min_size: float, hold: float,
                 rise_window: float = 0.05) -> list[tuple[int, int]]:
    """Find setpoint steps: a change of at least `min_size` within `rise_window` [s], then held.

    Returns:
        (start index, end-of-hold index) pairs on the uniform grid `t`.
    """
    if len(t) < 3:
        return []
    dt = float(np.median(np.diff(t)))
    k = max(1, round(rise_window / dt))
    n_hold = max(2, round(hold / dt))
    jump = np.full(len(sp), np.nan)
    jump[:-k] = sp[k:] - sp[:-k]
    candidates = np.flatnonzero(np.abs(jump) >= min_size)
    candidates = candidates[candidates + k + n_hold < len(sp)]
    if not len(candidates):
        return []
    # held: the n_hold samples after the edge all finite and within 10 % of the jump of the
    # first one; window max/min for all candidates at once (in chunks: bounded memory)
    bad = np.concatenate(([0], np.cumsum(~np.isfinite(sp))))
    finite = candidates[bad[candidates + k + n_hold] == bad[candidates + k]]
    windows = np.lib.stride_tricks.sliding_window_view(sp, n_hold)
    chunk = max(1, 2**20 // n_hold)
    held_ok = np.zeros(len(finite), dtype=bool)
    for c0 in range(0, len(finite), chunk):
        i = finite[c0:c0 + chunk]
        held, target, tol = windows[i + k], sp[i + k], 0.1 * np.abs(jump[i])
        held_ok[c0:c0 + chunk] = ((held.max(axis=1) - target <= tol)
                                  & (target - held.min(axis=1) <= tol))
    good = finite[held_ok]
    steps = []
    pos = 0
    while pos < len(good):   # one pass per accepted step: the next edge after its hold
        i = int(good[pos])
        end = i + k + n_hold
        steps.append((i, end))
        pos = int(np.searchsorted(good, end, side='right'))
    return steps


def step_metrics(t: Float1D, sp: Float1D, y: Float1D, start: int, end: int) -> StepMetrics:
    """Rise time, overshoot and settling time of the response y to the step at `start`."""
    y0, s0 = y[start], sp[start]
    s1 = sp[min(start + (end - start) // 4, end - 1)]
    size = s1 - s0
    tt = t[start:end] - t[start]
    yn = (y[start:end] - y0) / size
    def first(mask: np.ndarray) -> float:
        idx = np.flatnonzero(mask)
        return float(tt[idx[0]]) if len(idx) else float('nan')
    rise = first(yn >= 0.9) - first(yn >= 0.1)
    outside = np.flatnonzero(np.abs(yn - 1.0) > 0.05)
    settled = float(tt[outside[-1] + 1]) if len(outside) and outside[-1] + 1 < len(tt) else (
        0.0 if not len(outside) else float('nan'))
    peak = float(np.max(yn, initial=-np.inf, where=np.isfinite(yn)))
    return StepMetrics(t=float(t[start]), size=float(size), rise_time=rise,
                       overshoot=max(peak - 1.0, 0.0), settling_time=settled)


def deconvolved_step(sp: Float1D, y: Float1D, rate_hz: float, *, window_s: float = 2.0,
                     horizon_s: float = 0.5, snr: float = 100.0) -> StepEstimate | None:
    """Estimate the loop's step response by Wiener deconvolution of y against sp.

    The flight is cut into half-overlapping windows of `window_s`; in each the impulse response
    transfer function is H = mean(Y X*) / (mean(|X|^2) + mean(|X|^2) / snr) (the H1
    estimator), and the running sum of its impulse response over `horizon_s` is the step
    response. Windows where the setpoint barely moves are skipped.

    Returns:
        The mean response with its spread, or None if fewer than 3 windows were usable.
    """
    n = round(window_s * rate_hz)
    m = round(horizon_s * rate_hz)
    ok = np.isfinite(sp) & np.isfinite(y)
    if n < 16 or ok.sum() < 2 * n:
        return None
    sp = np.where(ok, sp, 0.0)
    y = np.where(ok, y, 0.0)
    starts = np.arange(0, len(sp) - n, n // 2)
    idx = starts[:, None] + np.arange(n)[None, :]
    valid = ok[idx].all(axis=1)
    xs, ys = sp[idx][valid], y[idx][valid]
    excitation = xs.std(axis=1)
    keep = excitation > 0.2 * np.percentile(excitation, 90) if len(excitation) else []
    xs, ys = xs[keep], ys[keep]
    if len(xs) < 3:
        return None
    win = np.hanning(n)
    xs = (xs - xs.mean(axis=1, keepdims=True)) * win
    ys = (ys - ys.mean(axis=1, keepdims=True)) * win
    fx, fy = np.fft.rfft(xs, axis=1), np.fft.rfft(ys, axis=1)
    cross, power = fy * np.conj(fx), np.abs(fx) ** 2
    reg = power.mean() / snr
    # H1 estimator (cross-spectrum over input power, averaged over windows) for the mean;
    # the same per window for the spread.
    h_mean = cross.mean(axis=0) / (power.mean(axis=0) + reg)
    h_each = cross / (power + reg)
    mean_step = np.cumsum(np.fft.irfft(h_mean, n=n)[:m])
    steps = np.cumsum(np.fft.irfft(h_each, n=n, axis=1)[:, :m], axis=1)
    # Not normalised: a steady-state value below 1 is a real tracking deficit (or the
    # regularisation's bias at low snr), and the report says so rather than hiding it.
    return StepEstimate(t=np.arange(m) / rate_hz, response=mean_step,
                        spread=steps.std(axis=0) / np.sqrt(len(steps)), windows=len(steps))
