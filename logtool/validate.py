"""Validation at the boundary: numeric CLI options, gains files and output paths.

Every check raises ConfigError (exit 2 in the CLI) with one line naming the option or file,
the key and the allowed range, before any work starts. Commands call `check_options(locals())`
first thing: only the options listed in OPTIONS are checked, others pass through.
"""

from __future__ import annotations

import math
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Final

from logtool.errors import ConfigError

# option -> (low, high, unit, low excluded); ranges are what a flight-log tool can act on.
OPTIONS: Final[dict[str, tuple[float, float, str, bool]]] = {
    'mass': (1e-3, 500.0, 'kg', False),
    'arm_length': (0.01, 20.0, 'm', False),
    'duration': (0.0, 3600.0, 's', True),
    'seed': (0.0, 2.0**32 - 1, '', False),
    'ctrl_rate': (0.0, 10_000.0, 'Hz', True),
    'imu_rate': (0.0, 10_000.0, 'Hz', True),
    'esc_rate': (0.0, 10_000.0, 'Hz', True),
    'log_rate': (0.0, 10_000.0, 'Hz', True),
    'slow_log_rate': (0.0, 10_000.0, 'Hz', True),
    'est_rate': (0.0, 10_000.0, 'Hz', True),
    'battery_rate': (0.0, 10_000.0, 'Hz', True),
    'imu_sample_rate': (0.0, 100_000.0, 'Hz', True),
    'esc_delay': (0.0, 1.0, 's', False),
    'motor_delay': (0.0, 1.0, 's', False),
    'esc_quantum': (0.0, 1000.0, 'rpm', False),
    'turbulence': (0.0, 30.0, 'm/s', False),
    'turbulence_tau': (0.0, 3600.0, 's', True),
    'added_mass': (0.0, 100.0, 'kg', False),
    'vibration': (0.0, 50.0, 'g', False),
    'vibration_gyro': (0.0, 100.0, 'rad/s', False),
    'accel_range': (0.0, 1000.0, 'g', True),
    'battery_r': (0.0, 10.0, 'ohm', False),
    'rotor_inertia': (0.0, 1.0, 'kg m^2', False),
    'thr_mdl_fac': (0.0, 1.0, '', False),
    'ct_spread': (0.0, 0.5, '', False),
    'blades': (1.0, 8.0, '', False),
    'gravity': (9.7, 9.9, 'm/s^2', False),
}
# options given as "a,b,c" text -> largest magnitude allowed per component
VECTORS: Final[dict[str, tuple[float, str]]] = {
    'wind': (50.0, 'm/s'), 'cg_offset': (1.0, 'm'),
}
# gains-file keys that are not gains, and what they take
_GAIN_TEXT: Final = {'integrator': ('logged', 'replay'), 'airframe': None}
_GAIN_NUMBERS: Final = {'max_duration': (0.0, 86_400.0, 's'), 'ctrl_rate_hz': (0.0, 10_000.0, 'Hz'),
                        'seed': (0.0, 2.0**32 - 1, '')}


def flag(name: str) -> str:
    """The command-line spelling of a parameter name: ctrl_rate -> --ctrl-rate."""
    return '--' + name.replace('_', '-')


def _range(lo: float, hi: float, unit: str, lo_open: bool) -> str:
    return f'{"(" if lo_open else "["}{lo:g}, {hi:g}]' + (f' {unit}' if unit else '')


def check_number(value: Any, where: str, lo: float, hi: float, unit: str = '',
                 *, lo_open: bool = False) -> float:
    """A finite number within [lo, hi] (lo excluded if lo_open), else one ConfigError."""
    ok = not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)
    if not ok or value > hi or value < lo or (lo_open and value == lo):
        msg = f'{where} = {value!r} is outside the allowed range {_range(lo, hi, unit, lo_open)}'
        raise ConfigError(msg)
    return float(value)


def check_vector(text: str, where: str, limit: float, unit: str) -> tuple[float, float, float]:
    """Three comma-separated finite numbers, each within +-limit."""
    try:
        values = tuple(float(v) for v in str(text).split(','))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) and abs(v) <= limit for v in values):
        msg = (f'{where} = {text!r}: expected three comma-separated finite numbers within '
               f'[-{limit:g}, {limit:g}] {unit}')
        raise ConfigError(msg)
    return values  # type: ignore[return-value]


def check_options(options: Mapping[str, Any]) -> None:
    """Check a command's options (its `locals()` at entry) against OPTIONS and VECTORS."""
    for name, value in options.items():
        if value is None:
            continue
        if name in OPTIONS:
            lo, hi, unit, lo_open = OPTIONS[name]
            check_number(value, flag(name), lo, hi, unit, lo_open=lo_open)
        elif name in VECTORS and isinstance(value, str):
            check_vector(value, flag(name), *VECTORS[name])


def check_gains(data: Mapping[str, Any], path: Path) -> None:
    """Every gain in a gains TOML is a finite number (or a list of them): a typo must not
    fall back silently to the autopilot's built-in value."""
    for key, value in data.items():
        where = f'{path}: {key}'
        if key in _GAIN_TEXT:
            allowed = _GAIN_TEXT[key]
            if not isinstance(value, str) or (allowed and value not in allowed):
                what = ' or '.join(repr(a) for a in allowed) if allowed else 'text'
                msg = f'{where} = {value!r}: expected {what}'
                raise ConfigError(msg)
        elif key == 'disturbances':
            if not isinstance(value, Mapping):
                msg = f'{where}: expected a table of numbers'
                raise ConfigError(msg)
            for sub, v in value.items():
                _gain_value(v, f'{where}.{sub}')
        elif key in _GAIN_NUMBERS:
            lo, hi, unit = _GAIN_NUMBERS[key]
            check_number(value, where, lo, hi, unit, lo_open=key != 'seed')
        else:
            _gain_value(value, where)


def _gain_value(value: Any, where: str) -> None:
    values = value if isinstance(value, list) else [value]
    if not values or not all(not isinstance(v, bool) and isinstance(v, int | float)
                             and math.isfinite(v) for v in values):
        msg = (f'{where} = {value!r}: a gain must be a finite number (or a list of them); '
               'it would otherwise fall back silently to the built-in value')
        raise ConfigError(msg)


def check_output(path: Path, *, folder: bool = False, need_parent: bool = True) -> None:
    """An output path logtool may write: its folder exists (if `need_parent`), and it is not
    a special file (a FIFO or device would block or swallow the output), nor a file where a
    folder goes."""
    parent = path.parent
    if need_parent and not parent.is_dir():
        msg = f'{path}: the folder {parent} does not exist'
        raise ConfigError(msg)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return
    except OSError as err:
        msg = f'{path}: cannot write there ({err.strerror})'
        raise ConfigError(msg) from None
    if folder and not stat.S_ISDIR(mode):
        msg = f'{path}: exists and is not a folder (CSV export writes one file per channel into it)'
        raise ConfigError(msg)
    if not folder and not stat.S_ISREG(mode):
        kind = 'a folder' if stat.S_ISDIR(mode) else 'a special file (FIFO, device or socket)'
        msg = f'{path}: is {kind}, not a file logtool can write'
        raise ConfigError(msg)


@contextmanager
def staged_outputs(target: Path) -> Iterator[Path]:
    """Write outputs under a temporary folder beside `target`, then move them into place.

    Yields the path to write instead of `target`; every file written into its folder moves to
    `target`'s folder when the block succeeds (os.replace: each file appears whole), and
    nothing is left behind when it fails.
    """
    check_output(target)
    tmp = Path(tempfile.mkdtemp(prefix=f'.{target.name}.', dir=target.parent))
    try:
        yield tmp / target.name
        for item in sorted(tmp.iterdir(), key=lambda p: p.name == target.name):
            os.replace(item, target.parent / item.name)  # the log last: it names the set
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
