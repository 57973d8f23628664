"""The typed registry of readers, in sniffing order (magic bytes first, extensions last)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Final

from logtool.io.protocol import LogFormat, LogReader
from logtool.io.tabular import TabularReader
from logtool.io.ulog import UlogReader

# Each importer adds one line here. Order matters: readers with magic bytes come first.
READERS: Final[Mapping[LogFormat, type[LogReader]]] = {
    LogFormat.ULOG: UlogReader,
    LogFormat.TABULAR: TabularReader,  # last: sniffs by extension
}
