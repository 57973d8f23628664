"""Motor layouts the autopilots number their motors by, where the log holds no rotor positions.

ArduPilot: AP_MotorsMatrix's setup_*_matrix tables (libraries/AP_Motors/AP_MotorsMatrix.cpp),
keyed by (FRAME_CLASS, FRAME_TYPE). Row i is motor i + 1 (the output SERVOn_FUNCTION 33 + i
drives): its roll, pitch and yaw factors before normalisation. add_motor(angle) gives roll
cos(angle + 90 deg) = -sin(angle), pitch cos(angle); yaw is +1 for a CCW propeller, -1 CW (V
frames scale it). So the rotor sits at (x, y) = (pitch, -roll) in body FRD, at unit arm for the
angle-defined frames and in proportion for the raw-factor ones (H, I, V, Y4, Y6).

PX4 before v1.13 (no CA_ROTOR* parameters): the mixer of the airframe's SYS_AUTOSTART group
(ROMFS init.d/airframes, e.g. 12001_octo_cox sets MIXER octo_cox), with the rotor positions of
its geometry file (src/lib/mixer/MultirotorMixer/geometries/*.toml, body FRD, unit arm).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Final

import numpy as np

from logtool._params import param_int
from logtool._typing import Float2D

Factors = tuple[tuple[float, float, float], ...]   # per motor: roll, pitch, yaw


def _angles(*motors: tuple[float, float]) -> Factors:
    """Factors of motors given as (angle [deg] clockwise from the nose, yaw factor)."""
    return tuple((-math.sin(math.radians(a)), math.cos(math.radians(a)), y) for a, y in motors)


def _roll_pitch_angles(*motors: tuple[float, float, float]) -> Factors:
    """Factors of motors given as (roll angle, pitch angle [deg], yaw factor) (V-/A-tail)."""
    return tuple((math.cos(math.radians(r + 90.0)), math.cos(math.radians(p)), y)
                 for r, p, y in motors)


CCW, CW = 1.0, -1.0
_QUAD_X = _angles((45, CCW), (-135, CCW), (-45, CW), (135, CW))
_Y6_DEFAULT: Final = ((-1.0, 0.666, CCW), (1.0, 0.666, CW), (1.0, 0.666, CCW),
                      (0.0, -1.333, CW), (-1.0, 0.666, CW), (0.0, -1.333, CCW))
# (FRAME_CLASS, FRAME_TYPE) -> factors; FRAME_CLASS 1 quad, 2 hexa, 3 octa, 4 octa-quad, 5 Y6,
# 12 dodeca-hexa, 14 deca; FRAME_TYPE 0 plus, 1 X, 2 V, 3 H, 4 V-tail, 5 A-tail, 6 plus
# reversed, 10 Y6B, 11 Y6F, 12 Betaflight X, 13 DJI X, 14 clockwise X, 15 I, 16 / 17 no yaw
# torque plus / X, 18 Betaflight X reversed, 19 Y4
ARDUPILOT: Final[dict[tuple[int, int], Factors]] = {
    (1, 0): _angles((90, CCW), (-90, CCW), (0, CW), (180, CW)),
    (1, 1): _QUAD_X,
    (1, 2): _angles((45, 0.7981), (-135, 1.0), (-45, -0.7981), (135, -1.0)),
    (1, 3): _angles((45, CW), (-135, CW), (-45, CCW), (135, CCW)),
    (1, 4): _roll_pitch_angles((60, 60, 0.0), (0, -160, CW), (-60, -60, 0.0), (0, 160, CCW)),
    (1, 5): _roll_pitch_angles((60, 60, 0.0), (0, -160, CCW), (-60, -60, 0.0), (0, 160, CW)),
    (1, 6): _angles((90, CW), (-90, CW), (0, CCW), (180, CCW)),
    (1, 12): _angles((135, CW), (45, CCW), (-135, CCW), (-45, CW)),
    (1, 13): _angles((45, CCW), (-45, CW), (-135, CCW), (135, CW)),
    (1, 14): _angles((45, CCW), (135, CW), (-135, CCW), (-45, CW)),
    (1, 16): _angles((90, 0.0), (-90, 0.0), (0, 0.0), (180, 0.0)),
    (1, 17): _angles((45, 0.0), (-135, 0.0), (-45, 0.0), (135, 0.0)),
    (1, 18): _angles((135, CCW), (45, CW), (-135, CW), (-45, CCW)),
    (1, 19): ((-1.0, 1.0, CCW), (0.0, -1.0, CW), (0.0, -1.0, CCW), (1.0, 1.0, CW)),
    (2, 0): _angles((0, CW), (180, CCW), (-120, CW), (60, CCW), (-60, CCW), (120, CW)),
    (2, 1): _angles((90, CW), (-90, CCW), (-30, CW), (150, CCW), (30, CCW), (-150, CW)),
    (2, 3): ((-1.0, 0.0, CW), (1.0, 0.0, CCW), (1.0, 1.0, CW), (-1.0, -1.0, CCW),
             (-1.0, 1.0, CCW), (1.0, -1.0, CW)),
    (2, 13): _angles((30, CCW), (-30, CW), (-90, CCW), (-150, CW), (150, CCW), (90, CW)),
    (2, 14): _angles((30, CCW), (90, CW), (150, CCW), (-150, CW), (-90, CCW), (-30, CW)),
    (3, 0): _angles((0, CW), (180, CW), (45, CCW), (135, CCW), (-45, CCW), (-135, CCW),
                    (-90, CW), (90, CW)),
    (3, 1): _angles((22.5, CW), (-157.5, CW), (67.5, CCW), (157.5, CCW), (-22.5, CCW),
                    (-112.5, CCW), (-67.5, CW), (112.5, CW)),
    (3, 2): ((0.83, 0.34, CW), (-0.67, -0.32, CW), (0.67, -0.32, CCW), (-0.50, -1.00, CCW),
             (1.00, 1.00, CCW), (-0.83, 0.34, CCW), (-1.00, 1.00, CW), (0.50, -1.00, CW)),
    (3, 3): ((-1.0, 1.0, CW), (1.0, -1.0, CW), (-1.0, 0.333, CCW), (-1.0, -1.0, CCW),
             (1.0, 1.0, CCW), (1.0, -0.333, CCW), (1.0, 0.333, CW), (-1.0, -0.333, CW)),
    (3, 13): _angles((22.5, CCW), (-22.5, CW), (-67.5, CCW), (-112.5, CW), (-157.5, CCW),
                     (157.5, CW), (112.5, CCW), (67.5, CW)),
    (3, 14): _angles((22.5, CCW), (67.5, CW), (112.5, CCW), (157.5, CW), (-157.5, CCW),
                     (-112.5, CW), (-67.5, CCW), (-22.5, CW)),
    (3, 15): ((0.333, -1.0, CW), (-0.333, 1.0, CW), (1.0, -1.0, CCW), (0.333, 1.0, CCW),
              (-0.333, -1.0, CCW), (-1.0, 1.0, CCW), (-1.0, -1.0, CW), (1.0, 1.0, CW)),
    (4, 0): _angles((0, CCW), (-90, CW), (180, CCW), (90, CW), (-90, CCW), (0, CW), (90, CCW),
                    (180, CW)),
    (4, 1): _angles((45, CCW), (-45, CW), (-135, CCW), (135, CW), (-45, CCW), (45, CW),
                    (135, CCW), (-135, CW)),
    (4, 2): _angles((45, 0.7981), (-45, -0.7981), (-135, 1.0), (135, -1.0), (-45, 0.7981),
                    (45, -0.7981), (135, 1.0), (-135, -1.0)),
    (4, 3): _angles((45, CW), (-45, CCW), (-135, CW), (135, CCW), (-45, CW), (45, CCW),
                    (135, CW), (-135, CCW)),
    (4, 12): _angles((135, CW), (45, CCW), (-135, CCW), (-45, CW), (135, CCW), (45, CW),
                     (-135, CW), (-45, CCW)),
    (4, 14): _angles((45, CCW), (45, CW), (135, CW), (135, CCW), (-135, CCW), (-135, CW),
                     (-45, CW), (-45, CCW)),
    (4, 18): _angles((135, CCW), (45, CW), (-135, CW), (-45, CCW), (135, CW), (45, CCW),
                     (-135, CCW), (-45, CW)),
    (5, 10): ((-1.0, 0.5, CW), (-1.0, 0.5, CCW), (0.0, -1.0, CW), (0.0, -1.0, CCW),
              (1.0, 0.5, CW), (1.0, 0.5, CCW)),
    (5, 11): ((0.0, -1.0, CCW), (-1.0, 0.5, CCW), (1.0, 0.5, CCW), (0.0, -1.0, CW),
              (-1.0, 0.5, CW), (1.0, 0.5, CW)),
    (12, 0): _angles((0, CCW), (0, CW), (60, CW), (60, CCW), (120, CCW), (120, CW), (180, CW),
                     (180, CCW), (-120, CCW), (-120, CW), (-60, CW), (-60, CCW)),
    (12, 1): _angles((30, CCW), (30, CW), (90, CW), (90, CCW), (150, CCW), (150, CW),
                     (-150, CW), (-150, CCW), (-90, CCW), (-90, CW), (-30, CW), (-30, CCW)),
    (14, 0): _angles((0, CCW), (36, CW), (72, CCW), (108, CW), (144, CCW), (180, CW),
                     (-144, CCW), (-108, CW), (-72, CCW), (-36, CW)),
    (14, 1): _angles((18, CCW), (54, CW), (90, CCW), (126, CW), (162, CCW), (-162, CW),
                     (-126, CCW), (-90, CW), (-54, CCW), (-18, CW)),
}
ARDUPILOT[(14, 14)] = ARDUPILOT[(14, 1)]
# Y6 frame types other than Y6B / Y6F take setup_y6_matrix's default table
Y6_CLASS: Final = 5


def ardupilot_frame(params: Mapping[str, float | int | str], n_motors: int | None = None
                    ) -> tuple[int, int] | None:
    """(FRAME_CLASS, FRAME_TYPE) of an ArduPilot log: Copter's, a QuadPlane's Q_FRAME_CLASS /
    Q_FRAME_TYPE, or Copter 3.4's FRAME (a frame type only, the class built into the firmware:
    taken from `n_motors`, 4 quad, 6 hexa or Y6 (type 10), 8 octa). None when neither is logged."""
    def num(key: str, default: int) -> int:
        got = param_int(params, key)
        return default if got is None else got

    if 'FRAME_CLASS' in params:
        return num('FRAME_CLASS', -1), num('FRAME_TYPE', 1)
    if 'Q_FRAME_CLASS' in params and num('Q_ENABLE', 1):
        return num('Q_FRAME_CLASS', -1), num('Q_FRAME_TYPE', 1)
    if 'FRAME' in params and n_motors in (4, 6, 8):
        ftype = num('FRAME', -1)
        fclass = {4: 1, 6: Y6_CLASS if ftype == 10 else 2, 8: 3}[n_motors]
        return fclass, ftype
    return None


def ardupilot_factors(frame_class: int, frame_type: int) -> Float2D | None:
    """Roll, pitch, yaw factors (m, 3) of an ArduPilot frame in motor order, before
    normalisation; None for a frame AP_MotorsMatrix does not set up."""
    got = ARDUPILOT.get((frame_class, frame_type))
    if got is None and frame_class == Y6_CLASS:
        got = _Y6_DEFAULT
    return None if got is None else np.array(got, dtype=np.float64)


_R2 = math.sqrt(0.5)
_S3 = math.sqrt(3.0) / 2.0
# PX4 geometry files: per motor (x, y) [body FRD, unit arm] and spin (+1 CCW)
_PX4_GEOMETRIES: Final[dict[str, tuple[tuple[float, float, float], ...]]] = {
    'quad_x': tuple((f[1], -f[0], f[2]) for f in _QUAD_X),
    'quad_plus': ((0.0, 1.0, CCW), (0.0, -1.0, CCW), (1.0, 0.0, CW), (-1.0, 0.0, CW)),
    'hex_x': ((0.0, 1.0, CW), (0.0, -1.0, CCW), (_S3, -0.5, CW), (-_S3, 0.5, CCW),
              (_S3, 0.5, CCW), (-_S3, -0.5, CW)),
    'hex_plus': ((1.0, 0.0, CW), (-1.0, 0.0, CCW), (-0.5, -_S3, CW), (0.5, _S3, CCW),
                 (0.5, -_S3, CCW), (-0.5, _S3, CW)),
    'octa_plus': ((1.0, 0.0, CW), (-1.0, 0.0, CW), (_R2, _R2, CCW), (-_R2, _R2, CCW),
                  (_R2, -_R2, CCW), (-_R2, -_R2, CCW), (0.0, -1.0, CW), (0.0, 1.0, CW)),
    'hex_cox': ((0.5, _S3, CW), (0.5, _S3, CCW), (-1.0, 0.0, CW), (-1.0, 0.0, CCW),
                (0.5, -_S3, CW), (0.5, -_S3, CCW)),
    'octa_cox': ((_R2, _R2, CCW), (_R2, -_R2, CW), (-_R2, -_R2, CCW), (-_R2, _R2, CW),
                 (_R2, -_R2, CCW), (_R2, _R2, CW), (-_R2, _R2, CCW), (-_R2, -_R2, CW)),
    # quad_wide.toml (MIXER quad_w, the 3DR Iris): quad_x's order on the SK450's arms [m]
    'quad_wide': tuple((x / 0.2880, y / 0.2880, s) for x, y, s in (
        (0.1515, 0.245, CCW), (-0.1515, -0.1875, CCW), (0.1515, -0.245, CW),
        (-0.1515, 0.1875, CW))),
}
# SYS_AUTOSTART group -> geometry (PX4's airframe groups: 4xxx quadrotor x, 5xxx +, 6xxx
# hexarotor x, 7xxx +, 9xxx octorotor +, 10xxx quadrotor wide, 11xxx hexarotor coaxial,
# 12xxx octorotor coaxial; 8xxx octorotor x is left out: its geometry file was not at hand to
# check the motor order). A group holds the odd other frame (10040 is a hexarotor): the
# caller checks the log's motor count against the layout's.
PX4_GROUPS: Final[dict[range, str]] = {
    range(4000, 5000): 'quad_x', range(5000, 6000): 'quad_plus', range(6000, 7000): 'hex_x',
    range(7000, 8000): 'hex_plus', range(9000, 10000): 'octa_plus',
    range(10000, 11000): 'quad_wide',
    range(11000, 12000): 'hex_cox', range(12000, 13000): 'octa_cox',
}


def px4_legacy_layout(autostart: int) -> tuple[tuple[float, float, float], ...] | None:
    """(x, y, spin) per motor [unit arm, body FRD; spin +1 CCW] of a PX4 airframe group before
    v1.13, or None for a group whose mixer geometry is not known here."""
    name = next((v for k, v in PX4_GROUPS.items() if autostart in k), None)
    return None if name is None else _PX4_GEOMETRIES[name]
