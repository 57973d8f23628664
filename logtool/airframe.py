"""Airframe description: mass, inertia, rotor geometry, propulsion and drag, with its TOML form.

The TOML schema is a stable interface (see /work/shared/spec/interfaces.md)::

    name = "fx450"
    mass = 2.125                 # kg
    [inertia]                    # kg m^2, each key optional
    J_xx = 0.0211
    [[rotor]]                    # one per rotor, in the autopilot's motor order
    x = 0.159                    # m, body FRD, from the centre of gravity
    y = 0.159
    z = 0.0
    direction = "ccw"            # seen from above
    tilt = 0.0                   # optional: rad about body y, + pitches the rotor nose-up
    [propulsion]                 # each key optional
    c_T = 1.105e-5               # N/(rad/s)^2
    c_M = 1.779e-7               # N m/(rad/s)^2
    C_r = 748.72                 # rad/s per unit throttle
    w_b = 176.79                 # rad/s
    T_m = 0.062                  # s
    J_r = 0.0                    # kg m^2
    [drag]                       # N/(m/s)^2 per body axis, each key optional
    C_d_x = 0.0101
    C_dm = 0.0                   # N m/(rad/s)^2, rotational drag (000 eq. 1-17)

Other sections (e.g. ``[ducted_fan]``, ``[tiltrotor]``, ``[meta]``) are kept verbatim in `extra`.
Only name, mass and the rotors are required; missing values are None.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from logtool.errors import ConfigError

DIRECTIONS: Final = ('ccw', 'cw')
INERTIA_KEYS: Final = ('J_xx', 'J_yy', 'J_zz')
PROPULSION_KEYS: Final = ('c_T', 'c_M', 'C_r', 'w_b', 'T_m', 'J_r')
DRAG_KEYS: Final = ('C_d_x', 'C_d_y', 'C_d_z', 'C_dm')
_TOP_KEYS: Final = {'name', 'mass', 'inertia', 'rotor', 'propulsion', 'drag'}
_ROTOR_KEYS: Final = {'x', 'y', 'z', 'direction', 'tilt'}
# (low, high) plausible range per key, in SI; a value outside names the key in the error.
_RANGES: Final[dict[str, tuple[float, float]]] = {
    'mass': (1e-3, 500.0),
    'J_xx': (1e-7, 500.0), 'J_yy': (1e-7, 500.0), 'J_zz': (1e-7, 500.0),
    'c_T': (1e-10, 1e-1), 'c_M': (1e-13, 1e-2), 'C_r': (1.0, 1e5), 'w_b': (-1e4, 1e4),
    'T_m': (1e-4, 2.0), 'J_r': (0.0, 1.0),
    'C_d_x': (0.0, 100.0), 'C_d_y': (0.0, 100.0), 'C_d_z': (0.0, 100.0), 'C_dm': (0.0, 100.0),
    'x': (-20.0, 20.0), 'y': (-20.0, 20.0), 'z': (-20.0, 20.0), 'tilt': (-math.pi, math.pi),
}


class AirframeError(ConfigError, ValueError):
    """An airframe file is missing a key, has a wrong type or a value out of range."""


@dataclass(frozen=True, slots=True)
class Rotor:
    """One rotor: position [m] in body FRD from the CG, spin seen from above, tilt [rad].

    The thrust axis is body -z rotated by `tilt` about body y: [-sin(tilt), 0, -cos(tilt)].
    """

    x: float
    y: float
    z: float = 0.0
    direction: str = 'ccw'
    tilt: float = 0.0

    @property
    def spin(self) -> int:
        """Return +1 for CCW seen from above (yaw reaction +tau_z in FRD), -1 for CW."""
        return 1 if self.direction == 'ccw' else -1


@dataclass(frozen=True, slots=True)
class Airframe:
    """A multirotor's physical parameters (SI). None means 'not known'."""

    name: str
    mass: float
    rotors: tuple[Rotor, ...]
    J_xx: float | None = None
    J_yy: float | None = None
    J_zz: float | None = None
    c_T: float | None = None
    c_M: float | None = None
    C_r: float | None = None
    w_b: float | None = None
    T_m: float | None = None
    J_r: float | None = None
    C_d_x: float | None = None
    C_d_y: float | None = None
    C_d_z: float | None = None
    C_dm: float | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def n_rotors(self) -> int:
        """Return the number of rotors."""
        return len(self.rotors)

    @property
    def arm_length(self) -> float:
        """Return the mean horizontal centre-to-rotor distance l_r [m]."""
        return sum(math.hypot(r.x, r.y) for r in self.rotors) / len(self.rotors)

    def missing(self, keys: tuple[str, ...]) -> list[str]:
        """Return those of `keys` whose value is None."""
        return [k for k in keys if getattr(self, k) is None]

    def require(self, keys: tuple[str, ...], *, purpose: str) -> None:
        """Raise AirframeError naming the keys `purpose` needs that are not given."""
        missing = self.missing(keys)
        if missing:
            msg = f'airframe {self.name!r}: {purpose} needs {", ".join(missing)}'
            raise AirframeError(msg)

    def to_dict(self) -> dict[str, Any]:
        """Return the TOML-shaped dictionary (absent values left out)."""
        out: dict[str, Any] = {'name': self.name, 'mass': self.mass}
        for section, keys in (('inertia', INERTIA_KEYS), ('propulsion', PROPULSION_KEYS),
                              ('drag', DRAG_KEYS)):
            values = {k: getattr(self, k) for k in keys if getattr(self, k) is not None}
            if values:
                out[section] = values
        out['rotor'] = [{'x': r.x, 'y': r.y, 'z': r.z, 'direction': r.direction,
                         **({'tilt': r.tilt} if r.tilt else {})} for r in self.rotors]
        out.update(self.extra)
        return out


def load_airframe(path: Path | str) -> Airframe:
    """Read and validate an airframe TOML file.

    Raises:
        AirframeError: The file cannot be read or a key is missing, mistyped or out of range.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        msg = f'{path}: cannot read airframe file: {err}'
        raise AirframeError(msg) from err
    try:
        return airframe_from_dict(data)
    except AirframeError as err:
        msg = f'{path}: {err}'
        raise AirframeError(msg) from None


def airframe_from_dict(data: Mapping[str, Any]) -> Airframe:
    """Validate a TOML-shaped mapping and build the Airframe; errors name the offending key."""
    if not isinstance(data.get('name'), str) or not data['name']:
        msg = "'name' must be a non-empty string"
        raise AirframeError(msg)
    values: dict[str, Any] = {'name': data['name'], 'mass': _number(data, 'mass', 'mass')}
    for section, keys in (('inertia', INERTIA_KEYS), ('propulsion', PROPULSION_KEYS),
                          ('drag', DRAG_KEYS)):
        table = data.get(section, {})
        if not isinstance(table, Mapping):
            msg = f'[{section}] must be a table'
            raise AirframeError(msg)
        unknown = set(table) - set(keys)
        if unknown:
            msg = f'[{section}] has unknown keys {sorted(unknown)}; allowed: {list(keys)}'
            raise AirframeError(msg)
        for key in keys:
            if key in table:
                values[key] = _number(table, key, f'{section}.{key}')
    values['rotors'] = _rotors(data.get('rotor'))
    values['extra'] = {k: v for k, v in data.items() if k not in _TOP_KEYS}
    _check_plain(values['extra'], '')
    frame = Airframe(**values)
    _check_inertia(frame)
    _check_geometry(frame)
    return frame


def dump_airframe(frame: Airframe) -> str:
    """Return the airframe as TOML text in the stable schema (loads back equal)."""
    data = frame.to_dict()
    lines = [f'name = {_toml_value(data["name"])}', f'mass = {_toml_value(data["mass"])}']
    rest = {k: v for k, v in data.items() if k not in {'name', 'mass', 'rotor'}}
    lines += [f'{k} = {_toml_value(v)}' for k, v in rest.items() if not isinstance(v, Mapping)]
    for key, value in rest.items():
        if isinstance(value, Mapping):
            _dump_table(key, value, lines)
    for rotor in data['rotor']:
        lines += ['', '[[rotor]]', *(f'{k} = {_toml_value(v)}' for k, v in rotor.items())]
    return '\n'.join(lines) + '\n'


def _dump_table(name: str, table: Mapping[str, Any], lines: list[str]) -> None:
    lines += ['', f'[{name}]']
    lines += [f'{k} = {_toml_value(v)}' for k, v in table.items() if not isinstance(v, Mapping)]
    for key, value in table.items():
        if isinstance(value, Mapping):
            _dump_table(f'{name}.{key}', value, lines)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int | float):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, str):
        return '"' + value.replace('\\', '\\\\').replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return '[' + ', '.join(_toml_value(v) for v in value) + ']'
    msg = f'cannot write {type(value).__name__} to airframe TOML'
    raise AirframeError(msg)


def _number(table: Mapping[str, Any], key: str, where: str) -> float:
    if key not in table:
        msg = f"'{where}' is required"
        raise AirframeError(msg)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        msg = f"'{where}' must be a finite number, got {value!r}"
        raise AirframeError(msg)
    low, high = _RANGES[key]
    if not low <= value <= high:
        msg = f"'{where}' = {value!r} is outside the plausible range [{low:g}, {high:g}] (SI units)"
        raise AirframeError(msg)
    return float(value)


def _rotors(raw: Any) -> tuple[Rotor, ...]:
    if not isinstance(raw, list) or not raw:
        msg = "at least one [[rotor]] table is required"
        raise AirframeError(msg)
    rotors = []
    for i, table in enumerate(raw):
        where = f'rotor[{i}]'
        if not isinstance(table, Mapping):
            msg = f'{where} must be a table'
            raise AirframeError(msg)
        unknown = set(table) - _ROTOR_KEYS
        if unknown:
            msg = f'{where} has unknown keys {sorted(unknown)}; allowed: {sorted(_ROTOR_KEYS)}'
            raise AirframeError(msg)
        direction = table.get('direction')
        if direction not in DIRECTIONS:
            msg = f"'{where}.direction' must be \"ccw\" or \"cw\", got {direction!r}"
            raise AirframeError(msg)
        coords = {k: _number(table, k, f'{where}.{k}') if k in table or k in 'xy' else 0.0
                  for k in ('x', 'y', 'z', 'tilt')}
        rotors.append(Rotor(coords['x'], coords['y'], coords['z'], direction, coords['tilt']))
    return tuple(rotors)


def _check_inertia(frame: Airframe) -> None:
    """Principal moments of a rigid body obey the triangle inequality.

    Measured tables break it a little (FX350 of 000: J_xx + J_yy = 0.84 J_zz), so only a breach
    by more than a factor 2 (a units or typing error) is rejected.
    """
    j = (frame.J_xx, frame.J_yy, frame.J_zz)
    if any(v is None for v in j):
        return
    a, b, c = (float(v) for v in j)  # type: ignore[arg-type]
    if 2 * (a + b) < c or 2 * (a + c) < b or 2 * (b + c) < a:
        msg = (f"'inertia' J_xx, J_yy, J_zz = {j} break the triangle inequality of a rigid "
               'body by more than a factor 2')
        raise AirframeError(msg)


MIN_ARM_M: Final = 0.005  # a rotor closer to the CG than this [m] gives no roll/pitch authority
_OWN_ACTUATION: Final = ('ducted_fan', 'tiltrotor')  # sections whose vehicles fly otherwise


def _check_plain(value: Any, where: str) -> None:
    """Extra sections hold numbers, text, booleans, arrays and tables only (no TOML dates:
    they are not JSON and not physics), and no NaN or infinity."""
    if isinstance(value, Mapping):
        for key, item in value.items():
            _check_plain(item, f'{where}.{key}' if where else str(key))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _check_plain(item, f'{where}[{i}]')
    elif isinstance(value, float) and not math.isfinite(value):
        msg = f"'{where}' must be finite, got {value!r}"
        raise AirframeError(msg)
    elif not isinstance(value, str | int | float | bool):
        msg = (f"'{where}' = {value!r} is a {type(value).__name__}; airframe files take "
               'numbers, text, booleans, arrays and tables only')
        raise AirframeError(msg)


def _check_geometry(frame: Airframe) -> None:
    """A multirotor that can fly: >= 3 rotors off the CG, surrounding it, spinning both ways.

    Vehicles with their own attitude actuation (a [ducted_fan] or [tiltrotor] section) and
    tilted rotors are exempt from the layout rules.
    """
    if any(k in frame.extra for k in _OWN_ACTUATION):
        return
    n = frame.n_rotors
    if n < 3:
        msg = (f'{n} rotor{"s" if n > 1 else ""}: a multirotor needs at least 3 (one or two fly '
               'only with a [ducted_fan] or [tiltrotor] section)')
        raise AirframeError(msg)
    arms = [math.hypot(r.x, r.y) for r in frame.rotors]
    near = [i for i, a in enumerate(arms) if a < MIN_ARM_M]
    if near:
        msg = (f"'rotor[{near[0]}]' x, y = ({frame.rotors[near[0]].x:g}, "
               f'{frame.rotors[near[0]].y:g}) m: every rotor must be at least {MIN_ARM_M:g} m '
               'from the CG horizontally (arm length 0 gives no roll or pitch authority)')
        raise AirframeError(msg)
    if any(r.tilt for r in frame.rotors):
        return
    if len({r.direction for r in frame.rotors}) < 2:
        msg = (f"'rotor[*].direction': all {n} rotors spin {frame.rotors[0].direction}; yaw "
               'needs rotors spinning both ways (ccw and cw)')
        raise AirframeError(msg)
    angles = sorted(math.atan2(r.y, r.x) for r in frame.rotors)
    gaps = [b - a for a, b in itertools.pairwise(angles)]
    gaps.append(angles[0] + 2 * math.pi - angles[-1])
    if max(gaps) > math.pi + 1e-9:
        msg = ("'rotor[*].x, y': the rotors do not surround the CG (they all lie in one "
               'half-plane through it), so no positive thrusts balance roll and pitch')
        raise AirframeError(msg)
