"""PWM output ranges [us] from the autopilot's parameters, to normalise motor PWM to [0, 1].

The one place where PX4's and ArduPilot's range parameters are read; the importers normalise
with these ranges and `logtool.model.limits` states the real output range on the same scale.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

Params = Mapping[str, float | int | str]


@dataclass(frozen=True, slots=True)
class PwmRange:
    """Per-output PWM range [us] used to normalise PWM to [0, 1]."""

    low: np.ndarray
    high: np.ndarray

    def normalize(self, pwm: np.ndarray, i: int) -> np.ndarray:
        """Map PWM [us] of output i to [0, 1]; values outside are clipped, 0 PWM is NaN."""
        lo, hi = self.low[min(i, len(self.low) - 1)], self.high[min(i, len(self.high) - 1)]
        if not hi > lo:
            lo, hi = 1000.0, 2000.0  # a range of zero width is unset, not a real range
        with np.errstate(invalid='ignore'):
            out = np.clip((pwm - lo) / (hi - lo), 0.0, 1.0)
        out[pwm <= 0] = np.nan  # 0 PWM means 'output disabled', not 'zero throttle'
        return out


def px4_pwm_range(params: Params) -> PwmRange:
    """PX4 PWM range [us] per output: PWM_MAIN_MIN<n>/MAX<n>, else the global PWM_MIN/PWM_MAX.

    A per-output value of -1 (PX4 v1.9-v1.12's default) means 'use the global PWM_MIN/PWM_MAX';
    without those, 1000/2000 us (PX4's defaults).
    """
    def value(name: str, fallback: float) -> float:
        v = params.get(name)
        return float(v) if isinstance(v, int | float) and math.isfinite(v) and v > 0 else fallback

    default_lo = value('PWM_MAIN_MIN', value('PWM_MIN', 1000.0))
    default_hi = value('PWM_MAIN_MAX', value('PWM_MAX', 2000.0))
    lo = [value(f'PWM_MAIN_MIN{i}', default_lo) for i in range(1, 17)]
    hi = [value(f'PWM_MAIN_MAX{i}', default_hi) for i in range(1, 17)]
    return PwmRange(np.array(lo), np.array(hi))


def ardupilot_pwm_range(params: Params, *, quadplane: bool = False) -> PwmRange:
    """ArduPilot motor PWM range [us]: MOT_PWM_MIN/MAX, else RC3_MIN/MAX, else 1000-2000."""
    prefix = 'Q_M_' if quadplane else 'MOT_'
    for lo_name, hi_name in ((f'{prefix}PWM_MIN', f'{prefix}PWM_MAX'), ('RC3_MIN', 'RC3_MAX')):
        lo, hi = params.get(lo_name), params.get(hi_name)
        if isinstance(lo, int | float) and isinstance(hi, int | float) and 0 < lo < hi < 1e5:
            return PwmRange(np.array([float(lo)]), np.array([float(hi)]))
    return PwmRange(np.array([1000.0]), np.array([2000.0]))
