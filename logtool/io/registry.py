"""The typed registry of readers, in sniffing order (magic bytes first, extensions last)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Final

from logtool.errors import LogReadError
from logtool.io.dataflash import DataflashReader
from logtool.io.dataflash_text import DataflashTextReader
from logtool.io.mcap_file import McapReader
from logtool.io.protocol import LogFormat, LogReader
from logtool.io.px4log import Px4logReader
from logtool.io.rosbag import Rosbag1Reader, Rosbag2Reader
from logtool.io.tabular import TabularReader
from logtool.io.tlog import TlogReader
from logtool.io.ulog import UlogReader
from logtool.model import FlightLog

# Each importer adds one line here. Order matters: readers with magic bytes come first.
READERS: Final[Mapping[LogFormat, type[LogReader]]] = {
    LogFormat.ULOG: UlogReader,
    LogFormat.PX4LOG: Px4logReader,  # b'\xa3\x95' with sdlog2's FMT records (TIME.StartTime)
    LogFormat.DATAFLASH: DataflashReader,  # b'\xa3\x95'
    LogFormat.DATAFLASH_TEXT: DataflashTextReader,  # first line 'FMT,'
    LogFormat.ROSBAG1: Rosbag1Reader,  # b'#ROSBAG V2.0\n'
    LogFormat.MCAP: McapReader,  # b'\x89MCAP0\r\n'
    LogFormat.ROSBAG2: Rosbag2Reader,  # a folder with metadata.yaml
    LogFormat.TLOG: TlogReader,  # [8-byte big-endian time][0xFE/0xFD frame], from any offset
    LogFormat.TABULAR: TabularReader,  # last: sniffs by extension
}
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
