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


class _Unsure(Exception):
    """The quick measure of a format cannot vouch that flattening it succeeds."""


_SURE_DEPTH: Final = 32  # nesting depth the quick measure vouches for (cycles go deeper)


def layout(name: str, formats: dict[str, list[Field]],
           measured: dict[str, tuple[int, int]] | None = None) -> Layout:
    """Lay out topic `name` (nested types, arrays flattened): its size and timestamp offset now,
    from sizes measured per format (`measured`: type -> (bytes, fields), kept by the caller
    across topics), and its field names and dtype on first use. Where the quick measure cannot
    vouch for the flattening (odd field names, deep nesting, a missing format, a huge record),
    the topic is flattened at once, so that the same formats fail here as before.

    Raises:
        KeyError: a format is missing.
        FormatError: the type nests itself, or the record is absurdly large, or names repeat.
    """
    try:
        return _quick(name, formats, {} if measured is None else measured)
    except _Unsure:
        names, types, dtype, max_size, ts_offset = _flattened(name, formats)
        return Layout(name, formats, max_size, ts_offset, (names, types, dtype))


def _quick(name: str, formats: dict[str, list[Field]],
           measured: dict[str, tuple[int, int]]) -> Layout:
    fields = formats.get(name)
    if fields is None:
        raise _Unsure
    _measure(name, formats, measured, 0)  # all nested formats sure
    size, offsets, ts_offset = 0, [], -1
    for type_fmt, n, field in fields:
        offsets.append(size)
        if field == 'timestamp' and not n:
            ts_offset = size if type_fmt == 'uint64_t' else -1
        size += (n or 1) * (_NBYTES[type_fmt] if type_fmt in TYPES else measured[type_fmt][0])
    for (type_fmt, _, field), offset in zip(reversed(fields), reversed(offsets), strict=True):
        # trailing padding (and fields of empty types) are not kept
        if not (field.startswith('_padding')
                or (type_fmt not in TYPES and not measured[type_fmt][1])):
            break
        size = offset
    return Layout(name, formats, size, ts_offset)


def _measure(type_name: str, formats: dict[str, list[Field]],
             measured: dict[str, tuple[int, int]], depth: int) -> tuple[int, int]:
    """(bytes, flattened fields) of a format, when its flattening surely succeeds: every
    nested format exists, nesting is shallow, field names are distinct, non-empty and have no
    '.' or '[' (so flattened names cannot repeat), and the field count is far from the limit."""
    known = measured.get(type_name)
    if known is not None:
        return known
    fields = formats.get(type_name)
    if fields is None or depth > _SURE_DEPTH:
        raise _Unsure
    names = {field for _, _, field in fields}
    if len(names) != len(fields) or any(not f or '.' in f or '[' in f for f in names):
        raise _Unsure
    nbytes = count = 0
    for type_fmt, n, _ in fields:
        if type_fmt in TYPES:
            b, c = _NBYTES[type_fmt], 1
        else:
            b, c = _measure(type_fmt, formats, measured, depth + 1)
        nbytes, count = nbytes + (n or 1) * b, count + (n or 1) * c
    if count > MAX_FIELDS // 2:
        raise _Unsure
    measured[type_name] = (nbytes, count)
    return nbytes, count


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
                    names.extend([f'{prefix}{field}[{i}]' for i in range(size)])
                    types.extend([type_fmt] * size)
                else:
                    names.append(prefix + field)
                    types.append(type_fmt)
            elif size > 0:
                for i in range(size):
                    flatten(f'{prefix}{field}[{i}].', type_fmt, (*stack, type_name))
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


def record_sizes(formats: dict[str, list[Field]]) -> set[int]:
    """Record sizes [bytes] of every format laid out as a topic (`layout(...).max_size`), for
    the formats that can be laid out (others cannot be subscribed); cheap: no field names, and
    a superset where `layout` would refuse a record for its field count."""
    nbytes = dict(_NBYTES)  # type -> record bytes
    count = dict.fromkeys(TYPES, 1)  # type -> flattened fields

    def measure(type_name: str, stack: tuple[str, ...]) -> None:
        if type_name in stack:
            raise FormatError(type_name)
        c = b = 0
        for t, n, _ in formats[type_name]:
            if t not in nbytes:
                measure(t, (*stack, type_name))
            c, b = c + (n or 1) * count[t], b + (n or 1) * nbytes[t]
        count[type_name], nbytes[type_name] = c, b

    sizes = set()
    for name, fields in formats.items():
        try:
            size = 0
            for t, n, _ in fields:
                if t not in nbytes:
                    measure(t, (name,))
                size += (n or 1) * nbytes[t]
        except (KeyError, FormatError, RecursionError):
            continue
        for t, n, f in reversed(fields):  # trailing padding (and empty types) are not kept
            if not (f.startswith('_padding') or not count[t]):
                break
            size -= (n or 1) * nbytes[t]
        sizes.add(size)
    return sizes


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
