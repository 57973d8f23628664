"""Hand-made flights for the detector unit tests: a PX4 quad X at 100 Hz whose channels the test
shapes, with phases given directly (FlightPhases)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from logtool.analysis.context import Flight
from logtool.errors import ImportIssue
from logtool.model import FlightLog, SourceInfo, make_channel, make_messages
from logtool.model.phases import FlightPhases

RATE = 100.0
# PX4 quad X: 1 front-right CCW, 2 rear-left CCW, 3 front-left CW, 4 rear-right CW
PX4_QUAD_X = {'CA_ROTOR_COUNT': 4,
              'CA_ROTOR0_PX': 0.15, 'CA_ROTOR0_PY': 0.15, 'CA_ROTOR0_KM': 0.05,
              'CA_ROTOR1_PX': -0.15, 'CA_ROTOR1_PY': -0.15, 'CA_ROTOR1_KM': 0.05,
              'CA_ROTOR2_PX': 0.15, 'CA_ROTOR2_PY': -0.15, 'CA_ROTOR2_KM': -0.05,
              'CA_ROTOR3_PX': -0.15, 'CA_ROTOR3_PY': 0.15, 'CA_ROTOR3_KM': -0.05}


@dataclass
class Synthetic:
    """A flight of `duration` s in the air from `takeoff` to `landing` (hovering between)."""

    duration: float = 40.0
    takeoff: float = 2.0
    landing: float = 38.0
    t: np.ndarray = field(init=False)
    motor: np.ndarray = field(init=False)
    euler: np.ndarray = field(init=False)
    euler_sp: np.ndarray = field(init=False)
    gyro: np.ndarray = field(init=False)
    rate_sp: np.ndarray = field(init=False)
    accel: np.ndarray = field(init=False)
    z: np.ndarray = field(init=False)
    voltage: np.ndarray = field(init=False)
    current: np.ndarray = field(init=False)
    rpm: np.ndarray | None = None
    velocity: np.ndarray | None = None     # (n, 3) NED [m/s]; None: no velocity channel
    parameters: dict = field(default_factory=lambda: dict(PX4_QUAD_X))
    setpoint_until: float | None = None    # attitude setpoints logged only before this [s]
    topics: dict[str, pd.DataFrame] = field(default_factory=dict)
    issues: tuple[ImportIssue, ...] = ()
    messages: list[tuple[float, str, str]] = field(default_factory=list)
    hover: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        n = round(self.duration * RATE)
        self.t = np.arange(n) / RATE
        air = self.air
        rng = np.random.default_rng(0)
        self.motor = np.where(air[:, None], 0.5, 0.0) + 0.005 * rng.standard_normal((n, 4)) * \
            air[:, None]
        self.euler = 0.005 * rng.standard_normal((n, 3))
        self.euler_sp = np.zeros((n, 3))
        self.rate_sp = 0.02 * rng.standard_normal((n, 3))
        self.gyro = self.rate_sp + 0.005 * rng.standard_normal((n, 3))
        self.accel = np.tile([0.0, 0.0, -9.81], (n, 1)) + 0.3 * rng.standard_normal((n, 3))
        climb = np.clip((self.t - self.takeoff) / 3.0, 0, 1) * \
            np.clip((self.landing - self.t) / 3.0, 0, 1)
        self.z = -5.0 * climb
        self.voltage = np.full(n, 16.4) - 0.6 * air
        self.current = np.where(air, 20.0, 0.5)

    @property
    def air(self) -> np.ndarray:
        """In-air mask on the grid."""
        return (self.t >= self.takeoff) & (self.t <= self.landing)

    def phases(self) -> FlightPhases:
        """Armed over the whole log, in the air from take-off to landing."""
        air = ((self.takeoff, self.landing),)
        hover = self.hover if self.hover is not None else ((self.takeoff + 4, self.landing - 4),)
        return FlightPhases(armed=((0.0, self.duration - 0.5),), in_air=air,
                            takeoffs=(self.takeoff,), landings=(self.landing,), hover=hover,
                            source='test')

    def log(self) -> FlightLog:
        """The canonical log."""
        t = self.t
        roll, pitch, yaw = self.euler.T
        cr, sr, cp, sp, cy, sy = (np.cos(roll / 2), np.sin(roll / 2), np.cos(pitch / 2),
                                  np.sin(pitch / 2), np.cos(yaw / 2), np.sin(yaw / 2))
        q = {'w': cr * cp * cy + sr * sp * sy, 'x': sr * cp * cy - cr * sp * sy,
             'y': cr * sp * cy + sr * cp * sy, 'z': cr * cp * sy - sr * sp * cy}
        xyz = ('x', 'y', 'z')
        sp = t < (np.inf if self.setpoint_until is None else self.setpoint_until)
        channels = {
            'motor': make_channel('motor', t, {f'm{i + 1}': self.motor[:, i] for i in range(4)}),
            'euler': make_channel('euler', t, dict(zip(('roll', 'pitch', 'yaw'), self.euler.T,
                                                       strict=True))),
            'euler_setpoint': make_channel('euler_setpoint', t[sp], dict(
                zip(('roll', 'pitch', 'yaw'), self.euler_sp[sp].T, strict=True))),
            'attitude': make_channel('attitude', t, q),
            'gyro': make_channel('gyro', t, dict(zip(xyz, self.gyro.T, strict=True))),
            'rate_setpoint': make_channel('rate_setpoint', t,
                                          dict(zip(xyz, self.rate_sp.T, strict=True))),
            'accel': make_channel('accel', t, dict(zip(xyz, self.accel.T, strict=True))),
            'position': make_channel('position', t, {'x': 0 * t, 'y': 0 * t, 'z': self.z}),
            'battery': make_channel('battery', t, {'voltage': self.voltage,
                                                   'current': self.current}),
        }
        if self.velocity is not None:
            channels['velocity'] = make_channel('velocity', t, dict(zip(xyz, self.velocity.T,
                                                                        strict=True)))
        if self.rpm is not None:
            channels['rotor_speed'] = make_channel('rotor_speed', t, {
                f'm{i + 1}': self.rpm[:, i] for i in range(4)})
        msgs = make_messages(np.array([m[0] for m in self.messages], dtype=float),
                             [m[1] for m in self.messages], ['test'] * len(self.messages),
                             [m[2] for m in self.messages])
        topics = {'x': pd.DataFrame({'v': t}, index=pd.Index(t, name='t')), **self.topics}
        return FlightLog(SourceInfo('ulog', 'synthetic.ulg', 'px4', 'quadrotor'), topics=topics,
                         parameters=self.parameters, channels=channels, messages=msgs,
                         issues=self.issues)

    def flight(self) -> Flight:
        """The detectors' view of it."""
        return Flight(self.log(), self.phases())

    def at(self, t0: float, t1: float | None = None) -> np.ndarray:
        """Mask of t0 <= t (< t1)."""
        return (self.t >= t0) & (self.t < (np.inf if t1 is None else t1))
