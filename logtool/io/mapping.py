"""Mapping tables: which source topic fields feed which canonical channel, with what scale.

A mapping is data (TOML), one table per format in logtool/io/mappings/, and the same schema is
the user's mapping file for CSV/Parquet logs. Each canonical channel lists candidate sources; the
first whose topic and fields are present wins::

    [[gyro]]
    topic = "vehicle_angular_velocity"
    x = "xyz[0]"
    y = "xyz[1]"
    z = { field = "xyz[2]", scale = 1.0, offset = 0.0 }

    [[motor]]                       # numbered channel: m1..mN
    topic = "actuator_outputs"
    pattern = "output[{i}]"         # {i} counts from 0, {n} from 1
    normalize = "pwm"               # PWM [us] -> [0, 1] with the log's PWM range
    time = "timestamp_sample"       # optional: a column [s] to use instead of the index
    prefer = "rate"                 # optional: among candidates saying so, the fastest wins

    [[velocity]]
    topic = "vehicle_local_position"
    x = "vx"
    y = "vy"
    z = "vz"
    valid = { x = "v_xy_valid", y = "v_xy_valid", z = "v_z_valid" }   # optional flags

value = raw * scale + offset, then `normalize`. Fields named in a source must all exist, except
the `valid` flags: where a column's flag field is in the topic, the samples it marks 0 (the
autopilot's own "not valid") become NaN; a topic without the flag (older firmware) is used as
it is.
A constant column is `{ value = 0.0 }`; `{ value = nan }` marks a column the log does not have.
"""

from __future__ import annotations

import string
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from logtool.errors import MappingError
from logtool.model.channels import (
    CHANNELS,
    NO_DATA_WHEN_ZERO,
    RawChannel,
    channel_arrays,
    channel_block,
    numbered,
)
from logtool.model.frames import euler_to_quat, quat_normalize, quat_to_euler
from logtool.model.pwm import PwmRange
from logtool.model.timebase import sample_rate
from logtool.model.topics import Topics

if TYPE_CHECKING:
    import pandas as pd

    Channel = RawChannel | pd.DataFrame
_SOURCE_KEYS = {'topic', 'pattern', 'normalize', 'time', 'count', 'scale', 'offset', 'prefer',
                'valid'}


@dataclass(frozen=True, slots=True)
class ColumnRule:
    """One canonical column: raw field value * scale + offset."""

    field: str
    scale: float = 1.0
    offset: float = 0.0
    value: float | None = None  # a constant column, e.g. x = y = 0 thrust of a multirotor


@dataclass(frozen=True, slots=True)
class ChannelSource:
    """One candidate source of a canonical channel."""

    topic: str
    columns: Mapping[str, ColumnRule] = field(default_factory=dict)
    pattern: ColumnRule | None = None
    normalize: str | None = None
    time: str | None = None
    count: int | None = None
    prefer_rate: bool = False
    valid: Mapping[str, str] = field(default_factory=dict)  # column -> flag field (0: invalid)


Mapping_ = dict[str, list[ChannelSource]]


def parse_mapping(data: Mapping[str, Any], *, origin: str) -> Mapping_:
    """Validate a mapping table (parsed TOML) and return channel -> candidate sources."""
    out: Mapping_ = {}
    for channel, sources in data.items():
        if channel not in CHANNELS or channel == 'mode':
            if channel in {'time', 'meta'}:
                continue
            msg = f'{origin}: unknown canonical channel [{channel}]; known: {", ".join(CHANNELS)}'
            raise MappingError(msg)
        if isinstance(sources, dict):
            sources = [sources]
        if not isinstance(sources, list):
            msg = f'{origin}: [{channel}] must be a table or [[{channel}]] tables, got {sources!r}'
            raise MappingError(msg)
        out[channel] = [_parse_source(channel, s, origin=origin) for s in sources]
    return out


def _number(value: Any, where: str) -> float:
    """A finite TOML number (not a bool), else one MappingError naming the key."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        msg = f'{where}: expected a finite number, got {value!r}'
        raise MappingError(msg)
    return float(value)


def _pattern(value: Any, where: str) -> None:
    """A numbered-column pattern must be text using only {i} (from 0) and/or {n} (from 1)."""
    text = value if isinstance(value, str) else value.get('field') if isinstance(value, dict) \
        else None
    if not isinstance(text, str):
        return  # _rule names the wrong type
    try:
        fields = [(f, spec, conv) for _, f, spec, conv in string.Formatter().parse(text)
                  if f is not None]
    except ValueError as err:
        msg = f'{where}: {text!r} is not a pattern ({err}); use {{i}} (from 0) or {{n}} (from 1)'
        raise MappingError(msg) from None
    if not fields or any(f not in {'i', 'n'} or spec or conv for f, spec, conv in fields):
        msg = (f'{where}: {text!r} must number its columns with {{i}} (from 0) or {{n}} '
               '(from 1) and nothing else')
        raise MappingError(msg)


def _rule(value: Any, *, where: str, scale: float = 1.0, offset: float = 0.0) -> ColumnRule:
    if isinstance(value, str):
        return ColumnRule(value, scale, offset)
    if isinstance(value, dict) and set(value) == {'value'}:
        v = value['value']
        if isinstance(v, float) and np.isnan(v):  # `value = nan`: a column the log lacks
            return ColumnRule('', value=v)
        return ColumnRule('', value=_number(v, f'{where}.value'))
    if isinstance(value, dict) and isinstance(value.get('field'), str):
        extra = set(value) - {'field', 'scale', 'offset'}
        if extra:
            msg = f'{where}: unknown keys {sorted(extra)}; allowed: field, scale, offset'
            raise MappingError(msg)
        return ColumnRule(value['field'], _number(value.get('scale', scale), f'{where}.scale'),
                          _number(value.get('offset', offset), f'{where}.offset'))
    msg = (f'{where}: expected a field name, {{ field = ..., scale = ... }} or {{ value = ... }}, '
           f'got {value!r}')
    raise MappingError(msg)


def _parse_source(channel: str, src: Any, *, origin: str) -> ChannelSource:
    where = f'{origin}: [[{channel}]]'
    if not isinstance(src, dict) or not isinstance(src.get('topic'), str):
        msg = f'{where} needs topic = "..."'
        raise MappingError(msg)
    spec = CHANNELS[channel]
    scale = _number(src.get('scale', 1.0), f'{where}.scale')
    offset = _number(src.get('offset', 0.0), f'{where}.offset')
    for key in ('time', 'normalize', 'prefer'):
        if src.get(key) is not None and not isinstance(src[key], str):
            msg = f'{where}.{key}: expected text, got {src[key]!r}'
            raise MappingError(msg)
    count = src.get('count')
    if count is not None and (isinstance(count, bool) or not isinstance(count, int)
                              or not 1 <= count <= 64):
        msg = f'{where}.count: expected a whole number 1..64, got {count!r}'
        raise MappingError(msg)
    columns = {k: _rule(v, where=f'{where}.{k}', scale=scale, offset=offset)
               for k, v in src.items() if k not in _SOURCE_KEYS}
    if spec.columns:
        bad = set(columns) - set(spec.columns)
        if bad:
            msg = f'{where}: unknown columns {sorted(bad)}; {channel} has {spec.columns}'
            raise MappingError(msg)
        if channel in {'attitude', 'attitude_setpoint'} and set(columns) != set(spec.columns):
            msg = f'{where}: a quaternion needs all of w, x, y, z'
            raise MappingError(msg)
    pattern = None
    if 'pattern' in src:
        _pattern(src['pattern'], f'{where}.pattern')
        pattern = _rule(src['pattern'], where=f'{where}.pattern', scale=scale, offset=offset)
    elif not spec.columns:
        bad = [k for k in columns if k not in numbered(spec.prefix, len(columns))]
        if bad:
            msg = (f'{where}: numbered channel {channel} takes pattern or '
                   f'{spec.prefix}1..N, got {bad}')
            raise MappingError(msg)
    normalize = src.get('normalize')
    if normalize not in {None, 'pwm', 'rc'}:
        msg = f"{where}: normalize must be 'pwm' or 'rc', got {normalize!r}"
        raise MappingError(msg)
    prefer = src.get('prefer')
    if prefer not in {None, 'rate'}:
        msg = f"{where}: prefer must be 'rate', got {prefer!r}"
        raise MappingError(msg)
    valid = src.get('valid', {})
    if not isinstance(valid, dict) or not all(isinstance(v, str) for v in valid.values()):
        msg = f'{where}.valid: expected {{ COLUMN = "flag field", ... }}, got {valid!r}'
        raise MappingError(msg)
    if set(valid) - set(columns):
        msg = (f'{where}.valid: columns {sorted(set(valid) - set(columns))} are not columns of '
               f'this source ({sorted(columns)})')
        raise MappingError(msg)
    return ChannelSource(src['topic'], columns, pattern, normalize, src.get('time'),
                         src.get('count'), prefer == 'rate', valid)


@cache
def builtin_mapping(name: str) -> Mapping_:
    """Return a packaged mapping table, e.g. 'ulog' -> logtool/io/mappings/ulog.toml."""
    # the package's own data file, read directly (importlib.resources costs the CLI start-up
    # tempfile, zipfile and threading)
    text = (Path(__file__).with_name('mappings') / f'{name}.toml').read_text(encoding='utf-8')
    return parse_mapping(tomllib.loads(text), origin=f'mappings/{name}.toml')


def load_mapping_file(path: Path) -> dict[str, Any]:
    """Read a user's mapping TOML, naming the file in any error."""
    try:
        return tomllib.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        msg = f'{path}: cannot read mapping file: {err}'
        raise MappingError(msg) from err


def build_channels(topics: Mapping[str, pd.DataFrame], mapping: Mapping_, *,
                   n_motors: int | None = None, pwm: PwmRange | None = None,
                   raw: bool = False) -> dict[str, Channel]:
    """Build canonical channels from source topics with a mapping table.

    Args:
        topics: Source topics indexed by 't' [s].
        mapping: Channel -> candidate sources (from `parse_mapping` / `builtin_mapping`).
        n_motors: Number of motors, to cut numbered motor channels; None keeps all found.
        pwm: PWM range for sources with normalize = 'pwm'.
        raw: Return RawChannel (numpy arrays: no DataFrame is built) instead of frames.

    Returns:
        Canonical channel name -> frame, then completed with derived channels (Euler angles
        from quaternions and back).
    """
    if not isinstance(topics, Topics):
        topics = Topics(frames=topics)
    channels: dict[str, Channel] = {}
    for name, sources in mapping.items():
        for src in sources:
            if src.topic not in topics or len(topics.times(src.topic)) == 0:
                continue
            built = _build_one(name, topics, src, n_motors=n_motors, pwm=pwm)
            if built is None or not len(built):
                continue
            if not src.prefer_rate:
                channels[name] = built
                break
            # prefer = "rate": of the candidates that say so, keep the fastest stream
            if name not in channels or _rate(built) > _rate(channels[name]):
                channels[name] = built
    channels = complete_channels(channels)
    return channels if raw else {k: v.frame() for k, v in channels.items()}


def _build_one(name: str, topics: Topics, src: ChannelSource, *, n_motors: int | None,
               pwm: PwmRange | None) -> RawChannel | None:
    spec = CHANNELS[name]
    available = topics.arrays(src.topic)
    if src.time is not None and src.time not in available:
        return None
    t = (np.asarray(available[src.time]).astype(np.float64) if src.time
         else topics.times(src.topic))
    rules: dict[str, ColumnRule] = dict(src.columns)
    if src.pattern is not None:
        limit = src.count or (n_motors if spec.prefix == 'm' else None) or 64
        for label, rule in _numbered_rules(src.pattern, spec.prefix, limit):
            if rule.field not in available:
                break
            rules[label] = rule
    if not rules or any(r.value is None and r.field not in available for r in rules.values()):
        return None
    if spec.prefix == 'm' and n_motors is not None:
        rules = {k: rules[k] for k in numbered('m', n_motors) if k in rules}
    if src.normalize == 'pwm' and pwm is None and any(r.value is None for r in rules.values()):
        return None
    output = {k: i for i, k in enumerate(rules)}  # the output number of 'pwm' ranges
    if spec.columns:
        rules = {c: rules[c] for c in spec.columns if c in rules}
        if len(rules) != len(spec.columns):
            return None
    # the columns side by side, scaled and normalised at once: raw * scale + offset
    block = np.empty((len(t), len(rules)))
    listed = list(rules.values())
    fields = [j for j, r in enumerate(listed) if r.value is None]
    for j in fields:
        raw = np.asarray(available[listed[j].field])
        block[:, j] = raw if raw.dtype.kind in 'biuf' else _as_float(raw)
    part = block if len(fields) == len(rules) else block[:, fields]
    rule_of = [listed[j] for j in fields]
    scale = np.array([r.scale for r in rule_of])
    if (scale != 1.0).any():
        part *= scale
    part += np.array([r.offset for r in rule_of])
    if src.normalize == 'pwm':
        labels = list(rules)
        for k, j in enumerate(fields):
            part[:, k] = pwm.normalize(part[:, k], output[labels[j]])
    elif src.normalize == 'rc':
        with np.errstate(invalid='ignore'):
            part = np.where(part > 0, np.clip((part - 1500.0) / 500.0, -1.0, 1.0), np.nan)
    if part is not block and len(fields) == len(listed):
        block = part
    elif part is not block:
        block[:, fields] = part
    for j, rule in enumerate(listed):
        if rule.value is not None:
            block[:, j] = rule.value
    for j, label in enumerate(rules):
        flag = src.valid.get(label)
        if flag is not None and flag in available:
            block[np.asarray(available[flag]) == 0, j] = np.nan
    zero = NO_DATA_WHEN_ZERO.get(name)
    if zero:   # a row whose `zero` columns are all exactly 0 holds no data
        cols = [list(rules).index(c) for c in zero]
        block[np.all(block[:, cols] == 0, axis=1)] = np.nan
    if not np.isfinite(block).any():
        return None  # a channel that is all NaN is absent, not present
    if name in {'attitude', 'attitude_setpoint'}:
        block = quat_normalize(block)
    return channel_block(name, t, block, tuple(rules))


@cache
def _numbered_rules(pattern: ColumnRule, prefix: str, limit: int
                    ) -> tuple[tuple[str, ColumnRule], ...]:
    """The columns a pattern names, (prefix1, rule of {i} = 0), (prefix2, ...), ... (once per
    process: a mapping's sources are fixed)."""
    return tuple((f'{prefix}{i + 1}', ColumnRule(pattern.field.format(i=i, n=i + 1),
                                                 pattern.scale, pattern.offset))
                 for i in range(limit))


def _rate(channel: Channel) -> float:
    t = channel.t if isinstance(channel, RawChannel) else channel.index.to_numpy()
    return float(np.nan_to_num(sample_rate(t)))


def _arrays(channel: Channel, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(t, the columns `names` side by side) of a RawChannel or a frame."""
    if isinstance(channel, RawChannel):
        return channel.t, channel.select(labels=names).values
    return channel.index.to_numpy(), channel[list(names)].to_numpy()


def _as_float(values: np.ndarray) -> np.ndarray:
    """Return values as float64; text that is not a number becomes NaN."""
    if values.dtype.kind in 'biuf':
        return values.astype(np.float64)
    import pandas as pd

    return pd.to_numeric(pd.Series(values), errors='coerce').to_numpy(np.float64)


def complete_channels(channels: dict[str, Channel]) -> dict[str, Channel]:
    """Derive Euler angles from quaternions, or quaternions from Euler angles, if one is absent
    (as a RawChannel from a RawChannel, a frame from a frame)."""
    for quat, euler in (('attitude', 'euler'), ('attitude_setpoint', 'euler_setpoint')):
        if quat in channels and euler not in channels:
            t, q = _arrays(channels[quat], ('w', 'x', 'y', 'z'))
            built = channel_arrays(euler, t, dict(zip(('roll', 'pitch', 'yaw'),
                                                      quat_to_euler(q).T, strict=True)))
            channels[euler] = built if isinstance(channels[quat], RawChannel) else built.frame()
        elif euler in channels and quat not in channels:
            t, e = _arrays(channels[euler], ('roll', 'pitch', 'yaw'))
            q = euler_to_quat(e[:, 0], e[:, 1], e[:, 2])
            built = channel_arrays(quat, t, dict(zip('wxyz', q.T, strict=True)))
            channels[quat] = built if isinstance(channels[euler], RawChannel) else built.frame()
    return channels
