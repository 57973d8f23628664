"""Rate-loop model of a flight, closed-loop validation and the autopilot's next parameters.

`rate_model(log)` identifies per-axis b, delay, lag and bias (and the collective thrust map)
from rates and torque/motor commands; `validate_closed_loop(log, model)` flies the autopilot's own
rate controller around it; `recommend(params, model, validation=...)` proposes PX4 / ArduPilot
parameters, written by `logtool.tuning.params_file`; `tuning_plan(log)` does all three once.
"""

from logtool.tuning.closed_loop import LoopController, PlantParams, fly
from logtool.tuning.data import RateData, TuningDataError, rate_data
from logtool.tuning.plan import TuningPlan, tuning_model, tuning_plan
from logtool.tuning.plant import AxisModel, RateModel, ThrustModel, rate_model
from logtool.tuning.recommend import Proposal, Recommendation, recommend
from logtool.tuning.validate import simulate_log, validate_closed_loop

__all__ = [
    'AxisModel',
    'LoopController',
    'PlantParams',
    'Proposal',
    'RateData',
    'RateModel',
    'Recommendation',
    'ThrustModel',
    'TuningDataError',
    'TuningPlan',
    'fly',
    'rate_data',
    'rate_model',
    'recommend',
    'simulate_log',
    'tuning_model',
    'tuning_plan',
    'validate_closed_loop',
]
