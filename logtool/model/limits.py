"""The output range the autopilot really uses, per motor, in the motor channel's own [0, 1] scale.

ArduPilot (AP_MotorsMulticopter): in flight a motor's output is
``actuator = MOT_SPIN_MIN + (MOT_SPIN_MAX - MOT_SPIN_MIN) * thrust`` and its PWM is
``MOT_PWM_MIN + (MOT_PWM_MAX - MOT_PWM_MIN) * actuator`` (the throttle channel's RCn_MIN/MAX when
MOT_PWM_MIN/MAX are unset); armed on the ground it idles at MOT_SPIN_ARM. The `motor` channel is
PWM normalised over the same range, so floor = MOT_SPIN_MIN, ceiling = MOT_SPIN_MAX and
idle = MOT_SPIN_ARM (re-expressed where the reader normalised over another PWM range).

PX4: with PWM outputs (actuator_outputs, before v1.13) the channel is PWM normalised over
PWM_MAIN_MINn..PWM_MAIN_MAXn (-1 or absent: the global PWM_MIN/PWM_MAX), which the mixer spans
armed: floor = idle = 0, ceiling = 1; disarmed the output is PWM_MAIN_DISn (else PWM_DISARMED).
From v1.13 the channel is `actuator_motors`, the allocator's thrust demand in [0, 1] before the
output driver applies the thrust curve THR_MDL_FAC (exposed as `thr_mdl_fac`): floor 0,
ceiling 1. Other sources: [0, 1].
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Final

import numpy as np
import pandas as pd

from logtool.model.pwm import ardupilot_pwm_range, px4_pwm_range

if TYPE_CHECKING:
    from logtool.model.flightlog import FlightLog

# ArduPilot defaults (AP_MotorsMulticopter.cpp, Copter 3.4 .. 4.x).
AP_SPIN_ARM: Final = 0.10
AP_SPIN_MIN: Final = 0.15
AP_SPIN_MAX: Final = 0.95


@dataclass(frozen=True, slots=True)
class OutputLimits:
    """Per-motor command range [0, 1] the autopilot really outputs, autopilot motor order.

    Attributes:
        floor: Lowest command the autopilot outputs armed and in flight, shape (n,).
        ceiling: Highest command the autopilot outputs, shape (n,).
        idle: Armed ground idle (spin-arm) level, shape (n,).
        thr_mdl_fac: PX4 THR_MDL_FAC (thrust-curve factor), or None; with `actuator_motors`
            (v1.13+) the channel is thrust demand before this curve.
        source: The parameters the range came from, for people.
        disarmed: Disarmed output level in channel scale (may be < 0: below the armed range),
            shape (n,), or None where unknown.
    """

    floor: np.ndarray
    ceiling: np.ndarray
    idle: np.ndarray
    thr_mdl_fac: float | None
    source: str
    disarmed: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of motors."""
        return len(self.ceiling)


def _num(params: Mapping[str, object], name: str) -> float | None:
    v = params.get(name)
    return float(v) if isinstance(v, int | float) and np.isfinite(v) else None


def _n_motors(log: FlightLog) -> int:
    if log.has('motor'):
        return len(log.channel('motor').columns)
    count = _num(log.parameters, 'CA_ROTOR_COUNT')
    return int(count) if count else 0


def _ardupilot(log: FlightLog, n: int) -> OutputLimits:
    p = log.parameters
    quadplane = log.source.vehicle == 'vtol' and any(k.startswith('Q_M_') for k in p)
    prefix = 'Q_M_' if quadplane else 'MOT_'
    given = {k: _num(p, f'{prefix}SPIN_{k.upper()}') for k in ('arm', 'min', 'max')}
    defaults = {'arm': AP_SPIN_ARM, 'min': AP_SPIN_MIN, 'max': AP_SPIN_MAX}
    spin = {k: v if v is not None and 0.0 <= v <= 1.0 else defaults[k] for k, v in given.items()}
    unset = [k.upper() for k, v in given.items() if v is None]
    lo, hi = _num(p, f'{prefix}PWM_MIN') or 0.0, _num(p, f'{prefix}PWM_MAX') or 0.0
    where = f'{prefix}PWM_MIN/MAX'
    if not 0 < lo < hi:  # ArduPilot then uses the throttle channel's range
        thr = int(_num(p, 'RCMAP_THROTTLE') or 3)
        lo, hi = _num(p, f'RC{thr}_MIN') or 0.0, _num(p, f'RC{thr}_MAX') or 0.0
        where = f'RC{thr}_MIN/MAX'
        if not 0 < lo < hi:
            lo, hi, where = 1000.0, 2000.0, 'PWM 1000-2000 (no range parameters)'
    io = ardupilot_pwm_range(p, quadplane=quadplane)  # the reader's normalisation range
    io_lo, io_hi = float(io.low[0]), float(io.high[0])

    def level(x: float) -> np.ndarray:
        return np.full(n, (lo + (hi - lo) * x - io_lo) / (io_hi - io_lo))

    source = (f'{prefix}SPIN_ARM/MIN/MAX {spin["arm"]:g}/{spin["min"]:g}/{spin["max"]:g} '
              f'over {where} {lo:g}-{hi:g} us'
              + (f' ({", ".join(unset)} not in the log: ArduPilot default)' if unset else ''))
    return OutputLimits(floor=level(spin['min']), ceiling=level(spin['max']),
                        idle=level(spin['arm']), thr_mdl_fac=None, source=source)


def _px4(log: FlightLog, n: int) -> OutputLimits:
    p = log.parameters
    fac = _num(p, 'THR_MDL_FAC')
    if 'actuator_motors' in log.topics:
        return OutputLimits(floor=np.zeros(n), ceiling=np.ones(n), idle=np.zeros(n),
                            thr_mdl_fac=fac,
                            source='actuator_motors thrust demand [0, 1], before THR_MDL_FAC')
    pwm = px4_pwm_range(p)
    dis = []
    for i in range(n):
        value = _num(p, f'PWM_MAIN_DIS{i + 1}')
        if value is None or value < 0:  # -1: the global disarmed value (v1.12: PWM_MAIN_DISARM)
            value = _num(p, 'PWM_MAIN_DISARM') or _num(p, 'PWM_DISARMED')
        lo, hi = pwm.low[min(i, len(pwm.low) - 1)], pwm.high[min(i, len(pwm.high) - 1)]
        dis.append(np.nan if value is None or not hi > lo else (value - lo) / (hi - lo))
    disarmed = np.array(dis) if n else None
    if disarmed is not None and np.isnan(disarmed).all():
        disarmed = _observed_disarmed(log, n)
    return OutputLimits(floor=np.zeros(n), ceiling=np.ones(n), idle=np.zeros(n),
                        thr_mdl_fac=fac, disarmed=disarmed,
                        source='actuator_outputs PWM over PWM_MAIN_MINn/MAXn '
                               '(-1: PWM_MIN/PWM_MAX), armed span [0, 1]')


def _observed_disarmed(log: FlightLog, n: int) -> np.ndarray | None:
    """Median motor command while disarmed (the actuator_outputs disarmed value)."""
    if not log.has('motor') or not log.phases.armed:
        return None
    motor = log.channel('motor')
    off = ~log.phases.armed_mask(motor.index.to_numpy())
    if not off.any():
        return None
    return np.nanmedian(motor.to_numpy()[off], axis=0)[:n]


def output_limits(log: FlightLog) -> OutputLimits:
    """Return the per-motor command floor, ceiling and idle the autopilot really uses."""
    n = _n_motors(log)
    if log.source.autopilot == 'ardupilot':
        return _ardupilot(log, n)
    if log.source.autopilot == 'px4':
        return _px4(log, n)
    return OutputLimits(floor=np.zeros(n), ceiling=np.ones(n), idle=np.zeros(n),
                        thr_mdl_fac=None, source='[0, 1] (no output-range parameters)')


def saturated(motor: pd.DataFrame, limits: OutputLimits, tol: float = 0.01) -> pd.DataFrame:
    """Where each motor command sits at its ceiling or floor.

    Args:
        motor: The `motor` channel (columns m1..mN in [0, 1]).
        limits: From `output_limits`.
        tol: How close [1] to a limit counts as at it.

    Returns:
        Boolean frame on the motor's index with two column levels: ('ceiling' | 'floor', mK);
        `sat['ceiling'].mean()` is the fraction of samples at the ceiling per motor. NaN is
        neither.
    """
    values = motor.to_numpy(dtype=np.float64)
    k = values.shape[1]
    pad = max(k - limits.n, 0)
    ceiling = np.r_[limits.ceiling, np.ones(pad)][:k] if k else limits.ceiling[:0]
    floor = np.r_[limits.floor, np.zeros(pad)][:k] if k else limits.floor[:0]
    with np.errstate(invalid='ignore'):
        high = values >= ceiling - tol
        low = values <= floor + tol
    cols = pd.MultiIndex.from_product([('ceiling', 'floor'), list(motor.columns)])
    return pd.DataFrame(np.hstack([high, low]), index=motor.index, columns=cols)
