"""The typed registry of readers, in sniffing order (magic bytes first, extensions last)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Final

from logtool.io.dataflash import DataflashReader
from logtool.io.dataflash_text import DataflashTextReader
from logtool.io.mcap_file import McapReader
from logtool.io.protocol import LogFormat, LogReader
from logtool.io.rosbag import Rosbag1Reader, Rosbag2Reader
from logtool.io.tabular import TabularReader
from logtool.io.tlog import TlogReader
from logtool.io.ulog import UlogReader

# Each importer adds one line here. Order matters: readers with magic bytes come first.
READERS: Final[Mapping[LogFormat, type[LogReader]]] = {
    LogFormat.ULOG: UlogReader,
    LogFormat.DATAFLASH: DataflashReader,  # b'\xa3\x95'
    LogFormat.TLOG: TlogReader,  # [8-byte big-endian time][0xFE/0xFD frame], twice
    LogFormat.DATAFLASH_TEXT: DataflashTextReader,  # first line 'FMT,'
    LogFormat.ROSBAG1: Rosbag1Reader,  # b'#ROSBAG V2.0\n'
    LogFormat.MCAP: McapReader,  # b'\x89MCAP0\r\n'
    LogFormat.ROSBAG2: Rosbag2Reader,  # a folder with metadata.yaml
    LogFormat.TABULAR: TabularReader,  # last: sniffs by extension
}
