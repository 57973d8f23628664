"""ArduPilot DataFlash text logs (.log: `FMT, 128, 89, FMT, BBnNZ, ...` then `IMU, 12345, ...`).

Lines are split the way pymavlink's DFReader_text splits them (on ', ', or on ',' when the file
has no 'FMT, '); a line whose type has no FMT yet or that has too few fields is skipped. Values
are written already scaled, so no format multiplier is applied. Fields are cut out of the file
with numpy (one gather per column) and parsed column-wise; FMT lines, a few hundred, are parsed
one by one.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar, Final

import numpy as np

from logtool.errors import CorruptLogError, ImportIssue
from logtool.io.ardupilot import FLOAT_CODES, FORMAT_DTYPES, INTEGER_CODES, STRING_CODES, DfFormat
from logtool.io.dataflash import DecodedType, assemble
from logtool.io.protocol import LogFormat
from logtool.model import FlightLog

_WHITESPACE: Final = np.array([9, 10, 11, 12, 13, 28, 29, 30, 31, 32], dtype=np.uint8)
_FMT_COLUMNS: Final = ('Type', 'Length', 'Name', 'Format', 'Columns')
_MAX_TOKEN: Final = 16
_MAX_FIELD: Final = 512  # bytes kept of one field (DataFlash text is at most 64 characters)


class DataflashTextReader:
    """Read DataFlash text dumps (Mission Planner / MAVProxy style .log files)."""

    format: ClassVar[LogFormat] = LogFormat.DATAFLASH_TEXT

    @staticmethod
    def sniff(path: Path, head: bytes) -> bool:
        """Recognise a first line starting with 'FMT,'."""
        del path
        return head.startswith(b'FMT,')

    def read(self, path: Path, *, mapping: Path | None = None) -> FlightLog:
        """Decode a text log; skipped lines and a cut-off last line become ImportIssues.

        Raises:
            CorruptLogError: the file has no FMT line.
        """
        data = path.read_bytes()
        lines = _Lines.split(data, path)
        decoded, issues = _decode(lines, path)
        return assemble(path, self.format, decoded, lines.count, issues, mapping=mapping)


class _Lines:
    """Line and field boundaries of a text log (byte offsets into `arr`)."""

    def __init__(self, arr: np.ndarray, start: np.ndarray, end: np.ndarray,
                 delims: np.ndarray, dlen: int, cut: bool) -> None:
        self.arr, self.start, self.end, self.delims, self.dlen, self.cut = (
            arr, start, end, delims, dlen, cut)
        first = np.searchsorted(delims, start)
        last = np.searchsorted(delims, end - dlen + 1)
        self.first_delim = first
        self.n_elements = np.where(end > start, last - first + 1, 0)
        self.count = len(start)

    @classmethod
    def split(cls, data: bytes, path: Path) -> _Lines:
        """Find lines (rstripped, as pymavlink does) and delimiters from the first 'FMT,'."""
        offset, delim = data.find(b'FMT, '), b', '
        if offset < 0:
            offset, delim = data.find(b'FMT,'), b','
        if offset < 0:
            raise CorruptLogError(path, "no 'FMT,' line: not a DataFlash text log", offset=0)
        arr = np.frombuffer(data, dtype=np.uint8)
        newline = offset + np.flatnonzero(arr[offset:] == 10)
        start = np.concatenate([[offset], newline + 1]).astype(np.int64)
        end = np.concatenate([newline, [len(arr)]]).astype(np.int64)
        cut = bool(end[-1] > start[-1])  # pymavlink drops a last line without a newline
        start, end = start[:-1], end[:-1]
        solid = np.flatnonzero(~np.isin(arr, _WHITESPACE))
        k = np.searchsorted(solid, end) - 1
        stripped = np.where(k >= 0, solid[np.maximum(k, 0)] + 1, start)
        end = np.maximum(stripped, start)
        if delim == b', ':
            delims = np.flatnonzero((arr[:-1] == 44) & (arr[1:] == 32)).astype(np.int64)
        else:
            delims = np.flatnonzero(arr == 44).astype(np.int64)
        return cls(arr, start, end, delims, len(delim), cut)

    def tokens(self) -> np.ndarray:
        """Return each line's first element (message name) as S16; b'' where there is none."""
        has = self.n_elements >= 2
        if not len(self.delims):
            return np.zeros(self.count, dtype=f'S{_MAX_TOKEN}')
        stop = np.where(has, self.delims[np.minimum(self.first_delim, len(self.delims) - 1)],
                        self.start)
        width = np.where(has & (stop - self.start <= _MAX_TOKEN), stop - self.start, 0)
        return self.field_bytes(self.start, self.start + width, _MAX_TOKEN)

    def field(self, rows: np.ndarray, j: int, n_fields: int) -> np.ndarray:
        """Return field j (0 = first after the name) of `rows` as fixed-width bytes."""
        d = self.first_delim[rows]
        lo = self.delims[d + j] + self.dlen
        last = j == n_fields - 1
        more = self.n_elements[rows] > n_fields + 1
        hi = (np.where(more, self.delims[np.minimum(d + j + 1, len(self.delims) - 1)],
                       self.end[rows]) if last else self.delims[d + j + 1])
        width = int(np.clip(np.max(hi - lo, initial=1), 1, _MAX_FIELD))
        return self.field_bytes(lo, np.minimum(hi, lo + width), width)

    def field_bytes(self, lo: np.ndarray, hi: np.ndarray, width: int) -> np.ndarray:
        """Gather arr[lo:hi] per row into an S{width} array (zero padded)."""
        idx = lo[:, None] + np.arange(width)
        chars = self.arr[np.minimum(idx, len(self.arr) - 1)].copy()
        chars[idx >= hi[:, None]] = 0
        return chars.view(f'S{width}').ravel()

    def text(self, row: int) -> str:
        """Return one line as text (for FMT lines)."""
        return bytes(self.arr[self.start[row]:self.end[row]]).decode('utf-8', errors='replace')


def _decode(lines: _Lines, path: Path) -> tuple[list[DecodedType], list[ImportIssue]]:
    """Group lines by message name and decode every FMT-defined type column-wise."""
    names, inverse = np.unique(lines.tokens(), return_inverse=True)
    inverse = inverse.ravel()
    by_name = {n.decode('latin-1'): np.flatnonzero(inverse == i)
               for i, n in enumerate(names.tolist()) if n}
    fmt_rows = by_name.get('FMT', np.empty(0, dtype=np.int64))
    defs, fmt_used, bad_fmt = _definitions(lines, fmt_rows)
    decoded: list[DecodedType] = []
    used = len(fmt_used)
    if used:
        decoded.append(DecodedType(DfFormat(0x80, 'FMT', 89, 'BBnNZ', _FMT_COLUMNS), fmt_used,
                                   _fmt_columns(lines, fmt_used)))
    for name, rows in by_name.items():
        if name == 'FMT' or name not in defs:
            continue
        versions = defs[name]
        starts = np.array([row for row, _ in versions], dtype=np.int64)
        epoch = np.searchsorted(starts, rows, side='right') - 1
        for e, (_, fmt) in enumerate(versions):
            sel = rows[(epoch == e) & (lines.n_elements[rows] >= len(fmt.format) + 1)]
            if len(sel):
                decoded.append(DecodedType(fmt, sel, _columns(lines, sel, fmt)))
                used += len(sel)
    issues = []
    content = int(np.count_nonzero(lines.end > lines.start))
    if content - used:
        issues.append(ImportIssue('corrupt', f'{content - used} lines were skipped (no FMT for '
                                  f'their name, too few fields{bad_fmt})'))
    if lines.cut:
        issues.append(ImportIssue('truncated', 'the last line has no line end and was dropped',
                                  t=float(lines.count - 1)))
    if not used:
        raise CorruptLogError(path, 'no line could be decoded as a DataFlash message')
    return decoded, issues


def _definitions(lines: _Lines, rows: np.ndarray,
                 ) -> tuple[dict[str, list[tuple[int, DfFormat]]], np.ndarray, str]:
    """Parse FMT lines into name -> [(line where it starts, definition)]."""
    defs: dict[str, list[tuple[int, DfFormat]]] = {}
    used, bad = [], 0
    delim = ', ' if lines.dlen == 2 else ','
    for row in rows.tolist():
        el = lines.text(row).split(delim)
        if len(el) < 6:
            continue
        columns = ','.join(el[5:]) if delim == ',' else el[5]
        if el[3] == 'FMT' and columns == 'Type,Length,Name,Format':
            columns = ','.join(_FMT_COLUMNS)
        try:
            fmt = DfFormat(int(el[1]), el[3], int(el[2]), el[4],
                           tuple(columns.split(',')) if columns else ())
        except ValueError:
            bad += 1
            continue
        if any(c not in FORMAT_DTYPES for c in fmt.format):
            bad += 1
            continue
        used.append(row)
        prev = defs.setdefault(fmt.name, [])
        if fmt.name != 'FMT' and (not prev or prev[-1][1] != fmt):
            prev.append((row, fmt))
    note = f', {bad} FMT lines unreadable' if bad else ''
    return defs, np.array(used, dtype=np.int64), note


def _fmt_columns(lines: _Lines, rows: np.ndarray) -> dict[str, np.ndarray]:
    """Decode the FMT lines themselves as a topic (Type, Length, Name, Format, Columns)."""
    delim = ', ' if lines.dlen == 2 else ','
    parts = [lines.text(r).split(delim) for r in rows.tolist()]
    cols = [(','.join(p[5:]) if delim == ',' else p[5]) for p in parts]
    return {'Type': _parse_int(np.array([p[1].encode() for p in parts])),
            'Length': _parse_int(np.array([p[2].encode() for p in parts])),
            'Name': np.array([p[3] for p in parts], dtype=object),
            'Format': np.array([p[4] for p in parts], dtype=object),
            'Columns': np.array(cols, dtype=object)}


def _columns(lines: _Lines, rows: np.ndarray, fmt: DfFormat) -> dict[str, np.ndarray]:
    """Decode the fields of one message type: integers, floats and text, column by column."""
    out: dict[str, np.ndarray] = {}
    for name, i in fmt.fields():
        raw, code = lines.field(rows, i, len(fmt.format)), fmt.format[i]
        if code in STRING_CODES or code == 'a':
            out[name] = _parse_text(raw)
        elif code == 'M':
            parsed = _parse_int(raw)
            out[name] = _parse_text(raw) if parsed.dtype.kind == 'f' else parsed
        elif code in INTEGER_CODES:
            out[name] = _parse_int(raw, unsigned=code == 'Q')
        elif code in FLOAT_CODES:
            out[name] = _parse_float(raw)
    return out


def _parse_int(raw: np.ndarray, *, unsigned: bool = False) -> np.ndarray:
    """Parse decimal integers column-wise; a column with unparsable cells becomes float (NaN)."""
    try:
        return raw.astype(np.uint64 if unsigned else np.int64)
    except (ValueError, OverflowError):
        if unsigned:
            return _parse_int(raw)
        return _coerce(raw)


def _parse_float(raw: np.ndarray) -> np.ndarray:
    try:
        return raw.astype(np.float64)
    except ValueError:
        return _coerce(raw)


def _coerce(raw: np.ndarray) -> np.ndarray:
    import pandas as pd  # only for columns with unparsable (damaged) cells

    text = np.char.decode(raw, 'latin-1')
    return pd.to_numeric(pd.Series(text), errors='coerce').to_numpy(dtype=np.float64)


def _parse_text(raw: np.ndarray) -> np.ndarray:
    """Decode text fields (UTF-8, invalid bytes replaced), cut at the first NUL."""
    uniq, inverse = np.unique(raw, return_inverse=True)
    table = np.array([b.decode('utf-8', errors='replace').split('\0', 1)[0]
                      for b in uniq.tolist()], dtype=object)
    return table[inverse.ravel()]
