"""Registry of canonical channels: fixed names, columns, SI units and frames.

A canonical channel is a DataFrame indexed by 't' [s from log start] whose columns are fixed by
its spec. Channels with one column per motor or RC input ('motor', 'rotor_speed', 'rc') name their
columns m1..mN / ch1..chN in the autopilot's motor and channel order.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Final

import numpy as np
import pandas as pd

from logtool.errors import LogtoolError


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    """What one canonical channel holds.

    Attributes:
        columns: Fixed column names, or () when columns are numbered with `prefix`.
        unit: SI unit of every column.
        frame: Reference frame, e.g. 'body FRD' or 'world NED'.
        description: One line for people.
        prefix: Column prefix of numbered channels ('m' for m1..mN).
    """

    columns: tuple[str, ...]
    unit: str
    frame: str
    description: str
    prefix: str = ''


XYZ: Final = ('x', 'y', 'z')
WXYZ: Final = ('w', 'x', 'y', 'z')
RPY: Final = ('roll', 'pitch', 'yaw')

CHANNELS: Final[dict[str, ChannelSpec]] = {
    'gyro': ChannelSpec(XYZ, 'rad/s', 'body FRD',
                        'angular rate from the gyroscope, as the rate controller sees it'),
    'gyro_raw': ChannelSpec(XYZ, 'rad/s', 'body FRD',
                            'raw gyroscope at the IMU log rate, before the controller filters'),
    'accel': ChannelSpec(XYZ, 'm/s^2', 'body FRD', 'specific force from the accelerometer'),
    'attitude': ChannelSpec(WXYZ, '1', 'body FRD -> world NED', 'attitude quaternion'),
    'euler': ChannelSpec(RPY, 'rad', 'ZYX Euler angles, NED', 'attitude as roll, pitch, yaw'),
    'rate_setpoint': ChannelSpec(XYZ, 'rad/s', 'body FRD', 'angular-rate setpoint'),
    'attitude_setpoint': ChannelSpec(WXYZ, '1', 'body FRD -> world NED',
                                     'attitude setpoint quaternion'),
    'euler_setpoint': ChannelSpec(RPY, 'rad', 'ZYX Euler angles, NED', 'attitude setpoint angles'),
    'thrust_setpoint': ChannelSpec(XYZ, '1', 'body FRD',
                                   'normalised collective thrust setpoint (z < 0 lifts)'),
    'torque_setpoint': ChannelSpec(XYZ, '1', 'body FRD',
                                   'normalised torque setpoint = rate-controller output'),
    'position': ChannelSpec(XYZ, 'm', 'world NED', 'local position'),
    'velocity': ChannelSpec(XYZ, 'm/s', 'world NED', 'local velocity'),
    'position_setpoint': ChannelSpec(XYZ, 'm', 'world NED', 'local position setpoint'),
    'velocity_setpoint': ChannelSpec(XYZ, 'm/s', 'world NED', 'local velocity setpoint'),
    'motor': ChannelSpec((), '1', 'motor order', 'normalised motor command in [0, 1]', 'm'),
    'rotor_speed': ChannelSpec((), 'rad/s', 'motor order', 'measured rotor speed (ESC)', 'm'),
    'battery': ChannelSpec(('voltage', 'current'), 'V, A', '-', 'battery voltage and current'),
    'rc': ChannelSpec((), '1', 'RC channel order', 'RC inputs normalised to [-1, 1]', 'ch'),
    'mode': ChannelSpec(('mode',), '-', '-', 'flight-mode changes (one row per change)'),
    'messages': ChannelSpec(('severity', 'source', 'text'), '-', '-',
                            "the autopilot's text messages and events (FlightLog.messages)"),
}


def numbered(prefix: str, n: int) -> list[str]:
    """Return the column names of a numbered channel: m1..mN or ch1..chN."""
    return [f'{prefix}{i + 1}' for i in range(n)]


def make_channel(name: str, t: np.ndarray, columns: dict[str, np.ndarray]) -> pd.DataFrame:
    """Build a canonical channel frame, checking its columns against the registry.

    Args:
        name: Channel name, a key of CHANNELS.
        t: Time [s] from log start, shape (n,).
        columns: Column name -> values in the channel's SI unit, shape (n,) each.

    Returns:
        A DataFrame indexed by 't', sorted in time, rows with a NaN time dropped.
    """
    spec = CHANNELS.get(name)
    if spec is None:
        msg = f'unknown canonical channel {name!r}; known: {", ".join(CHANNELS)}'
        raise LogtoolError(msg)
    if spec.columns and list(columns) != list(spec.columns):
        msg = f'channel {name!r} needs columns {spec.columns}, got {tuple(columns)}'
        raise LogtoolError(msg)
    if not spec.columns and list(columns) != numbered(spec.prefix, len(columns)):
        msg = f'channel {name!r} needs columns {spec.prefix}1..{spec.prefix}N, got {tuple(columns)}'
        raise LogtoolError(msg)
    t = np.asarray(t, dtype=np.float64)
    keep = np.isfinite(t)
    every = bool(keep.all())
    tk = t if every else t[keep]
    order = None if np.all(tk[1:] >= tk[:-1]) else np.argsort(tk, kind='stable')
    if name == 'mode':
        values = {k: np.asarray(v, dtype=object)[keep] for k, v in columns.items()}
        frame = pd.DataFrame(values, index=pd.Index(tk, name='t'))
    else:  # one float64 block: much cheaper to build than one block per column
        block = np.column_stack([np.asarray(v, dtype=np.float64) for v in columns.values()])
        frame = pd.DataFrame(block if every else block[keep], index=pd.Index(tk, name='t'),
                             columns=_labels(tuple(columns)), copy=False)
    return frame if order is None else frame.iloc[order]


@cache
def _labels(names: tuple[str, ...]) -> pd.Index:
    """One column Index per channel layout, shared by its frames (an Index is immutable;
    building the labels is most of the cost of a small frame)."""
    return pd.Index(names)
