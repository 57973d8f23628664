"""Inputs, sensor noise and physical priors of the independent EKF (identification.ekf).

Nothing here reads the least-squares results: the priors come from the airframe file (mass,
rotor geometry, inertia where given) and from broad physics of the log itself (the hover
command and rotor speed, the arm length), the sensor noise from each stream's own spectrum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from identification.ekf_kernel import (
    N_PARAM,
    P_A,
    P_BX,
    P_BY,
    P_CDX,
    P_CDY,
    P_CDZ,
    P_CT,
    P_F,
    P_JZ,
    P_KH,
    P_KZ,
    P_WB,
    G,
    hover_curve,
)
from identification.segments import Masks
from identification.signals import FlightSignals, commands_complete, finite_median, row_mean
from logtool.airframe import Airframe
from logtool.dsp import welch

SLOW_COMMANDS = 3.0      # commands logged slower than every 3rd EKF step are interpolated
SUB_SAMPLES = 4         # command samples averaged per EKF step
NOISE_BAND = (0.3, 0.48)  # fraction of the sample rate where the white sensor floor is read
# physical priors, one-sigma relative spreads (broad: the data must decide)
W_B_SHARE = 0.2          # motor speed at zero command / hover speed (ESC idle): C_r prior
THR_CURVE = (0.7, 0.3)   # PX4 THR_MDL_FAC-style thrust curve f: prior mean, std (f in [0, 1])
T_M_PRIOR = 0.05         # s, motor time constant of a small multirotor; +- 60 %
INERTIA_K = 0.4          # J_xx ~ k m l^2 (l the mean arm): 0.2-0.6 for multirotors; +- 50 %
J_ZZ_OVER_J_XX = 1.8     # planar mass distribution: J_zz ~ J_xx + J_yy; +- 50 % (no file J_zz)
CM_OVER_CT_PER_ARM = 0.08  # c_M / c_T ~ 0.08 l [m] (propeller sized for the arm); +- 60 %
JR_OVER_JZZ = 1e-3       # rotor inertia / yaw inertia; prior 1e-3 +- 2e-3
DRAG_PER_ARM2 = 0.6      # C_d ~ 1/2 rho c_d A, A ~ l^2: 0.6 l^2 N/(m/s)^2; +- 100 %
FILE_REL_SD = 0.3        # an airframe-file inertia is a prior of +- 30 %, still estimated
# the EKF's parameter states
ISLOG = np.ones(N_PARAM, dtype=np.bool_)   # state = log(value / nominal): positive parameters
ISLOG[[P_JZ, P_F]] = False                  # J_r/J_zz (may come out ~0) and f in [0, 1]: linear
BOUNDS = np.array([[-math.log(5.0), math.log(5.0)]] * N_PARAM)   # a factor 5 from the prior
BOUNDS[P_F] = (0.0, 1.0)
BOUNDS[P_JZ] = (-10.0, 20.0)
BOUNDS[[P_CDX, P_CDY, P_CDZ]] = (-math.log(10.0), math.log(10.0))
# verdict: posterior relative std at most this, and at most SHRINK of the prior std


@dataclass(frozen=True)
class Priors:
    """Nominal parameter values, the prior mean and std of the EKF's parameter states
    (log(value / nominal), relative; J_r/J_zz and f linear), and where each prior came from."""

    nominal: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    hover: dict[str, float]
    source: dict[str, str]


def white_noise_std(x: np.ndarray, fs: float) -> float:
    """White sensor-noise std of a stream from the floor of its spectrum [unit].

    The median one-sided PSD over NOISE_BAND of the sample rate (above the flight dynamics)
    times the Nyquist bandwidth; vibration peaks there do not move a median much.
    """
    v = np.asarray(x, dtype=np.float64)
    v = v[np.isfinite(v)]
    if len(v) < 256:
        return float(np.std(np.diff(v)) / math.sqrt(2.0)) if len(v) > 2 else 1.0
    f, pxx = welch(v - v.mean(), fs=fs, nperseg=min(1024, len(v) // 4))
    band = (f >= NOISE_BAND[0] * fs) & (f <= NOISE_BAND[1] * fs)
    floor = float(np.median(pxx[band])) if band.any() else float(np.median(pxx))
    return math.sqrt(max(floor * fs / 2.0, 1e-12))


def rpm_noise_std(raw: np.ndarray) -> float:
    """RPM noise [rad/s] from the second differences of its native samples (MAD), >= 0.5."""
    d2 = np.diff(raw[np.all(np.isfinite(raw), axis=1)], 2, axis=0).ravel()
    if not len(d2):
        return 5.0
    return max(float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0)), 0.5)


def commands_at(sig: FlightSignals, t: np.ndarray, delay: float, dt: float,
                need: np.ndarray | None = None) -> np.ndarray:
    """Mean motor command acting over each EKF step [t, t + dt) after a transport delay [s],
    shape (len(t), N): the mean of SUB_SAMPLES points per step, so a command that changes
    inside a step (a delay that is no whole number of steps) enters in proportion.

    A log of every controller output is held (the ESC holds each); snapshots of a faster loop,
    or a log slower than every SLOW_COMMANDS EKF steps, are interpolated between their samples
    (a hold lags them by half an interval on average, which the delay then absorbed: the EKF's
    delay came out 1-4 ms short at 100-125 Hz logs of a 250 Hz loop). Only the steps where
    `need` is True are computed (zeros elsewhere).
    """
    raw = sig.raw.get('motor')
    if raw is None:
        return np.zeros((len(t), 0))
    tr = raw.index.to_numpy(dtype=np.float64)
    vals = raw.to_numpy(dtype=np.float64)
    rate = sig.rates.get('motor', 0.0)
    slow = (rate > 0 and 1.0 / rate >= SLOW_COMMANDS * dt) or not commands_complete(raw, sig)
    sel = np.arange(len(t)) if need is None else np.flatnonzero(need)
    ts = (t[sel, None] + (np.arange(SUB_SAMPLES) + 0.5) / SUB_SAMPLES * dt - delay).ravel()
    out = np.zeros((len(t), vals.shape[1]))
    finite = np.isfinite(vals)
    held = None   # the hold's sample index, shared by the columns finite on every sample
    for j in range(vals.shape[1]):
        ok = finite[:, j]
        if ok.sum() < 2:
            continue
        if slow:
            v = np.interp(ts, tr[ok], vals[ok, j])
        elif ok.all():
            if held is None:
                held = np.clip(np.searchsorted(tr, ts + 1e-6, side='right') - 1, 0, len(tr) - 1)
            v = vals[held, j]
        else:
            k = np.searchsorted(tr[ok], ts + 1e-6, side='right') - 1
            v = vals[ok, j][np.clip(k, 0, ok.sum() - 1)]
        out[sel, j] = np.clip(v.reshape(len(sel), SUB_SAMPLES).mean(axis=1), 0.0, 1.0)
    return out


def mean_arm(frame: Airframe) -> float:
    """Mean horizontal rotor distance from the centre [m]."""
    return float(np.mean([math.hypot(r.x, r.y) for r in frame.rotors]))


def priors(sig: FlightSignals, m: Masks, frame: Airframe) -> Priors:
    """Physical priors: mass and geometry (and inertia where given) from the file, the hover
    point from the log (commands and rotor speeds in hover, else in the air)."""
    use = m.hover & m.rpm if (m.hover & m.rpm).sum() > sig.fs else m.in_air & m.rpm
    w_h = finite_median(row_mean(sig.omega[use]))  # type: ignore[index]
    s_h = finite_median(row_mean(sig.sigma[use]))  # type: ignore[index]
    f_z = finite_median(-sig.accel[use, 2])
    cz = np.array([math.cos(r.tilt) for r in frame.rotors])
    w2 = finite_median(np.sum(np.square(sig.omega[use]) * cz, axis=1))  # type: ignore[index]
    c_t = frame.mass * (f_z if math.isfinite(f_z) and f_z > 0.5 * G else G) / w2
    arm = mean_arm(frame)
    f0 = THR_CURVE[0]
    u_h, _, up_h, _ = hover_curve(s_h, f0)
    k_h = (1.0 - W_B_SHARE) * w_h / u_h * up_h   # the slope at hover of C_r u(s) + w_b
    source = {'c_T': 'hover: m f_z / sum w^2', 'C_r': 'hover speed and command with '
              f'w_b = {W_B_SHARE:.0%} of it', 'w_c': 'hover speed',
              'T_m': f'{T_M_PRIOR * 1e3:.0f} ms'}
    j_xx = INERTIA_K * frame.mass * arm**2
    j_yy = j_xx
    sd = np.ones(N_PARAM)
    sd_j = (0.5, 0.5)
    if frame.J_xx is not None and frame.J_yy is not None:
        j_xx, j_yy, sd_j = float(frame.J_xx), float(frame.J_yy), (FILE_REL_SD, FILE_REL_SD)
        source['J_xx'] = source['J_yy'] = 'airframe file (prior +- 30 %)'
    else:
        source['J_xx'] = source['J_yy'] = f'{INERTIA_K} m l^2 (l = {arm:.3f} m)'
    j_zz = float(frame.J_zz) if frame.J_zz is not None else J_ZZ_OVER_J_XX * j_xx
    c_m = float(frame.c_M) if frame.c_M is not None else CM_OVER_CT_PER_ARM * arm * c_t
    nominal = np.zeros(N_PARAM)
    nominal[[P_KH, P_WB, P_A, P_CT]] = k_h, w_h, 1.0 / T_M_PRIOR, c_t
    nominal[[P_BX, P_BY, P_KZ, P_JZ]] = 1.0 / j_xx, 1.0 / j_yy, c_m / j_zz, JR_OVER_JZZ
    nominal[[P_CDX, P_CDY, P_CDZ]] = DRAG_PER_ARM2 * arm**2
    nominal[P_F] = 1.0
    mean = np.zeros(N_PARAM)   # log(parameter / nominal), except J_r/J_zz and f (linear)
    mean[P_JZ] = 1.0
    mean[P_F] = f0
    sd[[P_KH, P_WB, P_A, P_CT]] = 0.5, 0.1, 0.6, 0.2
    sd[[P_BX, P_BY]] = sd_j
    sd[P_KZ] = 0.6
    sd[P_JZ] = 2.0
    sd[[P_CDX, P_CDY, P_CDZ]] = 1.0
    sd[P_F] = THR_CURVE[1]
    hover = {'w_h': w_h, 'sigma_h': s_h, 'arm': arm, 'J_zz_used': j_zz}
    return Priors(nominal, mean, sd, hover, source)
