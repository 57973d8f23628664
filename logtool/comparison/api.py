"""Python API of the comparison: paths or FlightLogs in, a Comparison or a DataFrame out."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from logtool.errors import LogImportWarning

if TYPE_CHECKING:
    import pandas as pd

    from logtool.airframe import Airframe
    from logtool.comparison.core import Comparison
    from logtool.model import FlightLog

CHANGE_COLUMNS = ('code', 'severity', 'title', 'evidence', 'motor', 'quantity', 'baseline',
                  'other', 'delta', 'delta_ci')


def _open(log: FlightLog | Path | str, mapping: Path | str | None) -> FlightLog:
    if isinstance(log, str | Path):
        from logtool.io import open_log

        with warnings.catch_warnings():
            warnings.simplefilter('ignore', LogImportWarning)
            return open_log(log, mapping=mapping)
    return log


def compare_logs(baseline: FlightLog | Path | str, other: FlightLog | Path | str, *,
                 airframe: Airframe | Path | str | None = None,
                 airframe_other: Airframe | Path | str | None = None,
                 mapping: Path | str | None = None, mapping_other: Path | str | None = None,
                 identify: bool = False) -> Comparison:
    """Analyse both flights once and compare them.

    Args:
        baseline, other: Logs (paths or FlightLogs).
        airframe: The owner's airframe (rotor layout, motor map, mass) of the baseline, and of
            the other flight unless `airframe_other` is given.
        mapping, mapping_other: CSV/Parquet mapping TOMLs (the other defaults to `mapping`).
        identify: Also run airframe identification on both (slow).
    """
    from logtool.airframe import load_airframe
    from logtool.analysis import analyse
    from logtool.analysis.context import Flight
    from logtool.comparison.core import compare_analyses

    if isinstance(airframe, str | Path):
        airframe = load_airframe(airframe)
    if isinstance(airframe_other, str | Path):
        airframe_other = load_airframe(airframe_other)
    log_a = _open(baseline, mapping)
    log_b = _open(other, mapping_other if mapping_other is not None else mapping)
    frame_b = airframe_other if airframe_other is not None else airframe
    a = analyse(log_a, airframe=airframe, identify=identify, replay=False)
    b = analyse(log_b, airframe=frame_b, identify=identify, replay=False)
    fl_a = Flight(log_a, a.phases, airframe=a.model or airframe)
    fl_b = Flight(log_b, b.phases, airframe=b.model or frame_b)
    return compare_analyses(a, b, fl_a, fl_b)


def compare(baseline: FlightLog | Path | str, other: FlightLog | Path | str,
            **kwargs: Any) -> pd.DataFrame:
    """The changes between two flights as a DataFrame (columns: the stable JSON keys).

    Keyword arguments as `compare_logs`; `attrs['comparison']` holds the whole JSON form
    (parameters_changed, unchanged, flights).
    """
    import pandas as pd

    result = compare_logs(baseline, other, **kwargs)
    data = result.to_dict()
    frame = pd.DataFrame(data['changes'], columns=list(CHANGE_COLUMNS))
    frame.attrs['comparison'] = data
    return frame
