"""Telemetry traps to detect and report, rather than absorb into a wrong value.

* RPM that only echoes the command (PX4 SITL `simulator_mavlink` writes esc_rpm = command x 6000):
  an affine, lag-free, scatter-free relation through the origin.
* A wrong motor pole count: the rotor frequency against the vibration peak in the gyro/accel
  spectrum (needs an IMU rate above twice the rotor frequency).
* Motor outputs or RPM logged too slowly to resolve the motor time constant (PX4's default
  10 Hz actuator logging).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from identification.signals import FlightSignals, finite_median
from logtool.dsp import welch
from logtool.model.timebase import resample

PX4_SITL_RPM_SCALE = 6000.0 * 2.0 * np.pi / 60.0  # rad/s per unit command (6000 rpm magic number)
POLE_CHECK_RATE = 2.7  # IMU rate / rotor frequency needed: Nyquist 1.35x the rotor line
MIN_DYNAMIC_RATE_HZ = 20.0  # below this, command or RPM logging cannot resolve T_m ~ 0.05 s


@dataclass(frozen=True, slots=True)
class Finding:
    """One telemetry finding: a short code, one readable sentence, and whether it blocks RPM use."""

    code: str
    detail: str
    blocks_rpm: bool = False

    def to_dict(self) -> dict[str, str | bool]:
        """Return a JSON-ready dictionary."""
        return {'code': self.code, 'detail': self.detail, 'blocks_rpm': self.blocks_rpm}


def rpm_echo(sig: FlightSignals, air: np.ndarray) -> Finding | None:
    """Return a finding if the RPM is an exact affine copy of the command (no motor physics).

    A real motor lags its command and never reads exactly zero at zero command while the rotor
    still spins, so a fit omega = a sigma + b at the RPM's own timestamps with R^2 > 0.999 and
    |b| below 1 % of the speed range is the signature of simulated/echoed telemetry.
    """
    mot, rs = sig.raw.get('motor'), sig.raw.get('rotor_speed')
    if mot is None or rs is None or len(rs) < 20:
        return None
    t = rs.index.to_numpy(dtype=np.float64)
    cmd = resample(mot, t, method='linear').to_numpy()
    w = rs.to_numpy(dtype=np.float64)
    ok = np.all(np.isfinite(cmd), axis=1) & np.all(np.isfinite(w), axis=1)
    if ok.sum() < 20:
        return None
    s, w = cmd[ok].ravel(), w[ok].ravel()
    if np.ptp(s) < 0.05:
        return None
    A = np.c_[s, np.ones_like(s)]
    (a, b), *_ = np.linalg.lstsq(A, w, rcond=None)
    resid = w - A @ np.array([a, b])
    r2 = 1.0 - float(np.var(resid) / np.var(w))
    span = float(np.ptp(w))
    if r2 > 0.999 and abs(b) < 0.01 * span and a > 0:
        magic = abs(a / PX4_SITL_RPM_SCALE - 1.0) < 0.01
        why = (f'rotor speed equals {a:.1f} rad/s x command + {b:.2f} rad/s with R^2 = {r2:.5f} '
               'and no motor lag: the RPM telemetry only echoes the command')
        if magic:
            why += ' (the PX4 SITL esc_rpm = command x 6000 magic number)'
        return Finding('rpm_echoes_command', why, blocks_rpm=True)
    return None


def logging_rates(sig: FlightSignals) -> list[Finding]:
    """Return findings on motor and RPM logging rates too low for motor dynamics."""
    out = []
    for name in ('motor', 'rotor_speed'):
        rate = sig.rates.get(name)
        if rate is not None and 0 < rate < MIN_DYNAMIC_RATE_HZ:
            out.append(Finding(f'slow_{name}_logging',
                               f'{name} is logged at {rate:.1f} Hz '
                               f'(< {MIN_DYNAMIC_RATE_HZ:.0f} Hz): '
                               'a motor time constant of tens of ms cannot be resolved; '
                               'raise the logging rate (PX4: SDLOG_PROFILE high rate)'))
    return out


def _aliased_harmonic(f_peak: float, f_rotor: float, fs: float, *, tol: float = 0.08) -> bool:
    """True when f_peak [Hz] is a harmonic h f_rotor (h = 1..4: rotor, blade pass) folded by
    sampling at fs [Hz]: an IMU logged by picking samples aliases the blade-pass line, so a peak
    at m fs +- f_peak is the same vibration, not a pole-count error."""
    for m in range(4):
        for f_true in (m * fs + f_peak, m * fs - f_peak):
            if f_true <= 0:
                continue
            h = round(f_true / f_rotor)
            if 1 <= h <= 4 and abs(f_true / (h * f_rotor) - 1.0) <= tol:
                return True
    return False


def pole_count(sig: FlightSignals, hover: np.ndarray) -> Finding | None:
    """Compare the rotor frequency with the vibration peak of the IMU spectrum in hover.

    Returns a finding when the check is impossible (IMU too slow) or the ratio of the spectral
    peak to the RPM-derived rotor frequency is off a whole number (1x, 2x blade pass) by > 8 %,
    which is what a wrong pole count (e.g. 12 vs 14 poles: x 1.17) looks like, and the peak is
    no sampling alias of a rotor or blade-pass harmonic (`_aliased_harmonic`).
    """
    if sig.omega is None:
        return None
    if hover.sum() < 4 * sig.fs:
        return Finding('pole_count_unchecked',
                       'no 4 s of hover to compare the RPM with the vibration spectrum; the RPM '
                       'scale (motor pole count) was not checked')
    f_rotor = finite_median(sig.omega[hover]) / (2 * np.pi)
    if not f_rotor > 0:
        return None
    # the spectrum is the accelerometer's: its own log rate bounds what it shows and folds it
    # (a faster gyro log does not; on the grid above the accelerometer's Nyquist there are only
    # the resampling's images)
    fs = min(sig.fs, sig.rates.get('accel') or sig.fs)
    if fs < POLE_CHECK_RATE * f_rotor:
        return Finding('pole_count_unchecked',
                       f'the accelerometer rate {fs:.0f} Hz (on the analysis grid) is below '
                       f'{POLE_CHECK_RATE:g}x the rotor frequency {f_rotor:.0f} Hz: its Nyquist '
                       f'{0.5 * fs:.0f} Hz must reach {0.5 * POLE_CHECK_RATE:g}x the rotor line '
                       'to see a pole-count error of up to ~35 %, so the RPM scale (motor pole '
                       'count) cannot be checked against the vibration spectrum')
    x = np.nan_to_num(sig.accel[hover])
    x -= x.mean(axis=0)
    f, p = welch(x, fs=sig.fs, axis=0, nperseg=min(len(x), int(4 * sig.fs)))
    p = p.sum(axis=1)
    band = f > 0.5 * f_rotor
    if not band.any():
        return None
    k = int(np.argmax(np.where(band, p, 0.0)))
    floor = float(np.median(p[band]))
    if p[k] < 20 * floor:
        return Finding('pole_count_unchecked',
                       'no clear motor-vibration peak in the hover IMU spectrum; '
                       'the RPM scale (pole count) could not be checked')
    ratio = f[k] / f_rotor
    nearest = max(1.0, round(ratio))
    if abs(ratio / nearest - 1.0) > 0.08 and not _aliased_harmonic(float(f[k]), f_rotor, fs):
        return Finding('pole_count_suspect',
                       f'vibration peak at {f[k]:.1f} Hz vs rotor frequency {f_rotor:.1f} Hz from '
                       f'RPM (ratio {ratio:.3f}): the ESC pole-count setting is probably wrong; '
                       'RPM-based '
                       'values are scaled by that ratio', blocks_rpm=True)
    return None
