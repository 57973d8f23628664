"""ArduPilot multicopter mixer limits (AP_MotorsMatrix::output_armed_stabilizing, Copter 4.x).

The rate controller's integrator may only shrink on an axis whose `motors.limit` flag the mixer
set in the last tick (AC_PID::update_i). The flags are not logged; this module recomputes them
from the logged rate-controller outputs (RATE.ROut/POut/YOut, which are _roll_in + _roll_in_ff),
the throttle (RATE.AOut = get_throttle()) and the throttle/attitude priority, as the source does
(cited from memory of AP_MotorsMatrix.cpp and AC_AttitudeControl_Multi.cpp, 4.0-4.2):

    comp = 1 / MOTB.LiftMax (battery-voltage compensation; 1 where not logged)
    r, p, y, thr = comp (ROut, POut, YOut, AOut);  thr_max = comp ThLimit (1 if not logged)
    avg_max = clamp(max(thr, thr (1 - mix) + hover mix) comp, thr, thr_max)
        mix: ATC_THR_MIX_MAX in the air, ATC_THR_MIX_MIN on the ground; hover: CTUN.ThH or
        MOT_THST_HOVER (get_throttle_avg_max)
    rp_i = r Rf_i + p Pf_i;  limit.roll = limit.pitch = rp_high - rp_low > 1 or avg_max < -rp_low
    best = min(0.5, avg_max); yaw_allowed = min over motors of the room left by best + rp_i
        (1 - best - rp_i upwards, best + rp_i downwards, / |Yf_i|), at least MOT_YAW_HEADROOM/1000
    limit.yaw = |y| > yaw_allowed;  y clipped
    rpy_i = rp_i + y Yf_i;  scale = 1/(high - low) if high - low > 1, min -avg_max/low if
        avg_max + low < 0;  scale < 1 sets all three flags

Factors: the frame's table (logtool.control.motor_layouts: roll cos(angle + 90 deg), pitch
cos(angle), yaw +1 CCW / -1 CW), each axis normalised to a largest magnitude of 0.5
(AP_MotorsMatrix::normalise_rpy_factors); frames without a table return None.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D
from logtool.control.px4_rate import param_float


def frame_factors(params: Mapping[str, float | int | str], n_motors: int | None = None
                  ) -> Float2D | None:
    """Normalised (roll, pitch, yaw) factors (3, m) of the log's frame
    (`logtool.control.motor_layouts`), else None (a frame AP_MotorsMatrix does not set up, or no
    frame parameters)."""
    from logtool.control.motor_layouts import ardupilot_factors, ardupilot_frame

    frame = ardupilot_frame(params, n_motors)
    raw = None if frame is None else ardupilot_factors(*frame)
    if raw is None:
        return None
    f = raw.T.copy()
    f[np.abs(f) < 1e-6] = 0.0
    top = np.abs(f).max(axis=1, keepdims=True)
    return np.where(top > 0, 0.5 * f / np.where(top > 0, top, 1.0), 0.0)


@njit(cache=True)
def mixer_limits(rpy: np.ndarray, thr: np.ndarray, avg_max: np.ndarray, thr_max: np.ndarray,
                 factors: np.ndarray, yaw_headroom: float) -> np.ndarray:
    """limit.roll/pitch/yaw flags (n, 3) of output_armed_stabilizing (module docstring).

    Args:
        rpy: Compensated roll, pitch, yaw inputs (n, 3). thr, avg_max, thr_max: compensated
            throttle, throttle_avg_max and throttle_thrust_max (n,). factors: (3, m).
        yaw_headroom: MOT_YAW_HEADROOM / 1000.
    """
    n = rpy.shape[0]
    m = factors.shape[1]
    out = np.zeros((n, 3), dtype=np.bool_)
    rp = np.empty(m)
    for k in range(n):
        t_max = thr_max[k]
        th = min(max(thr[k], 0.0), t_max)
        am = min(max(avg_max[k], th), t_max)
        lo, hi = 1.0, -1.0
        for i in range(m):
            rp[i] = rpy[k, 0] * factors[0, i] + rpy[k, 1] * factors[1, i]
            lo = min(lo, rp[i])
            hi = max(hi, rp[i])
        if hi - lo > 1.0 or am < -lo:
            out[k, 0] = True
            out[k, 1] = True
        best = min(0.5, am)
        y = rpy[k, 2]
        allowed = 1.0
        for i in range(m):
            yf = factors[2, i]
            if yf != 0.0:
                if y * yf > 0.0:
                    room = abs(max(1.0 - (best + rp[i]), 0.0) / yf)
                else:
                    room = abs(max(best + rp[i], 0.0) / yf)
                allowed = min(allowed, room)
        allowed = max(allowed, yaw_headroom)
        if abs(y) > allowed:
            y = min(max(y, -allowed), allowed)
            out[k, 2] = True
        lo, hi = 1.0, -1.0
        for i in range(m):
            v = rp[i] + y * factors[2, i]
            lo = min(lo, v)
            hi = max(hi, v)
        scale = 1.0
        if hi - lo > 1.0:
            scale = 1.0 / (hi - lo)
        if am + lo < 0.0:
            scale = min(scale, -am / lo)
        if scale < 1.0:
            out[k, 0] = True
            out[k, 1] = True
            out[k, 2] = True
    return out


def limits_from_log(params: Mapping[str, float | int | str], rpy: Float2D, throttle: Float1D,
                    in_air: np.ndarray, hover: Float1D | None = None,
                    lift_max: Float1D | None = None,
                    thr_limit: Float1D | None = None,
                    n_motors: int | None = None) -> np.ndarray | None:
    """The mixer's limit flags (n, 3) from logged outputs, or None for an unknown frame.

    Args:
        rpy: RATE.ROut/POut/YOut (n, 3). throttle: RATE.AOut (n,). in_air: (n,) selects
            ATC_THR_MIX_MAX (else ATC_THR_MIX_MIN). hover: CTUN.ThH (n,) or None
            (MOT_THST_HOVER). lift_max, thr_limit: MOTB.LiftMax / ThLimit (n,) or None.
        n_motors: The log's motor count (Copter 3.x's FRAME is a frame type only).
    """
    factors = frame_factors(params, n_motors)
    if factors is None:
        return None
    n = len(throttle)
    comp = np.ones(n) if lift_max is None else 1.0 / np.clip(np.asarray(lift_max), 0.1, None)
    hov = (np.full(n, param_float(params, 'MOT_THST_HOVER', 0.35)) if hover is None
           else np.asarray(hover, np.float64))
    mix = np.where(np.asarray(in_air, bool), param_float(params, 'ATC_THR_MIX_MAX', 0.5),
                   param_float(params, 'ATC_THR_MIX_MIN', 0.1))
    thr = np.clip(np.asarray(throttle, np.float64), 0.0, 1.0)
    avg = np.maximum(thr, thr * np.maximum(0.0, 1.0 - mix) + hov * mix)
    tmax = np.ones(n) if thr_limit is None else np.asarray(thr_limit, np.float64)
    return mixer_limits(np.ascontiguousarray(rpy * comp[:, None], np.float64), thr * comp,
                        avg * comp, tmax * comp, np.ascontiguousarray(factors),
                        param_float(params, 'MOT_YAW_HEADROOM', 200.0) * 0.001)
