"""Augmented-state extended Kalman filter (filterpy) estimating the airframe parameters jointly.

State: rotor speeds w_1..w_N [rad/s], body rates p, q, r [rad/s], and ten parameter multipliers
m_j (parameter = m_j x nominal_j, random walks): C_r, w_b, 1/T_m, c_T, 1/J_xx, 1/J_yy, c_M/J_zz,
C_d_x, C_d_y, C_d_z, and the accelerometer bias b [m/s^2] (constant).
Process model (exact first-order motor, Euler rigid body, body FRD):
    w_i+ = w_i + (1 - exp(-dt/T_m)) (C_r sigma_i + w_b - w_i)
    p+ = p + dt c_T/J_xx sum(-y_i w_i^2),  q+ = q + dt c_T/J_yy sum(x_i w_i^2),
    r+ = r + dt c_M/J_zz sum(s_i w_i^2)
Measurements: gyro (p, q, r), accelerometer specific force (f_x = -C_d_x u|u|/m + b_x,
f_y = -C_d_y v|v|/m + b_y, f_z = -(c_T sum w^2 + C_d_z w|w|)/m + b_z with body velocity from the
log as an input), and the RPM samples when they arrive. Measurement noise comes from the data
(second differences of each stream); nominal values and a broad prior from the least-squares fit.
Commands logged slower than every third step (e.g. 50 Hz actuator outputs of a 250 Hz controller)
are interpolated between their samples, and what the controller did in between enters as process
noise on the rotor speeds (holding them lagged the input and ran T_m to its bound).
The recursion is inherently sequential (one filterpy predict/update per sample).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from identification.estimate import ParameterEstimate, estimated, not_identifiable
from identification.segments import Masks, runs
from identification.signals import FlightSignals
from logtool.airframe import Airframe

EKF_PARAMS = ('C_r', 'w_b', 'T_m', 'c_T', 'J_xx', 'J_yy', 'c_M_over_J_zz', 'C_d_x', 'C_d_y',
              'C_d_z')
PRIOR_REL_STD = 0.5     # broad prior on every multiplier
START_OFFSET = 0.95    # multipliers start 5 % off the least-squares value: the EKF must converge
PARAM_WALK = 1e-9       # random-walk variance per step of each multiplier
ACCEL_BIAS_PRIOR = 0.1  # m/s^2
MAX_EKF_SECONDS = 120.0  # in-air data the recursion runs over (least squares uses it all)
MULT_BOUNDS = (0.1, 10.0)  # multipliers are clipped here; ending on a bound means divergence
SLOW_COMMANDS = 3.0  # commands logged slower than every 3rd EKF step are interpolated
CMD_NOISE_GAIN = 4.0  # safety factor on the unlogged-command process noise (see _slow_commands)


def _noise_std(x: np.ndarray) -> float:
    """White-noise std of a stream from its second differences (robust to the signal)."""
    d2 = np.diff(x[np.isfinite(x)], 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0)) if len(d2) else 1.0


def _colour_factor(innov: np.ndarray) -> float:
    """Return max over channels of (1 + rho_1) / (1 - rho_1), rho_1 the lag-1 autocorrelation."""
    worst = 1.0
    for col in innov.T:
        x = col[np.isfinite(col)]
        if len(x) < 50:
            continue
        x = x - x.mean()
        rho = float(x[1:] @ x[:-1] / (x @ x)) if x @ x > 0 else 0.0
        rho = min(max(rho, 0.0), 0.99)
        worst = max(worst, (1 + rho) / (1 - rho))
    return worst


def _slow_commands(sig: FlightSignals, idx: np.ndarray,
                   dt: float) -> tuple[np.ndarray, float, float] | None:
    """Commands logged slower than the EKF steps: interpolated input and its error variance.

    Holding a slow sample lags the command by (h - dt) / 2 on average (h the logged interval)
    and steps it; interpolating between the logged samples does neither. What the controller
    did between samples stays unknown: its variance per step is taken from the deviation of
    each sample from its neighbours' mean (var = 1.5 v for white command noise of variance v).

    Returns:
        (commands at the step times, shape (len(idx), N); v [1]; h [s]), or None when the
        commands are logged faster than 1 / (SLOW_COMMANDS dt) (the held grid input is then
        exact or close: at 100 Hz and 250 Hz steps the held input measured as good).
    """
    raw = sig.raw.get('motor')
    rate = sig.rates.get('motor', 0.0)
    if raw is None or not rate or 1.0 / rate < SLOW_COMMANDS * dt:
        return None
    t_raw = raw.index.to_numpy(dtype=np.float64)
    vals = raw.to_numpy(dtype=np.float64)
    out = np.zeros((len(idx), vals.shape[1]))
    dev = [np.zeros(0)]
    for j in range(vals.shape[1]):
        ok = np.isfinite(vals[:, j])
        if ok.sum() < 2:
            continue
        x = vals[ok, j]
        out[:, j] = np.interp(sig.t[idx], t_raw[ok], x)
        dev.append(x[1:-1] - 0.5 * (x[:-2] + x[2:]))
    d = np.concatenate(dev)
    v_cmd = float((1.4826 * np.median(np.abs(d - np.median(d)))) ** 2 / 1.5) if len(d) else 0.0
    return out, v_cmd, 1.0 / rate


def _inv(x: float) -> float:
    return 1.0 / x if x else 0.0


def _nominal(name: str, est: ParameterEstimate, frame: Airframe) -> float:
    """Least-squares value, else the airframe file's, else 0 (term switched off)."""
    if est.identifiable:
        return float(est.value)  # type: ignore[arg-type]
    if name == 'c_M_over_J_zz':
        return frame.c_M / frame.J_zz if frame.c_M and frame.J_zz else 0.0
    value = getattr(frame, name, None)
    return float(value) if value is not None else 0.0


class _Model:
    """Process and measurement functions of the augmented state, with analytic Jacobians."""

    def __init__(self, frame: Airframe, nominal: np.ndarray, dt: float) -> None:
        self.n = frame.n_rotors
        self.x_pos = np.array([r.x for r in frame.rotors])
        self.y_pos = np.array([r.y for r in frame.rotors])
        self.spin = np.array([float(r.spin) for r in frame.rotors])
        self.mass = frame.mass
        self.nom = nominal  # C_r, w_b, 1/T_m, c_T, 1/J_xx, 1/J_yy, c_M/J_zz, C_d_x, C_d_y, C_d_z
        self.dt = dt
        self.ip = self.n + 3  # index of the first multiplier
        self.ib = self.n + 13  # index of the accelerometer bias [m/s^2] (x, y, z)
        self.dim = self.n + 16

    def params(self, x: np.ndarray) -> np.ndarray:
        return self.nom * x[self.ip:self.ib]

    def predict(self, x: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return f(x) and its Jacobian F."""
        n, ip, dt = self.n, self.ip, self.dt
        w = x[:n]
        C_r, w_b, a, c_T, bx, by, kz = self.params(x)[:7]
        F = np.eye(self.dim)
        phi = 1.0 - np.exp(-a * dt)
        err = C_r * sigma + w_b - w
        xn = x.copy()
        xn[:n] = w + phi * err
        F[:n, :n] *= 1.0 - phi
        F[:n, ip] = phi * sigma * self.nom[0]
        F[:n, ip + 1] = phi * self.nom[1]
        F[:n, ip + 2] = dt * np.exp(-a * dt) * err * self.nom[2]
        w2 = w * w
        tx, ty, tz = -(w2 @ self.y_pos), w2 @ self.x_pos, w2 @ self.spin
        xn[n] += dt * bx * c_T * tx
        xn[n + 1] += dt * by * c_T * ty
        xn[n + 2] += dt * kz * tz
        F[n, :n] = dt * bx * c_T * (-2.0 * self.y_pos * w)
        F[n + 1, :n] = dt * by * c_T * (2.0 * self.x_pos * w)
        F[n + 2, :n] = dt * kz * (2.0 * self.spin * w)
        F[n, ip + 3] = dt * bx * tx * self.nom[3]
        F[n, ip + 4] = dt * c_T * tx * self.nom[4]
        F[n + 1, ip + 3] = dt * by * ty * self.nom[3]
        F[n + 1, ip + 5] = dt * c_T * ty * self.nom[5]
        F[n + 2, ip + 6] = dt * tz * self.nom[6]
        return xn, F

    def measure(self, x: np.ndarray, vb: np.ndarray, with_rpm: bool, tau: float = 0.0,
                sigma: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Return h(x) [gyro, accel, (rpm)] and its Jacobian H.

        An RPM sample taken tau [s] after the step time is predicted to first order along the
        motor dynamics, w + tau (C_r sigma + w_b - w) / T_m, so its timestamp is not rounded.
        """
        n, ip, m = self.n, self.ip, self.mass
        prm = self.params(x)
        c_T, cdx, cdy, cdz = prm[3], prm[7], prm[8], prm[9]
        w = x[:n]
        q2 = vb * np.abs(vb)
        rows = 6 + (n if with_rpm else 0)
        H = np.zeros((rows, self.dim))
        h = np.empty(rows)
        h[:3] = x[n:n + 3]
        H[0, n], H[1, n + 1], H[2, n + 2] = 1.0, 1.0, 1.0
        h[3] = -cdx * q2[0] / m
        h[4] = -cdy * q2[1] / m
        h[5] = -(c_T * (w @ w) + cdz * q2[2]) / m
        h[3:6] += x[self.ib:self.ib + 3]
        H[3:6, self.ib:self.ib + 3] = np.eye(3)
        H[3, ip + 7] = -q2[0] * self.nom[7] / m
        H[4, ip + 8] = -q2[1] * self.nom[8] / m
        H[5, :n] = -2.0 * c_T * w / m
        H[5, ip + 3] = -(w @ w) * self.nom[3] / m
        H[5, ip + 9] = -q2[2] * self.nom[9] / m
        if with_rpm:
            C_r, w_b, a = prm[0], prm[1], prm[2]
            sig = np.zeros(n) if sigma is None else sigma
            err = C_r * sig + w_b - w
            h[6:] = w + tau * a * err
            H[6:, :n] = np.eye(n) * (1.0 - tau * a)
            H[6:, ip] = tau * a * sig * self.nom[0]
            H[6:, ip + 1] = tau * a * self.nom[1]
            H[6:, ip + 2] = tau * err * self.nom[2]
        return h, H


def ekf_estimates(sig: FlightSignals, m: Masks, frame: Airframe,
                  ls: Mapping[str, ParameterEstimate], *,
                  rate_hz: float = 250.0,
                  max_seconds: float = MAX_EKF_SECONDS,
                  rpm_delay: float = 0.0) -> dict[str, ParameterEstimate]:
    """Run the augmented EKF over the in-air segments; return estimates keyed like LS.

    The recursion runs over at most `max_seconds` of in-air data (the first segments): the
    parameters are constants, and a sequential filter over a long log costs time linearly.
    `rpm_delay` [s] is the extra RPM delay behind the commands that the motor fit found (on top
    of the RPM-to-IMU alignment already removed in `sig`), against the held grid commands; with
    slow commands the hold's mean lag (h - dt) / 2 is added back, as they are interpolated here.

    A parameter the least-squares stage found not identifiable is not estimated (the EKF cannot
    create excitation the log lacks); it is reported with the same reason.
    """
    names = ('c_T', 'c_M', 'c_M_over_J_zz', 'C_r', 'w_b', 'T_m', 'J_xx', 'J_yy', 'J_zz', 'C_d_x',
             'C_d_y', 'C_d_z')
    core = ('C_r', 'w_b', 'T_m', 'c_T')
    missing = [k for k in core if not ls[k].identifiable]
    if sig.omega is None or sig.sigma is None or sig.v_body is None or missing:
        why = ('the EKF needs RPM, motor commands and body velocity' if sig.omega is None
               or sig.sigma is None or sig.v_body is None else
               f'the EKF needs the motor map and c_T, and {", ".join(missing)} '
               'are not identifiable from this log')
        return {k: not_identifiable(k, ls[k].reason if not ls[k].identifiable else why,
                                    method='ekf') for k in names}
    # parameters least squares could not determine are frozen (not estimated): drag at the
    # airframe file's value or 0, an unexcited axis's effectiveness at the file's value or 0
    frozen = [not ls[k].identifiable for k in EKF_PARAMS]
    v = {k: _nominal(k, ls[k], frame) for k in EKF_PARAMS}
    nominal = np.array([v['C_r'], v['w_b'], 1.0 / v['T_m'], v['c_T'], _inv(v['J_xx']),
                        _inv(v['J_yy']), v['c_M_over_J_zz'], v['C_d_x'], v['C_d_y'], v['C_d_z']])
    step = max(1, round(sig.fs / rate_hz))
    dt = step / sig.fs
    model = _Model(frame, nominal, dt)
    n = model.n
    # inputs on the EKF grid: the grid commands within one EKF step are combined with the
    # first-order lag's own weights a^(step-1-j) (a = exp(-dt_grid/T_m) at the LS T_m), which
    # is what the exact discretisation of a piecewise-constant command over the substeps gives
    k_end = (sig.n // step) * step
    a_sub = np.exp(-1.0 / (sig.fs * v['T_m']))
    wts = a_sub ** np.arange(step - 1, -1, -1.0)
    sigma = np.einsum('ksn,s->kn', np.nan_to_num(sig.sigma[:k_end]).reshape(-1, step, n),
                      wts / wts.sum())
    idx = np.arange(0, k_end, step)
    slow = _slow_commands(sig, idx, dt)
    q_cmd = 0.0
    if slow is not None:
        sigma, v_cmd, h_cmd = slow
        rpm_delay += 0.5 * (h_cmd - dt)  # the fitted delay was against the held (lagging) input
        # the interpolation error is correlated over the h / dt steps of one logged interval,
        # so its effect on the rotor speed adds up coherently: (h / dt)^2 white-step variances
        q_cmd = v_cmd * (h_cmd / dt) ** 2
    gyro, acc, vb = sig.gyro[idx], sig.accel[idx], np.nan_to_num(sig.v_body[idx])
    air = m.in_air[idx] & m.rpm[idx]
    raw = sig.raw['rotor_speed']
    t_rpm = raw.index.to_numpy(dtype=np.float64) - sig.rpm_delay - rpm_delay
    k_rpm = np.round((t_rpm - sig.t[0]) / dt).astype(int)
    ok = (k_rpm >= 0) & (k_rpm < len(idx))
    rpm_at = np.full((len(idx), n), np.nan)
    rpm_at[k_rpm[ok]] = raw.to_numpy(dtype=np.float64)[ok]
    tau_at = np.zeros(len(idx))
    tau_at[k_rpm[ok]] = (t_rpm[ok] - sig.t[0]) - k_rpm[ok] * dt
    r_gyro = [_noise_std(gyro[air, j]) for j in range(3)]
    r_acc = [_noise_std(acc[air, j]) for j in range(3)]
    r_rpm = max(_noise_std(np.nan_to_num(raw.to_numpy()[:, 0])), 0.5)
    R6 = np.diag(np.square([*r_gyro, *r_acc]))
    Rn = np.diag(np.square([*r_gyro, *r_acc, *([r_rpm] * n)]))
    kf = ExtendedKalmanFilter(dim_x=model.dim, dim_z=6)
    kf.P = np.eye(model.dim)
    free = ~np.asarray(frozen)
    kf.P[model.ip:model.ib, model.ip:model.ib] = np.diag(free * PRIOR_REL_STD**2)
    kf.P[model.ib:, model.ib:] = np.eye(3) * ACCEL_BIAS_PRIOR**2
    q = np.zeros(model.dim)
    q[:n] = (5.0 * dt / v['T_m']) ** 2           # unmodelled motor effects [rad/s]^2
    phi0 = 1.0 - np.exp(-dt / v['T_m'])
    q[:n] += CMD_NOISE_GAIN * (phi0 * v['C_r']) ** 2 * q_cmd  # unlogged command variation
    q[n:n + 3] = (2.0 * dt) ** 2                 # unmodelled torque: 2 rad/s^2
    q[model.ip:model.ib] = PARAM_WALK * free
    q[n:n + 3] += (~free[4:7]) * (20.0 * dt) ** 2  # unknown effectiveness: rates follow the gyro
    q[model.ib:] = 1e-12
    kf.Q = np.diag(q)
    x = np.zeros(model.dim)
    x[model.ip:model.ib] = np.where(free, START_OFFSET, 1.0)
    segments = []
    budget = max_seconds
    for seg in runs(air, idx / sig.fs + sig.t[0], 'ekf', min_s=2.0):
        if budget <= 2.0:
            break
        seg = type(seg)(seg.kind, seg.t0, min(seg.t1, seg.t0 + budget))
        budget -= seg.t1 - seg.t0
        segments.append(seg)
    used, nis = 0, 0.0
    innov = np.full((len(idx), 6 + n), np.nan)  # normalised innovations, for whiteness
    for seg in segments:
        k0 = round((seg.t0 - sig.t[0]) / dt)
        k1 = round((seg.t1 - sig.t[0]) / dt)
        w0 = rpm_at[k0] if np.all(np.isfinite(rpm_at[k0])) else np.nan_to_num(sig.omega[idx[k0]])
        x[:n], x[n:n + 3] = w0, np.nan_to_num(gyro[k0])
        kf.P[:model.ip, :] = 0.0
        kf.P[:, :model.ip] = 0.0
        kf.P[:n, :n] = np.eye(n) * (3 * r_rpm) ** 2
        kf.P[n:n + 3, n:n + 3] = np.eye(3) * 0.01
        kf.x = x
        for k in range(k0, k1):
            xn, F = model.predict(kf.x, sigma[k])
            kf.x = xn
            kf.P = F @ kf.P @ F.T + kf.Q
            have_rpm = bool(np.all(np.isfinite(rpm_at[k + 1])))
            z = np.concatenate([gyro[k + 1], acc[k + 1], rpm_at[k + 1]] if have_rpm else
                               [gyro[k + 1], acc[k + 1]])
            if not np.all(np.isfinite(z)):
                continue
            tau = tau_at[k + 1]  # the command acting at the sample: before or after t_{k+1}
            args = (vb[k + 1], have_rpm, tau, sigma[k] if tau < 0 else sigma[min(k + 1,
                                                                                 len(sigma) - 1)])
            kf.update(z, lambda s, a=args: model.measure(s, *a)[1],
                      lambda s, a=args: model.measure(s, *a)[0], R=Rn if have_rpm else R6)
            # keep the multipliers physical (a negative 1/T_m or c_T makes the model unstable)
            np.clip(kf.x[model.ip:model.ib], *MULT_BOUNDS, out=kf.x[model.ip:model.ib])
            nis += float(kf.y @ kf.SI @ kf.y) / len(z)
            innov[k + 1, :len(z)] = kf.y / np.sqrt(np.diag(kf.S))
            used += 1
        x = kf.x.copy()
    if used < 200:
        return {k: not_identifiable(k, f'only {used} in-air EKF steps', method='ekf')
                for k in names}
    mult = kf.x[model.ip:model.ib]
    pinned = [name for name, mu, f in zip(EKF_PARAMS, mult, free, strict=True)
              if f and not MULT_BOUNDS[0] * 1.01 < mu < MULT_BOUNDS[1] * 0.99]
    if pinned:
        why = (f'the EKF diverged: {", ".join(pinned)} ended on the x{MULT_BOUNDS[0]:g} / '
               f'x{MULT_BOUNDS[1]:g} bound of the least-squares value; use the least-squares '
               'estimates')
        return {k: not_identifiable(k, why, method='ekf') for k in names}
    # covariance matching: innovations larger than predicted (mean NIS per measurement > 1)
    # mean the noise model is optimistic; widen the parameter errors by that factor
    # and serially correlated innovations (model mismatch) carry less information than the
    # filter assumes: widen by the AR(1) variance factor (1 + rho) / (1 - rho) of the worst channel
    consistency = max(1.0, nis / used) * _colour_factor(innov)
    sd = np.sqrt(np.diag(kf.P)[model.ip:model.ib] * consistency)
    val = nominal * mult
    se = nominal * sd
    segs = tuple(s.label for s in segments)
    out: dict[str, ParameterEstimate] = {}
    note = (f'augmented EKF at {1 / dt:.0f} Hz over {used} steps; mean NIS per measurement '
            f'{nis / used:.2f}; errors widened x{np.sqrt(consistency):.2f} for innovation '
            'colour and size')
    direct = {'C_r': (val[0], se[0]), 'w_b': (val[1], se[1]), 'c_T': (val[3], se[3]),
              'c_M_over_J_zz': (val[6], se[6]), 'C_d_x': (val[7], se[7]),
              'C_d_y': (val[8], se[8]), 'C_d_z': (val[9], se[9]),
              'T_m': (_inv(val[2]), se[2] * _inv(val[2]) ** 2),
              'J_xx': (_inv(val[4]), se[4] * _inv(val[4]) ** 2),
              'J_yy': (_inv(val[5]), se[5] * _inv(val[5]) ** 2)}
    for name, (value, err) in direct.items():
        out[name] = (not_identifiable(name, ls[name].reason or 'not determined', method='ekf')
                     if frozen[EKF_PARAMS.index(name)] else
                     estimated(name, value, err, method='ekf', segments=segs, note=note))
    k, ke = direct['c_M_over_J_zz']
    if frozen[EKF_PARAMS.index('c_M_over_J_zz')]:
        out['c_M'] = not_identifiable('c_M', ls['c_M'].reason or 'needs c_M/J_zz', method='ekf')
        out['J_zz'] = not_identifiable('J_zz', ls['J_zz'].reason or 'needs c_M/J_zz',
                                       method='ekf')
        return out
    if frame.J_zz is not None:
        out['c_M'] = estimated('c_M', k * frame.J_zz, ke * frame.J_zz, method='ekf',
                               segments=segs, note='(c_M/J_zz) x J_zz from the airframe file')
    else:
        out['c_M'] = not_identifiable('c_M', ls['c_M'].reason or 'needs J_zz', method='ekf')
    if frame.c_M is not None:
        out['J_zz'] = estimated('J_zz', frame.c_M / k, frame.c_M * ke / k**2, method='ekf',
                                segments=segs, note='c_M from the airframe file / (c_M/J_zz)')
    else:
        out['J_zz'] = not_identifiable('J_zz', ls['J_zz'].reason or 'needs c_M', method='ekf')
    return out
