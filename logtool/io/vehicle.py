"""Vehicle facts shared by importers: MAVLink vehicle types and rotor counts."""

from __future__ import annotations

from typing import Final

# MAV_TYPE -> (vehicle name, number of lift rotors or None).
MAV_TYPES: Final[dict[int, tuple[str, int | None]]] = {
    1: ('fixed_wing', None),
    2: ('quadrotor', 4),
    3: ('coaxial_helicopter', 2),
    4: ('helicopter', 1),
    13: ('hexarotor', 6),
    14: ('octorotor', 8),
    15: ('tricopter', 3),
    19: ('vtol', 2),
    20: ('vtol', 4),
    21: ('vtol', None),
    22: ('vtol', None),
    29: ('dodecarotor', 12),
}

# ArduPilot FRAME_CLASS (AP_Motors motor_frame_class) -> (vehicle name, number of motors).
ARDUPILOT_FRAME_CLASSES: Final[dict[int, tuple[str, int | None]]] = {
    1: ('quadrotor', 4),
    2: ('hexarotor', 6),
    3: ('octorotor', 8),
    4: ('octorotor', 8),   # octa-quad
    5: ('hexarotor', 6),   # Y6
    6: ('helicopter', 1),
    7: ('tricopter', 3),
    8: ('single_copter', 1),
    9: ('coaxial_copter', 2),
    10: ('bicopter', 2),   # Copter's BiCopter; AP_Motors calls the class TAILSITTER
    11: ('helicopter', 2),  # dual heli
    12: ('dodecarotor', 12),
    13: ('helicopter', 4),  # heli-quad
    14: ('decarotor', 10),
    15: ('scripting', None),
    16: ('scripting', None),
    17: ('scripting', None),
}


def vehicle_from_mav_type(mav_type: object) -> tuple[str | None, int | None]:
    """Return (vehicle name, rotor count) for a MAV_TYPE value; (None, None) if unknown."""
    try:
        return MAV_TYPES.get(int(mav_type), (None, None))  # type: ignore[call-overload]
    except (TypeError, ValueError):
        return None, None
