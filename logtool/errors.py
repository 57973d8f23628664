"""Errors and import issues. Every error logtool raises on purpose derives from LogtoolError."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


class LogtoolError(Exception):
    """Base for every error logtool raises on purpose; the CLI maps it to exit code 1."""


class LogReadError(LogtoolError):
    """The path is not a readable flight log (the CLI maps it to exit code 2)."""


class UnsupportedFormatError(LogReadError, ValueError):
    """The file is not a flight-log format logtool reads."""


class CorruptLogError(LogReadError):
    """Nothing in the file could be decoded."""

    def __init__(self, path: Path | str, reason: str, *, offset: int | None = None) -> None:
        where = f' at byte {offset}' if offset is not None else ''
        super().__init__(f'{path}: unreadable{where}: {reason}')
        self.path = Path(path)
        self.offset = offset


class MissingChannelError(LogtoolError, KeyError):
    """A canonical channel was asked for that the log does not carry."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else 'missing channel'


class ConfigError(LogtoolError):
    """Bad configuration: an airframe, mapping or gains file, or an option value, outside what
    it allows (the CLI maps it to exit code 2, bad usage)."""


class MappingError(ConfigError):
    """A CSV/Parquet mapping file is malformed or does not match the data."""


class LogImportWarning(UserWarning):
    """A log was imported with damage: data was lost, truncated or skipped."""


@dataclass(frozen=True, slots=True)
class ImportIssue:
    """One piece of damage found while importing, kept with the log as data.

    Attributes:
        kind: 'truncated', 'corrupt', 'dropout', 'time_jump', 'skipped_topic', 'decode' or
            'clamped' (not damage: a time outside the log moved to its edge, e.g. a PX4
            message queued before the logger started placed at t = 0).
        detail: One sentence a person can read.
        topic: The topic it concerns, if one.
        t: Time [s] from log start where it happened, if known.
    """

    kind: str
    detail: str
    topic: str | None = None
    t: float | None = None

    def __str__(self) -> str:
        where = f' [{self.topic}]' if self.topic else ''
        when = f' at t={self.t:.3f} s' if self.t is not None else ''
        return f'{self.kind}{where}{when}: {self.detail}'
