"""Assemble a TuningReport from a FlightLog, one section builder per stage."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from logtool.airframe import load_airframe
from logtool.model import FlightLog
from reports.model import Finding, Section, TuningReport
from reports.sections import actuators, noise, replay, summary, tracking

SectionBuilder = Callable[[FlightLog], tuple[Section, list[Finding]]]
Progress = Callable[[str], None]

STAGES: tuple[tuple[str, SectionBuilder], ...] = (
    ('Flight summary', summary.build),
    ('Tracking', tracking.build),
    ('Noise and vibration', noise.build),
    ('Actuators', actuators.build),
)


def build_report(log: FlightLog, *, airframe: Path | None = None,
                 progress: Progress | None = None) -> TuningReport:
    """Build the report's sections and ranked findings.

    Args:
        log: The flight.
        airframe: Airframe TOML (mass, rotors, known parameters) for identification.
        progress: Called with each stage's name before it runs.
    """
    sections: list[Section] = []
    findings: list[Finding] = []
    for name, stage in STAGES:
        if progress:
            progress(name)
        section, found = stage(log)
        sections.append(section)
        findings.extend(found)
    frame = load_airframe(airframe) if airframe is not None else None
    sections.extend(_pending_sections(log, airframe))
    if progress:
        progress('Replay')
    section, found = replay.build(log, frame)
    sections.append(section)
    findings.extend(found)
    findings.sort(key=lambda f: -f.severity)
    sections.append(Section('findings', 'Findings', missing=None if findings else
                            'nothing in this log calls for a change'))
    title = f'Tuning report: {Path(log.source.path).name}'
    return TuningReport(title, log.source.path, tuple(sections), tuple(findings))


def _pending_sections(log: FlightLog, airframe: Path | None) -> list[Section]:
    """Sections whose analyses (identification, controller design, replay) are not built yet.

    They say so in one line rather than show numbers this version cannot compute.
    """
    needs = 'rotor_speed' if log.has('rotor_speed') else None
    ident = ('airframe identification is not implemented in this version of logtool'
             + ('' if needs else '; the log also has no ESC RPM (rotor_speed), so c_T, C_r, w_b '
                'and T_m could not be identified from it'))
    return [
        Section('identification', 'Identified parameters', missing=ident),
        Section('controller', 'Controller settings', missing='controller recommendations need '
                'the identified parameters, which this version does not compute yet'),
    ]
