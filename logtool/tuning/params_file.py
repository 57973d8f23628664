"""Parameter files the ground stations load: PX4 QGroundControl `.params` and ArduPilot `.parm`.

QGroundControl (PX4): `#` comment lines, then one tab-separated line per parameter:
`vehicle_id  component_id  NAME  VALUE  TYPE` with TYPE the MAVLink MAV_PARAM_TYPE (6 = INT32,
9 = REAL32). ArduPilot (Mission Planner / MAVProxy): `NAME,VALUE` per line, `#` comments.
Both writers put the current value and the rule in a comment before each changed line.
"""

from __future__ import annotations

from collections.abc import Iterable

from logtool.errors import LogtoolError
from logtool.tuning.recommend import Proposal

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9


class ParamFileError(LogtoolError, ValueError):
    """A parameter file line that is not in the expected format."""


def _fmt(value: float, integer: bool) -> str:
    return str(round(value)) if integer else f'{value:.6g}'


def _comment(p: Proposal) -> str:
    return (f'# {p.name}: current {_fmt(p.current, p.integer)} -> {_fmt(p.proposed, p.integer)}'
            f'; {p.rule}').replace('\n', ' ')


def write_qgc(proposals: Iterable[Proposal], *, source: str, only_changed: bool = True) -> str:
    """QGroundControl parameter file text (PX4)."""
    lines = ['# Onboard parameters for Vehicle 1', '#',
             f'# Proposed by logtool tune from {source}', '# Stack: PX4 Pro',
             '# Current values and the rule that chose each one are in the comments.', '#',
             '# Vehicle-Id Component-Id Name Value Type']
    for p in proposals:
        if only_changed and not p.changed:
            continue
        kind = MAV_PARAM_TYPE_INT32 if p.integer else MAV_PARAM_TYPE_REAL32
        lines.append(_comment(p))
        lines.append(f'1\t1\t{p.name}\t{_fmt(p.proposed, p.integer)}\t{kind}')
    return '\n'.join(lines) + '\n'


def write_parm(proposals: Iterable[Proposal], *, source: str, only_changed: bool = True) -> str:
    """ArduPilot .parm file text."""
    lines = [f'# Proposed by logtool tune from {source}',
             '# Current values and the rule that chose each one are in the comments.']
    for p in proposals:
        if only_changed and not p.changed:
            continue
        lines.append(_comment(p))
        lines.append(f'{p.name},{_fmt(p.proposed, p.integer)}')
    return '\n'.join(lines) + '\n'


def parse_qgc(text: str) -> dict[str, float | int]:
    """Parse a QGroundControl parameter file into {NAME: value}.

    Raises:
        ParamFileError: A non-comment line without 5 tab-separated fields or a bad value/type.
    """
    out: dict[str, float | int] = {}
    for no, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith('#'):
            continue
        parts = line.split('\t')
        if len(parts) != 5:
            msg = f'line {no}: expected 5 tab-separated fields, got {len(parts)}'
            raise ParamFileError(msg)
        _, _, name, value, kind = parts
        try:
            out[name] = int(value) if int(kind) == MAV_PARAM_TYPE_INT32 else float(value)
        except ValueError:
            msg = f'line {no}: bad value {value!r} or type {kind!r} for {name}'
            raise ParamFileError(msg) from None
    return out


def parse_parm(text: str) -> dict[str, float]:
    """Parse an ArduPilot .parm file into {NAME: value}.

    Raises:
        ParamFileError: A non-comment line that is not NAME,VALUE.
    """
    out: dict[str, float] = {}
    for no, line in enumerate(text.splitlines(), 1):
        body = line.split('#', 1)[0].strip()
        if not body:
            continue
        parts = [x.strip() for x in body.replace('\t', ',').split(',')]
        if len(parts) != 2 or not parts[0]:
            msg = f'line {no}: expected NAME,VALUE'
            raise ParamFileError(msg)
        try:
            out[parts[0]] = float(parts[1])
        except ValueError:
            msg = f'line {no}: bad value {parts[1]!r} for {parts[0]}'
            raise ParamFileError(msg) from None
    return out
