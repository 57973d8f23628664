"""Canonical channels of a FlightLog on one uniform grid, time-aligned, ready for regression.

All arrays are SI: body rates [rad/s] FRD, specific force [m/s^2] FRD, NED velocity [m/s],
body velocity [m/s] FRD (no wind assumed: air-relative = ground velocity), motor commands in [0, 1],
rotor speeds [rad/s]. Streams are resampled with logtool.model.timebase; commands with a
zero-order hold, measurements linearly. Differentiation always follows a zero-phase Butterworth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numba import njit

from identification import least_squares
from identification.least_squares import IdentificationError
from logtool import dsp as signal  # scipy.signal's names and numbers, without scipy.signal
from logtool.geodesy import STANDARD_GRAVITY, UNKNOWN_PLACE_SD, local_gravity
from logtool.model import FlightLog
from logtool.model.frames import quat_to_dcm
from logtool.model.timebase import resample, sample_rate, uniform_grid

MAX_GRID_HZ = 250.0
G = STANDARD_GRAVITY  # m/s^2


@dataclass(frozen=True)
class FlightSignals:
    """Streams of one log on a common grid.

    Attributes:
        t: Grid times [s], shape (n,).
        fs: Grid rate [Hz].
        gyro: Body rates [rad/s] FRD, shape (n, 3).
        accel: Specific force [m/s^2] FRD, shape (n, 3).
        R: Body->NED rotation matrices, shape (n, 3, 3), or None.
        vel_ned: NED velocity [m/s], shape (n, 3), or None.
        v_body: Body-frame velocity [m/s], shape (n, 3), or None.
        sigma: Motor commands in [0, 1], shape (n, N), or None.
        omega: Rotor speeds [rad/s], shape (n, N), or None (after removing `rpm_delay`).
        rates: Native rate [Hz] of each source stream.
        rpm_delay: Delay [s] of the RPM stream behind the IMU that was removed (0 if not
            estimated), from `rpm_imu_delays`.
        raw: Native frames of 'motor' and 'rotor_speed' (for telemetry checks), and the gyro's
            sample times (a frame without columns).
        omega2: Squared rotor speeds, squared at the native samples, then resampled.
        loop_rate_hz: The controller's loop rate from the log's parameters (PX4
            IMU_GYRO_RATEMAX, ArduPilot SCHED_LOOP_RATE), None when not logged: a motor log
            slower than it holds snapshots of a faster command.
        rpm_delay_se: Standard error [s] of `rpm_delay` (inf when not estimated).
        rpm_delay_attitude: (delay, standard error) [s] of the RPM stream from the roll and
            pitch equations alone ((0, inf) when not estimated).
        gravity: Local gravity [m/s^2], (its 1-sigma error [m/s^2], its source) in
            `gravity_note`: from the logged position (`logtool.geodesy.local_gravity`).
    """

    t: np.ndarray
    fs: float
    gyro: np.ndarray
    accel: np.ndarray
    R: np.ndarray | None
    vel_ned: np.ndarray | None
    v_body: np.ndarray | None
    sigma: np.ndarray | None
    omega: np.ndarray | None
    rates: dict[str, float]
    rpm_delay: float = 0.0
    raw: dict[str, pd.DataFrame] = field(default_factory=dict)
    omega2: np.ndarray | None = None
    loop_rate_hz: float | None = None
    rpm_delay_se: float = math.inf
    rpm_delay_attitude: tuple[float, float] = (0.0, math.inf)
    gravity: float = G
    gravity_note: tuple[float, str] = (UNKNOWN_PLACE_SD, 'standard gravity')

    @property
    def n(self) -> int:
        """Return the number of grid samples."""
        return len(self.t)

    def attitude_alignment(self) -> tuple[float, float] | None:
        """(shift, stderr) [s] from the global RPM-to-IMU alignment (`rpm_delay`) to the one of
        roll and pitch alone (`rpm_imu_delays`), at which the yaw fits read the RPM; None where
        that one is not determined or the global one was not made."""
        if not math.isfinite(self.rpm_delay_se):
            return None
        d, se = self.rpm_delay_attitude
        if not math.isfinite(se) or not RPM_DELAY_RANGE_S[0] < d < RPM_DELAY_RANGE_S[1]:
            return None
        return d - self.rpm_delay, se

    def match_rpm(self, x: np.ndarray) -> np.ndarray:
        """Pass a grid signal through the RPM stream's sample-and-interpolate operator.

        Linear interpolation of a slow stream is a low-pass (sinc^2 at its rate); putting the
        fast side of a regression through the same operator keeps the two consistent, so a
        torque from 50 Hz RPM and an angular acceleration from a 250 Hz gyro see the same filter.
        """
        if self.omega is None:
            return x
        return self.match_stream('rotor_speed', x)

    def resamples(self, name: str) -> bool:
        """Whether `match_stream(name, ...)` changes a signal: the stream is kept and logged
        below about the grid rate."""
        return name in self.raw and self.rates.get(name, 0) < 0.9 * self.fs

    def match_stream(self, name: str, x: np.ndarray) -> np.ndarray:
        """Pass a grid signal through the sample-and-interpolate operator of stream `name`
        ('rotor_speed' read `rpm_delay` earlier, 'gyro'); x itself where that stream is not
        kept or is logged at about the grid rate. A gyro logged at 50 Hz beside a 125 Hz
        accelerometer (the grid) is such a stream: the regressors of its angular acceleration
        need its operator too (sweep case .ulg 1012: J_xx / J_yy +0.9 % at z +3.4 without)."""
        if not self.resamples(name):
            return x
        raw = self.raw[name]
        tr = raw.index.to_numpy(dtype=np.float64) - (self.rpm_delay if name == 'rotor_speed'
                                                     else 0.0)
        tr = tr[(tr >= self.t[0]) & (tr <= self.t[-1])]
        x2 = x if x.ndim == 2 else x[:, None]
        out = np.column_stack([np.interp(self.t, tr, np.interp(tr, self.t, x2[:, j]))
                               for j in range(x2.shape[1])])
        return out if x.ndim == 2 else out[:, 0]


def row_mean(x: np.ndarray) -> np.ndarray:
    """Mean of the finite values of each row (NaN where a row has none), without warnings."""
    ok = np.isfinite(x)
    count = ok.sum(axis=1)
    total = np.where(ok, x, 0.0).sum(axis=1)
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def finite_median(x: np.ndarray) -> float:
    """Median of the finite values of x (NaN when there are none), without warnings."""
    v = np.asarray(x, dtype=np.float64).ravel()
    v = v[np.isfinite(v)]
    return float(np.median(v)) if len(v) else float('nan')


def lowpass(x: np.ndarray, fs: float, fc: float, *, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low-pass [fc Hz] along axis 0 (no lag, squared magnitude)."""
    x = np.asarray(x, dtype=np.float64)
    fc = min(fc, 0.45 * fs)
    if len(x) < 3 * (order + 1) * 2:
        return x.copy()
    sos = signal.butter(order, fc, fs=fs, output='sos')
    return signal.sosfiltfilt(sos, x, axis=0)


def derivative(x: np.ndarray, fs: float, fc: float) -> np.ndarray:
    """Return d/dt of x after the zero-phase low-pass at fc [Hz] (central differences)."""
    return np.gradient(lowpass(x, fs, fc), 1.0 / fs, axis=0)


def nav_specific_force(sig: FlightSignals) -> np.ndarray:
    """Specific force [m/s^2, body FRD] from the navigation velocity, R^T (v' - g e_3) (NED),
    shape (n, 3), NaN where velocity or attitude is missing: what the accelerometer would read
    without its own errors (vibration aliased into the band by its sampling among them)."""
    dv = np.gradient(sig.vel_ned, 1.0 / sig.fs, axis=0)
    dv[:, 2] -= sig.gravity
    return np.einsum('nji,nj->ni', sig.R, dv)


def estimate_delay(x: np.ndarray, y: np.ndarray, fs: float, *, max_lag_s: float = 0.2,
                   min_corr: float = 0.7) -> float:
    """Return d [s] such that y(t) ~ x(t - d), from the peak of the normalised cross-correlation.

    Both signals are detrended and band-passed (0.3 Hz .. fs/4) first; the peak is refined by a
    parabola through its neighbours. Positive d: y lags x. Returns 0 when the peak correlation is
    below `min_corr` (no common excitation to align on).
    """
    def prep(s: np.ndarray) -> np.ndarray:
        s = signal.detrend(np.asarray(s, dtype=np.float64))
        sos = signal.butter(2, [0.3, min(0.25 * fs, 20.0)], btype='band', fs=fs, output='sos')
        return signal.sosfiltfilt(sos, s)

    a, b = prep(x), prep(y)
    max_lag = max(1, round(max_lag_s * fs))
    full = signal.correlate(b, a, mode='full', method='fft')
    lags = np.arange(-len(a) + 1, len(b))
    keep = np.abs(lags) <= max_lag
    c, lags = full[keep], lags[keep]
    k = int(np.argmax(c))
    norm = float(np.sqrt(np.sum(a**2) * np.sum(b**2)))
    if norm == 0 or c[k] / norm < min_corr:
        return 0.0
    frac = 0.0
    if 0 < k < len(c) - 1:
        denom = c[k - 1] - 2 * c[k] + c[k + 1]
        frac = 0.5 * (c[k - 1] - c[k + 1]) / denom if denom != 0 else 0.0
    return float((lags[k] + frac) / fs)


RPM_DELAY_RANGE_S = (-0.03, 0.1)
ALIGN_FLOOR_S = 1.5e-4  # s, least alignment error assumed: 0.03-0.2 ms measured on the sweep
# the yaw fit reads the RPM at the alignment of roll and pitch alone: the global RPM-to-IMU
# alignment also fits the body-z force, which the collective steps' vertical drag and wind pull
# (sweep case .ulg 1015: 8.86 ms for a true 10 ms at +- 0.1 ms stated, 6.97 ms over the first
# 12 s alone; roll and pitch alone 9.91 ms), and c_M/J_zz moves ~6.6 % per ms with it
# (1015: -7.3 % off at 1.6 %)


def rpm_imu_delays(t: np.ndarray, fs: float, gyro: np.ndarray, accel: np.ndarray,
                   rs: pd.DataFrame, rate: float
                   ) -> tuple[tuple[float, float], tuple[float, float]]:
    """Delay [s] of the RPM stream behind the IMU, from the rigid-body equations.

    Roll and pitch acceleration and the body-z specific force are each linear in the rotors'
    w_i^2 (with a constant); for a trial delay D the RPM stream is read at t + D and the three
    regressions refitted, and D minimises the sum of their 1 - R^2 (grid, then a parabola).
    Unlike a cross-correlation of thrust and accelerometer, this uses the differential
    (attitude) excitation and is not pulled by drag, wind or vibration. Both sides pass the same
    zero-phase low-pass and the search runs on a grid decimated to 4x that cut-off.

    Returns ((delay, standard error) of the three equations, the same of roll and pitch alone)
    [s], one grid of per-equation costs serving both; each error from the cost's curvature,
    where the cost rises by its own value over the effective sample count. (0, inf) when
    nothing aligns.
    """
    none = (0.0, math.inf)
    fc = float(min(15.0, 0.3 * rate, 0.45 * fs))
    w2 = rs.to_numpy(dtype=np.float64) ** 2
    tr = rs.index.to_numpy(dtype=np.float64)
    okr = np.all(np.isfinite(w2), axis=1)
    if okr.sum() < 20:
        return none, none
    tr, w2 = tr[okr], lowpass(w2[okr], rate, fc)
    tgt = np.column_stack([derivative(np.nan_to_num(gyro[:, 0]), fs, fc),
                           derivative(np.nan_to_num(gyro[:, 1]), fs, fc),
                           lowpass(np.nan_to_num(accel[:, 2]), fs, fc)])
    step = max(1, int(fs / (4.0 * fc)))
    ts, ys = t[::step], tgt[::step]
    total = np.interp(ts, tr, w2.sum(axis=1))
    lo, hi = RPM_DELAY_RANGE_S
    use = (total > 0.25 * np.percentile(total, 95)) & (ts > tr[0] + hi) & (ts < tr[-1] + lo)
    use &= np.all(np.isfinite(ys), axis=1)
    if use.sum() < 50:
        return none, none
    ys = ys[use] - ys[use].mean(axis=0)
    ss = np.sum(ys**2, axis=0)
    tu = ts[use]
    w2c = w2 - w2.mean(axis=0)   # the fit is centred: a shifted table keeps the sums small

    def resid(d: float) -> np.ndarray:
        X = np.column_stack([np.interp(tu + d, tr, w2[:, j]) for j in range(w2.shape[1])])
        X -= X.mean(axis=0)
        coef, *_ = np.linalg.lstsq(X, ys, rcond=None)
        return (ys - X @ coef) / np.sqrt(np.maximum(ss, 1e-300))

    def axis_costs(d: float) -> np.ndarray:
        """Per-axis 1 - R^2 from the normal equations (one pass, no design matrix)."""
        G, b = _shifted_gram(tu + d, tr, w2c, ys)
        coef = np.linalg.lstsq(G, b, rcond=None)[0]
        return (ss - np.einsum('ja,ja->a', b, coef)) / np.maximum(ss, 1e-300)

    h = 0.002
    grid = np.arange(lo, hi + 1e-9, h)
    grid_costs = np.array([axis_costs(d) for d in grid])   # (n_grid, 3)

    def solve(axes: list[int]) -> tuple[float, float]:
        costs = grid_costs[:, axes].sum(axis=1)
        k = int(np.argmin(costs))
        if k in (0, len(grid) - 1):
            return none   # no interior minimum: nothing to align on
        c0, c1, c2 = costs[k - 1:k + 2]
        denom = c0 - 2 * c1 + c2
        frac = 0.5 * (c0 - c2) / denom if denom > 0 else 0.0
        d_opt = float(grid[k] + frac * h)
        if denom <= 0:
            return d_opt, math.inf
        fine = d_opt + np.linspace(-0.5, 0.5, 5) * h   # curvature where the error is decided
        per_axis = np.array([axis_costs(d) for d in fine])[:, axes]
        curv = [np.polyfit(fine - d_opt, per_axis[:, i], 2)[0] for i in range(len(axes))]
        r = resid(d_opt)
        info = 0.0
        for i, a in enumerate(axes):
            if curv[i] > 0:   # each axis: 1 sigma where its cost rises by c_a / n_eff_a
                n_eff = max(least_squares.effective_samples(r[:, a]), 1.0)
                info += curv[i] * n_eff / max(float(np.sum(r[:, a] ** 2)), 1e-300)
        c2, c1, _ = np.polyfit(fine - d_opt, per_axis.sum(axis=1), 2)
        if c2 > 0:
            d_opt = float(d_opt - c1 / (2 * c2))
        return d_opt, float(1.0 / np.sqrt(info)) if info > 0 else math.inf

    return solve([0, 1, 2]), solve([0, 1])


@njit(cache=True)
def _shifted_gram(x: np.ndarray, xp: np.ndarray, fp: np.ndarray,
                  y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centred X^T X and X^T y of X = fp (columns) linearly interpolated at the sorted times x
    (np.interp's end clamping), without forming X: one pass over the samples."""
    n, p, q = len(x), fp.shape[1], y.shape[1]
    sx, sxx, sxy, sy = np.zeros(p), np.zeros((p, p)), np.zeros((p, q)), np.zeros(q)
    row = np.empty(p)
    k = 0
    last = len(xp) - 1
    for i in range(n):
        xi = x[i]
        while k < last - 1 and xp[k + 1] <= xi:
            k += 1
        if xi <= xp[0]:
            row[:] = fp[0]
        elif xi >= xp[last]:
            row[:] = fp[last]
        else:
            f = (xi - xp[k]) / (xp[k + 1] - xp[k])
            for j in range(p):
                row[j] = fp[k, j] + f * (fp[k + 1, j] - fp[k, j])
        for j in range(p):
            rj = row[j]
            sx[j] += rj
            for m in range(j, p):
                sxx[j, m] += rj * row[m]
            for a in range(q):
                sxy[j, a] += rj * y[i, a]
        for a in range(q):
            sy[a] += y[i, a]
    for j in range(p):
        for m in range(j):
            sxx[j, m] = sxx[m, j]
    return sxx - np.outer(sx, sx) / n, sxy - np.outer(sx, sy) / n


def commands_complete(mot: pd.DataFrame, sig: FlightSignals) -> bool:
    """True when the command log runs at the controller's loop rate (or, that rate unknown,
    at the grid rate): every command the ESC held is in the log, so holding each sample is
    exact; a slower log holds snapshots of a faster command, best interpolated between them."""
    rate = sample_rate(mot.index.to_numpy(dtype=np.float64))
    return bool(rate >= 0.9 * (sig.loop_rate_hz or sig.fs))


def _frame_rate(frame: pd.DataFrame) -> float:
    rate = sample_rate(frame.index.to_numpy(dtype=np.float64))
    return 0.0 if np.isnan(rate) else rate


def _numbered(frame: pd.DataFrame, n_rotors: int) -> pd.DataFrame:
    cols = [f'm{i + 1}' for i in range(n_rotors)]
    missing = [c for c in cols if c not in frame.columns]
    if missing:
        msg = f'the airframe has {n_rotors} rotors but the log lacks columns {missing}'
        raise IdentificationError(msg)
    return frame[cols]


def build_signals(log: FlightLog, n_rotors: int, *, align_rpm: bool = True) -> FlightSignals:
    """Resample the log's gyro, accel, attitude, velocity, motor and rotor_speed onto one grid.

    Args:
        log: The flight log (canonical channels).
        n_rotors: Rotors of the airframe (columns m1..mN are used).
        align_rpm: Estimate and remove the delay of the RPM stream behind the accelerometer.

    Raises:
        IdentificationError: The log lacks the gyro or accelerometer, or they do not overlap.
    """
    for name in ('gyro', 'accel'):
        if not log.has(name):
            msg = f'identification needs the {name!r} channel, which the log does not carry'
            raise IdentificationError(msg)
    gyro_f, accel_f = log.channel('gyro'), log.channel('accel')
    rates = {'gyro': _frame_rate(gyro_f), 'accel': _frame_rate(accel_f)}
    fs = float(np.clip(max(rates['gyro'], rates['accel']), 1.0, MAX_GRID_HZ))
    t0 = max(float(gyro_f.index[0]), float(accel_f.index[0]))
    t1 = min(float(gyro_f.index[-1]), float(accel_f.index[-1]))
    if t1 - t0 < 2.0:
        msg = 'gyro and accelerometer overlap for less than 2 s'
        raise IdentificationError(msg)
    t = uniform_grid(t0, t1, fs)
    gyro = resample(gyro_f, t).to_numpy()
    accel = resample(accel_f, t).to_numpy()
    R = vel = vb = sigma = omega = None
    raw: dict[str, pd.DataFrame] = {'gyro': gyro_f.iloc[:, :0]}   # its sample times
    if log.has('attitude'):
        att = log.channel('attitude')
        rates['attitude'] = _frame_rate(att)
        q = np.array(resample(att, t).to_numpy(), dtype=np.float64)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        R = quat_to_dcm(q) if np.all(np.isfinite(q)) else _dcm_nan(q)
    if log.has('velocity'):
        vel_f = log.channel('velocity')
        rates['velocity'] = _frame_rate(vel_f)
        raw['velocity'] = vel_f
        vel = resample(vel_f, t).to_numpy()
        if R is not None:
            vb = np.einsum('nji,nj->ni', R, vel)
    if log.has('motor'):
        mot = _numbered(log.channel('motor'), n_rotors)
        rates['motor'] = _frame_rate(mot)
        raw['motor'] = mot
        # zero-order hold; 1 us tolerance so a command stamped on a grid time is not missed
        sigma = resample(mot, t + 1e-6, method='previous').to_numpy(dtype=np.float64)
    rpm_delay, rpm_delay_se = 0.0, math.inf
    attitude_delay = (0.0, math.inf)
    if log.has('rotor_speed'):
        rs = _numbered(log.channel('rotor_speed'), n_rotors)
        rates['rotor_speed'] = _frame_rate(rs)
        raw['rotor_speed'] = rs
        omega = resample(rs, t).to_numpy()
        ok = np.all(np.isfinite(omega), axis=1) & np.all(np.isfinite(accel), axis=1)
        if align_rpm and ok.sum() > 10 * fs and rates['rotor_speed'] >= 10.0:
            (rpm_delay, rpm_delay_se), attitude_delay = rpm_imu_delays(
                t, fs, gyro, accel, rs, rates['rotor_speed'])
            if abs(rpm_delay) > 0.05 / fs:
                omega = resample(rs.set_axis(rs.index - rpm_delay, axis=0), t).to_numpy()
            else:
                rpm_delay = 0.0
        # squares at the native samples, then interpolated: keeps T = c_T w^2 linear in the data
        shifted = rs.set_axis(rs.index - rpm_delay, axis=0)
        omega2 = resample(shifted**2, t).to_numpy()
    else:
        omega2 = None
    geo = log.channel('geodetic') if log.has('geodetic') else None
    g, g_sd, g_src = local_gravity(*((None, None) if geo is None else
                                     (geo['lat'].to_numpy(), geo['alt'].to_numpy())))
    return FlightSignals(t, fs, gyro, accel, R, vel, vb, sigma, omega, rates, rpm_delay, raw,
                         omega2, loop_rate(log), rpm_delay_se, attitude_delay, g, (g_sd, g_src))


LOOP_RATE_PARAMETERS = ('IMU_GYRO_RATEMAX', 'SCHED_LOOP_RATE')


def loop_rate(log: FlightLog) -> float | None:
    """The rate controller's loop rate [Hz] from the log's parameters, or None."""
    params = getattr(log, 'parameters', None) or {}
    for name in LOOP_RATE_PARAMETERS:
        value = params.get(name)
        if isinstance(value, int | float) and math.isfinite(value) and value > 0:
            return float(value)
    return None


def _dcm_nan(q: np.ndarray) -> np.ndarray:
    good = np.all(np.isfinite(q), axis=1)
    out = np.full((len(q), 3, 3), np.nan)
    if good.any():
        out[good] = quat_to_dcm(q[good])
    return out
