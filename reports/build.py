"""Assemble a TuningReport from a FlightLog, one section builder per stage."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from logtool.airframe import load_airframe
from logtool.model import FlightLog
from reports.model import Finding, Section, TuningReport
from reports.sections import (
    actuators,
    controller,
    identification,
    noise,
    replay,
    summary,
    tracking,
)

SectionBuilder = Callable[[FlightLog], tuple[Section, list[Finding]]]
Progress = Callable[[str], None]

STAGES: tuple[tuple[str, SectionBuilder], ...] = (
    ('Flight summary', summary.build),
    ('Tracking', tracking.build),
    ('Noise and vibration', noise.build),
    ('Actuators', actuators.build),
)


def build_report(log: FlightLog, *, airframe: Path | None = None, mass: float | None = None,
                 progress: Progress | None = None) -> TuningReport:
    """Build the report's sections and ranked findings.

    Args:
        log: The flight.
        airframe: Airframe TOML: at least mass and rotors (the owner's file); known
            parameters in it complete what the log cannot identify.
        mass: Vehicle mass [kg] when no airframe file is given (geometry from the log).
        progress: Called with each stage's name before it runs.
    """
    sections: list[Section] = []
    findings: list[Finding] = []

    def add(built: tuple[Section, list[Finding]]) -> None:
        sections.append(built[0])
        findings.extend(built[1])

    for name, stage in STAGES:
        if progress:
            progress(name)
        add(stage(log))
    if progress:
        progress('Identification')
    frame, why = identification.owner_airframe(
        log, load_airframe(airframe) if airframe is not None else None, mass)
    result = identification.run(log, frame) if frame is not None else None
    add(identification.build(log, frame, result, why))
    model, sources = identification.model_airframe(frame, result)
    sections.append(controller.build(model, sources))
    if progress:
        progress('Replay')
    add(replay.build(log, model))
    findings.sort(key=lambda f: -f.severity)
    sections.append(Section('findings', 'Findings', missing=None if findings else
                            'nothing in this log calls for a change'))
    title = f'Tuning report: {Path(log.source.path).name}'
    return TuningReport(title, log.source.path, tuple(sections), tuple(findings))
