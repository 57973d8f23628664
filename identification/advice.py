"""What fed each estimate, and how to fly to identify what a log could not determine.

`data_used` lists, per identified parameter, the log segments and the excitation level its fit
used; `how_to_fly` turns every not-identifiable parameter into a manoeuvre to fly (doublets or
chirps on an axis, vertical climbs, fast forward legs) or a logging change, grouped so one
manoeuvre is named once with the parameters it gives.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Final

from identification.estimate import ParameterEstimate

# collective steps: the climb and descent accelerations swing the commands from near idle to
# well above hover (a steady climb barely moves them); with commands logged below the loop rate
# the window-integral motor map needs them (measured: C_r within 1 % in 37/40 simulated flights)
_COLLECTIVE: Final = ('collective steps: vertical climbs and descents at about 2 m/s, each started '
                      'and stopped within 0.3-0.8 s, 3-4 in a row')
# parameter -> (manoeuvre, what it excites); the manoeuvre text is what a pilot flies
MANOEUVRES: Final[dict[str, tuple[str, str]]] = {
    'C_r': (_COLLECTIVE, 'the motor commands span their range (the speed-throttle curve)'),
    'w_b': (_COLLECTIVE, 'the motor commands span their range (the speed-throttle curve)'),
    'T_m': ('collective or attitude doublets of 0.2-0.5 s, motor commands and RPM logged at '
            '>= 100 Hz', 'rotor speed transients faster than the motor time constant'),
    'c_T': ('a 10 s hover and vertical climbs / descents below 2 m/s',
            'thrust against vertical acceleration'),
    'c_M_over_J_zz': ('yaw doublets (+-60-90 deg/s, 0.5 s each way) or a yaw chirp 0.3-3 Hz',
                      'yaw angular acceleration from rotor torque'),
    'J_r_over_J_zz': ('yaw doublets (+-60-90 deg/s, 0.5 s each way) or a yaw chirp 0.3-3 Hz',
                      'yaw angular acceleration from rotor torque'),
    'J_xx': ('roll doublets (+-1 rad/s, 0.3-0.5 s) or a roll chirp 0.5-5 Hz',
             'roll angular acceleration'),
    'J_yy': ('pitch doublets (+-1 rad/s, 0.3-0.5 s) or a pitch chirp 0.5-5 Hz',
             'pitch angular acceleration'),
    'C_d_x': ('fast forward flight: straight legs at >= 6 m/s, one with and one against the '
              'wind within 15 s', 'body-x airspeed changing while the wind stays put'),
    'C_d_y': ('sideways flight: straight legs at >= 4 m/s left and right within 15 s',
              'body-y airspeed changing while the wind stays put'),
    'C_d_z': ('vertical climbs and descents at 2-4 m/s', 'body-z airspeed'),
}
NEEDS_FILE: Final = {'c_M': 'J_zz', 'J_r': 'J_zz', 'J_zz': 'c_M'}


def _fix(name: str, est: ParameterEstimate) -> tuple[str, str] | None:
    """(what to do, why) for one not-identifiable parameter, or None when nothing helps."""
    reason = est.reason or ''
    if 'RPM' in reason and ('no ' in reason or 'telemetry' in reason or 'echo' in reason):
        return ('log the rotor speeds (ESC RPM telemetry: DShot/BLHeli ESC_STATUS, '
                'ArduPilot ESC or RPM messages) at >= 50 Hz', 'RPM is needed for ' + name)
    if name in NEEDS_FILE and 'airframe file' in reason:
        other = NEEDS_FILE[name]
        return (f'give {other} in the airframe file ([inertia] or [propulsion])',
                f'flight determines only the ratio; {name} needs {other}')
    if name in NEEDS_FILE:   # the ratio itself is missing: fly what gives it
        return MANOEUVRES['c_M_over_J_zz' if name != 'J_r' else 'J_r_over_J_zz']
    if 'snapshots' in reason:
        return ('log the motor outputs at the controller rate (>= 120 Hz), or fly '
                + _COLLECTIVE, f'{name}: slow command snapshots hide what the motors got')
    if 'too slow' in reason or 'log rate' in reason.lower() or 'resolve' in reason:
        return ('log the motor commands and RPM at >= 100 Hz', f'{name}: {reason[:120]}')
    if name in MANOEUVRES:
        return MANOEUVRES[name]
    return None


def how_to_fly(params: Mapping[str, ParameterEstimate]) -> list[dict[str, Any]]:
    """Manoeuvres (or logging changes) that would identify what is missing, one per action:
    [{action, excites, parameters}] in the order of the first parameter each gives."""
    out: dict[str, dict[str, Any]] = {}
    for name, est in params.items():
        if est.identifiable:
            continue
        fix = _fix(name, est)
        if fix is None:
            continue
        action, why = fix
        entry = out.setdefault(action, {'action': action, 'excites': why, 'parameters': []})
        entry['parameters'].append(name)
    return list(out.values())


def data_used(params: Mapping[str, ParameterEstimate]) -> list[dict[str, Any]]:
    """Per identified parameter: segments (labels), their count and the excitation level."""
    rows = []
    for name, est in params.items():
        if not est.identifiable:
            continue
        rows.append({'parameter': name, 'segments': list(est.segments),
                     'n_segments': len(est.segments),
                     'excitation': est.identifiability.excitation,
                     'n_samples': est.fit.n if est.fit is not None else None})
    return rows


def markdown(params: Mapping[str, ParameterEstimate]) -> list[str]:
    """Markdown lines: the data each estimate used, then how to fly for what is missing."""
    lines = []
    used = data_used(params)
    if used:
        lines += ['', 'Data used:']
        for r in used:
            segs = r['segments']
            shown = ', '.join(segs[:3]) + (f' (+{len(segs) - 3} more)' if len(segs) > 3 else '')
            exc = r['excitation']
            lines.append(f"* {r['parameter']}: {shown or 'all in-air data'}"
                         + (f'; excitation {exc:.3g}' if exc is not None else ''))
    advice = how_to_fly(params)
    if advice:
        lines += ['', 'How to fly to identify what is missing:']
        lines += [f"* {a['action']} -> {', '.join(a['parameters'])} ({a['excites']})"
                  for a in advice]
    return lines
