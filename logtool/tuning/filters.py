"""The autopilot's gyro filters as flown (from the log's parameters), their phase lag at the
rate-loop crossover, and filter proposals that account for the filters already active.

PX4 (sensors/vehicle_angular_velocity): IMU_GYRO_CUTOFF 2nd-order low-pass on the rates,
IMU_DGYRO_CUTOFF on the rate derivative (D term), static notches IMU_GYRO_NF0/NF1_FRQ/BW, dynamic
notches IMU_GYRO_DNF_EN (bit 0 ESC RPM, bit 1 FFT peaks) with IMU_GYRO_DNF_HMC harmonics.
ArduPilot (AP_InertialSensor): INS_GYRO_FILTER 2nd-order low-pass, harmonic notches
INS_HNTCH_* / INS_HNTC2_* (MODE 0 fixed, 1 throttle, 2 RPM sensor, 3 ESC telemetry, 4 FFT);
AC_PID's FLTT/FLTE/FLTD are the rate controller's own filters (in logtool.tuning.loop).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from logtool.control.px4_rate import param_float

PHASE_BUDGET_DEG = 15.0   # design choice: gyro filters may cost this much phase at crossover
NOTCH_MIN_DB = 10.0       # a peak this prominent, unattended by an active notch, gets one
HNTCH_MODES = {0: 'fixed frequency', 1: 'throttle-based', 2: 'RPM sensor', 3: 'ESC telemetry',
               4: 'in-flight FFT', 5: 'second RPM sensor'}


@dataclass(frozen=True, slots=True)
class GyroFilter:
    """One filter: kind ('lowpass2' | 'notch' | 'dynamic notch'), centre/cut-off [Hz] (None for
    tracking notches), bandwidth [Hz], the parameters it comes from, and a sentence."""

    kind: str
    freq_hz: float | None
    bandwidth_hz: float | None
    parameters: dict[str, Any]
    text: str
    applies_to: str = 'rates'

    def phase_deg(self, w: float) -> float:
        """Phase lag [deg, >= 0] at w [rad/s] (tracking notches: 0, their centre moves)."""
        if self.freq_hz is None or self.freq_hz <= 0:
            return 0.0
        if self.kind == 'lowpass2':
            s = 1j * w / (2 * np.pi * self.freq_hz)
            return float(-np.degrees(np.angle(1.0 / (s * s + np.sqrt(2.0) * s + 1.0))))
        if self.kind == 'notch' and self.bandwidth_hz:
            w0 = 2 * np.pi * self.freq_hz
            q = self.freq_hz / self.bandwidth_hz
            s = 1j * w
            return float(-np.degrees(np.angle((s * s + w0 * w0) / (s * s + w0 / q * s + w0 * w0))))
        return 0.0


def _p(params: Mapping[str, Any], name: str) -> float:
    return param_float(params, name, 0.0)


def gyro_filters(params: Mapping[str, Any], autopilot: str) -> list[GyroFilter]:
    """Every gyro filter the log's parameters enable (disabled ones are left out)."""
    out: list[GyroFilter] = []
    if autopilot == 'px4':
        fc = _p(params, 'IMU_GYRO_CUTOFF')
        if fc > 0:
            out.append(GyroFilter('lowpass2', fc, None, {'IMU_GYRO_CUTOFF': fc},
                                  f'low-pass {fc:g} Hz on the rates (IMU_GYRO_CUTOFF)'))
        fd = _p(params, 'IMU_DGYRO_CUTOFF')
        if fd > 0:
            out.append(GyroFilter('lowpass2', fd, None, {'IMU_DGYRO_CUTOFF': fd},
                                  f'low-pass {fd:g} Hz on the D term (IMU_DGYRO_CUTOFF)',
                                  'rate derivative'))
        for i in (0, 1):
            f0, bw = _p(params, f'IMU_GYRO_NF{i}_FRQ'), _p(params, f'IMU_GYRO_NF{i}_BW')
            if f0 > 0 and bw > 0:
                out.append(GyroFilter('notch', f0, bw, {f'IMU_GYRO_NF{i}_FRQ': f0,
                                                        f'IMU_GYRO_NF{i}_BW': bw},
                                      f'static notch {f0:g} Hz, {bw:g} Hz wide (NF{i})'))
        dnf = int(_p(params, 'IMU_GYRO_DNF_EN'))
        hmc = int(_p(params, 'IMU_GYRO_DNF_HMC')) or 1
        if dnf & 1:
            out.append(GyroFilter('dynamic notch', None, _p(params, 'IMU_GYRO_DNF_BW') or None,
                                  {'IMU_GYRO_DNF_EN': dnf, 'IMU_GYRO_DNF_HMC': hmc},
                                  f'ESC-RPM dynamic notch, {hmc} harmonic(s) (IMU_GYRO_DNF_EN)'))
        if dnf & 2:
            out.append(GyroFilter('dynamic notch', None, _p(params, 'IMU_GYRO_DNF_BW') or None,
                                  {'IMU_GYRO_DNF_EN': dnf,
                                   'IMU_GYRO_FFT_EN': _p(params, 'IMU_GYRO_FFT_EN')},
                                  'FFT-peak dynamic notch (IMU_GYRO_DNF_EN bit 1)'))
        return out
    if autopilot == 'ardupilot':
        fc = _p(params, 'INS_GYRO_FILTER')
        if fc > 0:
            out.append(GyroFilter('lowpass2', fc, None, {'INS_GYRO_FILTER': fc},
                                  f'low-pass {fc:g} Hz on the rates (INS_GYRO_FILTER)'))
        for pre in ('INS_HNTCH_', 'INS_HNTC2_'):
            if _p(params, pre + 'ENABLE') < 1:
                continue
            mode = int(_p(params, pre + 'MODE'))
            f0, bw = _p(params, pre + 'FREQ'), _p(params, pre + 'BW')
            kind = 'notch' if mode == 0 else 'dynamic notch'
            out.append(GyroFilter(kind, f0 if mode == 0 else None, bw or None,
                                  {k: params[k] for k in params if k.startswith(pre)},
                                  f'harmonic notch ({HNTCH_MODES.get(mode, mode)}), centre '
                                  f'{f0:g} Hz at hover, {bw:g} Hz wide ({pre}*)'))
    return out


def phase_at(filters: list[GyroFilter], w: float) -> dict[str, float]:
    """Phase lag [deg] of each rate filter at w [rad/s] (D-term filters excluded)."""
    return {f.text: f.phase_deg(w) for f in filters if f.applies_to == 'rates'}


def has_dynamic_notch(filters: list[GyroFilter]) -> bool:
    """True if a tracking notch (ESC RPM, FFT, throttle, RPM sensor) is active."""
    return any(f.kind == 'dynamic notch' for f in filters)


def fold_caveat(peak: Mapping[str, Any], rate_hz: float | None = None) -> str:
    """'' for a peak the log resolves, else why a static notch at it needs a faster log: the
    peak may be a motor line folded down (`model_noise.folded_from`)."""
    folded = list(peak.get('folded_from_hz') or [])
    if not folded:
        return ''
    at = f' logged at {rate_hz:.0f} Hz,' if rate_hz else ''
    return (f';{at} the {peak["f_hz"]:.0f} Hz peak may be a line at '
            f'{", ".join(f"{x:.0f}" for x in folded)} Hz folded down: confirm it on the raw gyro '
            'at its sensor rate (PX4 SDLOG_PROFILE high-rate or IMU FIFO; ArduPilot '
            'INS_LOG_BAT_MASK or INS_RAW_LOG_OPT) before setting a static notch, or use the '
            'ESC-RPM notch')


def notch_needed(peaks: list[dict[str, float]],
                 filters: list[GyroFilter]) -> dict[str, float] | None:
    """The strongest gyro noise peak that no active filter attends to, or None.

    A peak is attended when a dynamic notch is active (it tracks the motor lines) or a static
    notch's band covers it, or a rate low-pass sits at or below half its frequency.
    """
    for p in peaks:
        if p['prominence_db'] < NOTCH_MIN_DB:
            continue
        f = p['f_hz']
        covered = has_dynamic_notch(filters) or any(
            (x.kind == 'notch' and x.freq_hz and x.bandwidth_hz
             and abs(f - x.freq_hz) <= x.bandwidth_hz)
            or (x.kind == 'lowpass2' and x.applies_to == 'rates' and x.freq_hz
                and x.freq_hz <= 0.5 * f) for x in filters)
        if not covered:
            return p
    return None
