"""Physics and sensing realism of a simulated flight beyond the identification model.

Each switch but the ground is off by default (the flight is then the estimator's own model:
speed affine in the command, equal rotors, no motor delay, IMU sampled at the log rate).
Rotor inertia J_r (reaction torque J_r dw/dt, spin-signed, and the rotor gyroscopic torque)
comes from the airframe's [propulsion] J_r; wind and gusts from `Disturbances`; ESC telemetry
delay / RPM quantisation and the log rates from `SensorConfig` / `SimConfig`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from logtool.errors import LogtoolError
from logtool.geodesy import normal_gravity
from logtool.sim.rigid_body import GRAVITY


class RealismError(LogtoolError, ValueError):
    """A realism setting out of range."""


@dataclass(frozen=True, slots=True)
class Realism:
    """Realism switches.

    Attributes:
        thr_mdl_fac: Motor thrust curve in PX4's THR_MDL_FAC form: with u the command in [0, 1],
            rotor speed w = w_b + C_r sqrt(f u^2 + (1 - f) u), so with w_b = 0 the thrust is
            c_T C_r^2 (f u^2 + (1 - f) u); f = 1 is the affine speed map of the identification.
        ct_spread: Std of a per-rotor c_T factor (1 + ct_spread N(0, 1)), drawn per flight.
        motor_down_ratio: Spin-down time constant / spin-up T_m (ESCs without active braking
            slow down more slowly; Gazebo's iris: 2); 1 is the symmetric first-order motor.
        motor_delay_s: Transport delay [s] between the autopilot's output and the motor (ESC
            frame, filtering), rounded to physics steps.
        imu_sample_rate_hz: Raw IMU rate [Hz] (kHz: vibration, clipping and noise happen there);
            the logged IMU stream picks every k-th raw sample (aliasing) unless imu_average.
            None: the raw IMU runs at the physics rate when vibration is on, otherwise the IMU is
            sampled at the log rate directly.
        imu_average: The logged IMU sample is the mean of the raw samples since the last one
            (PX4's integrated sensor_combined); False picks the latest (aliasing in full).
        blades: Blades per propeller (blade-pass frequency = rotor speed x blades).
        ground: A flat ground at z = 0 NED (`altitude` m below the start): a falling vehicle
            hits it (impact spike in the accelerometer), a crash disarms, it comes to rest.
            On by default: a nominal flight never reaches it; False lets a vehicle fall on.
        gravity: Local gravity [m/s^2] (9.780 at the equator to 9.832 at the poles; the
            estimators take it from the logged latitude and altitude where there are some,
            else assume the standard GRAVITY, 9.80665, with an allowance for it). None: the
            normal gravity at `home` (`logtool.geodesy`), else the standard one; `g` is it.
        home: Latitude [deg], longitude [deg] and altitude above sea level [m] of the local
            NED origin (the ground below the start): the global position is logged (PX4
            vehicle_global_position, ArduPilot POS), flat earth around it; None logs none.
    """

    thr_mdl_fac: float = 1.0
    ct_spread: float = 0.0
    motor_down_ratio: float = 1.0
    motor_delay_s: float = 0.0
    imu_sample_rate_hz: float | None = None
    imu_average: bool = False
    blades: int = 2
    ground: bool = True
    gravity: float | None = None
    home: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        rate = self.imu_sample_rate_hz
        checks = ((0.0 <= self.thr_mdl_fac <= 1.0, f'thr_mdl_fac {self.thr_mdl_fac} not in [0, 1]'),
                  (0.0 <= self.ct_spread <= 0.3, f'ct_spread {self.ct_spread} not in [0, 0.3]'),
                  (0.2 <= self.motor_down_ratio <= 5.0,
                   f'motor_down_ratio {self.motor_down_ratio} not in [0.2, 5]'),
                  (0.0 <= self.motor_delay_s <= 0.2,
                   f'motor delay {self.motor_delay_s} s not in [0, 0.2]'),
                  (rate is None or (math.isfinite(rate) and 10.0 <= rate <= 100_000.0),
                   f'IMU sample rate {rate} Hz not in [10, 100000]'),
                  (isinstance(self.blades, int) and 1 <= self.blades <= 12,
                   f'blades {self.blades} not an integer in [1, 12]'),
                  (self.gravity is None or 9.7 <= self.gravity <= 9.9,
                   f'gravity {self.gravity} m/s^2 not in [9.7, 9.9]'),
                  (self.home is None or _valid_home(self.home),
                   f'home {self.home} not (latitude in [-90, 90] deg, longitude in [-180, 180] '
                   f'deg, altitude in [-500, 9000] m)'))
        for ok, msg in checks:
            if not ok:
                raise RealismError(msg)

    @property
    def g(self) -> float:
        """The local gravity the flight has [m/s^2]."""
        if self.gravity is not None:
            return self.gravity
        if self.home is not None:
            return float(normal_gravity(math.radians(self.home[0]), self.home[2]))
        return GRAVITY

    def to_dict(self) -> dict[str, Any]:
        """Return the settings for truth.json (gravity: the one flown)."""
        return {**asdict(self), 'gravity': self.g}


def _valid_home(home: tuple[float, float, float]) -> bool:
    """Whether `home` is (latitude, longitude, altitude) on Earth [deg, deg, m]."""
    if len(home) != 3 or not all(math.isfinite(v) for v in home):
        return False
    return abs(home[0]) <= 90.0 and abs(home[1]) <= 180.0 and -500.0 <= home[2] <= 9000.0
