"""Read-only memory maps of log files: the readers' zero-copy view of the bytes."""

from __future__ import annotations

import mmap
from pathlib import Path

import numpy as np

from logtool.errors import LogReadError


def map_file(path: Path) -> np.ndarray:
    """Return the file's bytes as a read-only uint8 array backed by a memory map.

    The pages are the operating system's file cache, not process memory: only what is read is
    paged in, and nothing is copied. The map closes when the last array using it is freed.

    Raises:
        LogReadError: the file cannot be opened or mapped.
    """
    try:
        with Path(path).open('rb') as fh:
            if fh.seek(0, 2) == 0:
                return np.empty(0, dtype=np.uint8)
            mapped = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    except (OSError, ValueError) as err:
        msg = f'{path}: cannot read the file ({err})'
        raise LogReadError(msg) from err
    return np.frombuffer(mapped, dtype=np.uint8)
