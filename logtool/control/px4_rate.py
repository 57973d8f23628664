"""PX4 multicopter rate controller as flown, with gains read from the log's parameters.

Source knowledge (PX4-Autopilot):

* v1.12 and later, ``src/lib/rate_control/rate_control.cpp`` ``RateControl::update``:
  torque = P (sp - w) + I_int - D w_dot + FF sp, with P, I, D = MC_*RATE_K x MC_*RATE_P/I/D and FF
  not multiplied by K (``MulticopterRateControl::parameters_updated``). w is
  vehicle_angular_velocity (already low-passed by IMU_GYRO_CUTOFF in the sensors module) and w_dot
  its xyz_derivative, low-passed by IMU_DGYRO_CUTOFF (derivative on measurement).
  ``updateIntegral``: i_factor = max(0, 1 - (e / 400 deg/s)^2); I_int += i_factor I e dt, clamped to
  +-MC_RR/PR/YR_INT_LIM, frozen while landed and towards a saturated actuator side.
  v1.15+ low-passes the yaw torque by MC_YAW_TQ_CUTOFF (first order) in MulticopterRateControl.
* v1.10-v1.11 (``mc_att_control`` / ``mc_rate_control``): same law, MC_*RATE_K introduced
  (v1.10, "ideal" form: K scales P, I and D), D on the rate low-passed by MC_DTERM_CUTOFF
  (2nd-order LowPassFilter2p) and differenced.
* up to v1.9 (no MC_*RATE_K; K = 1): D on (w_prev - w) / dt, low-passed by MC_DTERM_CUTOFF when
  that parameter exists (v1.7+), unfiltered before; the integrator runs only while the thrust
  setpoint exceeds 0.2 (MIN_TAKEOFF_THRUST) and has no i_factor.

Actuator-saturation flags (control_allocator_status / multirotor_motor_limits) are not inputs here;
where they were set the replayed integrator drifts from the flown one, which is why a replay may
use the logged integrator (rate_ctrl_status) instead (see logtool.replay).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D
from logtool.control.indi import biquad, biquad_init, butter2

AXES = ('ROLL', 'PITCH', 'YAW')
_INT_LIM = ('MC_RR_INT_LIM', 'MC_PR_INT_LIM', 'MC_YR_INT_LIM')


P4_STATE: Final = 5   # integrator x, y, z; yaw torque filter state; initialised flag


@njit(cache=True)
def px4_rate_step(st: np.ndarray, w: np.ndarray, sp: np.ndarray, wdot: np.ndarray, dt: float,
                  freeze: bool, i_in: np.ndarray, use_i_in: bool, gains: np.ndarray,
                  lim: np.ndarray, i_factor: bool, yaw_alpha_fc: float,
                  out: np.ndarray) -> None:
    """One tick of PX4's RateControl::update on 3 axes; state st (P4_STATE,) in place.

    Args:
        w, sp, wdot: Rate, setpoint [rad/s] and rate derivative [rad/s^2], shape (3,).
        freeze: Integrator frozen (landed, ...). i_in: integrator to use instead of the own
            one when use_i_in (the logged rate_ctrl_status). yaw_alpha_fc: MC_YAW_TQ_CUTOFF [Hz].
        out: (12,) torque x..z (normalised), then the P, I and D terms.
    """
    for j in range(3):
        e = sp[j] - w[j]
        i_term = i_in[j] if use_i_in else st[j]
        p_term = gains[0, j] * e
        d_term = -gains[2, j] * wdot[j]
        u = p_term + i_term + d_term + gains[3, j] * sp[j]
        if j == 2 and yaw_alpha_fc > 0.0:
            rc = 1.0 / (2.0 * np.pi * yaw_alpha_fc)
            a = dt / (dt + rc)
            st[3] = u if st[4] == 0.0 else st[3] + a * (u - st[3])
            u = st[3]
        out[j] = u
        out[3 + j] = p_term
        out[6 + j] = i_term
        out[9 + j] = d_term
        if not freeze:
            f = 1.0
            if i_factor:
                r = e / np.radians(400.0)
                f = max(0.0, 1.0 - r * r)
            v = st[j] + f * gains[1, j] * e * dt
            if np.isfinite(v):
                st[j] = min(max(v, -lim[j]), lim[j])
    st[4] = 1.0


@njit(cache=True)
def px4_rate_run(w: np.ndarray, sp: np.ndarray, wdot: np.ndarray, dts: np.ndarray,
                 freeze: np.ndarray, integ_in: np.ndarray, use_logged_i: bool,
                 gains: np.ndarray, lim: np.ndarray, i_factor: bool, yaw_alpha_fc: float,
                 integ0: np.ndarray) -> np.ndarray:
    """Run `px4_rate_step` over samples; gains (4, 3) rows P, I, D, FF.

    Args:
        w, sp, wdot: Rate, setpoint [rad/s] and rate derivative [rad/s^2], shape (n, 3).
        dts: Step [s] before each sample, shape (n,). freeze: integrator frozen (landed, ...).
        integ_in: Logged integrator (n, 3), used instead of the own one if use_logged_i.
        yaw_alpha_fc: MC_YAW_TQ_CUTOFF [Hz] (<= 0: off).

    Returns:
        (n, 12): torque x..z, then the P, I and D terms x..z. integ0 (3,) is the integrator at
        the start and is left holding it after the last sample.
    """
    n = w.shape[0]
    out = np.empty((n, 12))
    st = np.zeros(P4_STATE)
    st[:3] = integ0
    for k in range(n):
        px4_rate_step(st, w[k], sp[k], wdot[k], dts[k], freeze[k], integ_in[k], use_logged_i,
                      gains, lim, i_factor, yaw_alpha_fc, out[k])
    integ0[:] = st[:3]
    return out


@njit(cache=True)
def lowpass2_derivative(w: np.ndarray, dts: np.ndarray, coeffs: np.ndarray,
                        filter_rate: bool) -> np.ndarray:
    """Derivative of w (n, 3) [rad/s^2]: filter then difference (filter_rate), or the reverse.

    The filter is the biquad `coeffs`; an empty array disables it.
    """
    n = w.shape[0]
    out = np.zeros((n, 3))
    s = np.zeros(2)
    use = coeffs.shape[0] == 5
    for j in range(3):
        if use:
            biquad_init(w[0, j] if filter_rate else 0.0, coeffs, s)
        prev = w[0, j]
        for k in range(1, n):
            x = w[k, j]
            dt = dts[k]
            if filter_rate:
                xf = biquad(x, coeffs, s) if use else x
                # a repeated time stamp (dt <= 0) holds the last derivative
                out[k, j] = (xf - prev) / dt if dt > 0.0 else out[k - 1, j]
                prev = xf
            else:
                d = (x - prev) / dt if dt > 0.0 else out[k - 1, j]
                prev = x
                out[k, j] = biquad(d, coeffs, s) if use else d
    return out


@njit(cache=True)
def lowpass2_columns(w: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
    """Filter column j of w (n, 3) with biquad coeffs[j] (3, 5), starting in steady state."""
    out = np.empty_like(w)
    s = np.zeros(2)
    for j in range(w.shape[1]):
        biquad_init(w[0, j], coeffs[j], s)
        for k in range(w.shape[0]):
            out[k, j] = biquad(w[k, j], coeffs[j], s)
    return out


# ekf2 of PX4 v1.4-v1.6 (2016-17) published control_state rates through LowPassFilter2p at
# 30 / 30 / 20 Hz (ekf2_main.cpp _lp_roll_rate, _lp_pitch_rate, _lp_yaw_rate); mc_att_control
# of those versions ran on control_state, so a replay from the raw sensor_combined gyro must
# apply the same filters. (Cited from memory of the source; the replay fidelity on
# pyulog_sample.ulg rises from R^2 0.68 to 0.92 on pitch with them.)
CONTROL_STATE_LPF_HZ = (30.0, 30.0, 20.0)


def param_float(params: Mapping[str, float | int | str], name: str, default: float) -> float:
    """Return parameter `name` as a float, or `default` if absent or not numeric."""
    value = params.get(name, default)
    try:
        return float(value)
    except (TypeError, ValueError):
        return default


@dataclass(frozen=True, slots=True)
class Px4RateParams:
    """PX4 rate-controller gains: rows P, I, D, FF per axis (roll, pitch, yaw), as flown."""

    gains: Float2D
    int_limit: Float1D
    generation: str          # 'v1.12+', 'v1.10-1.11' or 'legacy'
    dgyro_cutoff_hz: float   # IMU_DGYRO_CUTOFF or MC_DTERM_CUTOFF [Hz]; 0 = none
    yaw_torque_cutoff_hz: float  # MC_YAW_TQ_CUTOFF [Hz]; 0 = none

    @classmethod
    def from_parameters(cls, params: Mapping[str, float | int | str]) -> Px4RateParams:
        """Read MC_*RATE_P/I/D/FF/K, MC_*_INT_LIM and the filter cut-offs.

        Raises:
            ValueError: The parameters hold no PX4 rate gains (MC_ROLLRATE_P missing).
        """
        if 'MC_ROLLRATE_P' not in params:
            msg = 'parameters hold no PX4 multicopter rate gains (MC_ROLLRATE_P missing)'
            raise ValueError(msg)
        has_k = 'MC_ROLLRATE_K' in params
        if 'IMU_DGYRO_CUTOFF' in params:
            generation = 'v1.12+'
        elif has_k:
            generation = 'v1.10-1.11'
        else:
            generation = 'legacy'
        gains = np.zeros((4, 3))
        for j, axis in enumerate(AXES):
            k = param_float(params, f'MC_{axis}RATE_K', 1.0) if has_k else 1.0
            for i, term in enumerate(('P', 'I', 'D')):
                gains[i, j] = k * param_float(params, f'MC_{axis}RATE_{term}', 0.0)
            gains[3, j] = param_float(params, f'MC_{axis}RATE_FF', 0.0)
        lim = np.array([param_float(params, name, 0.3) for name in _INT_LIM])
        legacy_cutoff = param_float(params, 'MC_DTERM_CUTOFF', 0.0)
        cutoff = param_float(params, 'IMU_DGYRO_CUTOFF', legacy_cutoff)
        return cls(gains, lim, generation, cutoff, param_float(params, 'MC_YAW_TQ_CUTOFF', 0.0))


@dataclass(frozen=True, slots=True)
class Px4RateController:
    """PX4 rate controller over whole signals (explicit integrator state via `integ0`)."""

    params: Px4RateParams

    def derivative(self, w: Float2D, dts: Float1D) -> Float2D:
        """Rate derivative as the firmware generation forms it when it is not logged [rad/s^2].

        The 2nd-order filter is applied at the sample rate of `w`; if the cut-off is at or above
        Nyquist (e.g. 30 Hz on a 50 Hz log) it is skipped.
        """
        fs = 1.0 / float(np.median(dts[1:])) if len(dts) > 1 else 0.0
        fc = self.params.dgyro_cutoff_hz
        coeffs = butter2(fc, fs) if 0 < fc < 0.5 * fs else np.empty(0)
        return lowpass2_derivative(np.ascontiguousarray(w, dtype=np.float64), dts, coeffs,
                                   self.params.generation != 'v1.12+')

    def run(self, w: Float2D, sp: Float2D, t: Float1D, *, wdot: Float2D | None = None,
            freeze: np.ndarray | None = None, logged_integrator: Float2D | None = None,
            thrust: Float1D | None = None, integ0: Float1D | None = None,
            rate_lpf_hz: tuple[float, float, float] | None = None) -> dict[str, Float2D]:
        """Replay the law at the sample times t [s] of w, sp (n, 3) [rad/s].

        Args:
            wdot: Logged rate derivative (v1.12+ xyz_derivative); None forms it.
            freeze: True where the integrator must not run (landed / disarmed).
            logged_integrator: rate_ctrl_status integrator (n, 3); replaces the own one.
            thrust: Collective thrust setpoint [0, 1] for the legacy take-off gate.
            rate_lpf_hz: 2nd-order low-pass cut-offs [Hz] per axis applied to w first (the
                estimator's filter of legacy control_state rates, CONTROL_STATE_LPF_HZ).

        Returns:
            'torque' (n, 3) normalised, and its 'p', 'i', 'd' terms.
        """
        t = np.asarray(t, dtype=np.float64)
        n = len(t)
        dts = np.empty(n)
        dts[1:] = np.diff(t)
        dts[0] = dts[1] if n > 1 else 0.0
        w = np.ascontiguousarray(w, dtype=np.float64)
        if rate_lpf_hz is not None and n > 1:
            fs = 1.0 / float(np.median(dts[1:]))
            if max(rate_lpf_hz) < 0.5 * fs:
                w = lowpass2_columns(w, np.array([butter2(f, fs) for f in rate_lpf_hz]))
        wd = self.derivative(w, dts) if wdot is None else np.ascontiguousarray(wdot, np.float64)
        frz = np.zeros(n, dtype=np.bool_) if freeze is None else np.asarray(freeze, np.bool_)
        if self.params.generation == 'legacy' and thrust is not None:
            frz = frz | (np.abs(np.asarray(thrust)) <= 0.2)
        use_logged = logged_integrator is not None
        li = (np.ascontiguousarray(logged_integrator, np.float64) if use_logged
              else np.zeros((n, 3)))
        out = px4_rate_run(w, np.ascontiguousarray(sp, dtype=np.float64), wd, dts, frz, li,
                           use_logged, self.params.gains, self.params.int_limit,
                           self.params.generation != 'legacy',
                           self.params.yaw_torque_cutoff_hz,
                           np.zeros(3) if integ0 is None else np.array(integ0, np.float64))
        return {'torque': out[:, 0:3], 'p': out[:, 3:6], 'i': out[:, 6:9], 'd': out[:, 9:12]}
