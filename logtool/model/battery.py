"""Battery-normalised motor command: the command scaled to a common supply voltage.

A motor command u is a duty cycle: the motor sees about u * V_batt. Scaling by V_batt / v_ref
gives the command that would drive the same motor voltage from a v_ref pack, so flights on a full
and a tired pack compare. (ArduPilot with MOT_BAT_VOLT_MAX set already compensates its outputs
for voltage sag; its raw commands rise as the pack drains and this scaling removes that rise.)
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Final

import numpy as np
import pandas as pd

from logtool.errors import MissingChannelError

if TYPE_CHECKING:
    from logtool.model.flightlog import FlightLog

CELL_FULL_V: Final = 4.2  # LiPo cell at full charge [V]
MIN_VALID_V: Final = 1.0  # below this a voltage reading is no reading [V]


def reference_voltage(log: FlightLog) -> tuple[float, str] | None:
    """A pack's reference voltage [V] and where it came from.

    Cell count x 4.2 V from PX4 BAT1_N_CELLS / BAT_N_CELLS, else ArduPilot MOT_BAT_VOLT_MAX, else
    the median in-air voltage of this log (then only commands within this log compare).
    """
    p = log.parameters
    for name in ('BAT1_N_CELLS', 'BAT_N_CELLS'):
        cells = p.get(name)
        if isinstance(cells, int | float) and cells >= 1:
            return float(cells) * CELL_FULL_V, f'{name} {int(cells)} x {CELL_FULL_V} V'
    vmax = p.get('MOT_BAT_VOLT_MAX')
    if isinstance(vmax, int | float) and vmax > MIN_VALID_V:
        return float(vmax), 'MOT_BAT_VOLT_MAX'
    if not log.has('battery'):
        return None
    batt = log.channel('battery')
    v = batt['voltage'].to_numpy(np.float64)
    keep = np.isfinite(v) & (v > MIN_VALID_V)
    if log.phases.known and log.phases.in_air:
        keep &= log.phases.in_air_mask(batt.index.to_numpy())
    if not keep.any():
        return None
    return float(np.median(v[keep])), 'median in-air voltage of this log'


def normalised_command(log: FlightLog, v_ref: float | None = None) -> pd.DataFrame:
    """Motor commands scaled by measured voltage / v_ref [V], columns m1..mN.

    Args:
        log: A log with `motor` and `battery` channels.
        v_ref: Reference voltage [V]; None: `reference_voltage(log)`.

    Returns:
        The `motor` frame scaled per sample by V(t) / v_ref (voltage interpolated onto the motor
        times); NaN where the voltage is unknown. `attrs['v_ref']` holds the reference used.

    Raises:
        MissingChannelError: the log has no motor or battery channel, or no valid voltage.
    """
    motor = log.channel('motor')
    batt = log.channel('battery')
    v = batt['voltage'].to_numpy(np.float64)
    tb = batt.index.to_numpy()
    ok = np.isfinite(v) & (v > MIN_VALID_V)
    if ok.sum() < 1:
        msg = f'{log.source.path}: the battery channel has no valid voltage'
        raise MissingChannelError(msg)
    where = 'given'
    if v_ref is None:
        ref = reference_voltage(log)
        if ref is None:
            msg = f'{log.source.path}: no reference voltage (no cell count, no in-air voltage)'
            raise MissingChannelError(msg)
        v_ref, where = ref
    t = motor.index.to_numpy()
    vt = np.interp(t, tb[ok], v[ok], left=np.nan, right=np.nan)
    out = motor.mul(vt / float(v_ref), axis=0)
    out.attrs['v_ref'] = float(v_ref)
    out.attrs['v_ref_source'] = where
    return out
