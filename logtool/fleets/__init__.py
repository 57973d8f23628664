"""Fleet analysis on Dask: every log's analysis as a Parquet row, vehicle drift over time.

`fleet(paths, out=...)` (also `logtool.fleet`) returns the table as a DataFrame; the Dask and
analysis modules load on the first call.
"""

from __future__ import annotations

from typing import Any


def fleet(*args: Any, **kwargs: Any) -> Any:
    """Analyse many logs on Dask; see logtool.fleets.run.fleet."""
    from logtool.fleets.run import fleet as run

    return run(*args, **kwargs)


__all__ = ['fleet']
