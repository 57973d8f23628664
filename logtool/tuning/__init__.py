"""Rate-loop model of a flight, closed-loop validation and the autopilot's next parameters.

`rate_model(log)` identifies per-axis b, delay, lag and bias (and the collective thrust map)
from rates and torque/motor commands; `validate_closed_loop(log, model)` flies the autopilot's own
rate controller around it; `recommend(log, model)` proposes PX4 / ArduPilot parameters, written by
`logtool.tuning.params_file`.
"""

from logtool.tuning.closed_loop import LoopController, PlantParams, fly
from logtool.tuning.data import RateData, TuningDataError, rate_data
from logtool.tuning.plant import AxisModel, RateModel, ThrustModel, rate_model

__all__ = [
    'AxisModel',
    'LoopController',
    'PlantParams',
    'RateData',
    'RateModel',
    'ThrustModel',
    'TuningDataError',
    'fly',
    'rate_data',
    'rate_model',
]
