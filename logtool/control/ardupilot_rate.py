"""ArduPilot AC_PID rate controller (Copter ATC_RAT_RLL/PIT/YAW_*), gains read from the log.

Source knowledge (ArduPilot libraries/AC_PID/AC_PID.cpp, ``AC_PID::update_all``, Copter 4.x):

    target  += alpha(FLTT) (target_in - target)              first-order, alpha = dt/(dt + RC)
    error   += alpha(FLTE) ((target - measurement) - error)
    deriv   += alpha(FLTD) ((error - error_prev) / dt - deriv)  derivative on error
    integ   += error KI dt, clamped to +-IMAX, only reducing while the output is limited
    output   = KP error + integ + KD deriv + KFF target       (FF added by AC_AttitudeControl)

Copter 3.4-3.6 (one ATC_RAT_*_FILT parameter) filters the input error with FILT and
differentiates it, which is the same recursion with FLTT = 0 (off), FLTE = FLTD = FILT; that is the
fallback when FLTE/FLTD are absent. The 'limit' flags (motors.limit.roll/pitch/yaw) are not
logged; the replay may take them from `logtool.control.ardupilot_mixer` on the logged outputs and
throttle. SMAX slew limiting (4.2+) is not modelled (an SMAX of 0, the default, disables it);
the output is held to the motors' +-1 range.

Logged below the loop rate (RATE at ~10 Hz for a 400 Hz loop, no PIDR/PIDP/PIDY): the D term
(derivative at the loop rate through the FLTD filter) reacts to gyro content the log aliases.
`run_decimated` splits the logged error at `split_hz`: below it the AC_PID recursion runs on the
resolved error (the integral of vibration at the loop rate is ~0); above it the content is taken
as aliased vibration and gets the loop's in-phase gain Re[H_E (KP + KD H_D)] (`aliased_gain`:
the discrete FLTE/FLTD filters at SCHED_LOOP_RATE, averaged over the band from the log's Nyquist
to the loop's with the weight of a vibration that is white at the IMU and passed through the
2nd-order INS_GYRO_FILTER). That spectrum is an assumption the log cannot check (it holds no
gyro content above its Nyquist); the gain's range over the band bounds it. Axes with an error
filter (FLTE, or 3.x FILT) or no D term run the plain recursion at the log rate.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

import numpy as np
from numba import njit

from logtool._typing import Float1D, Float2D
from logtool.control.px4_rate import param_float

AXES = ('RLL', 'PIT', 'YAW')


@njit(cache=True)
def _alpha(dt: float, fc: float) -> float:
    if fc <= 0.0:
        return 1.0
    rc = 1.0 / (2.0 * np.pi * fc)
    return dt / (dt + rc)


AP_STATE: Final = 13  # per axis target, error, deriv, integ (3 x 4), initialised flag


_NO_LIMIT: Final = np.zeros(3, dtype=np.bool_)


@njit(cache=True)
def acpid_integrate(integ: float, inc: float, imax: float, limit: bool) -> float:
    """AC_PID::update_i: add inc (KI e dt) unless limited and growing; clamp to +-imax."""
    if not limit or (integ > 0.0 and inc < 0.0) or (integ < 0.0 and inc > 0.0):
        return min(max(integ + inc, -imax), imax)
    return integ


@njit(cache=True)
def integrate_increments(err_int: np.ndarray, ki: np.ndarray, imax: np.ndarray,
                         reset: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """The AC_PID integrator (n, 3) from the error integral of each sample interval.

    err_int (n, 3): integral of (target - rate) over the interval before each sample [rad];
    reset (n,): I held at zero; limit (n, 3): the mixer's flags (as acpid_step_limited).
    """
    n = err_int.shape[0]
    out = np.zeros((n, 3))
    for j in range(3):
        integ = 0.0
        for k in range(n):
            if reset[k] or ki[j] == 0.0:
                integ = 0.0
            else:
                integ = acpid_integrate(integ, ki[j] * err_int[k, j], imax[j], limit[k, j])
            out[k, j] = integ
    return out


@njit(cache=True)
def acpid_step(st: np.ndarray, target_in: np.ndarray, meas: np.ndarray, dt: float,
               gains: np.ndarray, filt: np.ndarray, imax: np.ndarray, i_in: np.ndarray,
               use_i_in: bool, reset: bool, out: np.ndarray) -> None:
    """One tick of AC_PID::update_all on 3 axes, motors never limited (`acpid_step_limited`)."""
    acpid_step_limited(st, target_in, meas, dt, gains, filt, imax, i_in, use_i_in, reset,
                       _NO_LIMIT, out)


@njit(cache=True)
def acpid_step_limited(st: np.ndarray, target_in: np.ndarray, meas: np.ndarray, dt: float,
                       gains: np.ndarray, filt: np.ndarray, imax: np.ndarray,
                       i_in: np.ndarray, use_i_in: bool, reset: bool, limit: np.ndarray,
                       out: np.ndarray) -> None:
    """One tick of AC_PID::update_all on 3 axes; state st (AP_STATE,) in place.

    gains (4, 3) rows KP, KI, KD, KFF; filt (3, 3) rows FLTT, FLTE, FLTD [Hz]; reset: I held
    at zero (landed / spooled down); i_in replaces the own I term when use_i_in; limit (3,):
    motors.limit.roll/pitch/yaw, where AC_PID::update_i lets the integrator only shrink.
    out (15,): output(3), P(3), I(3), D(3), FF(3).
    """
    first = st[12] == 0.0
    for j in range(3):
        s = st[4 * j:4 * j + 4]
        if first:
            s[0] = target_in[j]
            s[1] = target_in[j] - meas[j]
            s[2] = 0.0
            s[3] = 0.0
        else:
            error_last = s[1]
            s[0] += _alpha(dt, filt[0, j]) * (target_in[j] - s[0])
            s[1] += _alpha(dt, filt[1, j]) * ((s[0] - meas[j]) - s[1])
            if dt > 0.0:
                s[2] += _alpha(dt, filt[2, j]) * ((s[1] - error_last) / dt - s[2])
        if gains[1, j] != 0.0 and dt > 0.0 and not reset:
            s[3] = acpid_integrate(s[3], s[1] * gains[1, j] * dt, imax[j], limit[j])
        else:
            s[3] = 0.0
        i_term = i_in[j] if use_i_in else s[3]
        p_term = gains[0, j] * s[1]
        d_term = gains[2, j] * s[2]
        ff = gains[3, j] * s[0]
        out[j] = p_term + i_term + d_term + ff
        out[3 + j] = p_term
        out[6 + j] = i_term
        out[9 + j] = d_term
        out[12 + j] = ff
    st[12] = 1.0


@njit(cache=True)
def acpid_run(target_in: np.ndarray, meas: np.ndarray, dts: np.ndarray, gains: np.ndarray,
              filt: np.ndarray, imax: np.ndarray, integ_in: np.ndarray,
              use_logged_i: bool, reset: np.ndarray, limit: np.ndarray, state: np.ndarray,
              resume: bool) -> np.ndarray:
    """Run `acpid_step_limited` over samples (n, 3); reset (n,), limit (n, 3). Returns (n, 15)
    as acpid_step.

    state (4, 3): rows target, error, deriv, integ per axis; used as the start when resume,
    and always left holding the state after the last sample.
    """
    n = target_in.shape[0]
    out = np.empty((n, 15))
    st = np.zeros(AP_STATE)
    if resume:
        for j in range(3):
            st[4 * j:4 * j + 4] = state[:, j]
        st[12] = 1.0
    for k in range(n):
        acpid_step_limited(st, target_in[k], meas[k], dts[k], gains, filt, imax, integ_in[k],
                           use_logged_i, reset[k], limit[k], out[k])
    for j in range(3):
        state[:, j] = st[4 * j:4 * j + 4]
    return out


@dataclass(frozen=True, slots=True)
class ArdupilotRateParams:
    """AC_PID gains: gains rows KP, KI, KD, KFF; filters rows FLTT, FLTE, FLTD [Hz]; IMAX.

    loop_hz: SCHED_LOOP_RATE [Hz]; gyro_lpf_hz: INS_GYRO_FILTER [Hz] (0: unknown / off).
    """

    gains: Float2D
    filters: Float2D
    imax: Float1D
    loop_hz: float = 400.0
    gyro_lpf_hz: float = 0.0

    @classmethod
    def from_parameters(cls, params: Mapping[str, float | int | str]) -> ArdupilotRateParams:
        """Read ATC_RAT_{RLL,PIT,YAW}_{P,I,D,FF,FLTT,FLTE,FLTD,FILT,IMAX}, SCHED_LOOP_RATE and
        INS_GYRO_FILTER.

        Raises:
            ValueError: The parameters hold no ArduPilot rate gains (ATC_RAT_RLL_P missing).
        """
        if 'ATC_RAT_RLL_P' not in params:
            msg = 'parameters hold no ArduPilot rate gains (ATC_RAT_RLL_P missing)'
            raise ValueError(msg)
        gains = np.zeros((4, 3))
        filters = np.zeros((3, 3))
        imax = np.zeros(3)
        for j, ax in enumerate(AXES):
            pre = f'ATC_RAT_{ax}_'
            for i, term in enumerate(('P', 'I', 'D', 'FF')):
                gains[i, j] = param_float(params, pre + term, 0.0)
            legacy = param_float(params, pre + 'FILT', 0.0)
            filters[0, j] = param_float(params, pre + 'FLTT', 0.0)
            filters[1, j] = param_float(params, pre + 'FLTE', legacy)
            filters[2, j] = param_float(params, pre + 'FLTD', legacy)
            imax[j] = param_float(params, pre + 'IMAX', 0.5)
        loop = param_float(params, 'SCHED_LOOP_RATE', 400.0)
        return cls(gains, filters, imax, loop if loop > 0 else 400.0,
                   max(param_float(params, 'INS_GYRO_FILTER', 0.0), 0.0))

    def decimated_axes(self, log_hz: float) -> np.ndarray:
        """Axes (3,) whose D term a log at log_hz [Hz] cannot resolve: KD > 0, no error filter
        (FLTE 0) and log_hz below twice FLTD (or FLTD 0, unfiltered)."""
        g, f = self.gains, self.filters
        return (g[2] > 0) & (f[1] <= 0) & ((f[2] <= 0) | (log_hz < 2.0 * f[2]))


def aliased_gain(params: ArdupilotRateParams, f_lo_hz: float,
                 n: int = 4000) -> tuple[Float1D, Float1D, Float1D]:
    """In-phase gain of AC_PID's P + D path to error content from f_lo_hz to the loop Nyquist.

    G(f) = Re[H_E(f) (KP + KD H_D(f))] with the discrete FLTE low-pass and FLTD-filtered
    difference at loop_hz (AC_PID::update_all). Returns (weighted, lowest, highest) per axis:
    weighted is the mean of G under a vibration white at the IMU through the 2nd-order
    INS_GYRO_FILTER (flat where that is 0); lowest/highest bound G over the band.
    """
    dt = 1.0 / params.loop_hz
    f = np.linspace(max(f_lo_hz, 1e-3), 0.5 * params.loop_hz, n)
    z1 = np.exp(-2j * np.pi * f * dt)
    fc = params.gyro_lpf_hz
    if fc > 0:
        s = 1j * f / fc
        weight = np.abs(1.0 / (s * s + np.sqrt(2.0) * s + 1.0)) ** 2
    else:
        weight = np.ones_like(f)
    out = np.zeros((3, 3))
    for j in range(3):
        ae = _alpha(dt, params.filters[1, j])
        ad = _alpha(dt, params.filters[2, j])
        he = ae / (1.0 - (1.0 - ae) * z1)
        hd = ad * (1.0 - z1) / dt / (1.0 - (1.0 - ad) * z1)
        g = np.real(he * (params.gains[0, j] + params.gains[2, j] * hd))
        out[:, j] = (np.sum(g * weight) / np.sum(weight), g.min(), g.max())
    return out[0], out[1], out[2]


@dataclass(frozen=True, slots=True)
class ArdupilotRateController:
    """ArduPilot rate PID over whole signals at the given sample times."""

    params: ArdupilotRateParams

    def run(self, rate: Float2D, target: Float2D, t: Float1D, *,
            logged_integrator: Float2D | None = None,
            reset: np.ndarray | None = None,
            limit: np.ndarray | None = None) -> dict[str, Float2D]:
        """Replay with measured rate and rate target (n, 3) [rad/s] at times t [s].

        Args:
            logged_integrator: PIDR/PIDP/PIDY.I (n, 3), replacing the own integrator.
            reset: True where the I terms are held at zero (on the ground), shape (n,).
            limit: The mixer's limit.roll/pitch/yaw flags (n, 3) (ardupilot_mixer); None:
                never limited.

        Returns:
            'output' (n, 3) normalised (RATE.ROut/POut/YOut), and 'p', 'i', 'd', 'ff' terms.
        """
        t = np.asarray(t, dtype=np.float64)
        n = len(t)
        dts = np.empty(n)
        dts[1:] = np.diff(t)
        dts[0] = dts[1] if n > 1 else 0.0
        use = logged_integrator is not None
        li = (np.ascontiguousarray(logged_integrator, np.float64) if use
              else np.zeros((n, 3)))
        out = acpid_run(np.ascontiguousarray(target, np.float64),
                        np.ascontiguousarray(rate, np.float64), dts, self.params.gains,
                        self.params.filters, self.params.imax, li, use,
                        np.zeros(n, np.bool_) if reset is None
                        else np.asarray(reset, np.bool_),
                        np.zeros((n, 3), np.bool_) if limit is None
                        else np.ascontiguousarray(limit, np.bool_), np.zeros((4, 3)), False)
        return {'output': np.clip(out[:, :3], -1.0, 1.0), 'p': out[:, 3:6], 'i': out[:, 6:9],
                'd': out[:, 9:12], 'ff': out[:, 12:15]}

    def run_decimated(self, rate: Float2D, target: Float2D, t: Float1D, *,
                      reset: np.ndarray | None = None, limit: np.ndarray | None = None,
                      split_hz: float = 0.5, hf_gain: Float1D | None = None,
                      error_integral: Float2D | None = None) -> dict[str, Float2D]:
        """Replay from samples logged far below the loop rate (see the module docstring).

        Axes `ArdupilotRateParams.decimated_axes` selects get the split model; the others are
        the plain recursion at the log rate (as `run`).

        Args:
            split_hz: Below it the logged error is resolved by the log; above it, it is taken
                as aliased vibration [Hz].
            hf_gain: Gain on the aliased part per axis (3,); None: `aliased_gain` weighted
                from the log's Nyquist.
            error_integral: Integral of (target - rate) over each sample interval (n, 3) [rad]
                from a source without the aliasing (the attitude increments): on the split
                axes the integrator accumulates it instead of the sampled error.

        Returns:
            As `run`, plus 'hf' (n, 3): the aliased part's contribution, 'hf_error' (n, 3): the
            aliased error itself (zero on the other axes) and 'hf_gain' (1, 3).
        """
        from logtool.dsp import butter, lfilter, lfilter_zi

        t = np.asarray(t, dtype=np.float64)
        target = np.asarray(target, np.float64)
        rate = np.asarray(rate, np.float64)
        fs = 1.0 / float(np.median(np.diff(t)))
        axes = self.params.decimated_axes(fs)
        gain = (aliased_gain(self.params, 0.5 * fs)[0] if hf_gain is None
                else np.asarray(hf_gain, np.float64))
        err = target - rate
        bb, aa = butter(1, min(split_hz / (0.5 * fs), 0.9))
        zi = lfilter_zi(bb, aa)[:, None] * err[0][None, :]
        low = lfilter(bb, aa, err, axis=0, zi=zi)[0]
        hi = np.where(axes[None, :], err - low, 0.0)
        base = self.run(target - (err - hi), target, t, reset=reset, limit=limit)
        hf = hi * gain
        g = self.params.gains
        d_part = np.where(axes, gain - g[0], 0.0)
        out = dict(base)
        if error_integral is not None:
            n = len(t)
            own = integrate_increments(
                np.ascontiguousarray(error_integral, np.float64), g[1], self.params.imax,
                np.zeros(n, np.bool_) if reset is None else np.asarray(reset, np.bool_),
                np.zeros((n, 3), np.bool_) if limit is None
                else np.ascontiguousarray(limit, np.bool_))
            integ = np.where(axes[None, :], own, base['i'])
            # the I term feeds no other state of AC_PID: swapping it is exact
            base = {**base, 'output': base['output'] - base['i'] + integ, 'i': integ}
            out = dict(base)
        out['output'] = np.clip(base['output'] + hf, -1.0, 1.0)
        out['p'] = base['p'] + g[0] * hi
        out['d'] = base['d'] + d_part * hi
        out['hf'] = hf
        out['hf_error'] = hi
        out['hf_gain'] = np.where(axes, gain, 0.0)[None, :]
        return out
