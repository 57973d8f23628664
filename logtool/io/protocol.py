"""The one reader protocol every importer implements."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import ClassVar, Protocol

from logtool.model import FlightLog


class LogFormat(StrEnum):
    """Formats logtool reads."""

    ULOG = 'ulog'
    PX4LOG = 'px4log'
    DATAFLASH = 'dataflash'
    DATAFLASH_TEXT = 'dataflash_text'
    TLOG = 'tlog'
    ROSBAG1 = 'rosbag1'
    ROSBAG2 = 'rosbag2'
    MCAP = 'mcap'
    TABULAR = 'tabular'


class LogReader(Protocol):
    """Reads one log format into the canonical FlightLog.

    Readers are classes with a no-argument constructor (options are keyword arguments of
    `read`); they do not inherit from this protocol.
    """

    format: ClassVar[LogFormat]

    @staticmethod
    def sniff(path: Path, head: bytes) -> bool:
        """Return True if the file (first 64 bytes in `head`; b'' for a folder) is this format."""
        ...

    def read(self, path: Path, *, mapping: Path | None = None) -> FlightLog:
        """Decode the file; raise CorruptLogError if nothing is readable.

        Damage after a valid start yields a partial FlightLog with `issues` and a
        LogImportWarning.
        """
        ...
