"""Write log streams as one CSV table plus its mapping TOML (`<stem>.mapping.toml` beside it).

Every stream (logtool/sim/streams.py schema, SI units) is put on the time grid of the `motors`
stream with a zero-order hold, as an in-house logger that writes one row per control loop would.
The mapping file follows logtool/io/mapping.py with a `[time]` and a `[meta]` table, so the
project's CSV reader (logtool/io/tabular.py) rebuilds the canonical channels. Truth columns
(`true_*`) are written too but not mapped.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Final

import numpy as np
import pandas as pd

Streams = Mapping[str, Mapping[str, np.ndarray]]
RPM_PER_RAD_S: Final = 60.0 / (2.0 * np.pi)
# stream -> (stream column, CSV column, scale)
_COLUMNS: Final = {
    'imu': [('gyro_x', 'gyro_x', 1.0), ('gyro_y', 'gyro_y', 1.0), ('gyro_z', 'gyro_z', 1.0),
            ('accel_x', 'accel_x', 1.0), ('accel_y', 'accel_y', 1.0),
            ('accel_z', 'accel_z', 1.0)],
    'attitude': [(c, f'q_{c}', 1.0) for c in 'wxyz'],
    'local_position': [(c, f'pos_{c}', 1.0) for c in 'xyz'] + [(f'v{c}', f'vel_{c}', 1.0)
                                                               for c in 'xyz'],
    'trajectory_setpoint': [(c, f'pos_sp_{c}', 1.0) for c in 'xyz'] + [(f'v{c}', f'vel_sp_{c}', 1.0)
                                                                       for c in 'xyz'],
    'attitude_setpoint': [(c, f'q_sp_{c}', 1.0) for c in 'wxyz'],
    'rates_setpoint': [(c, f'rate_sp_{c}', 1.0) for c in 'xyz'] + [('thrust', 'thrust_sp', 1.0)],
    'torque_setpoint': [(c, f'torque_sp_{c}', 1.0) for c in 'xyz'],
    'controller': [('force', 'force_sp_n', 1.0), ('torque_x', 'torque_sp_x_nm', 1.0),
                   ('torque_y', 'torque_sp_y_nm', 1.0), ('torque_z', 'torque_sp_z_nm', 1.0)],
    'battery': [('voltage', 'battery_v', 1.0), ('current', 'battery_a', 1.0)],
    'mode': [('nav_state', 'nav_state', 1.0)],
}


def _hold(t: np.ndarray, src: Mapping[str, np.ndarray], col: str) -> np.ndarray:
    """Zero-order hold of src[col] onto t (the latest sample at or before each t)."""
    idx = np.clip(np.searchsorted(src['t'], t, side='right') - 1, 0, len(src['t']) - 1)
    return np.asarray(src[col])[idx]


def streams_table(streams: Streams, *, n_motors: int) -> pd.DataFrame:
    """Return all streams as one table on the motor-command time grid (column time_s [s])."""
    grid = np.asarray(streams['motors']['t'])
    cols: dict[str, np.ndarray] = {'time_s': grid}
    for stream, spec in _COLUMNS.items():
        if stream in streams:
            for src, dst, scale in spec:
                cols[dst] = _hold(grid, streams[stream], src) * scale
    for i in range(n_motors):
        cols[f'motor_{i + 1}'] = np.asarray(streams['motors'][f'm{i + 1}'])
        if 'rotor_speed' in streams:
            cols[f'rpm_{i + 1}'] = _hold(grid, streams['rotor_speed'], f'm{i + 1}') * RPM_PER_RAD_S
    if 'truth' in streams:
        truth = streams['truth']
        for col in truth:
            if col != 't':
                cols[f'true_{col}'] = np.interp(grid, truth['t'], truth[col])
    return pd.DataFrame(cols)


def mapping_toml(columns: list[str], *, n_motors: int) -> str:
    """Return the mapping TOML that maps the table's columns to canonical channels."""
    lines = ['# Mapping of a logtool-simulated CSV log (schema: logtool/io/mapping.py).',
             '[time]', 'column = "time_s"', 'unit = "s"', '', '[meta]', 'autopilot = "px4"',
             'vehicle = "quadrotor"', 'sitl = true', f'n_motors = {n_motors}', '']

    def table(name: str, pairs: list[tuple[str, str]]) -> None:
        """Add [[name]] if its columns exist; a value starting with '{' is an inline table."""
        if all(col in columns for _, col in pairs if not col.startswith('{')):
            body = [f'{k} = {v}' if v.startswith('{') else f'{k} = "{v}"' for k, v in pairs]
            lines.extend([f'[[{name}]]', *body, ''])

    table('gyro', [(c, f'gyro_{c}') for c in 'xyz'])
    table('accel', [(c, f'accel_{c}') for c in 'xyz'])
    table('attitude', [(c, f'q_{c}') for c in 'wxyz'])
    table('position', [(c, f'pos_{c}') for c in 'xyz'])
    table('velocity', [(c, f'vel_{c}') for c in 'xyz'])
    table('position_setpoint', [(c, f'pos_sp_{c}') for c in 'xyz'])
    table('velocity_setpoint', [(c, f'vel_sp_{c}') for c in 'xyz'])
    table('attitude_setpoint', [(c, f'q_sp_{c}') for c in 'wxyz'])
    table('rate_setpoint', [(c, f'rate_sp_{c}') for c in 'xyz'])
    table('torque_setpoint', [(c, f'torque_sp_{c}') for c in 'xyz'])
    if 'thrust_sp' in columns:
        table('thrust_setpoint', [('x', '{ value = 0.0 }'), ('y', '{ value = 0.0 }'),
                                  ('z', '{ field = "thrust_sp", scale = -1.0 }')])
    table('battery', [('voltage', 'battery_v'), ('current', 'battery_a')])
    lines.extend(['[[motor]]', 'pattern = "motor_{n}"', ''])
    if 'rpm_1' in columns:
        lines.extend(['[[rotor_speed]]', 'pattern = { field = "rpm_{n}", scale = '
                      f'{1.0 / RPM_PER_RAD_S!r} }}   # rpm -> rad/s', ''])
    return '\n'.join(lines)


def write_tabular(path: Path | str, streams: Streams, *, n_motors: int) -> tuple[Path, Path]:
    """Write the CSV and `<stem>.mapping.toml` beside it; return both paths."""
    path = Path(path)
    table = streams_table(streams, n_motors=n_motors)
    table.to_csv(path, index=False, float_format='%.9g')
    mapping = path.with_name(f'{path.stem}.mapping.toml')
    mapping.write_text(mapping_toml(list(table.columns), n_motors=n_motors))
    return path, mapping
