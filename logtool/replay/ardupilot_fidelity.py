"""ArduPilot open-loop fidelity where the rate loop's slow states are not logged.

Without PIDR/PIDP/PIDY the AC_PID integrator is not in the log, and with RATE logged far below
the loop rate (9.8 Hz for 400 Hz) its replay from the sampled error is a random walk: the
aliased vibration in the sampled rate integrates (KI sum e dt) into an offset the loop's own
integrator, which averages that vibration out at the loop rate, never had. Two answers here:

* `attitude_error_integral`: the rate's integral over each log interval is the logged
  attitude's change (the estimator integrated the gyro at its full rate), so the pure replay
  accumulates KI x (integral of the target - attitude increment) instead; no fitting.
* `estimate_slow_states`: the integrator and the D term's gain to the aliased vibration (which
  depends on its unlogged spectrum) tracked as the states of a Kalman filter on the output:

    I[k+1] = I[k] + dI_replay[k] + w,  w ~ N(0, q),  q = KI^2 S0 / (2 fs)
    g[k+1] = g[k]                                      (prior: aliased_gain, sd half its range)
    y[k]   = logged[k] - (P + D + FF on the resolved error)[k] = I[k] + g h[k] + v,  v ~ N(0, r)

  with S0 the sampled error's one-sided PSD in the log's upper band (the aliased floor: q is
  the drift the sampled error would give, an upper bound), h the aliased error and r the
  logged output's variance above the split (all of it noise for the slow states). Sample k is
  predicted from the outputs before k only (the a priori estimate), so no sample is fitted to
  itself; on the ground I is 0 (Copter resets the rate I terms while landed). Its R^2 is
  reported as *estimated*, next to the pure replay's.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D
from logtool.control.ardupilot_rate import ArdupilotRateParams, aliased_gain
from logtool.model.flightlog import FlightLog
from logtool.replay.metrics import none_if_nan, r2

RPY: Final = ('roll', 'pitch', 'yaw')


@njit(cache=True)
def track_slow_states(y: np.ndarray, h: np.ndarray, di: np.ndarray, active: np.ndarray,
                      q: float, r: float, g0: float, pg0: float, pi0: float) -> np.ndarray:
    """Kalman filter of (I, g) on one axis; returns (n, 2) a priori estimates of I and g.

    Args:
        y: Logged output minus the replayed P + D + FF of the resolved error, shape (n,).
        h: Aliased error (regressor of g), shape (n,). di: replayed integrator increments.
        active: In the air; elsewhere I is 0 with variance pi0. q, r: process / measurement
            noise variances; g0, pg0: the prior of g and its variance.
    """
    n = y.shape[0]
    out = np.zeros((n, 2))
    x0, x1 = 0.0, g0
    p00, p01, p11 = pi0, 0.0, pg0
    for k in range(n):
        if not active[k]:
            x0, p00, p01 = 0.0, pi0, 0.0
            out[k, 0], out[k, 1] = x0, x1
            continue
        x0 += di[k]
        p00 += q
        out[k, 0], out[k, 1] = x0, x1
        hk = h[k]
        # S = H P H' + r with H = [1, h]
        ph0 = p00 + p01 * hk
        ph1 = p01 + p11 * hk
        s = ph0 + ph1 * hk + r
        k0, k1 = ph0 / s, ph1 / s
        innov = y[k] - (x0 + x1 * hk)
        x0 += k0 * innov
        x1 += k1 * innov
        p00, p01, p11 = p00 - k0 * ph0, p01 - k0 * ph1, p11 - k1 * ph1
    return out


MAX_INCREMENT_RAD: Final = 0.35  # turn per log interval still taken as the rate integral


def attitude_error_integral(log: FlightLog, t: Float1D, target: Float2D,
                            rate: Float2D | None = None) -> Float2D | None:
    """Integral of (target - body rate) over each interval of t (n, 3) [rad], the body rate's
    integral taken from the logged attitude (canonical 'euler', e.g. ATT), else None.

    The attitude is the integral of the gyro at the estimator's full rate, so its increments
    between two log samples hold what the loop integrated; the sampled rate (RATE.R) holds
    one instant of a vibrating signal. Increment k: rotation vector of q[k-1]^-1 q[k] (body
    frame), the attitude interpolated onto t; the target integrated by the trapezoid rule.
    Intervals turning more than MAX_INCREMENT_RAD take the sampled `rate` (trapezoid) instead.
    """
    from logtool.model.frames import euler_to_quat, quat_multiply, quat_normalize

    if not log.has('euler') or len(t) < 3:
        return None
    eul = log.channel('euler')
    te = eul.index.to_numpy(dtype=np.float64)
    vals = eul[['roll', 'pitch', 'yaw']].to_numpy(dtype=np.float64)
    ok = np.all(np.isfinite(vals), axis=1)
    if ok.sum() < 3:
        return None
    q = euler_to_quat(*vals[ok].T)
    # keep consecutive quaternions in one hemisphere before interpolating the components
    flip = np.r_[1.0, np.where(np.sum(q[1:] * q[:-1], axis=1) < 0, -1.0, 1.0)].cumprod()
    q = q * flip[:, None]
    qi = quat_normalize(np.column_stack([np.interp(t, te[ok], q[:, i]) for i in range(4)]))
    dq = quat_multiply(qi[:-1] * np.array([1.0, -1.0, -1.0, -1.0]), qi[1:])
    dq *= np.where(dq[:, :1] < 0, -1.0, 1.0)
    sin_half = np.linalg.norm(dq[:, 1:], axis=1)
    angle = 2.0 * np.arctan2(sin_half, dq[:, 0])
    rotvec = dq[:, 1:] * (angle / np.maximum(sin_half, 1e-12))[:, None]
    dt = np.diff(t)
    tint = 0.5 * (target[1:] + target[:-1]) * dt[:, None]
    # the rotation vector is the rate integral while the axis holds still over the interval;
    # above MAX_INCREMENT_RAD (tumbling, fast spins) coning breaks that: the sampled rate there
    big = angle > MAX_INCREMENT_RAD
    if rate is not None:
        rotvec[big] = 0.5 * (rate[1:] + rate[:-1])[big] * dt[big, None]
    return np.vstack([np.zeros((1, 3)), tint - rotvec])


def _aliased_floor(err: Float1D, fs: float) -> float:
    """One-sided PSD [(rad/s)^2/Hz] of err in the upper half of the log's band (median)."""
    from logtool.dsp import welch

    f, p = welch(err, fs=fs, nperseg=min(128, len(err)))
    band = p[f >= 0.25 * fs]
    return float(np.median(band)) if len(band) else float('nan')


def estimate_slow_states(params: ArdupilotRateParams, out: dict[str, Float2D], logged: Float2D,
                         err: Float2D, active: np.ndarray, fs: float,
                         split_hz: float = 0.5) -> tuple[Float2D, dict[str, Any]]:
    """Predict the logged output with the integrator and aliased-D gain estimated (module doc).

    Args:
        out: ArdupilotRateController.run or run_decimated output ('output', 'i', optional
            'hf', 'hf_error'). logged: RATE.ROut/POut/YOut (n, 3). err: sampled error [rad/s].
        active: In-air samples (n,). fs: log rate [Hz].

    Returns:
        The predicted output (n, 3) and the JSON block (per-axis r2, estimated and modelled
        aliased gain with its range, noise variances, method).
    """
    from logtool.dsp import butter, lfilter

    n = len(active)
    hf = out.get('hf', np.zeros((n, 3)))
    h_err = out.get('hf_error', np.zeros((n, 3)))
    resolved = out['output'] - out['i'] - hf
    di = np.diff(out['i'], axis=0, prepend=out['i'][:1])
    model, lo, hi = aliased_gain(params, 0.5 * fs)
    bb, aa = butter(1, min(split_hz / (0.5 * fs), 0.9))
    pred = np.zeros((n, 3))
    axes: dict[str, dict[str, Any]] = {}
    act = np.asarray(active, np.bool_)
    for j, axis in enumerate(RPY):
        y = logged[:, j] - resolved[:, j]
        s0 = _aliased_floor(err[act, j], fs)
        q = params.gains[1, j] ** 2 * s0 / (2.0 * fs)
        r = float(np.var((logged[:, j] - lfilter(bb, aa, logged[:, j]))[act]))
        decimated = bool(np.any(h_err[:, j] != 0.0))
        g0 = float(model[j]) if decimated else 0.0
        pg0 = (0.5 * float(hi[j] - lo[j])) ** 2 if decimated else 0.0
        if not (np.isfinite(q) and np.isfinite(r) and r > 0):
            axes[axis] = {'r2': None, 'note': 'too few in-air samples to estimate'}
            continue
        st = track_slow_states(np.ascontiguousarray(y), np.ascontiguousarray(h_err[:, j]),
                               np.ascontiguousarray(di[:, j]), act, q, r, g0, pg0, r)
        pred[:, j] = resolved[:, j] + st[:, 0] + st[:, 1] * h_err[:, j]
        row: dict[str, Any] = {'r2': none_if_nan(round(r2(logged[act, j], pred[act, j]), 3)),
                               'q_integrator': none_if_nan(q), 'r_output': none_if_nan(r)}
        if decimated:
            row['aliased_gain'] = round(float(st[act, 1][-1]), 3)
            row['aliased_gain_model'] = round(float(model[j]), 3)
            row['aliased_gain_range'] = [round(float(lo[j]), 3), round(float(hi[j]), 3)]
        axes[axis] = row
    block = {'axes': axes, 'method': (
        'integrator (and, on axes whose D term the log cannot resolve, the gain to aliased '
        'vibration) estimated from the logged output by a Kalman filter; each sample predicted '
        'from the outputs before it only (logtool.replay.ardupilot_fidelity)')}
    return pred, block


def integrator_drift(params: ArdupilotRateParams, err: Float2D, active: np.ndarray,
                     fs: float) -> dict[str, float | None]:
    """Standard deviation [normalised output] the replayed integrator drifts over the in-air
    time from integrating the aliased floor: KI sqrt(S0 T / 2)."""
    act = np.asarray(active, np.bool_)
    dur = act.sum() / fs
    return {axis: none_if_nan(round(float(params.gains[1, j] * np.sqrt(
        _aliased_floor(err[act, j], fs) * dur / 2.0)), 4)) for j, axis in enumerate(RPY)}
