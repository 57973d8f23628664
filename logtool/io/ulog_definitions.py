"""The definitions section of a ULog file (formats, info, parameters, flag bits), and the info
and parameter messages met later in the data section: `UlogFile`'s parsing of them, as pyulog.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Final

import numpy as np

from logtool.io.ulog_format import TYPES, parse_format, parse_info

MAX_PLAUSIBLE: Final = 10000  # pyulog: an unknown message larger than this is corruption
HEADER: Final = struct.Struct('<HB')  # message size, type
_BATCH: Final = 16  # parameter messages in a row parsed at once (fewer: one by one)
_DEFINITION_TYPES: Final = frozenset(b'IMFPQB')
_DATA_SECTION_START: Final = frozenset(b'ALC')
_PARAM_TYPES: Final = {name: struct.Struct('<' + code).unpack  # PX4 parameters: int32, float
                       for name, (code, _, _) in TYPES.items() if name in ('int32_t', 'float')}


class UnknownIncompatibleFlagError(Exception):
    """The log sets an incompatible flag this decoder does not know."""


class Definitions:
    """Parsing of definition, info and parameter messages (a base of `UlogFile`, whose
    attributes these methods fill)."""

    _raw: bytes
    _buf: memoryview
    start_timestamp: int
    compat_flags: list[int]
    incompat_flags: list[int]
    appended_offsets: list[int]
    info: dict[str, object]
    info_types: dict[str, str]
    info_multiple: dict[str, list[list[object]]]
    initial_parameters: dict[str, int | float]
    default_parameters: dict[int, dict[str, int | float]]
    formats: dict[str, list]
    _format_payloads: list[bytes]  # the FORMAT messages in file order (they define `formats`)
    _events: list[tuple[int, str, object]]

    # records a damaged message at byte offset (what, text); UlogFile defines it
    _corrupt: Callable[[int, str], None]

    def _read_definitions(self, pos: int) -> int:
        """Parse the definitions section; return the offset of the first data-section message."""
        raw, n = self._raw, len(self._buf)
        header = HEADER.unpack_from
        run: list[int] = []  # offsets of the parameter messages met since the last other one
        while pos + 3 <= n:
            size, typ = header(raw, pos)
            end = pos + 3 + size
            if end > n:
                end = n
            if typ == 80:  # 'P' (hundreds, back to back): parsed together before the next
                run.append(pos)
                pos = end
                continue
            if run:
                self._parameters(run)
                run = []
            if typ in _DATA_SECTION_START:
                return pos
            payload = raw[pos + 3:end]
            try:
                if typ in _DEFINITION_TYPES:
                    self._definition(typ, payload, pos)
                elif typ == 0 or size == 0 or size > MAX_PLAUSIBLE:
                    self._corrupt(pos, 'corrupt message header in the definitions')
                    end = pos + 1  # advance one byte and try again (as pyulog)
            except (IndexError, ValueError, KeyError, OverflowError, struct.error):
                self._corrupt(pos, 'undecodable definition message')
            pos = end
        if run:
            self._parameters(run)
        return pos

    def _parameters(self, run: list[int]) -> None:
        """Parse the initial-parameter messages at offsets `run` (increasing), in file order.

        The common case (an int32_t or float value of 4 bytes) is read for all at once: the
        keys decoded together, the values through one int32 and one float32 view; any other
        message the slow way, in its place (the same values, order and damage records).
        """
        raw, n, params = self._raw, len(self._buf), self.initial_parameters
        fast: list[tuple[str, int | float] | None] = [None] * len(run)
        if len(run) >= _BATCH:
            arr = np.frombuffer(self._buf, dtype=np.uint8)
            at = np.array(run, dtype=np.int64)
            end = np.minimum(at + 3 + (arr[at].astype(np.int64) | arr[at + 1].astype(np.int64)
                                       << 8), n)
            key_len = arr[np.minimum(at + 3, n - 1)].astype(np.int64)
            key_end = at + 4 + key_len
            ok = (end > at + 3) & (end - key_end == 4)
            idx = np.flatnonzero(ok)
            value_at = key_end[idx]
            values = np.ndarray((max(n - 3, 0),), dtype=np.dtype((np.void, 4)), buffer=self._buf,
                                strides=(1,))[value_at] if len(idx) else np.zeros(0, 'V4')
            ints = values.view('<i4').ravel().tolist()
            floats = values.view('<f4').ravel().tolist()
            starts = (at[idx] + 4).tolist()
            keys = b'\n'.join([raw[a:b] for a, b in zip(starts, value_at.tolist(), strict=True)]
                              ).decode('utf-8', 'ignore').split('\n')
            if len(keys) == len(idx):  # (else a key holds a newline: all the slow way)
                for i, type_key, iv, fv in zip(idx.tolist(), keys, ints, floats, strict=True):
                    type_str, _, rest = type_key.partition(' ')
                    if _ and (type_str == 'int32_t' or type_str == 'float'):
                        fast[i] = (rest.split(' ', 1)[0], iv if type_str == 'int32_t' else fv)
        for pos, got in zip(run, fast, strict=True):
            if got is not None:
                params[got[0]] = got[1]
                continue
            payload = raw[pos + 3:min(pos + 3 + (raw[pos] | raw[pos + 1] << 8), n)]
            try:  # as _info
                key_len = payload[0]
                parts = payload[1:1 + key_len].decode('utf-8', 'ignore').split(' ')
                unpack = _PARAM_TYPES.get(parts[0])
                params[parts[1]] = (unpack(payload[1 + key_len:])[0] if unpack
                                    else parse_info(payload)[2])
            except (IndexError, ValueError, KeyError, OverflowError, struct.error):
                self._corrupt(pos, 'undecodable definition message')

    def _definition(self, typ: int, payload: bytes, pos: int) -> None:
        if typ == 70:  # 'F'
            payload = bytes(payload)  # (hashable: a bytearray file's slices are not)
            name, fields = parse_format(payload)
            self.formats[name] = fields
            self._format_payloads.append(payload)
        elif typ == 66:  # 'B'
            # (pyulog only prints a warning when it is not the first message)
            offsets = list(struct.unpack_from('<3Q', payload, 16))  # short: corrupt, as pyulog
            while offsets and offsets[-1] == 0:
                offsets.pop()
            self.compat_flags = list(payload[0:8])
            self.incompat_flags = list(payload[8:16])
            self.appended_offsets = offsets
            if self.incompat_flags[0] & ~1 or any(self.incompat_flags[1:]):
                msg = 'unknown incompatible flag set: the log cannot be parsed'
                raise UnknownIncompatibleFlagError(msg)
        else:
            self._info(typ, payload, self.start_timestamp, in_data=False)

    def _info(self, typ: int, payload: bytes, stamp: int, *, in_data: bool) -> None:
        if typ == 73:  # 'I'
            type_str, key, value = parse_info(payload)
            self.info[key] = value
            self.info_types[key] = type_str
        elif typ == 77:  # 'M' (hundreds: console output, perf counters): strings inline
            key_len = payload[1]
            type_key = payload[2:2 + key_len].decode('utf-8', 'ignore').split(' ')
            key = type_key[1]  # IndexError: corrupt (as parse_info)
            value = (payload[2 + key_len:].decode('utf-8', 'ignore')
                     if type_key[0].startswith('char[') else parse_info(payload[1:])[2])
            lists = self.info_multiple.get(key)
            if lists is None:
                self.info_multiple[key] = [[value]]
            elif payload[0]:  # continued
                lists[-1].append(value)
            else:
                lists.append([value])
        elif typ == 80:  # 'P' (hundreds per log): the common numeric case inline
            key_len = payload[0]
            parts = payload[1:1 + key_len].decode('utf-8', 'ignore').split(' ')
            key, unpack = parts[1], _PARAM_TYPES.get(parts[0])  # IndexError: corrupt
            value = unpack(payload[1 + key_len:])[0] if unpack else parse_info(payload)[2]
            if in_data:
                self._events.append((stamp, key, value))  # stamp: the message's offset
            else:
                self.initial_parameters[key] = value
        elif typ == 81:  # 'Q'
            bits = payload[0]
            _, key, value = parse_info(payload[1:])
            for bit in range(8):
                if bits >> bit & 1:
                    self.default_parameters.setdefault(bit, {})[key] = value
