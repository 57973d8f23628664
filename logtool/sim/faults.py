"""Injected faults of a simulated flight: damaged propeller, motor failure, CG offset, added mass,
vibration with accelerometer clipping, battery sag. Each is off by default and recorded in truth.

Motors are 1-based in the autopilot order (the airframe's [[rotor]] order); times in s from the
start of the flight; CG offset in m body FRD (the true CG relative to the one the rotor positions
and the controller's mixer assume).

CLI / airframe-file syntax of one fault (`parse_fault`)::

    rotor_loss:m3:10%        rotor 3 gives 10 % less thrust (and drag torque) the whole flight
    rotor_loss:m3:10%@20     ... from t = 20 s
    motor_failure:m1@20      from t = 20 s motor 1's output is at its floor (0) and it stops
    motor_failure:m1@20:motor   motor 1 stops; the autopilot's output is left free (it rises)
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from typing import Any, Final

from logtool.errors import LogtoolError

Vec3 = tuple[float, float, float]
FAILURE_MODES: Final = ('output', 'motor')
FAULT_SYNTAX: Final = ('rotor_loss:mN:P%[@T] or motor_failure:mN@T[:output|:motor] '
                       '(N motor 1-based, P percent, T seconds)')
_ROTOR_LOSS = re.compile(r'rotor_loss:m(\d+):([0-9.eE+-]+)%?(?:@([0-9.eE+-]+))?')
_MOTOR_FAILURE = re.compile(r'motor_failure:m(\d+)@([0-9.eE+-]+)(?::(output|motor))?')


class FaultError(LogtoolError, ValueError):
    """A fault specification that cannot be parsed or does not fit the airframe."""


@dataclass(frozen=True, slots=True)
class RotorLoss:
    """A damaged propeller: rotor `motor` (1-based) loses `fraction` of its c_T and c_M from t."""

    motor: int
    fraction: float
    t: float = 0.0

    def __post_init__(self) -> None:
        if self.motor < 1 or not 0.0 < self.fraction < 1.0 or not math.isfinite(self.t) \
                or self.t < 0:
            msg = (f'rotor loss m{self.motor} {100 * self.fraction:g} % @ {self.t:g} s: the motor '
                   'is 1-based, the loss between 0 and 100 %, the time >= 0 s')
            raise FaultError(msg)


@dataclass(frozen=True, slots=True)
class MotorFailure:
    """Motor `motor` (1-based) stops at t [s].

    Attributes:
        mode: 'output': the autopilot's output to that motor goes to `floor` (a PX4 / ArduPilot
            failure injection or a removed output function); 'motor': the motor or ESC dies while
            the autopilot's output stays free (it rises toward its ceiling).
        floor: The logged output [0, 1] in mode 'output'.
    """

    motor: int
    t: float
    mode: str = 'output'
    floor: float = 0.0

    def __post_init__(self) -> None:
        if self.motor < 1 or not math.isfinite(self.t) or self.t < 0 \
                or self.mode not in FAILURE_MODES or not 0.0 <= self.floor < 1.0:
            msg = (f'motor failure m{self.motor} @ {self.t:g} s ({self.mode}, floor '
                   f'{self.floor:g}): the motor is 1-based, the time >= 0 s, the mode one of '
                   f'{", ".join(FAILURE_MODES)}, the floor in [0, 1)')
            raise FaultError(msg)


@dataclass(frozen=True, slots=True)
class Faults:
    """Faults injected in one flight (all off by default).

    Attributes:
        rotor_loss: Damaged propellers.
        motor_failure: Motors that stop.
        cg_offset: True CG minus the nominal one [m, body FRD]; the controller does not know.
        added_mass: Payload at the CG [kg] the controller does not know.
        vibration_g: Accelerometer vibration at the blade-pass frequency (rotor speed x blade
            count), amplitude [g] on body z at hover speed, 0.6 of it on x and y, growing with
            rotor speed squared (an imbalance force); the sum over rotors has RMS ~ amplitude /
            sqrt 2.
        vibration_gyro: Gyro vibration amplitude [rad/s] at hover, same frequencies.
        frame_resonance: (frequency [Hz], amplitude [rad/s]) of a frame resonance every gyro
            reading carries, the rate controller's included (it passes the gyro filters): three
            tones at 0.8, 1 and 1.25 x the frequency with wandering phases (logtool.sim.imu.
            resonance); (0, 0) = none. The rate log samples it as the controller saw it.
        accel_range_g: Accelerometer full scale [g]: raw samples beyond it clip (and are
            counted, as ArduPilot's VIBE.Clip and PX4's sensor_accel.clip_counter do).
        battery_sag: Motors slowed by the sagging pack voltage V / V_ref (ESC not
            voltage-compensated); the voltage itself always sags (SensorConfig.r_internal).
        esc_compensated: With battery_sag: the ESCs hold their speed (RPM governor), so only
            the voltage and current show the sag.
    """

    rotor_loss: tuple[RotorLoss, ...] = ()
    motor_failure: tuple[MotorFailure, ...] = ()
    cg_offset: Vec3 = (0.0, 0.0, 0.0)
    added_mass: float = 0.0
    vibration_g: float = 0.0
    vibration_gyro: float = 0.0
    frame_resonance: tuple[float, float] = (0.0, 0.0)
    accel_range_g: float = 16.0
    battery_sag: bool = False
    esc_compensated: bool = False

    def __post_init__(self) -> None:
        # lists are accepted; store tuples so that equal settings compare and hash equal
        for name in ('rotor_loss', 'motor_failure', 'cg_offset', 'frame_resonance'):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        checks = ((len(self.cg_offset) == 3 and all(math.isfinite(v) and abs(v) < 1.0
                                                    for v in self.cg_offset),
                   f'cg_offset {self.cg_offset} must be three numbers below 1 m'),
                  (0.0 <= self.added_mass < 1000.0, f'added_mass {self.added_mass} must be >= 0'),
                  (0.0 <= self.vibration_g < 100.0, f'vibration {self.vibration_g} g must be >= 0'),
                  (0.0 <= self.vibration_gyro < 100.0,
                   f'gyro vibration {self.vibration_gyro} rad/s must be >= 0'),
                  (len(self.frame_resonance) == 2 and 0.0 <= self.frame_resonance[0] < 1000.0
                   and 0.0 <= self.frame_resonance[1] < 100.0,
                   f'frame resonance {self.frame_resonance} must be (Hz in [0, 1000), rad/s in '
                   '[0, 100))'),
                  (1.0 <= self.accel_range_g <= 100.0,
                   f'accelerometer range {self.accel_range_g} g must be in [1, 100]'))
        for ok, msg in checks:
            if not ok:
                raise FaultError(msg)
        motors = [f.motor for f in self.motor_failure]
        if len(set(motors)) != len(motors):
            msg = f'motor failure given twice for one motor: {motors}'
            raise FaultError(msg)

    @property
    def any(self) -> bool:
        """Return True when any fault is injected."""
        return self != Faults(accel_range_g=self.accel_range_g,
                              esc_compensated=self.esc_compensated)

    def check_motors(self, n_rotors: int) -> None:
        """Raise FaultError when a fault names a motor the airframe does not have."""
        for f in (*self.rotor_loss, *self.motor_failure):
            if f.motor > n_rotors:
                msg = f'fault on motor m{f.motor}: the airframe has {n_rotors} motors'
                raise FaultError(msg)

    def to_dict(self) -> dict[str, Any]:
        """Return the faults for truth.json (motors 1-based, percent, seconds)."""
        return {
            'any': self.any,
            'rotor_loss': [{'motor': f.motor, 'percent': 100.0 * f.fraction, 't_s': f.t}
                           for f in self.rotor_loss],
            'motor_failure': [{'motor': f.motor, 't_s': f.t, 'mode': f.mode, 'floor': f.floor}
                              for f in self.motor_failure],
            'cg_offset_m_frd': list(self.cg_offset), 'added_mass_kg': self.added_mass,
            'vibration_g': self.vibration_g, 'vibration_gyro_rad_s': self.vibration_gyro,
            'frame_resonance_hz': self.frame_resonance[0],
            'frame_resonance_rad_s': self.frame_resonance[1],
            'accel_range_g': self.accel_range_g, 'battery_sag': self.battery_sag,
            'esc_compensated': self.esc_compensated}


def parse_fault(text: str) -> RotorLoss | MotorFailure:
    """Parse one fault specification (see the module docstring).

    Raises:
        FaultError: The text matches neither form or a value is out of range.
    """
    spec = text.strip().lower()
    m = _ROTOR_LOSS.fullmatch(spec)
    try:
        if m:
            return RotorLoss(int(m[1]), float(m[2]) / 100.0, float(m[3]) if m[3] else 0.0)
        m = _MOTOR_FAILURE.fullmatch(spec)
        if m:
            return MotorFailure(int(m[1]), float(m[2]), m[3] or 'output')
    except ValueError as err:   # FaultError is a ValueError; float('1e') is one too
        if isinstance(err, FaultError):
            raise
    msg = f'fault {text!r}: expected {FAULT_SYNTAX}'
    raise FaultError(msg)


def with_faults(faults: Faults, specs: list[str]) -> Faults:
    """Return `faults` plus the parsed rotor-loss / motor-failure specifications."""
    parsed = [parse_fault(s) for s in specs]
    losses = tuple(p for p in parsed if isinstance(p, RotorLoss))
    failures = tuple(p for p in parsed if isinstance(p, MotorFailure))
    return replace(faults, rotor_loss=(*faults.rotor_loss, *losses),
                   motor_failure=(*faults.motor_failure, *failures))
