"""Importers: open any supported log as a FlightLog. Format chosen by content, then extension."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Final

from logtool._lazy import lazy_getattr
from logtool.errors import ImportIssue, LogImportWarning, LogReadError, UnsupportedFormatError

if TYPE_CHECKING:
    from logtool.io.protocol import LogFormat, LogReader
    from logtool.io.registry import READERS
    from logtool.model import FlightLog

HEAD_BYTES: Final = 64

__all__ = ['READERS', 'LogFormat', 'LogReader', 'open_log', 'sniff_format', 'warn_issues']

# Imported on first access, so that `import logtool.io` does not load every reader's libraries.
_LAZY: Final = {'READERS': 'logtool.io.registry', 'LogFormat': 'logtool.io.protocol',
                'LogReader': 'logtool.io.protocol'}


__getattr__ = lazy_getattr(__name__, _LAZY)


def sniff_format(path: Path) -> type[LogReader]:
    """Return the reader class for `path`, chosen by magic bytes first, then extension.

    Raises:
        LogReadError: the path is missing, empty, a folder that is not a bag, or unknown.
    """
    path = Path(path)
    if not path.exists():
        msg = f'{path}: no such file or folder'
        raise LogReadError(msg)
    head = b''
    if path.is_file():
        if path.stat().st_size == 0:
            msg = f'{path}: the file is empty'
            raise LogReadError(msg)
        with path.open('rb') as fh:
            head = fh.read(HEAD_BYTES)
    from logtool.io.registry import READERS

    for reader in READERS.values():
        if reader.sniff(path, head):
            return reader
    what = 'folder is not a ROS2 bag (no metadata.yaml)' if path.is_dir() else (
        'not a flight log logtool reads (ULog, DataFlash .bin/.log, .tlog, ROS bag, MCAP, '
        'CSV/Parquet with a mapping file)')
    msg = f'{path}: {what}'
    raise UnsupportedFormatError(msg)


def open_log(path: Path | str, *, mapping: Path | str | None = None) -> FlightLog:
    """Open any supported flight log.

    Args:
        path: Log file, or ROS2 bag folder.
        mapping: Mapping TOML for CSV/Parquet logs (default: `<log>.mapping.toml` beside it).

    Returns:
        The canonical FlightLog. Damage found while reading is in `log.issues` and is also
        issued as a LogImportWarning.

    Raises:
        LogReadError: the path is not a readable log (missing, empty, unknown or corrupt).
    """
    path = Path(path)
    reader = sniff_format(path)
    from logtool.io.registry import read_with_fallback  # a reader that recognises nothing

    log = read_with_fallback(path, reader, mapping=Path(mapping) if mapping is not None else None)
    warn_issues(path, log.issues)
    return log


def warn_issues(path: Path, issues: Sequence[ImportIssue]) -> None:
    """Issue one LogImportWarning for damage that lost data (not for routine dropouts)."""
    serious = [i for i in issues if i.kind in {'truncated', 'corrupt', 'decode', 'skipped_topic'}]
    if serious:
        more = f' (+{len(serious) - 1} more)' if len(serious) > 1 else ''
        warnings.warn(LogImportWarning(f'{path.name}: {serious[0]}{more}'), stacklevel=3)
