"""logtool: multirotor flight-log import, controller replay and airframe identification.

Time [s] from log start, SI units, body FRD, world NED, quaternions w-x-y-z.

The package imports lazily: `import logtool` loads only the error types; `open_log`,
`FlightLog` and `SourceInfo` load the importers and model (numpy, pandas) on first access.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from logtool._lazy import lazy_getattr
from logtool.errors import (
    CorruptLogError,
    ImportIssue,
    LogImportWarning,
    LogReadError,
    LogtoolError,
    MissingChannelError,
    UnsupportedFormatError,
)

if TYPE_CHECKING:
    from logtool.comparison import compare
    from logtool.fleets import fleet
    from logtool.io import open_log
    from logtool.model import FlightLog, SourceInfo

__all__ = [
    'CorruptLogError',
    'FlightLog',
    'ImportIssue',
    'LogImportWarning',
    'LogReadError',
    'LogtoolError',
    'MissingChannelError',
    'SourceInfo',
    'UnsupportedFormatError',
    'compare',
    'fleet',
    'open_log',
]

_LAZY = {'open_log': 'logtool.io', 'FlightLog': 'logtool.model', 'SourceInfo': 'logtool.model',
         'compare': 'logtool.comparison', 'fleet': 'logtool.fleets'}


__getattr__ = lazy_getattr(__name__, _LAZY)
