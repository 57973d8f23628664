"""Airframe geometry from the log's parameters when no airframe file is given.

PX4 v1.13+: CA_ROTOR_COUNT and CA_ROTORn_PX/PY/PZ [m, FRD], spin from the sign of CA_ROTORn_KM
(+ = CCW seen from above). PX4 before (a mixer file chosen by the airframe's start script):
SYS_AUTOSTART's airframe group, 4000-4999 "Quadrotor x" (mixer quad_x: motor 1 front right
CCW, 2 rear left CCW, 3 front left CW, 4 rear right CW) and 5000-5999 "Quadrotor +" (quad_plus:
1 right, 2 left CCW; 3 front, 4 rear CW), the groups of PX4's ROMFS init.d/airframes.
ArduPilot: FRAME_CLASS/FRAME_TYPE give the motor angles and spins (quad X and +). Neither
older PX4 nor ArduPilot logs hold the arm length, which must then be given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Final

from logtool.airframe import Airframe, Rotor
from logtool.errors import LogtoolError

# ArduPilot (FRAME_CLASS, FRAME_TYPE) -> motor angles [deg, clockwise from the nose], +1 CCW
ARDUPILOT_FRAMES: Final[dict[tuple[int, int], tuple[tuple[float, int], ...]]] = {
    (1, 1): ((45.0, 1), (-135.0, 1), (-45.0, -1), (135.0, -1)),   # quad X
    (1, 0): ((90.0, 1), (-90.0, 1), (0.0, -1), (180.0, -1)),      # quad +
}


# PX4 SYS_AUTOSTART airframe group -> the same angles and spins (the quad_x / quad_plus mixers
# number and spin their motors as ArduPilot's quad X / + do)
PX4_GROUPS: Final[dict[range, tuple[tuple[float, int], ...]]] = {
    range(4000, 5000): ARDUPILOT_FRAMES[(1, 1)],
    range(5000, 6000): ARDUPILOT_FRAMES[(1, 0)],
}


class GeometryError(LogtoolError):
    """The log does not say enough to build the airframe; the message names what is missing."""


def rotors_from_log(parameters: Mapping[str, float | int | str], *,
                    arm_length: float | None = None) -> tuple[tuple[Rotor, ...] | None, list[str]]:
    """Rotor positions [m, FRD] and spins from log parameters, and what is missing for them.

    PX4 logs give positions; ArduPilot logs give motor angles only, so their rotors are at
    `arm_length` (None: nothing can be placed, and the arm length is named as missing).
    """
    if 'CA_ROTOR_COUNT' in parameters:
        n = int(parameters['CA_ROTOR_COUNT'])
        keys = [k for i in range(n) for k in (f'CA_ROTOR{i}_PX', f'CA_ROTOR{i}_PY')]
        absent = [k for k in keys if k not in parameters]
        if n < 1 or absent:
            return None, [f'PX4 rotor positions ({", ".join(absent) or "CA_ROTOR_COUNT = 0"})']
        return tuple(Rotor(float(parameters[f'CA_ROTOR{i}_PX']),
                           float(parameters[f'CA_ROTOR{i}_PY']),
                           float(parameters.get(f'CA_ROTOR{i}_PZ', 0.0)),
                           'ccw' if float(parameters.get(f'CA_ROTOR{i}_KM', 0.05)) >= 0
                           else 'cw') for i in range(n)), []
    if 'FRAME_CLASS' in parameters:
        key = (int(parameters['FRAME_CLASS']), int(parameters.get('FRAME_TYPE', 1)))
        layout = ARDUPILOT_FRAMES.get(key)
        if layout is None:
            return None, [f'rotor geometry for ArduPilot FRAME_CLASS/FRAME_TYPE {key} '
                          '(only quad X and + are known)']
        what = 'ArduPilot logs carry motor angles'
    elif 'SYS_AUTOSTART' in parameters and 'MC_ROLLRATE_P' in parameters:
        autostart = int(float(parameters['SYS_AUTOSTART']))
        layout = next((v for k, v in PX4_GROUPS.items() if autostart in k), None)
        if layout is None:
            return None, [f'rotor geometry for PX4 airframe SYS_AUTOSTART {autostart} (no '
                          'CA_ROTOR* parameters; only the quad X and + groups are known)']
        what = 'PX4 logs before v1.13 carry the airframe group'
    else:
        return None, ['rotor geometry (no PX4 CA_ROTOR* or ArduPilot FRAME_CLASS parameters)']
    if arm_length is None:
        return None, [f'the arm length ({what}, not distances: --arm-length M)']
    return tuple(Rotor(arm_length * math.cos(math.radians(a)),
                       arm_length * math.sin(math.radians(a)), 0.0,
                       'ccw' if s > 0 else 'cw') for a, s in layout), []


def airframe_from_log(parameters: Mapping[str, float | int | str], *, mass: float | None,
                      arm_length: float | None = None, name: str = 'from-log') -> Airframe:
    """Build an owner's airframe (mass + rotors) from log parameters.

    Raises:
        GeometryError: Mass or rotor geometry cannot be determined; the message names what.
    """
    rotors, missing = rotors_from_log(parameters, arm_length=arm_length)
    if mass is None:
        missing.append('the mass (--mass KG)')
    if missing or rotors is None:
        msg = ('cannot build the airframe from the log: missing ' + '; '.join(missing)
               + '; give --airframe AIRFRAME.toml')
        raise GeometryError(msg)
    return Airframe(name=name, mass=float(mass), rotors=rotors)  # type: ignore[arg-type]
