"""ROS messages -> numpy columns, decoded per topic from raw ROS1 or CDR bytes.

A topic's messages are grouped by byte length; within a group one message is walked against
its definition to find every field's byte offset, and the messages whose length prefixes
(strings, sequences) match that walk share its layout. Each field is then read for the whole
group with one numpy view, so no per-message Python objects are built. Messages that do not
fit their definition are counted as bad, never guessed.

Columns are named like ULog fields: nested fields joined with '.', array elements as
'name[i]' (e.g. 'pose.position.x', 'orientation_covariance[0]', 'esc[2].esc_rpm').
builtin_interfaces Time fields become int64 nanoseconds (listed in `Decoded.stamps`; the
reader turns them into seconds from the bag start), Duration fields seconds.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cache, lru_cache
from importlib import resources
from typing import Final

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, TypesysError, get_types_from_idl, get_types_from_msg
from rosbags.typesys import get_typestore as _get_typestore

from logtool.errors import LogtoolError

TIME: Final = 'builtin_interfaces/msg/Time'
DURATION: Final = 'builtin_interfaces/msg/Duration'
MAX_ARRAY_COLUMNS: Final = 64  # longer arrays (images, point clouds, maps) are not columns
_SIZES: Final = {'bool': 1, 'byte': 1, 'char': 1, 'int8': 1, 'uint8': 1, 'int16': 2,
                 'uint16': 2, 'int32': 4, 'uint32': 4, 'int64': 8, 'uint64': 8, 'float32': 4,
                 'float64': 8, 'float128': 16}
# numpy type codes matching rosbags' deserialiser (byte is signed, char unsigned).
_CODES: Final = {'bool': '?', 'byte': 'i1', 'char': 'u1', 'int8': 'i1', 'uint8': 'u1',
                 'int16': 'i2', 'uint16': 'u2', 'int32': 'i4', 'uint32': 'u4', 'int64': 'i8',
                 'uint64': 'u8', 'float32': 'f4', 'float64': 'f8'}

Typesdict = dict[str, tuple[list, list]]


class LayoutError(LogtoolError):
    """A message's bytes do not fit its definition.

    Attributes:
        checks: The (offset, length prefix) pairs read before the misfit; every message with
            the same length and the same prefixes misfits the same way.
    """

    def __init__(self, msg: str, checks: Sequence[tuple[int, int]] = ()) -> None:
        super().__init__(msg)
        self.checks = list(checks)


@dataclass(frozen=True, slots=True)
class _Leaf:
    name: str
    offset: int  # byte offset in the raw message
    kind: str  # a base type, 'string', 'time' or 'duration'
    count: int = -1  # -1 scalar, else number of array elements
    nbytes: int = 0  # string length [bytes]
    key: tuple[int, ...] = ()  # field and element indices along the path: definition order


@dataclass(slots=True)
class _Walk:
    """Byte layout of one message: its leaves, and the length prefixes that fixed it."""

    raw: bytes
    types: Typesdict
    cdr: bool
    pos: int = 0
    leaves: list[_Leaf] = field(default_factory=list)
    checks: list[tuple[int, int]] = field(default_factory=list)  # (offset, uint32 value)
    order: str = '<'
    path: list[int] = field(default_factory=list)

    def align(self, size: int) -> None:
        if self.cdr:  # CDR aligns to the element size, counted after the 4-byte header
            self.pos = 4 + (self.pos - 4 + size - 1) // size * size

    def need(self, nbytes: int) -> None:
        if nbytes < 0 or self.pos + nbytes > len(self.raw):
            msg = f'field at byte {self.pos} needs {nbytes} bytes, message has {len(self.raw)}'
            raise LayoutError(msg)

    def length(self) -> int:
        self.align(4)
        self.need(4)
        value = int.from_bytes(self.raw[self.pos:self.pos + 4], 'little' if self.order == '<'
                               else 'big')
        self.checks.append((self.pos, value))
        self.pos += 4
        return value

    def message(self, msgtype: str, prefix: str, emit: bool) -> None:
        try:
            fields = self.types[msgtype][1]
        except KeyError:
            msg = f'no definition for {msgtype}'
            raise LayoutError(msg) from None
        for i, (name, desc) in enumerate(fields):
            self.path.append(i)
            self.field(prefix + name, desc, emit)
            self.path.pop()

    def field(self, name: str, desc: tuple, emit: bool) -> None:
        node, arg = desc
        if node == Nodetype.BASE:
            self.base(name, arg[0], emit)
        elif node == Nodetype.NAME:
            if arg in (TIME, DURATION):
                self.align(4)
                self.need(8)
                if emit:
                    self.leaves.append(_Leaf(name, self.pos, 'time' if arg == TIME else
                                             'duration', key=tuple(self.path)))
                self.pos += 8
            else:
                self.message(arg, name + '.', emit)
        else:
            sub, count = arg
            if node == Nodetype.SEQUENCE:
                count = self.length()
                minimum = _SIZES.get(sub[1][0], 4) if sub[0] == Nodetype.BASE else 1
                self.need(count * minimum)  # a garbage count must not drive a long loop
            self.array(name, sub, count, emit and count <= MAX_ARRAY_COLUMNS)

    def base(self, name: str, kind: str, emit: bool) -> None:
        if kind == 'string':
            size = self.length()
            self.need(size)
            if self.cdr and size < 1:
                msg = f'CDR string at byte {self.pos} has no terminator'
                raise LayoutError(msg)
            if emit:
                self.leaves.append(_Leaf(name, self.pos, 'string', nbytes=size - self.cdr,
                                         key=tuple(self.path)))
            self.pos += size
            return
        if kind not in _SIZES:
            msg = f'unsupported field type {kind}'
            raise LayoutError(msg)
        self.align(min(_SIZES[kind], 8))
        self.need(_SIZES[kind])
        if emit and kind in _CODES:
            self.leaves.append(_Leaf(name, self.pos, kind, key=tuple(self.path)))
        self.pos += _SIZES[kind]

    def array(self, name: str, sub: tuple, count: int, emit: bool) -> None:
        if sub[0] == Nodetype.BASE and sub[1][0] in _CODES:
            kind = sub[1][0]
            if count:
                self.align(_SIZES[kind])
            self.need(count * _SIZES[kind])
            if emit:
                self.leaves.append(_Leaf(name, self.pos, kind, count=count, key=tuple(self.path)))
            self.pos += count * _SIZES[kind]
            return
        for i in range(count):
            self.path.append(i)
            self.field(f'{name}[{i}]', sub, emit)
            self.path.pop()


def layout(raw: bytes, msgtype: str, types: Typesdict, *, cdr: bool
           ) -> tuple[list[_Leaf], list[tuple[int, int]]]:
    """Walk one message and return its leaves and the length prefixes that fixed them.

    Raises:
        LayoutError: the bytes do not fit the definition (the checks so far are in `.checks`).
    """
    walk = _Walk(raw, types, cdr)
    if cdr:
        walk.need(4)
        if raw[0] != 0 or raw[1] not in (0, 1):
            msg = 'unsupported CDR encapsulation'
            raise LayoutError(msg)
        walk.order, walk.pos = '<' if raw[1] else '>', 4
    try:
        walk.message(msgtype, '', True)
    except LayoutError as err:
        raise LayoutError(str(err), walk.checks) from None
    slack = len(raw) - walk.pos
    if slack < 0 or slack > (3 if cdr else 0):  # CDR may pad the end to 4 bytes
        msg = f'{msgtype} ends at byte {walk.pos} but the message has {len(raw)} bytes'
        raise LayoutError(msg, walk.checks)
    return walk.leaves, walk.checks


@dataclass(frozen=True, slots=True)
class Decoded:
    """One topic's columns.

    Attributes:
        columns: Column name -> values, shape (n_good,) each.
        good: Which input messages were decoded, shape (n,).
        stamps: Names of Time columns (int64 ns; 0 means unset).
        error: Why the first bad message did not decode ('' when none was bad).
    """

    columns: dict[str, np.ndarray]
    good: np.ndarray
    stamps: tuple[str, ...]
    error: str = ''


def decode(raws: Sequence[bytes], msgtype: str, types: Typesdict, *, cdr: bool) -> Decoded:
    """Decode all messages of one topic into columns (see the module docstring)."""
    n = len(raws)
    lengths = np.fromiter(map(len, raws), dtype=np.int64, count=n)
    good = np.zeros(n, dtype=bool)
    parts: list[tuple[np.ndarray, dict[str, np.ndarray]]] = []
    stamps: dict[str, None] = {}
    keys: dict[str, tuple[int, ...]] = {}
    error = ''
    for size in np.unique(lengths):
        rows = np.flatnonzero(lengths == size)
        mat = np.frombuffer(b''.join([raws[i] for i in rows]), dtype=np.uint8).reshape(
            len(rows), int(size))
        left = np.arange(len(rows))
        while left.size:
            sample = raws[rows[left[0]]]
            try:
                leaves, checks = layout(sample, msgtype, types, cdr=cdr)
            except LayoutError as err:
                leaves, checks = None, err.checks
                error = error or str(err)
            same = _matching(mat, left, checks, cdr=cdr)
            if leaves is not None:
                sel = rows[left[same]]
                good[sel] = True
                parts.append((sel, _extract(mat[left[same]], leaves, sample, cdr, stamps,
                                            keys)))
            left = left[~same]
    return Decoded(_merge(parts, good, keys), good, tuple(stamps), error)


def _matching(mat: np.ndarray, left: np.ndarray, checks: list[tuple[int, int]], *, cdr: bool
              ) -> np.ndarray:
    """Rows of `mat[left]` with the same length prefixes (and CDR header) as the first."""
    same = np.ones(left.size, dtype=bool)
    sub = mat[left]
    if cdr and sub.shape[1] >= 2:
        same &= (sub[:, 0] == sub[0, 0]) & (sub[:, 1] == sub[0, 1])
    for offset, _ in checks:
        same &= (sub[:, offset:offset + 4] == sub[0, offset:offset + 4]).all(axis=1)
    same[0] = True
    return same


def _extract(mat: np.ndarray, leaves: list[_Leaf], sample: bytes, cdr: bool,
             stamps: dict[str, None], keys: dict[str, tuple[int, ...]]
             ) -> dict[str, np.ndarray]:
    order = '>' if cdr and sample[1] == 0 else '<'
    out: dict[str, np.ndarray] = {}
    for leaf in leaves:
        if leaf.count < 0 or leaf.kind not in _CODES:
            keys.setdefault(leaf.name, leaf.key)
        else:
            for i in range(leaf.count):
                keys.setdefault(f'{leaf.name}[{i}]', (*leaf.key, i))
    k = mat.shape[0]
    for leaf in leaves:
        if leaf.kind == 'string':
            if leaf.nbytes == 0:
                out[leaf.name] = np.full(k, '', dtype=object)
                continue
            raw = np.ascontiguousarray(mat[:, leaf.offset:leaf.offset + leaf.nbytes])
            text = np.char.decode(raw.view(f'S{leaf.nbytes}').ravel(), 'utf-8', 'replace')
            out[leaf.name] = text.astype(object)
        elif leaf.kind in ('time', 'duration'):
            raw = np.ascontiguousarray(mat[:, leaf.offset:leaf.offset + 8])
            sec = raw[:, :4].copy().view(order + 'i4')[:, 0].astype(np.int64)
            nsec = raw[:, 4:].copy().view(order + 'u4')[:, 0].astype(np.int64)
            if leaf.kind == 'time':
                out[leaf.name] = sec * 1_000_000_000 + nsec
                stamps[leaf.name] = None
            else:
                out[leaf.name] = sec + nsec * 1e-9
        else:
            code = _CODES[leaf.kind]
            dtype = np.dtype(code if code in ('?', 'i1', 'u1') else order + code)
            count = max(leaf.count, 1)
            raw = np.ascontiguousarray(mat[:, leaf.offset:leaf.offset + count * dtype.itemsize])
            if code == '?':
                values = raw != 0  # any non-zero byte is True, as for rosbags
            else:
                values = raw.view(dtype)
                if not dtype.isnative:
                    values = values.astype(dtype.newbyteorder('='))
            if leaf.count < 0:
                out[leaf.name] = values[:, 0]
            else:
                for i in range(leaf.count):
                    out[f'{leaf.name}[{i}]'] = values[:, i]
    return out


def _merge(parts: list[tuple[np.ndarray, dict[str, np.ndarray]]], good: np.ndarray,
           keys: dict[str, tuple[int, ...]]) -> dict[str, np.ndarray]:
    """Join the groups' rows in message order and their columns in definition order.

    A column some groups lack (a shorter array) is NaN there (None for text).
    """
    if len(parts) == 1 and good.all():
        return parts[0][1]
    position = np.cumsum(good) - 1  # input index -> output row
    n = int(good.sum())
    out: dict[str, np.ndarray] = {}
    for name in sorted(keys, key=keys.__getitem__):
        have = [cols[name] for _, cols in parts if name in cols]
        complete = len(have) == len(parts)
        dtypes = {v.dtype for v in have}
        if len(dtypes) == 1 and complete:
            column = np.empty(n, dtype=have[0].dtype)
        elif all(v.dtype == object for v in have):
            column = np.full(n, None, dtype=object)
        else:
            column = np.full(n, np.nan)
        for sel, cols in parts:
            if name in cols:
                column[position[sel]] = cols[name]
        out[name] = column
    return out


# -- message definitions -------------------------------------------------------------------

def parse_definition(text: str, msgtype: str, encoding: str = 'msg') -> Typesdict:
    """Parse a message definition (.msg text with 'MSG:' sections, or IDL) into types.

    Raises:
        LayoutError: the text is not a definition rosbags can parse.
    """
    return dict(_parse_cached(text, msgtype, encoding))


@lru_cache(maxsize=512)
def _parse_cached(text: str, msgtype: str, encoding: str) -> tuple[tuple[str, tuple], ...]:
    """Parse once per distinct definition: bags of one robot repeat the same texts."""
    try:
        if encoding == 'idl':
            sep = '=' * 80 + '\n'
            types: Typesdict = {}
            blocks = text.split(sep)[1:] if text.startswith(f'{sep}IDL: ') else [text]
            for block in blocks:
                types.update(get_types_from_idl(block.split('\n', 1)[1]
                                                if block.startswith('IDL: ') else block))
            return tuple(types.items())
        return tuple(get_types_from_msg(text, msgtype).items())
    except (TypesysError, ValueError, IndexError, KeyError, AssertionError, RecursionError) as err:
        msg = f'cannot parse the definition of {msgtype}: {err}'
        raise LayoutError(msg) from err


@cache
def _shipped_files() -> dict[str, str]:
    """msgtype -> text of the definitions in logtool/io/msgdefs/ (named pkg__Name.msg)."""
    folder = resources.files('logtool.io').joinpath('msgdefs')
    out = {}
    for entry in folder.iterdir():
        if entry.name.endswith('.msg') and '__' in entry.name:
            pkg, name = entry.name[:-4].split('__', 1)
            out[f'{pkg}/msg/{name}'] = entry.read_text()
    return out


@cache
def _shipped(msgtype: str) -> tuple[tuple[str, tuple[list, list]], ...]:
    text = _shipped_files().get(msgtype)
    return () if text is None else tuple(parse_definition(text, msgtype).items())


@cache
def _standard_types(ros1: bool) -> Typesdict:
    """ROS1 Noetic or ROS2 Humble standard types (loaded on first need: it takes ~0.1 s)."""
    return dict(_get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE).fielddefs)


def complete_types(needed: Iterable[str], known: Typesdict, *, ros1: bool = False) -> Typesdict:
    """Add definitions for `needed` types and their dependencies that `known` lacks.

    Sources, in order: the file's own definitions (`known`), logtool/io/msgdefs/, then the
    standard types of ROS1 Noetic (`ros1`, where std_msgs/Header has a seq) or ROS2 Humble.
    Types found nowhere stay missing (see `missing_types`).
    """
    types = dict(known)
    todo = [t for t in needed if t not in types]
    while todo:
        name = todo.pop()
        if name in types or name in (TIME, DURATION):
            continue
        found = dict(_shipped(name))
        if not found and name in _standard_types(ros1):
            found = {name: _standard_types(ros1)[name]}
        for key, value in found.items():
            types.setdefault(key, value)
        if name in types:
            todo.extend(_dependencies(types[name][1]))
    return types


def missing_types(msgtype: str, types: Typesdict) -> list[str]:
    """Return the types `msgtype` needs (itself included) that `types` does not define."""
    missing, seen, todo = [], set(), [msgtype]
    while todo:
        name = todo.pop()
        if name in seen or name in (TIME, DURATION):
            continue
        seen.add(name)
        if name not in types:
            missing.append(name)
            continue
        todo.extend(_dependencies(types[name][1]))
    return missing


def _dependencies(fields: list) -> list[str]:
    out = []
    for _, (node, arg) in fields:
        sub = arg[0] if node in (Nodetype.ARRAY, Nodetype.SEQUENCE) else (node, arg)
        if sub[0] == Nodetype.NAME:
            out.append(sub[1])
    return out
