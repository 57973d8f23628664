"""Independent augmented-state EKF of the airframe parameters (a check on least squares).

Nothing is taken from the least-squares stage: the filter starts from physical priors
(`identification.ekf_setup`: mass, geometry and any inertia from the airframe file, the hover
point of the log), reads its sensor noise from each stream's spectrum floor, finds the command-
to-rotor delay itself (maximum likelihood over a grid of delays), sets its process noise and
model-error variances from its own innovations (covariance matching on a tuning pass; the
unmodelled force on the velocity by innovation whiteness over the flight, `_force_walk`), and gives
its own verdicts from the posterior (`identification.ekf_verdicts`): a parameter is identified when
its posterior standard deviation is small against the value and against the prior.
The model (`identification.ekf_kernel`) carries the rotor terms least squares has (spin-signed
rotor acceleration J_r w' in yaw, rotor gyroscopic torque in roll and pitch), a PX4-style
thrust curve, the accelerometer bias, an unmodelled angular acceleration per axis and the
horizontal wind (drag acts on the air-relative velocity; body x / y specific force as 10 Hz
block means, `_block_xy`). The recursion is numba (cache=True).
It runs over the level flight, then the rotors alone over the armed idle and the take-off
(`_rotor_segments`), with the RPM read at the roll/pitch alignment (`_rpm_shift`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from identification.ekf_kernel import (
    N_PARAM,
    P_BX,
    P_BY,
    P_CDX,
    P_CDY,
    P_CDZ,
    P_F,
    P_JZ,
    P_KZ,
    G,
    layout,
    run,
)
from identification.ekf_setup import (
    BOUNDS,
    ISLOG,
    Priors,
    commands_at,
    priors,
    rpm_noise_std,
    white_noise_std,
)
from identification.ekf_verdicts import jacobian, verdicts
from identification.estimate import ParameterEstimate, not_identifiable
from identification.segments import Masks, Segment, runs
from identification.signals import FlightSignals, commands_complete, row_mean
from identification.telemetry import MIN_DYNAMIC_RATE_HZ
from logtool.airframe import Airframe

NAMES = ('c_T', 'c_M', 'c_M_over_J_zz', 'C_r', 'w_b', 'T_m', 'J_xx', 'J_yy', 'J_zz', 'C_d_x',
         'C_d_y', 'C_d_z', 'J_r_over_J_zz', 'J_r')
MAX_EKF_SECONDS = 120.0   # in-air data the main pass runs over (the first segments)
LEVEL_START_S = 1.0       # s of level flight the filter starts in (after a take-off's climb)
CLIMB_SPEED = 1.0         # m/s, vertical speed above which the vehicle is not yet level
DELAYS_S = np.arange(0.0, 0.0405, 0.01)  # coarse grid of command-to-rotor delays [s]
DELAY_WINDOW_S = 10.0
DELAY_FINE_S = 0.00125   # finest spacing of the delay search [s]
TUNE_WINDOW_S = 30.0
CHI2_1_MEDIAN = 0.4549  # median of a chi-square variable with one degree of freedom
Q_W_RANGE = (2e-4, 5e-3)  # per-step rotor-speed process std, fraction of the hover speed
DRIFT_FLOOR = 0.1
MIN_STEPS = 500      # EKF steps of in-air data with RPM needed
MIN_RATE_HZ = 50.0   # slowest EKF step rate (IMU log rate) that resolves motor and rate dynamics
WIND_WALK = 0.1      # m/s per sqrt(s): the mean wind drifts (0.55 m/s in 30 s); gusts: model error
TORQUE_WALK = 0.1    # rad/s^2 per sqrt(s): unmodelled angular acceleration (trim, CG, rotor spread)
VEL_FLOOR = 0.005    # m/s, least white error of the log's velocity (the autopilot's estimate)
# m/s^2/sqrt(Hz): unmodelled force tried. Not 0: air is never still, and with none the
# velocity innovations stayed white on a branch where the wind ran to 17-23 m/s and the drag to
# 0.08-0.1 of its value (a large wind's drag is near linear in the airspeed, so it mimics the
# drag's slope): 3 of 200 sweep flights claimed C_d 90 % low at z -66 to -148
FORCE_WALKS = (0.02, 0.05, 0.1, 0.2, 0.4, 0.8)
WIND_MAX = 15.0      # m/s: a multirotor flight test's wind is below this; a larger EKF wind
                     # is the drag-wind trade above, and its drag is not claimed
WIND_WALK_ALT = 3.0  # the other wind walk tried, times WIND_WALK (`_wind_sensitivity`)
WHITE_S = 3.0        # s, horizon over which the velocity innovations must be white
TRANSIENT_S = 5.0    # s, start of a segment left out of the whiteness test
ACC_XY_HZ = 10.0     # rate of the block means of the body x / y specific force
FORCE_SD = 0.3       # m/s^2, unmodelled specific force per step (gusts), before tuning
VEL_START_SD = 10.0  # m/s, velocity state's start where the log has no velocity there
PARAM_WALK = 1e-10        # random-walk variance per step of each multiplier
@dataclass(frozen=True)
class _Grid:
    """The EKF's samples: every `step`-th grid sample, RPM at its own time stamps."""

    t: np.ndarray
    dt: float
    gyro: np.ndarray
    acc: np.ndarray
    vb: np.ndarray
    rot: np.ndarray
    rpm: np.ndarray
    tau: np.ndarray
    air: np.ndarray
    spin: np.ndarray      # armed on the ground with every rotor turning and RPM present
    drag: bool
    climb: np.ndarray
    vel: np.ndarray       # logged NED velocity samples at their nearest step, NaN elsewhere
    vel_grid: np.ndarray  # NED velocity interpolated at every step (segment starts), NaN: none


def _grid(sig: FlightSignals, m: Masks, rate_hz: float) -> _Grid:
    step = max(1, round(sig.fs / rate_hz))
    idx = np.arange(0, sig.n - step + 1, step)
    dt = step / sig.fs
    t = sig.t[idx]
    drag = sig.v_body is not None and sig.R is not None
    vb = np.nan_to_num(sig.v_body[idx]) if drag else np.zeros((len(idx), 3))  # type: ignore
    rot = np.nan_to_num(sig.R[idx]) if drag else np.zeros((len(idx), 3, 3))  # type: ignore
    rpm, tau = _rpm_steps(sig, t, dt, _rpm_shift(sig))
    acc = _block_xy(sig.accel[idx], dt)
    air = m.in_air[idx] & m.rpm[idx]
    spin = m.ground_spin[idx] & m.rpm[idx]
    climb = np.zeros(len(idx), dtype=bool) if sig.vel_ned is None else \
        np.abs(np.nan_to_num(sig.vel_ned[idx, 2])) > CLIMB_SPEED
    vel = np.full((len(idx), 3), np.nan)
    vel_grid = np.full((len(idx), 3), np.nan)
    if drag and 'velocity' in sig.raw:
        vr = sig.raw['velocity']
        kv = np.round((vr.index.to_numpy(dtype=np.float64) - t[0]) / dt).astype(np.int64)
        okv = (kv >= 0) & (kv < len(idx))
        vel[kv[okv]] = vr.to_numpy(dtype=np.float64)[okv, :3]
        vel_grid = sig.vel_ned[idx]  # type: ignore[index]
    return _Grid(t, dt, sig.gyro[idx], acc, vb, rot, rpm, tau, air, spin, drag,
                 climb, vel, vel_grid)


def _block_xy(acc: np.ndarray, dt: float) -> np.ndarray:
    """The specific force with body x and y as means over blocks of 1 / ACC_XY_HZ [s], one
    sample per block (NaN between). They hold only drag, the accelerometer bias and the wind:
    the blade-pass vibration the IMU log aliases (2-5 m/s^2 rms on simulated flights, beating
    near 0 Hz) took them as force at 250 Hz: from the first 0.2 s of level flight the drag
    states ran to 20-40x their prior (sweep airframe 1000: C_d_x +1455 % at z 27)."""
    k = _block_steps(dt)
    out = acc.copy()
    out[:, :2] = np.nan
    n = len(acc) // k
    if n:
        blocks = acc[:n * k, :2].reshape(n, k, 2)
        out[np.arange(n) * k + k // 2, :2] = np.column_stack([row_mean(blocks[:, :, j])
                                                              for j in range(2)])
    return out


def _block_steps(dt: float) -> int:
    """EKF steps of dt [s] in one `_block_xy` block."""
    return max(1, round(1.0 / (ACC_XY_HZ * dt)))


def _velocity_noise(sig: FlightSignals) -> np.ndarray:
    """White error [m/s] of the log's NED velocity per axis, from the floor of its spectrum
    (at least VEL_FLOOR): the autopilot's estimate is smooth, its slow errors and the unmodelled
    force are the process noise `_force_walk` finds."""
    raw = sig.raw.get('velocity')
    if raw is None or len(raw) < 16:
        return np.full(3, VEL_FLOOR)
    fs = sig.rates.get('velocity', 0.0)
    vals = raw.to_numpy(dtype=np.float64)
    return np.array([max(white_noise_std(vals[:, j], fs), VEL_FLOOR) if fs > 0 else VEL_FLOOR
                     for j in range(3)])


def _rpm_shift(sig: FlightSignals) -> float:
    """Shift [s] from the global RPM-to-IMU alignment to the one of roll and pitch alone, at
    which the filter reads the RPM, as the least-squares yaw fit does (0 where that one is not
    determined). The yaw rate holds J_r/J_zz sum(s_i w_i) at once, so c_M/J_zz moves with the
    alignment, by up to 20 % per ms where the rotors' reaction torque dominates yaw: sweep
    airframe .bin 2021 (J_r/c_M 684 s) was +9.7 % off read at the global alignment, -0.5 %
    at a 0.5 ms smaller RPM delay, +2.1 % here. EKF sweep, 40 + 40 (ULog / .bin): c_M/J_zz within
    4.5 % 94 / 79 -> 94 / 95 % of the identified, median 1.3 / 1.7 -> 1.0 / 0.9 % off. The
    alignment's own error is not added to the stated errors: the checkpoint drift (`_drift`)
    holds it (median |z| 0.44 / 0.36 without it)."""
    got = sig.attitude_alignment()
    return 0.0 if got is None else got[0]


def _rpm_steps(sig: FlightSignals, t: np.ndarray, dt: float, shift: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """RPM samples at their nearest EKF step (NaN where none) and their offset [s] past it,
    the RPM stream's time stamps moved back by the signals' RPM delay plus `shift` [s]."""
    raw = sig.raw['rotor_speed']
    t_rpm = raw.index.to_numpy(dtype=np.float64) - sig.rpm_delay - shift
    k = np.round((t_rpm - t[0]) / dt).astype(np.int64)
    ok = (k >= 0) & (k < len(t))
    rpm = np.full((len(t), raw.shape[1]), np.nan)
    tau = np.zeros(len(t))
    rpm[k[ok]] = raw.to_numpy(dtype=np.float64)[ok]
    tau[k[ok]] = t_rpm[ok] - t[k[ok]]
    return rpm, tau


def _rotor_segments(g: _Grid, seg: np.ndarray) -> tuple[np.ndarray, list[Segment]]:
    """Step ranges (>= 1 s) where only the rotors are modelled: armed on the ground with the
    rotors turning, and the flight before the first full segment (the take-off). The idle and
    the climb hold the low and high commands that bend the thrust curve, as in the least-squares
    motor map. EKF sweep 20 + 20 (ULog / .bin): C_r max 3.8 / 6.3 % -> 1.3 / 1.3 % off. They
    run after the flight: run first, the flight that follows pulled C_r back to 0.8 / 1.0 %
    off at the median (the parameter walk weights what comes last)."""
    first = int(seg[0, 0]) if len(seg) else len(g.t)
    before = np.zeros(len(g.t), dtype=bool)
    before[:first] = True
    mask = g.spin | (g.air & before)
    out, segs = [], []
    for run_ in runs(mask, g.t, 'ekf-rotor', min_s=1.0):
        k0 = int(np.searchsorted(g.t, run_.t0))
        k1 = int(np.searchsorted(g.t, run_.t1)) + 1
        if k0 < first and k1 > first:
            k1 = first
        out.append((k0, k1))
        segs.append(run_)
    return np.array(out, dtype=np.int64).reshape(-1, 2), segs


def _segments(g: _Grid, seconds: float) -> tuple[np.ndarray, list[Segment]]:
    """Step ranges of the first in-air runs (>= 2 s) adding up to at most `seconds`, from
    where the vehicle first flies level (vertical speed within CLIMB_SPEED for LEVEL_START_S)
    on: a filter started in a take-off's climb converged elsewhere (random
    airframe 1006 of bench/sweep_identify.py from the ground: c_T and J_xx 27-36 % high, z 6-8;
    started after the climb, 0.8-2.7 %)."""
    start = g.t[0]
    for h in runs(g.air & ~g.climb, g.t, 'level', min_s=LEVEL_START_S):
        start = h.t0
        break
    out, segs, budget = [], [], seconds
    for seg in runs(g.air & (g.t >= start), g.t, 'ekf', min_s=2.0):
        if budget <= 2.0:
            break
        t1 = min(seg.t1, seg.t0 + budget)
        budget -= t1 - seg.t0
        k0 = int(np.searchsorted(g.t, seg.t0))
        k1 = int(np.searchsorted(g.t, t1)) + 1
        out.append((k0, k1))
        segs.append(Segment('ekf', seg.t0, t1))
    return np.array(out, dtype=np.int64).reshape(-1, 2), segs


class _Filter:
    """One configured filter: priors, noise, geometry; `run` starts from the priors."""

    def __init__(self, sig: FlightSignals, g: _Grid, frame: Airframe, pri: Priors,
                 seg: np.ndarray) -> None:
        self.sig, self.g, self.pri = sig, g, pri
        n = frame.n_rotors
        self.n = n
        self.ip, self.ib, self.iv, self.idd, self.ig, self.dim = layout(n)
        self.velocity = g.drag and bool(np.isfinite(g.vel[:, 0]).any())
        self.geo = np.array([[r.x, r.y, float(r.spin), math.cos(r.tilt)] for r in frame.rotors])
        self.need = np.zeros(len(g.t), dtype=bool)   # the steps any pass runs over
        for k0, k1 in seg:
            self.need[k0:k1] = True
        air = g.air & self.need
        r_rpm = rpm_noise_std(sig.raw['rotor_speed'].to_numpy(dtype=np.float64))
        fs = 1.0 / g.dt
        xy_hz = fs / _block_steps(g.dt)   # `_block_xy`'s rate
        self.r = np.array([*(white_noise_std(g.gyro[air, j], fs) ** 2 for j in range(3)),
                           *(white_noise_std(g.acc[air, j], fs if j == 2 else xy_hz) ** 2
                             for j in range(3)),
                           r_rpm**2, *(_velocity_noise(sig) ** 2)])
        self.consts = np.array([g.dt, frame.mass, float(frame.J_zz or 0.0), (3 * r_rpm) ** 2,
                                9 * float(np.max(self.r[:3])), pri.hover['sigma_h']])
        w_h = pri.hover['w_h']
        q = np.zeros(self.dim)
        q[:n] = (2e-3 * w_h) ** 2
        q[n:n + 3] = (2.0 * g.dt) ** 2
        q[self.ip:self.ib] = PARAM_WALK
        q[self.ib:self.iv] = 1e-12
        q[self.iv:self.idd] = WIND_WALK**2 * g.dt if g.drag else 0.0
        q[self.idd:self.ig] = TORQUE_WALK**2 * g.dt
        q[n + 3:n + 6] = (FORCE_SD * g.dt) ** 2
        if not g.drag:
            q[self.ip + np.array([P_CDX, P_CDY, P_CDZ])] = 0.0
        self.q = q

    def start(self, mult: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Prior state and covariance; the parameters' mean at `mult` when given."""
        x = np.zeros(self.dim)
        P = np.zeros((self.dim, self.dim))
        x[self.ip:self.ib] = self.pri.mean if mult is None else mult
        sd = self.pri.sd.copy()
        if not self.g.drag:
            sd[[P_CDX, P_CDY, P_CDZ]] = 0.0
        P[self.ip:self.ib, self.ip:self.ib] = np.diag(sd**2)
        P[self.ib:self.iv, self.ib:self.iv] = np.eye(3) * 0.3**2
        P[self.iv:self.idd, self.iv:self.idd] = np.eye(2) * (5.0**2 if self.g.drag else 0.0)
        P[self.idd:self.ig, self.idd:self.ig] = np.eye(3) * 1.0
        # local gravity: from the logged position, else the standard G with its spread
        x[self.ig] = self.sig.gravity - G if self.velocity else 0.0
        P[self.ig, self.ig] = self.sig.gravity_note[0] ** 2 if self.velocity else 0.0
        return x, P

    def run(self, seg: np.ndarray, delay: float, use: tuple[bool, bool, bool, bool],
            q: np.ndarray | None = None, r: np.ndarray | None = None,
            mult: np.ndarray | None = None, body: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray, float, int, np.ndarray, np.ndarray]:
        """One pass over `seg` from the priors (kernel.run; `body` False: rotor-only)."""
        x, P = self.start(mult)
        body = np.ones(len(seg), dtype=np.bool_) if body is None else body
        g = self.g
        need = np.zeros(len(g.t), dtype=bool)   # the kernel reads commands only on seg's steps
        for k0, k1 in seg:
            need[k0:k1] = True
        sigma = commands_at(self.sig, g.t, delay, g.dt, need)
        rows = int(seg[:, 1].max()) if len(seg) else 0   # steps past seg's end stay unwritten
        innov = np.full((rows, 11), np.nan)
        svar = np.full((rows, 11), np.nan)
        use = (*use[:3], use[3] and self.velocity)
        # checkpoints at each sixth of the second half of the flight's steps (`_drift`; the
        # first half holds the convergence from the priors), counted in the order run: the
        # flight's segments come first, rotor-only ones after
        n_steps = int(np.maximum(seg[:, 1] - seg[:, 0] - 1, 0)[body].sum())
        ckpt = np.maximum(1, (np.arange(3, 7) * n_steps) // 6)
        self.ck_x = np.full((4, N_PARAM), np.nan)
        self.ck_p = np.full((4, N_PARAM, N_PARAM), np.nan)
        ll, count = run(x, P, self.q if q is None else q, self.pri.nominal, self.geo,
                        self.consts, sigma, g.gyro, g.acc, g.vb, g.rot, g.rpm, g.tau, g.vel,
                        seg, body, _rotor_start(g, seg), _velocity_start(g, seg),
                        self.r if r is None else r, np.array(use), BOUNDS, ISLOG, innov, svar,
                        ckpt, self.ck_x, self.ck_p)
        return x, P, ll, count, innov, svar


def _rotor_start(g: _Grid, seg: np.ndarray) -> np.ndarray:
    """Rotor speeds at each segment's first step, (S, n, 2): value [rad/s] interpolated between
    the RPM samples around it, and the variance of that interpolation, (half the change between
    them)^2. The first step rarely holds an RPM sample (RPM at 50-200 Hz, steps at the IMU
    rate); a rotor state started at zero there took a first innovation of the whole hover speed
    into the motor parameters through their cross-covariance (sweep airframe 1000: C_r -8 %,
    T_m -35 % started from the truth)."""
    have = np.flatnonzero(np.isfinite(g.rpm).all(axis=1))
    out = np.zeros((len(seg), g.rpm.shape[1], 2))
    if not len(have):
        return out
    t_s = g.t[have] + g.tau[have]
    for s, (k0, _) in enumerate(seg):
        t0 = g.t[k0]
        j = int(np.clip(np.searchsorted(t_s, t0), 1, max(1, len(have) - 1)))
        a, b = have[max(j - 1, 0)], have[min(j, len(have) - 1)]
        wa, wb = g.rpm[a], g.rpm[b]
        span = t_s[min(j, len(have) - 1)] - t_s[max(j - 1, 0)]
        frac = float(np.clip((t0 - t_s[max(j - 1, 0)]) / span, 0.0, 1.0)) if span > 0 else 0.0
        out[s, :, 0] = wa + frac * (wb - wa)
        out[s, :, 1] = (0.5 * (wb - wa)) ** 2
    return out


def _velocity_start(g: _Grid, seg: np.ndarray) -> np.ndarray:
    """NED velocity at each segment's first step, (S, 3, 2): value [m/s] and an added variance,
    VEL_START_SD^2 where the log has no velocity there (the state starts at 0 and the first
    velocity samples set it; a confident wrong start would move the parameters, as a rotor
    state started at zero did)."""
    v = g.vel_grid[seg[:, 0]] if len(seg) else np.zeros((0, 3))
    bad = ~np.isfinite(v)
    return np.stack([np.where(bad, 0.0, v), np.where(bad, VEL_START_SD**2, 0.0)], axis=-1)


def _window(seg: np.ndarray, steps: int) -> np.ndarray:
    """The first `steps` steps of the segment ranges."""
    out, left = [], steps
    for k0, k1 in seg:
        if left < 10:
            break
        out.append((k0, min(k1, k0 + left)))
        left -= out[-1][1] - k0
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def _delay(flt: _Filter, seg: np.ndarray) -> tuple[float, float]:
    """Command-to-rotor delay [s] of maximum likelihood over DELAYS_S, refined, and the
    standard error [s] its likelihood curvature gives (over the scored half window).

    Each trial delay runs the filter on the RPM alone from the priors over the first
    DELAY_WINDOW_S; the score is the RPM log-likelihood of the window's second half, after the
    motor parameters have converged (the start transient would swamp the delay). The RPM
    measures the rotors directly; the gyro's likelihood also moved with the body model's errors
    (sweep airframe 1018, true 8.9 ms: the gyro's maximum at 0 ms, 520 above its value at
    7.5 ms, the RPM's at 10-12.5 ms).
    """
    win = _window(seg, round(DELAY_WINDOW_S / flt.g.dt))
    late = np.zeros(len(flt.g.t), dtype=bool)
    for k0, k1 in win:
        late[(k0 + k1) // 2:k1] = True

    def score(d: float) -> float:
        *_, innov, _ = flt.run(win, d, (False, False, True, False))
        return float(np.nansum(innov[late[:len(innov)], 7]))

    # coarse grid, then halving the spacing around the best point down to DELAY_FINE_S, then
    # a parabola through the best and its neighbours there: the RPM likelihood peaks within
    # about a millisecond (sweep airframe 1000: curvature 7 per ms^2), far inside the coarse spacing
    ll = {float(d): score(float(d)) for d in DELAYS_S}
    best = max(ll, key=ll.__getitem__)
    step = float(DELAYS_S[1] - DELAYS_S[0])
    while step > DELAY_FINE_S * 1.01:
        step /= 2
        for d in (best - step, best + step):
            if DELAYS_S[0] <= d <= DELAYS_S[-1] and d not in ll:
                ll[d] = score(d)
        best = max(ll, key=ll.__getitem__)
    lo, hi = ll.get(best - step), ll.get(best + step)
    if lo is None or hi is None:
        return best, step
    den = lo - 2 * ll[best] + hi
    if den >= 0:
        return best, step
    frac = float(np.clip(0.5 * (lo - hi) / den, -0.5, 0.5))
    return best + frac * step, step / math.sqrt(-den)


def _tune(flt: _Filter, seg: np.ndarray, delay: float) -> tuple[np.ndarray, np.ndarray]:
    """Process noise of the fast states and model-error variance of the specific force from the
    innovations of a tuning pass (covariance matching over its second half).

    A directly measured random-walk state with measurement variance R and innovation variance
    V has per-step process variance q = (V - R)^2 / V in steady state; a specific-force channel
    whose innovations exceed the filter's own prediction carries unmodelled force (gusts, rotor
    spread), added to its variance.
    """
    win = _window(seg, round(TUNE_WINDOW_S / flt.g.dt))
    *_, innov, svar = flt.run(win, delay, (True, True, True, True))
    half = np.zeros(len(innov), dtype=bool)
    for k0, k1 in win:
        half[(k0 + k1) // 2:k1] = True
    q, r = flt.q.copy(), flt.r.copy()
    n = flt.n
    for j in range(7):   # gyro, accel, RPM (the velocity: `_force_walk`)
        y = innov[half, j]
        s = svar[half, j]
        ok = np.isfinite(y)
        if ok.sum() < 50:
            continue
        v = float(np.median(y[ok] ** 2)) / CHI2_1_MEDIAN  # robust to the start transient
        every = max(1.0, len(y) / ok.sum())   # steps between samples (RPM, velocity)
        if j < 3:
            q[n + j] = max(_walk_variance(v, r[j], 1.0), 1e-10)
        elif j < 6:   # unmodelled force; correlated (aliased vibration) carries less
            r[j] = (r[j] + max(0.0, v - float(np.mean(s[ok])))) * _ar_factor(y[ok] / np.sqrt(s[ok]))
        elif j == 6:
            q[:n] = float(np.clip(_walk_variance(v, r[6], every),
                                  *(np.array(Q_W_RANGE) * flt.pri.hover['w_h']) ** 2))
    if flt.velocity:
        q[n + 3:n + 6] = _force_walk(flt, seg, delay, q, r) ** 2 * flt.g.dt
    return q, r


def _force_walk(flt: _Filter, seg: np.ndarray, delay: float, q: np.ndarray, r: np.ndarray
                ) -> np.ndarray:
    """Unmodelled specific force [m/s^2/sqrt(Hz)] per NED axis: the least of FORCE_WALKS
    whose velocity innovations over the whole flight `seg` are white over WHITE_S (Bartlett
    long-run variance of the normalised innovations at most 1; innovation whiteness, Mehra
    1970). The first TRANSIENT_S of each segment (the start from the priors) is left out.

    Gusts and turbulence push the vehicle with a force the drag of a slowly walking wind does
    not hold; its effect on one step is below the log's velocity noise, so a variance match
    finds none, but over seconds the innovations stay correlated (lag 1-2 s autocorrelation
    0.2-0.4 on simulated flights with gusts), and a filter without it put the gusts into drag:
    C_d_x +22 % at a stated 3 % (sweep airframe 1025)."""
    n = flt.n
    out = np.full(3, FORCE_WALKS[-1])
    todo = np.ones(3, dtype=bool)
    half = np.zeros(int(seg[:, 1].max()), dtype=bool)
    for k0, k1 in seg:
        half[k0 + round(TRANSIENT_S / flt.g.dt):k1] = True
    for walk in FORCE_WALKS:
        qt = q.copy()
        qt[n + 3:n + 6] = walk**2 * flt.g.dt
        *_, innov, svar = flt.run(seg, delay, (True, True, True, True), qt, r)
        for a in np.flatnonzero(todo):
            y, s = innov[half, 8 + a], svar[half, 8 + a]
            ok = np.isfinite(y)
            if ok.sum() < 50:
                out[a], todo[a] = walk, False
                continue
            every = float(np.median(np.diff(np.flatnonzero(ok)))) * flt.g.dt
            if _long_run(y[ok] / np.sqrt(s[ok]), max(1, round(WHITE_S / every))) <= 1.0:
                out[a], todo[a] = walk, False
        if not todo.any():
            break
    return out


def _long_run(z: np.ndarray, lags: int) -> float:
    """Bartlett long-run variance over the variance of a series (1: white) up to `lags`."""
    z = z - z.mean()
    zz = float(np.sum(z * z))
    if zz <= 0 or len(z) <= lags:
        return 1.0
    k = np.arange(1, lags + 1)
    ac = np.array([np.sum(z[j:] * z[:-j]) for j in k]) / zz
    return float(1.0 + 2.0 * np.sum((1.0 - k / (lags + 1)) * ac))


def _walk_variance(v: float, r: float, every: float) -> float:
    """Per-step process variance of a directly measured random-walk state whose innovations
    have variance v under measurement variance r, measured every `every` steps."""
    return (v - r) ** 2 / v / every if v > r else 0.0


def _ar_factor(z: np.ndarray) -> float:
    """(1 + rho) / (1 - rho) of a normalised innovation series' lag-1 correlation rho (clipped
    to [0, 0.95]): how many samples carry the information of one white sample."""
    z = z - z.mean()
    zz = float(np.sum(z * z))   # np.sum, not BLAS dot: 3-8 ms per call on a busy machine
    rho = float(np.clip(np.sum(z[1:] * z[:-1]) / zz, 0.0, 0.95)) if zz > 0 else 0.0
    return (1 + rho) / (1 - rho)


def _drift(ck_x: np.ndarray, ck_p: np.ndarray, pri: Priors) -> np.ndarray:
    """Variance factor per SI parameter (`ekf_verdicts.physical`'s order) from how far its
    estimate moved between checkpoints.

    For a consistent filter the change of an estimate from one checkpoint to the next has
    variance P_before - P_after; model error the noise model does not hold (rotor spread,
    turbulence, command sampling) makes it move further. The factor is the pooled ratio of the
    three changes' squares to their expected variances, at least 1. It is taken of the SI
    values (C_r = k_h / u'(s_h) from two states), not of the states: along the ridge of the hover
    slope k_h and the curve f both states wander while C_r holds, and their factors (up to 250,
    sweep airframe 2004) made C_r's 95 % intervals 10x too wide. The expected variance is
    floored at DRIFT_FLOOR of the later variance (an estimate whose variance no longer shrinks
    still moves with its random walk).
    """
    vals, var = [], []
    for x, P in zip(ck_x, ck_p, strict=True):
        if not np.all(np.isfinite(x)):
            vals.append(np.full(len(x), np.nan))
            var.append(np.full(len(x), np.nan))
            continue
        v, Jac = jacobian(x, pri)
        vals.append(v)
        var.append(np.diag(Jac @ P @ Jac.T))
    d2 = np.diff(np.array(vals), axis=0) ** 2
    p = np.array(var)
    dv = np.maximum(-np.diff(p, axis=0), DRIFT_FLOOR * p[1:])
    ratio = np.nansum(d2, axis=0) / np.nansum(dv, axis=0)
    return np.maximum(np.nan_to_num(ratio, nan=1.0), 1.0)


def _hold_sd(sig: FlightSignals) -> float:
    """Delay error [s] the ESC's hold leaves: it holds each output for one loop period (the
    command log's interval where the loop rate is unknown) from an instant the log does not
    give, uniform over the period: period / sqrt(12). The search's own curvature is sharper
    (0.1-0.5 ms) than the errors it makes against the sweep's effective delays (transport plus
    half the 250 Hz loop's hold: sd 0.85 ms, 40 cases)."""
    rate = sig.loop_rate_hz or sig.rates.get('motor', 0.0)
    return 1.0 / rate / math.sqrt(12.0) if rate > 0 else 0.0


def _delay_sensitivity(flt: _Filter, seg: np.ndarray, body: np.ndarray, delay: float,
                       sd: float, q: np.ndarray, r: np.ndarray, mult: np.ndarray) -> np.ndarray:
    """Change of the parameter states for a delay error of sd [s] (central difference
    of two more passes over the same segments, one-sided at the grid's ends); it joins the
    stated errors after their widening (`ekf_verdicts.physical`'s `sens`).

    The motor lag and the transport delay trade against each other (a ramp's response gives
    their sum): on random-21 T_m moves -1.6 ms per ms of delay, and a posterior conditional
    on the maximum-likelihood delay stated T_m -18 % off at 3.5 % and c_T -1.3 % off at 0.37 %.
    Non-finite where a pass diverges.
    """
    if sd <= 0.0:
        return np.zeros_like(mult)
    lo = max(float(DELAYS_S[0]), delay - sd)
    hi = min(float(DELAYS_S[-1]), delay + sd)
    pts = [(d, flt.run(seg, d, (True, True, True, True), q, r, body=body)[0][flt.ip:flt.ib])
           for d in (lo, hi) if abs(d - delay) > 1e-9]
    if len(pts) == 2:
        (d0, x0), (d1, x1) = pts
    elif pts:
        (d0, x0), (d1, x1) = (delay, mult), pts[0]
    else:
        return np.zeros_like(mult)
    return (x1 - x0) / (d1 - d0) * sd


def _wind_sensitivity(flt: _Filter, seg: np.ndarray, body: np.ndarray, delay: float,
                      q: np.ndarray, r: np.ndarray, mult: np.ndarray) -> np.ndarray:
    """Change of the parameter states when the wind walks WIND_WALK_ALT times as fast (one more
    pass); it joins the stated errors as the delay's does. The walk is a design choice the
    data do not fix (the gusts are the unmodelled force of `_force_walk`), and drag moves with
    it as least squares' drag moves with the wind pieces' length: on simulated flights with
    gusts C_d_x changed by 0-13 % between 0.1 and 0.3 m/s/sqrt(s), against stated errors of
    2-7 %. Zero without the drag model; non-finite where the pass diverges."""
    if not flt.g.drag:
        return np.zeros_like(mult)
    qa = q.copy()
    qa[flt.iv:flt.idd] *= WIND_WALK_ALT**2
    return _pass_change(flt, seg, body, delay, qa, r, mult)


def _force_sensitivity(flt: _Filter, seg: np.ndarray, body: np.ndarray, delay: float,
                       q: np.ndarray, r: np.ndarray, mult: np.ndarray) -> np.ndarray:
    """Change of the parameter states when the unmodelled force walks one FORCE_WALKS step
    faster on every axis (one more pass); it joins the stated errors as the wind walk's does:
    `_force_walk` picks the least walk whose innovations are white, and a faster one fits the
    data too. Zero without the velocity channel; non-finite where the pass diverges."""
    if not flt.velocity:
        return np.zeros_like(mult)
    n = flt.n
    walk = np.sqrt(q[n + 3:n + 6] / flt.g.dt)
    up = np.array([min((w for w in FORCE_WALKS if w > x + 1e-12), default=x) for x in walk])
    qa = q.copy()
    qa[n + 3:n + 6] = up**2 * flt.g.dt
    return _pass_change(flt, seg, body, delay, qa, r, mult)


def _pass_change(flt: _Filter, seg: np.ndarray, body: np.ndarray, delay: float,
                 q: np.ndarray, r: np.ndarray, mult: np.ndarray) -> np.ndarray:
    """Parameter states of a full pass with process noise `q`, less `mult` (the flight's)."""
    return flt.run(seg, delay, (True, True, True, True), q, r, body=body)[0][flt.ip:flt.ib] - mult


def _colour(innov: np.ndarray, svar: np.ndarray) -> np.ndarray:
    """Variance factor per parameter from the AR(1) factor (1 + rho) / (1 - rho) of the
    normalised innovations (correlated innovations carry less information): the median over
    the channels, and for the body-rate parameters the factor of their own gyro axis where it
    is larger (J_xx: x; J_yy: y; c_M/J_zz and J_r/J_zz: z). On the sweep's worst c_M/J_zz cases
    (-7..-17 % at z -2.2..-3.9) the yaw gyro's factor is 2.8-7.2 against a median of 1.2-1.7;
    model error in yaw shows there, not in the other channels."""
    per = np.full(7, np.nan)
    for j in range(7):
        ok = np.isfinite(innov[:, j])
        if ok.sum() < 100:
            continue
        per[j] = _ar_factor(innov[ok, j] / np.sqrt(svar[ok, j]))
    median = float(np.nanmedian(per)) if np.isfinite(per).any() else 1.0
    out = np.full(N_PARAM, median)
    for param, axis in ((P_BX, 0), (P_BY, 1), (P_KZ, 2), (P_JZ, 2)):
        if np.isfinite(per[axis]):
            out[param] = max(median, float(per[axis]))
    return out


def ekf_estimates(sig: FlightSignals, m: Masks, frame: Airframe, *,
                  rate_hz: float = 250.0, max_seconds: float = MAX_EKF_SECONDS
                  ) -> dict[str, ParameterEstimate]:
    """Run the independent EKF over the in-air segments; return estimates keyed like LS.

    It takes nothing from least squares: its priors, noise, delay and verdicts are its own
    (identify_airframe runs it beside the least-squares fits). It runs over at most
    `max_seconds` of in-air data (the first segments).
    """
    if sig.omega is None or sig.sigma is None or 'rotor_speed' not in sig.raw \
            or 'motor' not in sig.raw:
        why = 'the EKF needs rotor-speed (RPM) telemetry and motor commands'
        return {k: not_identifiable(k, why, method='ekf') for k in NAMES}
    g = _grid(sig, m, rate_hz)
    seg, segments = _segments(g, max_seconds)
    steps = int(np.sum(seg[:, 1] - seg[:, 0])) if len(seg) else 0
    if 1.0 / g.dt < MIN_RATE_HZ:
        why = (f'the IMU is logged at {1 / g.dt:.1f} Hz: too slow for the EKF\'s rotor and '
               f'body-rate dynamics (needs >= {MIN_RATE_HZ:g} Hz)')
        return {k: not_identifiable(k, why, method='ekf') for k in NAMES}
    if steps < MIN_STEPS:
        why = (f'only {steps * g.dt:.1f} s of in-air data with RPM in runs of >= 2 s '
               f'({steps} EKF steps at {1 / g.dt:.0f} Hz; the EKF needs {MIN_STEPS})')
        return {k: not_identifiable(k, why, method='ekf') for k in NAMES}
    pri = priors(sig, m, frame)
    flt = _Filter(sig, g, frame, pri, seg)
    delay, delay_curv = _delay(flt, seg)
    q, r = _tune(flt, seg, delay)
    rseg, rsegments = _rotor_segments(g, seg)
    body = np.r_[np.ones(len(seg), dtype=np.bool_), np.zeros(len(rseg), dtype=np.bool_)]
    every = np.vstack([seg, rseg])
    x, P, _, count, innov, svar = flt.run(every, delay, (True, True, True, True), q, r,
                                          body=body)
    mult = x[flt.ip:flt.ib]
    widen = np.sqrt(_drift(flt.ck_x, flt.ck_p, pri) * _colour(innov, svar))
    cov = P[flt.ip:flt.ib, flt.ip:flt.ib]
    delay_sd = max(delay_curv, _hold_sd(sig))
    sens = np.vstack([_delay_sensitivity(flt, every, body, delay, delay_sd, q, r, mult),
                      _wind_sensitivity(flt, every, body, delay, q, r, mult),
                      _force_sensitivity(flt, every, body, delay, q, r, mult)])
    rotor_only = ('; the rotors alone over the armed idle and the take-off (segments '
                  'ekf-rotor)' if len(rseg) else '')
    note = (f'independent EKF at {1 / g.dt:.0f} Hz over {count} updates from physical priors'
            f'{rotor_only}; '
            f'command-to-rotor delay {delay * 1e3:.1f} +- {delay_sd * 1e3:.1f} ms (own maximum '
            f'likelihood; its error is in the stated errors); thrust curve f = {mult[P_F]:.2f}')
    out = verdicts(mult, cov, pri, frame, tuple(s.label for s in (*segments, *rsegments)),
                   note, widen, sens)
    _implausible_wind(out, x[flt.iv:flt.idd])
    _snapshot_lag_refusal(out, sig)
    return _slow_rpm_refusals(out, sig.rates.get('rotor_speed', 0.0))


# the EKF's T_m from command snapshots rises with their interval / T_m (100 + 100 sweep flights,
# interval / true T_m: 0.1-0.15 +1.8 % mean, 0.2-0.3 +6.9 % (95 % coverage 88 %), 0.3-0.45
# +10.6 % (within 15 % in 80 %), 0.45-0.8 +17.6 % (coverage 38 %)): the command rebuilt between
# snapshots is not what the rotors got (a centred hold instead of the interpolation was no
# better: T_m +26 / +37 % on two of these flights)
T_M_SNAPSHOT = 0.3


def _snapshot_lag_refusal(out: dict[str, ParameterEstimate], sig: FlightSignals) -> None:
    """Refuse T_m where the commands are snapshots of a faster loop logged more than
    T_M_SNAPSHOT of the EKF's T_m apart."""
    est, rate = out.get('T_m'), sig.rates.get('motor', 0.0)
    if est is None or not est.identifiable or rate <= 0 or 'motor' not in sig.raw \
            or commands_complete(sig.raw['motor'], sig):
        return
    gap, t_m = 1.0 / rate, float(est.value)  # type: ignore[arg-type]
    if gap <= T_M_SNAPSHOT * t_m:
        return
    _refuse(out, ('T_m',),
            f'the motor commands are snapshots of a faster loop logged every '
            f'{gap * 1e3:.0f} ms, more than {T_M_SNAPSHOT:g} of the EKF\'s T_m '
            f'({t_m * 1e3:.0f} ms): the command it rebuilds between them is not what the rotors '
            f'got, and the lag comes out long; log the motor outputs at '
            f'>= {1.0 / (T_M_SNAPSHOT * t_m):.0f} Hz')


def _implausible_wind(out: dict[str, ParameterEstimate], wind: np.ndarray) -> None:
    """Refuse the drag where the EKF's wind (north, east [m/s]) exceeds WIND_MAX."""
    speed = float(np.hypot(*wind))
    if speed <= WIND_MAX:
        return
    why = (f'the EKF\'s wind ran to {speed:.0f} m/s (more than {WIND_MAX:.0f} m/s): a large '
           'wind with a small drag mimics the drag\'s slope, so drag and wind are traded, '
           'not identified')
    _refuse(out, ('C_d_x', 'C_d_y', 'C_d_z'), why)


def _refuse(out: dict[str, ParameterEstimate], names: tuple[str, ...], why: str) -> None:
    """Mark the identified ones of `names` in `out` not identifiable by the EKF, for `why`."""
    for name in names:
        if name in out and out[name].identifiable:
            out[name] = not_identifiable(name, why, method='ekf')


# what the rotor-speed states carry between RPM samples: below MIN_DYNAMIC_RATE_HZ the samples
# are further apart than the motor lag, and the posterior of these is overconfident. J_xx /
# J_yy: the roll and pitch torques are differences of those rotor speeds; 10 + 10 sweep
# flights at 10 Hz RPM had them +0.3..+9.6 % off, 95 % coverage 55-90 %, z up to 5.9
RPM_DYNAMIC = ('C_r', 'w_b', 'T_m', 'c_M_over_J_zz', 'c_M', 'J_zz', 'J_r_over_J_zz', 'J_r',
               'J_xx', 'J_yy')


def _slow_rpm_refusals(out: dict[str, ParameterEstimate], rpm_rate: float
                       ) -> dict[str, ParameterEstimate]:
    """The EKF's verdicts with the motor map, T_m, the inertia and the yaw terms refused where
    the RPM is logged below MIN_DYNAMIC_RATE_HZ. Sweep flights with 10 Hz RPM claimed them at z
    up to 6.5 (.ulg 1004: w_b -10 %, T_m -17 %; .bin 2005: T_m -36 % at z -5.1; c_M/J_zz at z
    3.0-3.1; .ulg 1009: J_xx / J_yy +5 % at z 5-6)."""
    if not 0.0 < rpm_rate < MIN_DYNAMIC_RATE_HZ:
        return out
    why = (f'the RPM is logged at {rpm_rate:.1f} Hz (< {MIN_DYNAMIC_RATE_HZ:.0f} Hz): its samples '
           'lie further apart than the motor lag, so the EKF\'s rotor speeds between them are its '
           'own model, not data, and its posterior of this is overconfident')
    _refuse(out, RPM_DYNAMIC, why)
    return out
