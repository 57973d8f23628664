"""Vibration: accelerometer vibration level and clipping, in the air, where the log can tell.

Sources, best first:
- ArduPilot VIBE (VibeX/Y/Z [m/s^2] computed on board at the full IMU rate as the RMS of the
  accelerometer above 5 Hz; Clip0-2 or Clip: cumulative clip counts). ArduPilot's guidance:
  below 30 m/s^2 acceptable, above 30 problems are possible, above 60 nearly always; any clip
  count growing in flight means the accelerometer saturated.
- PX4 vehicle_imu_status accel_clipping[0-2] (cumulative) or sensor_accel clip_counter[0-2].
- The same VIBE-style level computed here from a logged accelerometer at >= 200 Hz
  (RMS of accel minus its 5 Hz low-pass); a slower log cannot tell motor vibration (the
  blade-pass frequency is 50-300 Hz), and the finding says so.
"""

from __future__ import annotations

import numpy as np

from logtool.analysis.context import Flight, unmapped
from logtool.analysis.findings import Finding, span
from logtool.model import median_rate

LEVEL_WORTH, LEVEL_SHOULD = 30.0, 60.0   # m/s^2 (ArduPilot's documented levels)
MIN_RATE_HZ = 200.0
HIGH_PASS_HZ = 5.0
EDGE_S = 1.0     # ignore this long after take-off and before touchdown (ground contact)


def _air(fl: Flight, t: np.ndarray, until: float | None) -> np.ndarray:
    m = fl.phases.in_air_mask(t)
    for a, b in fl.phases.in_air:
        m &= ~(((t >= a) & (t < a + EDGE_S)) | ((t > b - EDGE_S) & (t <= b)))
    if until is not None:
        m &= t < until
    return m


def _topics(fl: Flight, base: str) -> list[str]:
    return [k for k in fl.log.topics if k == base or k.startswith(base + '.')]


def _vibe(fl: Flight, until: float | None) -> tuple[float, int, str] | None:
    """(peak level [m/s^2], clips in the air, source) from ArduPilot VIBE."""
    level, clips, found = 0.0, 0, False
    for key in _topics(fl, 'VIBE'):
        v = fl.log.topics[key]
        t = v.index.to_numpy()
        air = _air(fl, t, until)
        if air.sum() < 3:
            continue
        found = True
        xyz = v[[c for c in ('VibeX', 'VibeY', 'VibeZ') if c in v]].to_numpy(dtype=float)[air]
        level = max(level, float(np.nanmax(np.nanpercentile(xyz, 95, axis=0))))
        for col in [c for c in v.columns if c.startswith('Clip')]:
            c = v[col].to_numpy(dtype=float)[air]
            c = c[np.isfinite(c)]
            if len(c):
                clips += int(max(c[-1] - c[0], 0))
    return (level, clips, 'ArduPilot VIBE') if found else None


def _px4_clips(fl: Flight, until: float | None) -> int | None:
    total, found = 0, False
    for key in _topics(fl, 'vehicle_imu_status'):
        v = fl.log.topics[key]
        cols = [c for c in v.columns if c.startswith('accel_clipping')]
        air = _air(fl, v.index.to_numpy(), until)
        if not cols or air.sum() < 2:
            continue
        found = True
        c = v[cols].to_numpy(dtype=float)[air]
        total += int(np.nansum(np.maximum(c[-1] - c[0], 0)))
    if found:
        return total
    for key in _topics(fl, 'sensor_accel'):
        v = fl.log.topics[key]
        cols = [c for c in v.columns if c.startswith('clip_counter')]
        air = _air(fl, v.index.to_numpy(), until)
        if cols and air.sum() >= 2:
            found = True
            total += int(np.nansum(v[cols].to_numpy(dtype=float)[air]))
    return total if found else None


def _level_from_accel(fl: Flight, until: float | None) -> tuple[float, float] | None:
    """(level [m/s^2], rate [Hz]) as the RMS of accel minus its 5 Hz low-pass, in the air."""
    key = ('vibration_level', until)
    if key not in fl.cache:
        fl.cache[key] = _compute_level(fl, until)
    return fl.cache[key]


def _compute_level(fl: Flight, until: float | None) -> tuple[float, float] | None:
    if not fl.log.has('accel'):
        return None
    acc = fl.log.channel('accel')
    t = acc.index.to_numpy()
    rate = median_rate(t)
    if not np.isfinite(rate) or rate < MIN_RATE_HZ:
        return None
    from logtool.dsp import butter, sosfiltfilt

    x = acc[['x', 'y', 'z']].to_numpy(dtype=float)
    x = np.where(np.isfinite(x), x, 0.0)
    sos = butter(2, HIGH_PASS_HZ, 'highpass', fs=rate, output='sos')
    hp = sosfiltfilt(sos, x, axis=0)
    air = _air(fl, t, until)
    if air.sum() < rate:
        return None
    return float(np.max(np.sqrt(np.mean(hp[air] ** 2, axis=0)))), float(rate)


def vibration(fl: Flight, *, until: float | None = None) -> list[Finding]:
    """Vibration level and clipping in the air (before `until` [s], e.g. a crash)."""
    if why := unmapped(fl.log):
        return [Finding('vibration_unknown', 'info', 'The log\'s columns are unmapped: give a '
                        'mapping file with --mapping to analyse it', f'{why}, so no sensor is '
                        'read (the sensors may well be in the table)', None, confidence=0.9,
                        section='noise')]
    if not fl.phases.in_air:
        return []
    where = span(fl.phases.in_air[0][0], until or fl.phases.in_air[-1][1])
    vibe = _vibe(fl, until)
    rate = None
    if vibe is not None:
        level, clips, source = vibe
    else:
        clips = _px4_clips(fl, until)
        own = _level_from_accel(fl, until)
        if own is None and clips is None:
            acc_rate = median_rate(fl.log.channel('accel').index.to_numpy()) \
                if fl.log.has('accel') else float('nan')
            why = ('no accelerometer is logged' if not np.isfinite(acc_rate) else
                   f'the accelerometer is logged at {acc_rate:.0f} Hz (< {MIN_RATE_HZ:.0f} Hz: '
                   'motor vibration at the blade-pass frequency is not resolved)'
                   if acc_rate < MIN_RATE_HZ else 'under a second of normal flight is logged '
                   'before the first critical event')
            return [Finding('vibration_unknown', 'info', 'The log cannot tell the vibration '
                            'level: log the IMU faster or enable the autopilot vibration '
                            'metrics', f'{why}, and there is no on-board vibration metric or '
                            'clip counter', None, confidence=0.9, section='noise')]
        level, rate = own if own is not None else (float('nan'), None)
        source = (f'accelerometer at {rate:.0f} Hz, RMS above {HIGH_PASS_HZ:.0f} Hz'
                  if rate else 'PX4 clip counters')
        clips = clips or 0
    findings = []
    if np.isfinite(level) and level >= LEVEL_WORTH:
        sev = 'should_change' if level >= LEVEL_SHOULD else 'worth_a_look'
        findings.append(Finding(
            'vibration', sev, 'Reduce vibration: balance the propellers, check the motor '
            'bearings and the flight controller mounting', f'vibration level {level:.0f} m/s^2 '
            f'in the air ({source}; above {LEVEL_WORTH:.0f} problems are possible, above '
            f'{LEVEL_SHOULD:.0f} nearly certain)', where, confidence=0.85, section='noise'))
    if clips > 0:
        findings.append(Finding(
            'vibration', 'should_change' if clips >= 50 else 'worth_a_look',
            'The accelerometer clipped in the air: vibration exceeds its range, the estimator '
            'is fed wrong data', f'{clips} clip events in the air ({source}; level '
            f'{level:.0f} m/s^2)' if np.isfinite(level) else f'{clips} clip events in the air',
            where, confidence=0.9, section='noise'))
    return findings


def vibration_levels(fl: Flight, *, until: float | None = None) -> dict[str, float | int | str]:
    """The numbers behind the vibration finding, for the analysis data."""
    vibe = _vibe(fl, until)
    if vibe is not None:
        return {'level_m_s2': vibe[0], 'clips': vibe[1], 'source': vibe[2]}
    own = _level_from_accel(fl, until) if fl.phases.in_air else None
    clips = _px4_clips(fl, until)
    return {'level_m_s2': own[0] if own else None, 'clips': clips,
            'source': f'accelerometer at {own[1]:.0f} Hz' if own else
            ('PX4 clip counters' if clips is not None else 'not determinable')}
