"""Export a FlightLog's canonical channels (and optionally its topics) to Parquet or CSV."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from logtool.model import FlightLog


def export_frame(log: FlightLog, *, include_topics: bool = False) -> pd.DataFrame:
    """Return one long-format frame: columns t [s], group, column, value.

    Groups are canonical channel names, or 'topic:NAME' for source topics. The long form keeps
    every stream at its own sample times without resampling.
    """
    groups = {name: frame for name, frame in log.channels.items() if name != 'mode'}
    if include_topics:
        groups |= {f'topic:{name}': frame for name, frame in log.topics.items()}
    parts = []
    for name, frame in groups.items():
        numeric = frame.select_dtypes('number')
        if numeric.empty:
            continue
        long = numeric.reset_index().melt(id_vars='t', var_name='column', value_name='value')
        long.insert(1, 'group', name)
        parts.append(long)
    if not parts:
        return pd.DataFrame({'t': [], 'group': [], 'column': [], 'value': []})
    return pd.concat(parts, ignore_index=True)


def write_export(log: FlightLog, out: Path, *, include_topics: bool = False) -> list[Path]:
    """Write the export to `out` (.parquet: one long table; .csv: one wide file per group).

    Returns:
        The paths written.
    """
    if out.suffix.lower() == '.parquet':
        out.parent.mkdir(parents=True, exist_ok=True)
        export_frame(log, include_topics=include_topics).to_parquet(out, index=False)
        return [out]
    folder = out.with_suffix('')
    folder.mkdir(parents=True, exist_ok=True)
    groups = dict(log.channels)
    if include_topics:
        groups |= {f'topic_{name}': frame for name, frame in log.topics.items()}
    written = []
    for name, frame in groups.items():
        path = folder / f'{name.strip("/").replace("/", "_")}.csv'
        frame.to_csv(path)
        written.append(path)
    return written
