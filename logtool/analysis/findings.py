"""Findings as data: one thing a flight-test engineer should know, with its evidence.

The JSON form of a finding is stable (see README "Finding codes"):
{"code", "severity", "title", "evidence", "t": [t0, t1] | null, "motor": int | null (1-based,
autopilot order), "axis": "roll" | "pitch" | "yaw" | null, "confidence": float}, plus the report
section ("section") and plot ("plot") the evidence points at.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Final

SEVERITIES: Final = ('critical', 'should_change', 'worth_a_look', 'info')
AXES: Final = ('roll', 'pitch', 'yaw')

# code -> one line for the README and people
CODES: Final[dict[str, str]] = {
    'no_flight': 'the log never armed, never left the ground, or is a bench/ground run',
    'crash': 'the flight ended in a crash: loss of control followed by impact, disarm in the '
             'air, or the autopilot says so',
    'loss_of_control': 'attitude error or tilt beyond the stated limits while airborne',
    'motor_failure': "one motor's output at its floor or removed while the others rise",
    'thrust_loss': 'motors on one side at their ceiling while the attitude error grows there',
    'weak_rotor': 'in steady hover one rotor needs more command than the layout explains',
    'cg_offset': 'in steady hover the roll/pitch trim says the centre of gravity is off',
    'yaw_trim': 'in steady hover the airframe needs a steady yaw torque',
    'saturation': "motor commands at the autopilot's real output ceiling or floor in the air",
    'hover_command': 'hover command so high that little control margin is left',
    'vibration': 'high vibration levels or accelerometer clipping',
    'vibration_unknown': 'the log cannot tell vibration (no on-board metric, slow IMU log)',
    'power': 'voltage sag under load, low cell voltage at landing, brown-out, current spikes',
    'log_damaged': 'damage inside the log: lost sync, corrupt records, gaps',
    'log_rate': 'the gyro is logged too slowly for noise and step analysis',
    'tracking_overshoot': 'a rate loop overshoots its setpoint steps (plausible estimate)',
    'tracking_slow': 'a rate loop responds slowly to its setpoint steps (plausible estimate)',
    'tracking_excitation': 'not enough excitation for a step-response estimate',
    'gyro_filter': 'a gyro noise peak a notch or low-pass filter should remove',
    'identification': 'a telemetry problem that limits airframe identification',
    'replay': 'a replay result worth a look',
    'failsafe': "the autopilot's failsafe fired in the air (battery, RC or data link, "
                'geofence, position estimate, kill switch or flight termination)',
    'autopilot_message': 'the autopilot reported an error or worse',
    'tuning_withheld': "the report sections' tuning advice withheld: the flight lost control",
    'estimate_disagreement': 'least squares and the EKF identify a parameter differently, beyond '
                             'their combined uncertainty',
}


@dataclass(frozen=True, slots=True)
class Finding:
    """One finding.

    Attributes:
        code: Machine-readable code, a key of CODES.
        severity: 'critical' (crash, motor failure, thrust loss), 'should_change',
            'worth_a_look' or 'info'.
        title: What it means or what to do, one line.
        evidence: The measured quantities that say so, with numbers, units and times.
        t: (t0, t1) [s from log start] where it happened, or None.
        motor: Motor number (1-based, autopilot order), or None.
        axis: 'roll', 'pitch', 'yaw' or None.
        confidence: 0..1, how sure the detector is.
        section: Key of the report section holding the evidence.
        plot: Name of the plot the evidence points at ('motor', 'attitude', ...), or None.
    """

    code: str
    severity: str
    title: str
    evidence: str
    t: tuple[float, float] | None = None
    motor: int | None = None
    axis: str | None = None
    confidence: float = 1.0
    section: str = 'findings'
    plot: str | None = None

    def __post_init__(self) -> None:
        if self.severity not in SEVERITIES:
            msg = f'finding severity must be one of {SEVERITIES}, got {self.severity!r}'
            raise ValueError(msg)
        if self.axis is not None and self.axis not in AXES:
            msg = f'finding axis must be one of {AXES} or None, got {self.axis!r}'
            raise ValueError(msg)

    @property
    def rank(self) -> int:
        """0 for critical .. 3 for info (sort key)."""
        return SEVERITIES.index(self.severity)

    def with_severity(self, severity: str) -> Finding:
        """A copy with another severity."""
        return replace(self, severity=severity)

    def to_dict(self) -> dict[str, Any]:
        """The stable JSON form (no NaN: a non-finite number becomes null)."""
        t = None if self.t is None else [_num(self.t[0]), _num(self.t[1])]
        return {'code': self.code, 'severity': self.severity, 'title': self.title,
                'evidence': self.evidence, 't': t, 'motor': self.motor, 'axis': self.axis,
                'confidence': _num(round(float(self.confidence), 3)), 'section': self.section,
                'plot': self.plot}


def _num(value: float) -> float | None:
    value = float(value)
    return round(value, 3) if math.isfinite(value) else None


def ordered(findings: list[Finding] | tuple[Finding, ...]) -> tuple[Finding, ...]:
    """Findings sorted by severity, then time of occurrence (untimed last), stable otherwise."""
    return tuple(sorted(findings, key=lambda f: (f.rank, f.t[0] if f.t else math.inf)))


def span(t0: float, t1: float) -> tuple[float, float]:
    """A (t0, t1) pair of plain floats rounded to the millisecond."""
    return (round(float(t0), 3), round(float(t1), 3))
