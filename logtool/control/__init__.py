"""Controllers, observers and allocation as pure numerics on arrays (no pandas, no FlightLog).

Each block is a frozen parameter object with an explicit state, `reset()` and a compiled `run`
over a whole signal (numba kernels, `@njit(cache=True)`).
"""

from logtool.control.allocation import PriorityAllocator, decouple, tiltrotor_allocate
from logtool.control.ardupilot_rate import ArdupilotRateController, ArdupilotRateParams
from logtool.control.cfo import Cfo2, Cfo3
from logtool.control.hod import Hod
from logtool.control.indi import IndiRate, butter2, indi_position, so3_error
from logtool.control.ladrc import Ladrc, Leso, TrackingDifferentiator, fhan, nozzle_torque
from logtool.control.mcc import Mcc2, Mcc3, position_p, table6_channel, throttles
from logtool.control.px4_rate import Px4RateController, Px4RateParams

__all__ = [
    'ArdupilotRateController',
    'ArdupilotRateParams',
    'Cfo2',
    'Cfo3',
    'Hod',
    'IndiRate',
    'Ladrc',
    'Leso',
    'Mcc2',
    'Mcc3',
    'PriorityAllocator',
    'Px4RateController',
    'Px4RateParams',
    'TrackingDifferentiator',
    'butter2',
    'decouple',
    'fhan',
    'indi_position',
    'nozzle_torque',
    'position_p',
    'so3_error',
    'table6_channel',
    'throttles',
    'tiltrotor_allocate',
]
