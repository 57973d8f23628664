"""ULog definitions: field types, format messages, and the flattened layout of a logged topic.

The layout follows pyulog exactly (the reference): nested types are flattened as
`outer.inner`, arrays as `name[i]`, trailing `_padding` fields are dropped from the record (a
data message longer than the record is corrupt), `bool` and `char` decode as int8.
"""

from __future__ import annotations

import struct
from typing import Final

import numpy as np

# type name -> (struct code, size [bytes], numpy dtype)
TYPES: Final[dict[str, tuple[str, int, type]]] = {
    'int8_t': ('b', 1, np.int8), 'uint8_t': ('B', 1, np.uint8),
    'int16_t': ('h', 2, np.int16), 'uint16_t': ('H', 2, np.uint16),
    'int32_t': ('i', 4, np.int32), 'uint32_t': ('I', 4, np.uint32),
    'int64_t': ('q', 8, np.int64), 'uint64_t': ('Q', 8, np.uint64),
    'float': ('f', 4, np.float32), 'double': ('d', 8, np.float64),
    'bool': ('?', 1, np.int8), 'char': ('c', 1, np.int8),
}
_STRUCTS: Final = {name: struct.Struct('<' + code) for name, (code, _, _) in TYPES.items()}
_NBYTES: Final = {name: size for name, (_, size, _) in TYPES.items()}
_DTYPES: Final = {name: np.dtype(kind).newbyteorder('<') for name, (_, _, kind) in TYPES.items()}
MAX_ARRAY: Final = 0xFFFF  # larger array sizes are corrupt (as pyulog)
MAX_FIELDS: Final = 1 << 16  # a flattened topic with more fields is corrupt (nesting bombs)

Field = tuple[str, int, str]  # (type name, array size (0: scalar), field name)


class FormatError(ValueError):
    """A format or subscription message that cannot be laid out."""


def text(raw: bytes) -> str:
    """Decode a ULog string (UTF-8, undecodable bytes dropped, as pyulog)."""
    return raw.decode('utf-8', 'ignore')


_PARSED: dict[bytes, tuple[str, tuple[Field, ...]]] = {}  # format payload -> parse_format
_PARSED_MAX: Final = 8192  # entries kept (a process reading logs of many firmware versions)


def parse_format(payload: bytes) -> tuple[str, list[Field]]:
    """Parse a FORMAT message 'name:type field;type[n] field;...' (each distinct payload once
    per process: a log's formats are those of its firmware, shared by its other logs)."""
    known = _PARSED.get(payload)
    if known is not None:
        return known[0], list(known[1])
    name, fields = _parse_format(payload)
    if len(_PARSED) >= _PARSED_MAX:
        _PARSED.clear()
    _PARSED[bytes(payload)] = (name, tuple(fields))
    return name, fields


def _parse_format(payload: bytes) -> tuple[str, list[Field]]:
    name, _, body = text(payload).partition(':')
    fields = []
    for item in body.split(';'):
        if not item:
            continue
        parts = item.split(' ')
        type_str, field_name = parts[0], parts[1]  # IndexError: corrupt
        a_pos = type_str.find('[')
        if a_pos == -1:
            fields.append((type_str, 0, field_name))
            continue
        size = int(type_str[a_pos + 1:type_str.find(']')])
        if size < 0 or size > MAX_ARRAY:
            msg = f'invalid array size {size}'
            raise FormatError(msg)
        fields.append((type_str[:a_pos], size, field_name))
    return name, fields


class Layout:
    """The record of one logged topic: its size and time base at once, its fields on first use.

    Attributes:
        name: The topic's format name.
        max_size: Record size = largest accepted payload [bytes] (trailing padding dropped, as
            pyulog: longer payloads are corrupt).
        timestamp_offset: Byte offset of the uint64 'timestamp' field, or -1 if there is none.
        names: Flattened field names, in record order (built on first use).
        types: ULog type name per field (built on first use).
        dtype: Packed little-endian numpy dtype of one record (built on first use).
    """

    __slots__ = ('_fields', '_formats', 'max_size', 'name', 'timestamp_offset')

    def __init__(self, name: str, formats: dict[str, list[Field]], max_size: int,
                 timestamp_offset: int,
                 fields: tuple[tuple[str, ...], tuple[str, ...], np.dtype] | None = None) -> None:
        self.name, self._formats = name, formats
        self.max_size, self.timestamp_offset = max_size, timestamp_offset
        self._fields = fields

    @property
    def names(self) -> tuple[str, ...]:
        return self._built()[0]

    @property
    def types(self) -> tuple[str, ...]:
        return self._built()[1]

    @property
    def dtype(self) -> np.dtype:
        return self._built()[2]

    def _built(self) -> tuple[tuple[str, ...], tuple[str, ...], np.dtype]:
        if self._fields is None:
            self._fields = _flattened(self.name, self._formats)[:3]
        return self._fields


_INDICES: Final = tuple(f'[{i}]' for i in range(256))  # array element suffixes


def _indices(size: int) -> tuple[str, ...] | list[str]:
    """'[0]', '[1]', ... '[size - 1]' (the common sizes formatted once)."""
    return _INDICES[:size] if size <= len(_INDICES) else [f'[{i}]' for i in range(size)]


_SURE_DEPTH: Final = 32  # nesting levels a sure shape may have


def layout(name: str, formats: dict[str, list[Field]],
           shape: tuple[int, int] | None = None) -> Layout:
    """Lay out topic `name` (nested types, arrays flattened). With its `shape` (record size,
    timestamp offset: `record_shapes`, given only where flattening surely succeeds) the field
    names and dtype are built on first use; without, the topic is flattened at once.

    Raises:
        KeyError: a format is missing.
        FormatError: the type nests itself, or the record is absurdly large, or names repeat.
    """
    if shape is not None:
        return Layout(name, formats, shape[0], shape[1])
    names, types, dtype, max_size, ts_offset = _flattened(name, formats)
    return Layout(name, formats, max_size, ts_offset, (names, types, dtype))


def _flattened(name: str, formats: dict[str, list[Field]]
               ) -> tuple[tuple[str, ...], tuple[str, ...], np.dtype, int, int]:
    """Flatten topic `name`: (names, types, dtype, max_size, timestamp_offset).

    Raises:
        KeyError: a format is missing.
        FormatError: the type nests itself, or the record is absurdly large, or names repeat.
    """
    names: list[str] = []
    types: list[str] = []

    def flatten(prefix: str, type_name: str, stack: tuple[str, ...]) -> None:
        if type_name in stack:
            msg = f'format {type_name} contains itself'
            raise FormatError(msg)
        for type_fmt, size, field in formats[type_name]:
            if len(names) > MAX_FIELDS:
                msg = f'topic {name} flattens to more than {MAX_FIELDS} fields'
                raise FormatError(msg)
            if type_fmt in TYPES:
                if size > 0:
                    base = prefix + field
                    names.extend([base + i for i in _indices(size)])
                    types.extend([type_fmt] * size)
                else:
                    names.append(prefix + field)
                    types.append(type_fmt)
            elif size > 0:
                for i in _indices(size):
                    flatten(f'{prefix}{field}{i}.', type_fmt, (*stack, type_name))
            else:
                flatten(f'{prefix}{field}.', type_fmt, (*stack, type_name))

    flatten('', name, ())
    while names and names[-1].startswith('_padding'):
        names.pop()
        types.pop()
    sizes = [_NBYTES[t] for t in types]
    max_size = sum(sizes)  # as pyulog: longer payloads are corrupt
    ts_offset = -1
    if 'timestamp' in names:
        i = names.index('timestamp')
        if types[i] == 'uint64_t':  # pyulog reads 8 bytes there; only a uint64 is a time base
            ts_offset = sum(sizes[:i])
    try:  # (the dict form builds 3-4x faster than a list of tuples)
        dtype = np.dtype({'names': names, 'formats': [_DTYPES[t] for t in types]})
    except ValueError as err:  # repeated field names
        raise FormatError(str(err)) from err
    return tuple(names), tuple(types), dtype, max_size, ts_offset


def record_shapes(formats: dict[str, list[Field]]
                  ) -> tuple[set[int], dict[str, tuple[int, int]]]:
    """Record sizes [bytes] of every format laid out as a topic (`layout(...).max_size`), and
    the (size, timestamp offset) of those whose flattening surely succeeds (`layout`'s shape).

    The sizes cover the formats that can be laid out (others cannot be subscribed); cheap: no
    field names, and a superset where `layout` would refuse a record for its field count or
    repeated names. A shape is sure where every nested format exists and none nests itself,
    field names are distinct, non-empty and free of '.' and '[' (so flattened names cannot
    repeat) and the field count is far from the limit; the other formats are flattened when
    subscribed, failing there as they would.
    """
    nbytes = dict(_NBYTES)  # type -> record bytes
    count = dict.fromkeys(TYPES, 1)  # type -> flattened fields
    unsure: set[str] = set()  # nested formats that cannot vouch for their flattening
    height = dict.fromkeys(TYPES, 0)  # type -> nesting levels below it

    def odd(fields: list[Field]) -> bool:
        names = [f for _, _, f in fields]
        joined = ';'.join(names)
        return (len(set(names)) != len(names) or '.' in joined or '[' in joined
                or '' in names)

    def measure(type_name: str, stack: tuple[str, ...]) -> None:
        if type_name in stack:
            raise FormatError(type_name)
        c = b = h = 0
        fields = formats[type_name]
        bad = odd(fields)
        for t, n, _ in fields:
            if t not in nbytes:
                measure(t, (*stack, type_name))
            bad = bad or t in unsure
            c, b, h = c + (n or 1) * count[t], b + (n or 1) * nbytes[t], max(h, height[t] + 1)
        count[type_name], nbytes[type_name], height[type_name] = c, b, h
        if bad or h >= _SURE_DEPTH:  # (deeper: flattening could overflow the stack)
            unsure.add(type_name)

    sizes, shapes = set(), {}
    for name, fields in formats.items():
        try:
            size, fields_n, ts_offset, bad = 0, 0, -1, odd(fields)
            for t, n, f in fields:
                if t not in nbytes:
                    measure(t, (name,))
                if f == 'timestamp' and not n:  # (a sure shape has one such field at most)
                    ts_offset = size if t == 'uint64_t' else -1
                size += (n or 1) * nbytes[t]
                fields_n += (n or 1) * count[t]
                bad = bad or t in unsure
        except (KeyError, FormatError, RecursionError):
            continue
        for t, n, f in reversed(fields):  # trailing padding (and empty types) are not kept
            if not (f.startswith('_padding') or not count[t]):
                break
            size -= (n or 1) * nbytes[t]
        sizes.add(size)
        if not bad and fields_n <= MAX_FIELDS // 2:
            shapes[name] = (size, ts_offset)
    return sizes, shapes


def parse_info(payload: bytes) -> tuple[str, str, object]:
    """Parse an INFO/PARAMETER payload: key length, 'type key', value. Returns (type, key, value).

    Strings decode as str, basic types as Python numbers, other types stay bytes (as pyulog).
    """
    key_len = payload[0]
    type_key = text(payload[1:1 + key_len]).split(' ')
    type_str, key = type_key[0], type_key[1]
    raw = payload[1 + key_len:]
    if type_str.startswith('char['):
        return type_str, key, text(raw)
    if type_str in TYPES:
        (value,) = _STRUCTS[type_str].unpack(raw)
        return type_str, key, value
    return type_str, key, bytes(raw)
