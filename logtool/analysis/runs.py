"""The expensive per-flight runs the report used to start from its sections: airframe
identification, the controller replays and the what-if flights. Run once in `analyse`, rendered
by the sections."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from logtool.airframe import Airframe
from logtool.errors import LogtoolError
from logtool.model import FlightLog

CLOSED_LOOP_STACKS = ('pid', 'mcc', 'ladrc', 'mc-ladrc')
CLOSED_LOOP_MAX_S = 60.0   # bounds the report's run time on long logs
WHAT_IF_MAX_S = 5 * CLOSED_LOOP_MAX_S   # the what-if flights are cheaper: a longer stretch
SIM_KEYS = ('J_xx', 'J_yy', 'J_zz', 'c_T', 'c_M', 'C_r', 'w_b', 'T_m')


def owner_airframe(log: FlightLog, airframe: Airframe | None,
                   mass: float | None) -> tuple[Airframe | None, str | None]:
    """The airframe identification starts from: the file given, or geometry from the log."""
    if airframe is not None:
        return airframe, None
    from identification.geometry import airframe_from_log

    try:
        return airframe_from_log(log.parameters, mass=mass), None
    except LogtoolError as err:
        return None, str(err)


def run_identification(log: FlightLog, frame: Airframe) -> Any:
    """Identify with both methods; the IdentificationResult or the one-line reason it failed."""
    from identification.airframe_id import identify_airframe

    try:
        return identify_airframe(log, frame, method='both')
    except LogtoolError as err:
        return str(err)


def model_airframe(frame: Airframe | None,
                   result: Any) -> tuple[Airframe | None, Mapping[str, str]]:
    """The airframe with identified values filled in, and where each value came from."""
    if frame is None:
        return None, {}
    if result is None or isinstance(result, str):
        return frame, {}
    from identification.outputs import identified_airframe

    sources = {name: est.method for name, est in result.parameters.items() if est.identifiable}
    return identified_airframe(frame, result.parameters, result.derived), sources


@dataclass(frozen=True)
class ReplayRuns:
    """Replay results of one flight.

    Attributes:
        open_loop: The autopilot's own rate controller replayed open loop (ReplayResult), or None.
        open_why: Why there is no open-loop result.
        closed: Closed-loop results per stack on the airframe model.
        notes: Sentences about what did not run and why.
        what_if: What-if flights of every stack on the identified rate-loop plant
            (logtool.replay.WhatIf), or None.
        what_if_why: Why there are no what-if flights.
    """

    open_loop: Any = None
    open_why: str | None = None
    closed: Mapping[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    what_if: Any = None
    what_if_why: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """Replay metrics as JSON-ready data."""
        out: dict[str, Any] = {'notes': list(self.notes)}
        if self.open_loop is not None:
            out['open_loop'] = {'controller': self.open_loop.controller,
                                'axes': self.open_loop.metrics()}
        else:
            out['open_loop'] = None
            out['open_why'] = self.open_why
        out['closed_loop'] = {k: r.metrics() for k, r in self.closed.items()}
        return out


def run_what_if(log: FlightLog, airframe: Airframe | None = None) -> tuple[Any, str | None]:
    """The what-if flights (logtool.replay.what_if) over the first WHAT_IF_MAX_S, with the
    airframe's inertia (the unexplained torque in N m) where known; or the reason they fail."""
    from logtool.replay import what_if
    from logtool.replay.whatif import with_inertia

    try:
        flown = what_if(log, max_duration=WHAT_IF_MAX_S)
    except LogtoolError as err:
        return None, str(err)
    return with_inertia(flown, inertia_of(airframe)), None


def inertia_of(airframe: Airframe | None) -> np.ndarray | None:
    """(J_xx, J_yy, J_zz) [kg m^2] of the airframe, None where it lacks one."""
    if airframe is None or airframe.missing(('J_xx', 'J_yy', 'J_zz')):
        return None
    return np.array([airframe.J_xx, airframe.J_yy, airframe.J_zz], dtype=np.float64)


def run_replays(log: FlightLog, airframe: Airframe | None,
                what_if: tuple[Any, str | None] | None = None) -> ReplayRuns:
    """Open-loop replay of the autopilot's rate controller, the closed-loop stacks on the
    airframe model and the what-if flights on the identified rate-loop plant (`what_if`:
    run_what_if's answer computed already without an airframe; the airframe's inertia is put
    in here)."""
    from logtool.replay import run_closed_loop, run_open_loop

    stack = {'px4': 'px4', 'ardupilot': 'ardupilot'}.get(log.source.autopilot or '')
    result, why = None, None
    if stack is None:
        why = ('no replayable autopilot rate controller for autopilot '
               f'{log.source.autopilot or "unknown"} (PX4 and ArduPilot are supported)')
    else:
        try:
            result = run_open_loop(log, stack)
        except LogtoolError as err:
            why = str(err)
    notes: list[str] = []
    closed: dict[str, Any] = {}
    if airframe is None:
        notes.append('Closed-loop comparison not run: it needs an airframe model '
                     '(--airframe with inertia and propulsion, or identified parameters).')
    elif missing := airframe.missing(SIM_KEYS):
        notes.append(f'Closed-loop comparison not run: the airframe lacks {", ".join(missing)}.')
    elif not log.has('euler_setpoint'):
        notes.append('Closed-loop comparison not run: the log has no attitude setpoint.')
    else:
        for name in CLOSED_LOOP_STACKS:
            try:
                closed[name] = run_closed_loop(log, name, airframe, max_duration=CLOSED_LOOP_MAX_S)
            except LogtoolError as err:
                notes.append(f'Closed loop {name}: {err}.')
    if what_if is None:
        w, w_why = run_what_if(log, airframe)
    else:
        from logtool.replay.whatif import with_inertia

        w, w_why = what_if
        w = None if w is None else with_inertia(w, inertia_of(airframe))
    return ReplayRuns(result, why, closed, tuple(notes), w, w_why)
