"""What-if flights as results: one stack as a ReplayResult (`replay --mode closed` without an
airframe), the JSON blocks the open-loop replay attaches (units, own tracking, plant), and the
report's what-if data."""

from __future__ import annotations

from typing import Any

from logtool.errors import LogtoolError
from logtool.model.flightlog import FlightLog
from logtool.replay.plant import AXES, RatePlant
from logtool.replay.whatif import UNITS, Flight, WhatIf, what_if


def _units(error_unit: str = 'rad/s') -> dict[str, str]:
    return {**UNITS, 'rms_error': error_unit, 'max_error': error_unit}


def own_flight(log: FlightLog, controller: str, *, max_duration: float | None = None,
               plant: RatePlant | None = None) -> tuple[WhatIf, Flight]:
    """What-if flight of one stack ('px4' / 'ardupilot' only on that autopilot's log).

    Raises:
        LogtoolError: The stack cannot fly on this log (see `what_if`), or the log's own
            autopilot is not `controller`.
    """
    stack = 'autopilot' if controller in ('px4', 'ardupilot') else controller
    w = what_if(log, [stack], plant=plant, max_duration=max_duration)
    if controller not in w.flights:
        msg = next((n for n in w.notes if 'not flown' in n), f'{controller} not flown')
        msg = msg.replace('autopilot controller', controller)
        raise LogtoolError(msg)
    return w, w.flights[controller]


def blocks(w: WhatIf, f: Flight) -> dict[str, Any]:
    """JSON blocks of a what-if flight: units, own (effort, saturation, rate R^2), plant."""
    own = {a: {k: v for k, v in m.items() if k not in ('rms_error', 'max_error')}
           for a, m in f.metrics.items()}
    return {'units': _units(), 'own': own, 'plant': w.plant.as_table(), 'gains_rule': f.rule,
            'unexplained_torque': w.disturbance.trim()}


def what_if_result(log: FlightLog, controller: str, *, max_duration: float | None = None,
                   plant: RatePlant | None = None) -> Any:
    """`replay --mode closed` without an airframe: `controller` on the identified plant.

    Fidelity per axis compares the flown rates with the logged ones (the model's validation
    for the autopilot's own controller); rms/max_error are the stack's own [rad/s].
    """
    from logtool.replay.result import AxisReplay, ReplayResult

    w, f = own_flight(log, controller, max_duration=max_duration, plant=plant)
    xyz = ('x', 'y', 'z')
    outputs = {f'u_{a}': f.u_app[:, j] for j, a in enumerate(AXES)}
    outputs |= {f'omega_{a}': f.omega[:, j] for j, a in enumerate(xyz)}
    states = {f'unexplained_accel_{a}': w.disturbance.accel[:, j] for j, a in enumerate(AXES)}
    axes = {a: AxisReplay(w.setpoint[:, j] - f.omega[:, j], f'omega_{xyz[j]}', w.gyro[:, j])
            for j, a in enumerate(AXES)}
    notes = (*w.notes, f'closed loop on the rate-loop plant identified from the log; '
             f'gains: {f.rule}')
    return ReplayResult(w.t, outputs, states, axes, controller, mode='closed', notes=notes,
                        active=w.active, tracking=f.metrics, as_flown=w.as_flown,
                        extra=blocks(w, f))


def whatif_data(w: WhatIf) -> dict[str, Any]:
    """JSON-ready what-if block: rows (as flown first), rules, plant, trim, spikes, units."""
    return {'rows': dict(w.rows()), 'rules': {k: f.rule for k, f in w.flights.items()},
            'plant': w.plant.as_table(), 'unexplained_torque': w.disturbance.trim(),
            'spikes': [{'t': t, 'axis': a, 'z': z} for t, a, z in w.disturbance.spikes()],
            'units': _units(), 'notes': list(w.notes)}
