"""Airframe geometry from the log's parameters when no airframe file is given.

PX4 v1.13+: CA_ROTOR_COUNT and CA_ROTORn_PX/PY/PZ [m, FRD], spin from the sign of CA_ROTORn_KM
(+ = CCW seen from above). PX4 before: the mixer of the airframe's SYS_AUTOSTART group, and
ArduPilot: FRAME_CLASS/FRAME_TYPE (Q_FRAME_* on a QuadPlane, FRAME on Copter 3.4), both from the
autopilots' own motor tables (`logtool.control.motor_layouts`). Neither older PX4 nor ArduPilot logs
hold the arm length, which must then be given.
"""

from __future__ import annotations

from collections.abc import Mapping

from logtool.airframe import Airframe, Rotor
from logtool.errors import LogtoolError


class GeometryError(LogtoolError):
    """The log does not say enough to build the airframe; the message names what is missing."""


def rotors_from_log(parameters: Mapping[str, float | int | str], *,
                    arm_length: float | None = None, n_motors: int | None = None
                    ) -> tuple[tuple[Rotor, ...] | None, list[str]]:
    """Rotor positions [m, FRD] and spins from log parameters, and what is missing for them.

    PX4 logs give positions; ArduPilot and older PX4 logs give the layout only, so their rotors
    are at `arm_length` times the table's unit positions (None: nothing can be placed, and the
    arm length is named as missing). `n_motors`: the log's motor count, which Copter 3.4's
    FRAME needs (its frame class was built into the firmware).
    """
    from logtool.control.motor_layouts import ardupilot_factors, ardupilot_frame, px4_legacy_layout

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
    frame = ardupilot_frame(parameters, n_motors)
    if frame is not None:
        factors = ardupilot_factors(*frame)
        if factors is None or not (factors[:, 2] != 0).all():
            why = 'not in AP_MotorsMatrix' if factors is None else 'motors without yaw torque'
            return None, [f'rotor geometry for ArduPilot FRAME_CLASS/FRAME_TYPE {frame} ({why})']
        layout = [(p, -r, y) for r, p, y in factors]
        what = 'ArduPilot logs carry motor angles'
    elif 'SYS_AUTOSTART' in parameters and 'MC_ROLLRATE_P' in parameters:
        autostart = int(float(parameters['SYS_AUTOSTART']))
        got = px4_legacy_layout(autostart)
        if got is None:
            return None, [f'rotor geometry for PX4 airframe SYS_AUTOSTART {autostart} (no '
                          'CA_ROTOR* parameters, and its airframe group\'s mixer is not known)']
        layout = list(got)
        what = 'PX4 logs before v1.13 carry the airframe group'
    else:
        return None, ['rotor geometry (no PX4 CA_ROTOR* or ArduPilot FRAME_CLASS parameters)']
    if n_motors is not None and len(layout) != n_motors:
        return None, [f'rotor geometry: the frame parameters give {len(layout)} motors, the log '
                      f'drives {n_motors}']
    if arm_length is None:
        return None, [f'the arm length ({what}, not distances: --arm-length M)']
    return tuple(Rotor(arm_length * x, arm_length * y, 0.0, 'ccw' if s > 0 else 'cw')
                 for x, y, s in layout), []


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
