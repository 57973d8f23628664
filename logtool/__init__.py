"""logtool: multirotor flight-log import, controller replay and airframe identification.

Time [s] from log start, SI units, body FRD, world NED, quaternions w-x-y-z.
"""

from logtool.errors import (
    CorruptLogError,
    ImportIssue,
    LogImportWarning,
    LogReadError,
    LogtoolError,
    MissingChannelError,
    UnsupportedFormatError,
)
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
    'open_log',
]
