"""One tuning pass over a flight: rate model -> closed-loop validation -> recommendations.

`tuning_plan(log, peaks)` computes the three once per FlightLog (the report's noise and
controller sections and `logtool tune` share it); `tuning_model(log)` is its rate model alone,
also computed once per FlightLog (the what-if flights and the replay model stacks fly it).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

from logtool.model import FlightLog
from logtool.tuning.data import TuningDataError, flight_parameters
from logtool.tuning.plant import RateModel, rate_model
from logtool.tuning.recommend import Recommendation, recommend
from logtool.tuning.validate import validate_closed_loop


@dataclass(frozen=True, slots=True)
class TuningPlan:
    """Model, validation and proposals of one flight; `error` says why there is no model."""

    model: RateModel | None
    validation: dict[str, Any] | None
    recommendation: Recommendation | None
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The `logtool tune --json` dictionary."""
        return {'model': None if self.model is None else self.model.to_dict(),
                'validation': self.validation,
                'recommendation': (None if self.recommendation is None
                                   else self.recommendation.to_dict()),
                'error': self.error}


_CACHE: list[tuple[FlightLog, TuningPlan]] = []
_MODELS: list[tuple[FlightLog, RateModel | str]] = []


def tuning_model(log: FlightLog) -> RateModel:
    """The rate model of `log` (`rate_model`, cached per log object).

    Raises:
        TuningDataError: The log lacks the gyro or any torque command.
    """
    model = next((m for cached, m in _MODELS if cached is log), None)
    if model is None:
        try:
            model = rate_model(log)
        except TuningDataError as err:
            model = str(err)
        _MODELS.append((log, model))
        del _MODELS[:-4]
    if isinstance(model, str):
        raise TuningDataError(model)
    return model


def tuning_plan(log: FlightLog, peaks: Sequence[Mapping[str, float]] | None = None
                ) -> TuningPlan:
    """The tuning pass of `log` (cached per log object; `peaks` used on the first call)."""
    for cached, plan in _CACHE:
        if cached is log:
            return plan
    try:
        model = tuning_model(log)
    except TuningDataError as err:
        plan = TuningPlan(None, None, None, str(err))
    else:
        validation = validate_closed_loop(log, model)
        params, changed = flight_parameters(log)
        rec = recommend(params, model, validation=validation, peaks=peaks or ())
        rec = replace(rec, notes=(*rec.notes, 'current = the value in force during the flight '
                                  'window (the one validated)', *changed))
        plan = TuningPlan(model, validation, rec)
    _CACHE.append((log, plan))
    del _CACHE[:-4]
    return plan
