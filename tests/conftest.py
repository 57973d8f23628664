"""Shared test helpers: the public fixture logs in ../shared/fixtures/logs/ (never copied here)."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from logtool import FlightLog, LogImportWarning, LogReadError, open_log

REPO = Path(__file__).resolve().parents[1]
FIXTURE_LOGS = REPO.parent / 'shared' / 'fixtures' / 'logs'
BUNDLED = REPO / 'fixtures'


def fixture_log(name: str) -> Path:
    """Return the path of a shared fixture log, skipping the test if it is not there."""
    path = FIXTURE_LOGS / name
    if not path.exists():
        pytest.skip(f'shared fixture log {name} not found under {FIXTURE_LOGS} '
                    '(the public logs are not part of this repository)')
    return path


def fixture_logs(*suffixes: str) -> list[str]:
    """Names of the shared fixture logs with one of `suffixes` (empty list if absent)."""
    if not FIXTURE_LOGS.is_dir():
        return []
    return sorted(p.name for p in FIXTURE_LOGS.iterdir()
                  if p.name.lower().endswith(tuple(s.lower() for s in suffixes)))


def fixture_bytes(name: str) -> bytes:
    """The bytes of a shared fixture log, or b'' if the folder is absent (for module constants)."""
    path = FIXTURE_LOGS / name
    return path.read_bytes() if path.exists() else b''


def read_damaged(data: bytes, path: Path) -> FlightLog | LogReadError:
    """Write damaged bytes to `path` and open them: a partial FlightLog or the one LogReadError."""
    path.write_bytes(data)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', LogImportWarning)
            return open_log(path)
    except LogReadError as err:
        return err
