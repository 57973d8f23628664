"""Random but plausible quad-X airframes and realism settings for tests (seeded, reproducible).

`random_airframe(seed)` draws a 0.8-3 kg quad X in the PX4 / ArduPilot motor order (m1 front
right CCW, m2 rear left CCW, m3 front left CW, m4 rear right CW) with hover throttle 0.4-0.6 and
thrust-to-weight about 2, so the reference PID flies it. `random_realism(seed)` and
`random_wind(seed)` draw the realism the identification must survive; `random_fault(kind,
seed, frame)` the SimConfig settings of one labelled fault.
"""

from __future__ import annotations

import math
from typing import Any, Final

import numpy as np

from logtool.airframe import Airframe, Rotor
from logtool.geodesy import ANOMALY_SD, normal_gravity
from logtool.sim.disturbances import Disturbances
from logtool.sim.faults import Faults, MotorFailure, RotorLoss
from logtool.sim.realism import Realism
from logtool.sim.rigid_body import GRAVITY
from logtool.sim.rotors import hover_speed
from logtool.sim.sensors import SensorConfig

FAULT_KINDS: Final = ('rotor_loss', 'thrust_loss', 'motor_failure', 'cg_offset', 'added_mass',
                      'vibration', 'clipping', 'battery_sag')


def quad_x_rotors(arm: float) -> tuple[Rotor, ...]:
    """Return the four rotors of a quad X with centre-to-rotor distance arm [m], autopilot order."""
    a = arm / math.sqrt(2.0)
    return (Rotor(a, a, 0.0, 'ccw'), Rotor(-a, -a, 0.0, 'ccw'), Rotor(a, -a, 0.0, 'cw'),
            Rotor(-a, a, 0.0, 'cw'))


def random_airframe(seed: int, *, rotor_inertia: bool = True) -> Airframe:
    """Draw a plausible quad-X airframe with every simulation parameter.

    Args:
        seed: Seed of the draw.
        rotor_inertia: Give the rotors an inertia J_r (1-4 x m_prop r^2 / 12 of a two-blade
            propeller sized for the arm); False sets J_r = 0 (the identification model).
    """
    rng = np.random.default_rng([seed, 7])
    mass = rng.uniform(0.8, 3.0)
    arm = 0.12 * (mass / 0.8) ** 0.4 * rng.uniform(0.9, 1.1)
    jxx = mass * arm**2 * rng.uniform(0.35, 0.5)
    w_h = rng.uniform(450.0, 1100.0)
    c_t = mass * GRAVITY / (4 * w_h**2)
    sigma_h = rng.uniform(0.4, 0.6)
    w_b = rng.uniform(0.1, 0.3) * w_h
    prop_r = 0.45 * arm          # propeller radius that fits the arm
    prop_m = 0.01 + 0.04 * prop_r / 0.12
    j_r = prop_m * prop_r**2 / 12.0 * rng.uniform(1.0, 4.0) if rotor_inertia else 0.0
    drag = rng.uniform(0.005, 0.02, 3) * mass / 1.5
    return Airframe(
        name=f'random-{seed}', mass=float(mass), rotors=quad_x_rotors(float(arm)),
        J_xx=float(jxx), J_yy=float(jxx * rng.uniform(0.95, 1.1)),
        J_zz=float(jxx * rng.uniform(1.6, 2.0)), c_T=float(c_t),
        c_M=float(c_t * rng.uniform(0.014, 0.022)), C_r=float((w_h - w_b) / sigma_h),
        w_b=float(w_b), T_m=float(rng.uniform(0.03, 0.08)), J_r=float(j_r),
        C_d_x=float(drag[0]), C_d_y=float(drag[1]), C_d_z=float(drag[2]))


def random_realism(seed: int) -> Realism:
    """Draw realism switches: thrust curve 0.5-1, c_T spread 1-4 %, motor delay 0-10 ms,
    raw IMU at 1 kHz with the logged sample the latest raw one, a start anywhere on Earth
    (latitude uniform on the sphere, altitude 0-3000 m) with its local gravity: the normal
    gravity there plus an anomaly of 1 sigma ANOMALY_SD."""
    rng = np.random.default_rng([seed, 8])
    thr, spread, delay = rng.uniform(0.5, 1.0), rng.uniform(0.01, 0.04), rng.uniform(0.0, 0.01)
    lat = float(np.degrees(np.arcsin(rng.uniform(-1.0, 1.0))))
    lon, alt = float(rng.uniform(-180.0, 180.0)), float(rng.uniform(0.0, 3000.0))
    gravity = normal_gravity(np.radians(lat), alt) + ANOMALY_SD * float(rng.standard_normal())
    return Realism(thr_mdl_fac=float(thr), ct_spread=float(spread), motor_delay_s=float(delay),
                   imu_sample_rate_hz=1000.0, gravity=float(gravity), home=(lat, lon, alt))


def random_wind(seed: int, *, mean: float = 4.0, turbulence: float = 0.5) -> Disturbances:
    """Draw a mean horizontal wind (speed up to `mean` m/s, any direction), turbulence of std
    up to `turbulence` m/s and one 1-cos gust of up to 2 m/s in the first 20 s."""
    rng = np.random.default_rng([seed, 9])
    speed, heading = rng.uniform(0.3, 1.0) * mean, rng.uniform(0, 2 * np.pi)
    gust_dir = rng.uniform(0, 2 * np.pi)
    gust = rng.uniform(0.5, 2.0)
    return Disturbances(wind=(speed * math.cos(heading), speed * math.sin(heading), 0.0),
                        gust=(gust * math.cos(gust_dir), gust * math.sin(gust_dir), 0.0),
                        gust_start=float(rng.uniform(2.0, 20.0)),
                        gust_duration=float(rng.uniform(1.0, 4.0)),
                        turbulence_std=float(rng.uniform(0.3, 1.0) * turbulence),
                        turbulence_tau=float(rng.uniform(0.5, 2.0)))


def random_fault(kind: str, seed: int, frame: Airframe, *,
                 duration: float = 60.0) -> dict[str, Any]:
    """Return SimConfig keyword arguments injecting one fault of `kind` (see FAULT_KINDS).

    rotor_loss: 10-20 % on one rotor, the whole flight (a weak rotor in hover);
    thrust_loss: from mid-flight one rotor loses so much that its hover speed would be
    1.1-1.3 x its top speed (it sits at the ceiling, attitude lost: a mechanical failure);
    motor_failure: one output to its floor from mid-flight, ground on (it crashes);
    cg_offset: 1-3 cm horizontally; added_mass: 10-25 % of the mass; vibration: 3-8 g at
    blade pass, no clipping; clipping: 20-30 g against a 16 g range; battery_sag: a small pack
    (1500-2500 mAh, 40-80 mOhm) driving the motors. Motors are drawn 1..4 (1-based); the
    injected values are in each flight's truth.json.
    """
    if kind not in FAULT_KINDS:
        msg = f'unknown fault kind {kind!r}; known: {", ".join(FAULT_KINDS)}'
        raise ValueError(msg)
    rng = np.random.default_rng([seed, 10, FAULT_KINDS.index(kind)])
    motor = int(rng.integers(1, 5))
    t_mid = float(rng.uniform(0.4, 0.6) * duration)
    out: dict[str, Any] = {}
    if kind == 'rotor_loss':
        out['faults'] = Faults(rotor_loss=(RotorLoss(motor, float(rng.uniform(0.1, 0.2))),))
    elif kind == 'thrust_loss':
        w_max = float(frame.C_r) + float(frame.w_b)  # type: ignore[arg-type]
        loss = 1.0 - (hover_speed(frame) / (rng.uniform(1.1, 1.3) * w_max)) ** 2
        out['faults'] = Faults(rotor_loss=(RotorLoss(motor, float(loss), t_mid),))
        out['realism'] = Realism(ground=True)
    elif kind == 'motor_failure':
        out['faults'] = Faults(motor_failure=(MotorFailure(motor, t_mid),))
        out['realism'] = Realism(ground=True)
    elif kind == 'cg_offset':
        r, a = rng.uniform(0.01, 0.03), rng.uniform(0, 2 * np.pi)
        out['faults'] = Faults(cg_offset=(float(r * math.cos(a)), float(r * math.sin(a)), 0.0))
    elif kind == 'added_mass':
        out['faults'] = Faults(added_mass=float(rng.uniform(0.1, 0.25) * frame.mass))
    elif kind == 'vibration':
        out['faults'] = Faults(vibration_g=float(rng.uniform(3.0, 8.0)))
    elif kind == 'clipping':
        out['faults'] = Faults(vibration_g=float(rng.uniform(20.0, 30.0)), accel_range_g=16.0)
    else:
        out['faults'] = Faults(battery_sag=True)
        out['sensors'] = SensorConfig(capacity_mah=float(rng.uniform(1500.0, 2500.0)),
                                      r_internal=float(rng.uniform(0.04, 0.08)))
    return out
