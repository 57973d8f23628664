"""Flight simulator: ground truth with known parameters.

Closed-loop 6-DOF quad-X with the reference PID and sensor models (flight.py); the 001 tilt-rotor
plant (tiltrotor.py) flown closed loop with 001's allocation (tiltrotor_flight.py); the open-loop
plant of the 003 ducted fan (ducted_fan.py). Faults (faults.py) and realism (realism.py) are
switched in SimConfig, or from an airframe file's [simulation] table (settings.py);
random_frames.py draws airframes for tests.

World NED, body FRD, quaternions w-x-y-z, SI units, time [s] from the start of the flight.
"""

from __future__ import annotations

from typing import Final

from logtool._lazy import lazy_getattr

# Imported on first access: `from logtool.sim.output import ...` (or the report's closed loops)
# must not load the whole simulator.
_LAZY: Final = {
    'Disturbances': '.disturbances',
    'FAULT_KINDS': '.random_frames',
    'FaultError': '.faults',
    'Faults': '.faults',
    'FlightResult': '.flight',
    'MANOEUVRES': '.manoeuvres',
    'ManoeuvreError': '.manoeuvres',
    'MotorFailure': '.faults',
    'Nozzles': '.tiltrotor',
    'OutputFormatError': '.output',
    'Realism': '.realism',
    'RealismError': '.realism',
    'Reference': '.manoeuvres',
    'RotorLoss': '.faults',
    'SensorConfig': '.sensors',
    'SimConfig': '.flight',
    'TiltrotorFlight': '.tiltrotor_flight',
    'default_gains': '.flight',
    'fly_tiltrotor': '.tiltrotor_flight',
    'hover_fan_speed': '.ducted_fan',
    'make_reference': '.manoeuvres',
    'parse_fault': '.faults',
    'random_airframe': '.random_frames',
    'random_fault': '.random_frames',
    'random_realism': '.random_frames',
    'random_wind': '.random_frames',
    'save_flight': '.output',
    'simulate': '.flight',
    'simulate_ducted_fan': '.ducted_fan',
    'simulate_tiltrotor': '.tiltrotor',
}

__getattr__ = lazy_getattr(__name__, _LAZY)

__all__ = [
    'FAULT_KINDS',
    'MANOEUVRES',
    'Disturbances',
    'FaultError',
    'Faults',
    'FlightResult',
    'ManoeuvreError',
    'MotorFailure',
    'Nozzles',
    'OutputFormatError',
    'Realism',
    'RealismError',
    'Reference',
    'RotorLoss',
    'SensorConfig',
    'SimConfig',
    'TiltrotorFlight',
    'default_gains',
    'fly_tiltrotor',
    'hover_fan_speed',
    'make_reference',
    'parse_fault',
    'random_airframe',
    'random_fault',
    'random_realism',
    'random_wind',
    'save_flight',
    'simulate',
    'simulate_ducted_fan',
    'simulate_tiltrotor',
]
