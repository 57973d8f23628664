"""Flight simulator: ground truth with known parameters.

Closed-loop 6-DOF quad-X with the reference PID and sensor models (flight.py); the 001 tilt-rotor
plant (tiltrotor.py) flown closed loop with 001's allocation (tiltrotor_flight.py); the open-loop
plant of the 003 ducted fan (ducted_fan.py). Faults (faults.py) and realism (realism.py) are
switched in SimConfig, or from an airframe file's [simulation] table (settings.py);
random_frames.py draws airframes for tests.

World NED, body FRD, quaternions w-x-y-z, SI units, time [s] from the start of the flight.
"""

from logtool.sim.disturbances import Disturbances
from logtool.sim.ducted_fan import hover_fan_speed, simulate_ducted_fan
from logtool.sim.faults import FaultError, Faults, MotorFailure, RotorLoss, parse_fault
from logtool.sim.flight import FlightResult, SimConfig, default_gains, simulate
from logtool.sim.manoeuvres import MANOEUVRES, ManoeuvreError, Reference, make_reference
from logtool.sim.output import OutputFormatError, save_flight
from logtool.sim.random_frames import (
    FAULT_KINDS,
    random_airframe,
    random_fault,
    random_realism,
    random_wind,
)
from logtool.sim.realism import Realism, RealismError
from logtool.sim.sensors import SensorConfig
from logtool.sim.tiltrotor import Nozzles, simulate_tiltrotor
from logtool.sim.tiltrotor_flight import TiltrotorFlight, fly_tiltrotor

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
