"""The typed registry of readers, in sniffing order (magic bytes first, extensions last)."""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Final

from logtool.errors import LogReadError
from logtool.io.protocol import LogFormat, LogReader
from logtool.model import FlightLog

# Each importer adds one line here: format -> 'module:ReaderClass'. Order matters: readers with
# magic bytes come first. A reader's module (and its libraries) is imported only when a file
# is sniffed that far down the list (a ULog imports no ROS, MCAP or MAVLink code).
_READERS: Final[dict[LogFormat, str]] = {
    LogFormat.ULOG: 'logtool.io.ulog:UlogReader',
    # b'\xa3\x95' with sdlog2's FMT records (TIME.StartTime)
    LogFormat.PX4LOG: 'logtool.io.px4log:Px4logReader',
    LogFormat.DATAFLASH: 'logtool.io.dataflash:DataflashReader',  # b'\xa3\x95'
    LogFormat.DATAFLASH_TEXT: 'logtool.io.dataflash_text:DataflashTextReader',  # line 'FMT,'
    LogFormat.ROSBAG1: 'logtool.io.rosbag:Rosbag1Reader',  # b'#ROSBAG V2.0\n'
    LogFormat.MCAP: 'logtool.io.mcap_file:McapReader',  # b'\x89MCAP0\r\n'
    LogFormat.ROSBAG2: 'logtool.io.rosbag:Rosbag2Reader',  # a folder with metadata.yaml
    # [8-byte big-endian time][0xFE/0xFD frame], from any offset
    LogFormat.TLOG: 'logtool.io.tlog:TlogReader',
    LogFormat.TABULAR: 'logtool.io.tabular:TabularReader',  # last: sniffs by extension
}


class _Readers(Mapping[LogFormat, type[LogReader]]):
    """Format -> reader class, in sniffing order, each imported on first access."""

    def __getitem__(self, fmt: LogFormat) -> type[LogReader]:
        module, name = _READERS[fmt].split(':')
        return getattr(importlib.import_module(module), name)

    def __iter__(self) -> Iterator[LogFormat]:
        return iter(_READERS)

    def __len__(self) -> int:
        return len(_READERS)


READERS: Final[Mapping[LogFormat, type[LogReader]]] = _Readers()
HEAD_BYTES: Final = 64


def read_with_fallback(path: Path, first: type[LogReader], *,
                       mapping: Path | None = None) -> FlightLog:
    """Read `path` with the sniffed reader; if it recognises nothing, try the next candidates.

    A reader recognises nothing when it raises LogReadError (CorruptLogError: nothing of its
    format decodes). Every other reader in READERS whose sniff also accepts the file is then
    tried in order, so one format's reader never turns another format's file into an empty log.

    Raises:
        LogReadError: no candidate reads the file; the first reader's error (one clear line).
    """
    try:
        return first().read(path, mapping=mapping)
    except LogReadError as err:
        error = err
    head = b''
    if path.is_file():
        with path.open('rb') as fh:
            head = fh.read(HEAD_BYTES)
    for reader in READERS.values():
        if reader is first or not reader.sniff(path, head):
            continue
        try:
            return reader().read(path, mapping=mapping)
        except LogReadError:
            continue
    raise error
