"""Custom CSV/Parquet logs -> FlightLog, with a TOML mapping file naming time and channels.

The mapping file (default `<log>.mapping.toml` beside the log) uses the schema of
logtool/io/mapping.py plus a `[time]` table and an optional `[meta]` table::

    [time]
    column = "timestamp"
    unit = "us"                 # s, ms, us or ns
    [meta]                      # all optional
    autopilot = "px4"
    vehicle = "quadrotor"
    sitl = true
    n_motors = 4
    pwm_min = 1000              # for normalize = "pwm"
    pwm_max = 2000
    [[gyro]]
    x = "ang_vel_x"             # topic defaults to the table itself
    y = { field = "gyro_y_deg", scale = 0.017453292519943295 }
    z = "ang_vel_z"

Without a mapping file the table is still imported as one topic with a guessed time column.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, ClassVar, Final

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from logtool.errors import CorruptLogError, ImportIssue, MappingError
from logtool.io.mapping import build_channels, load_mapping_file, parse_mapping
from logtool.io.protocol import LogFormat
from logtool.model import FlightLog, SourceInfo
from logtool.model.pwm import PwmRange

PARQUET_MAGIC: Final = b'PAR1'
SUFFIXES: Final = {'.csv', '.parquet', '.pq'}
TIME_UNITS: Final = {'s': 1.0, 'ms': 1e-3, 'us': 1e-6, 'ns': 1e-9}
_TIME_NAMES: Final = re.compile(r'^(t|time|timestamp|time_?(s|sec|ms|us|usec|ns)|'
                                r'time\[(s|ms|us|ns)\]|timestamp_?(s|ms|us|ns))$', re.IGNORECASE)
_META_KEYS: Final = {'autopilot', 'vehicle', 'sitl', 'n_motors', 'pwm_min', 'pwm_max'}


class TabularReader:
    """Read CSV or Parquet logs of any in-house logger through a mapping file."""

    format: ClassVar[LogFormat] = LogFormat.TABULAR

    @staticmethod
    def sniff(path: Path, head: bytes) -> bool:
        """Recognise Parquet by magic bytes, CSV by extension and a printable first line."""
        if head.startswith(PARQUET_MAGIC):
            return True
        if path.suffix.lower() != '.csv' or not head:
            return False
        first = head.split(b'\n', 1)[0]
        return b',' in first and all(32 <= c < 127 or c in b'\t\r' for c in first)

    def read(self, path: Path, *, mapping: Path | None = None) -> FlightLog:
        """Read the table, convert its time column and build the mapped canonical channels."""
        mapping_path = mapping or _default_mapping(path)
        config = load_mapping_file(mapping_path) if mapping_path else {}
        issues: list[ImportIssue] = []
        table = _read_table(path, issues)
        if table.empty or not len(table.columns):
            raise CorruptLogError(path, 'the table has no rows')
        t, time_col = _time_axis(table, config.get('time'), path, mapping_path, issues)
        frame = table.drop(columns=[time_col] if time_col else [])
        frame.index = pd.Index(t, name='t')
        bad = ~np.isfinite(t)
        if bad.any():
            issues.append(ImportIssue('corrupt', f'{int(bad.sum())} rows whose {time_col!r} cell '
                                      'is not a number were dropped'))
            frame = frame[~bad]
        if not frame.index.is_monotonic_increasing:
            issues.append(ImportIssue('time_jump', 'time is not monotonic; rows sorted by time'))
            frame = frame.sort_index(kind='stable')
        topic = path.stem
        topics = {topic: frame}
        meta = _check_meta(config.get('meta', {}), mapping_path)
        channel_tables = {k: v for k, v in config.items() if k not in {'time', 'meta'}}
        for sources in channel_tables.values():
            for src in sources if isinstance(sources, list) else [sources]:
                if isinstance(src, dict):
                    src.setdefault('topic', topic)
        parsed = parse_mapping(channel_tables, origin=str(mapping_path))
        _check_fields(parsed, frame, mapping_path)
        pwm = PwmRange(np.array([float(meta.get('pwm_min', 1000))]),
                       np.array([float(meta.get('pwm_max', 2000))]))
        channels = build_channels(topics, parsed, n_motors=meta.get('n_motors'), pwm=pwm)
        source = SourceInfo(format=self.format.value, path=str(path),
                            autopilot=meta.get('autopilot'), vehicle=meta.get('vehicle'),
                            sitl=meta.get('sitl'))
        return FlightLog(source=source, topics=topics, channels=channels, issues=tuple(issues),
                         metadata={'mapping': str(mapping_path) if mapping_path else None})


def _default_mapping(path: Path) -> Path | None:
    candidate = path.with_name(f'{path.stem}.mapping.toml')
    return candidate if candidate.exists() else None


def _read_table(path: Path, issues: list[ImportIssue]) -> pd.DataFrame:
    if path.suffix.lower() in {'.parquet', '.pq'} or path.read_bytes()[:4] == PARQUET_MAGIC:
        try:
            return pq.read_table(path).to_pandas()
        except (pa.ArrowException, OSError) as err:
            raise CorruptLogError(path, f'not a readable Parquet file ({err})') from err
    raw = path.read_bytes()
    if not raw.endswith(b'\n'):
        issues.append(ImportIssue('truncated', 'the file does not end with a newline; '
                                  'the last (partial) row was dropped'))
        raw = raw[:raw.rfind(b'\n') + 1]
    try:
        table = pd.read_csv(pd.io.common.BytesIO(raw), on_bad_lines='skip',
                            encoding_errors='replace', low_memory=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise CorruptLogError(path, f'not a readable CSV table ({err})') from err
    lines = raw.count(b'\n') - 1
    if lines > len(table):
        issues.append(ImportIssue('corrupt', f'{lines - len(table)} malformed rows were skipped'))
    return table.loc[:, [c for c in table.columns if not str(c).startswith('Unnamed: ')]]


def _time_axis(table: pd.DataFrame, time_cfg: Any, path: Path, mapping_path: Path | None,
               issues: list[ImportIssue]) -> tuple[np.ndarray, str | None]:
    """Return time [s from the first row] and the time column's name."""
    if time_cfg is not None:
        if not isinstance(time_cfg, dict) or not isinstance(time_cfg.get('column'), str):
            msg = f'{mapping_path}: [time] needs column = "..." and unit = "s|ms|us|ns"'
            raise MappingError(msg)
        col, unit = time_cfg['column'], time_cfg.get('unit', 's')
        if set(time_cfg) - {'column', 'unit'}:
            msg = (f'{mapping_path}: [time] takes column and unit, got '
                   f'{sorted(set(time_cfg) - {"column", "unit"})}')
            raise MappingError(msg)
        if not isinstance(unit, str) or unit not in TIME_UNITS:
            msg = f'{mapping_path}: [time] unit must be one of {sorted(TIME_UNITS)}, got {unit!r}'
            raise MappingError(msg)
        if col not in table.columns:
            msg = f'{mapping_path}: time column {col!r} is not in {path.name}'
            raise MappingError(msg)
        scale = TIME_UNITS[unit]
    else:
        col = next((c for c in table.columns if _TIME_NAMES.match(str(c))), None)
        if col is None:
            issues.append(ImportIssue('no_time', 'no time column and no mapping file: t is the '
                                      'row number, not seconds'))
            return np.arange(len(table), dtype=np.float64), None
        numbers = pd.to_numeric(table[col], errors='coerce').to_numpy(np.float64)
        scale = _guess_scale(str(col), numbers[np.isfinite(numbers)])
        issues.append(ImportIssue('time_unit', f'no mapping file: time from column {col!r} '
                                  f'taken as {_unit_name(scale)}'))
    raw = pd.to_numeric(table[col], errors='coerce').to_numpy(np.float64)
    if not np.isfinite(raw).any():
        raise CorruptLogError(path, f'time column {col!r} holds no numbers')
    return (raw - np.nanmin(raw)) * scale, str(col)


def _check_meta(meta: Any, mapping_path: Path | None) -> dict[str, Any]:
    """Validate [meta]: one MappingError naming the file, key and what it allows."""
    if not isinstance(meta, dict) or set(meta) - _META_KEYS:
        msg = f'{mapping_path}: [meta] takes only {sorted(_META_KEYS)}'
        raise MappingError(msg)
    for key in ('autopilot', 'vehicle'):
        if key in meta and not isinstance(meta[key], str):
            msg = f'{mapping_path}: [meta] {key} must be text, got {meta[key]!r}'
            raise MappingError(msg)
    if 'sitl' in meta and not isinstance(meta['sitl'], bool):
        msg = f'{mapping_path}: [meta] sitl must be true or false, got {meta["sitl"]!r}'
        raise MappingError(msg)
    n = meta.get('n_motors')
    if n is not None and (isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 16):
        msg = f'{mapping_path}: [meta] n_motors must be a whole number 1..16, got {n!r}'
        raise MappingError(msg)
    for key in ('pwm_min', 'pwm_max'):
        v = meta.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)
                              or not 0.0 <= v <= 5000.0):
            msg = f'{mapping_path}: [meta] {key} must be a number 0..5000 [us], got {v!r}'
            raise MappingError(msg)
    if not meta.get('pwm_min', 1000) < meta.get('pwm_max', 2000):
        msg = f'{mapping_path}: [meta] pwm_min must be below pwm_max'
        raise MappingError(msg)
    return meta


def _guess_scale(name: str, values: np.ndarray) -> float:
    """Pick the time unit from the name's suffix, else the first giving steps of 0.1 ms..1 s."""
    for unit, scale in (('ns', 1e-9), ('us', 1e-6), ('usec', 1e-6), ('ms', 1e-3)):
        if name.lower().endswith((unit, f'[{unit}]')):
            return scale
    step = np.nanmedian(np.diff(values)) if len(values) > 1 else 1.0
    for scale in (1.0, 1e-3, 1e-6, 1e-9):
        if 1e-4 <= step * scale <= 1.0:
            return scale
    return 1.0


def _unit_name(scale: float) -> str:
    return next(name for name, s in TIME_UNITS.items() if s == scale)


def _check_fields(parsed: dict[str, Any], frame: pd.DataFrame, mapping_path: Path | None) -> None:
    """Name mapped fields missing from the table: a typo must not silently drop a channel."""
    for channel, sources in parsed.items():
        for src in sources:
            missing = [r.field for r in src.columns.values()
                       if r.value is None and r.field not in frame.columns]
            if missing:
                msg = (f'{mapping_path}: [[{channel}]] names columns not in the table: {missing}; '
                       f'columns are {list(frame.columns)}')
                raise MappingError(msg)
