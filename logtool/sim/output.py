"""Save a simulated flight as a log (format from the extension) plus truth.json beside it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Final

from logtool.errors import LogtoolError
from logtool.io.write_dataflash import ardupilot_parameters, write_dataflash
from logtool.io.write_tabular import write_tabular
from logtool.io.write_ulog import px4_parameters, write_ulog
from logtool.jsonutil import json_safe
from logtool.sim.flight import FlightResult
from logtool.sim.rotors import hover_throttle

FORMATS: Final = ('.ulg', '.bin', '.csv')
_PX4_LOG_LEVEL_INFO: Final = 54


class OutputFormatError(LogtoolError, ValueError):
    """The output file extension names no format the simulator writes."""


def save_flight(result: FlightResult, path: Path | str, *, groundtruth: bool = True,
                truth_name: str = 'truth.json') -> tuple[Path, Path]:
    """Write the flight as .ulg, .bin or .csv (+ mapping) and the truth JSON beside it.

    Args:
        result: The simulated flight.
        path: Output log path; its suffix chooses the format.
        groundtruth: Also log the true state (ULog *_groundtruth topics, CSV true_* columns).
        truth_name: File name of the truth JSON, written in the log's folder.

    Returns:
        The log path and the truth path.

    Raises:
        OutputFormatError: The suffix is not one of .ulg, .bin, .csv.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        msg = f'{path}: output format {suffix or "(none)"} is not one of {", ".join(FORMATS)}'
        raise OutputFormatError(msg)
    frame = result.airframe
    streams = dict(result.streams)
    if not groundtruth:
        streams.pop('truth', None)
    n = frame.n_rotors
    sigma_h = hover_throttle(frame)
    note = (f'logtool simulate: airframe {frame.name}, manoeuvre {result.config.manoeuvre}, '
            f'seed {result.config.seed}')
    if suffix == '.ulg':
        params = {**px4_parameters(frame, hover_throttle=sigma_h),
                  'IMU_GYRO_RATEMAX': int(result.config.ctrl_rate_hz)}
        write_ulog(path, streams, n_motors=n, parameters=params,
                   messages=[(0.0, _PX4_LOG_LEVEL_INFO, note)])
    elif suffix == '.bin':
        params = ardupilot_parameters(frame, hover_throttle=sigma_h,
                                      loop_rate_hz=result.config.ctrl_rate_hz)
        write_dataflash(path, streams, n_motors=n, parameters=params,
                        texts=[(0.0, 'Frame: QUAD/X'), (0.0, note[:64])])
    else:
        write_tabular(path, streams, n_motors=n)
    truth = path.with_name(truth_name)
    text = json.dumps(json_safe({**result.truth, 'log': path.name}), indent=2, sort_keys=True,
                      allow_nan=False)
    truth.write_text(text + '\n')
    return path, truth
