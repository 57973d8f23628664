"""Assemble a TuningReport from a FlightLog: the flight analysis (logtool.analysis: phases,
detectors, identification, noise spectra, controller settings, replays and what-if flights)
computed once, then one section builder per stage rendering it; the findings summary opens the
report."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from logtool.airframe import load_airframe
from logtool.analysis import Finding as AnalysisFinding
from logtool.analysis import FlightAnalysis, analyse
from logtool.model import FlightLog
from reports.figures import time_markers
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
)
# Section findings whose subject a detector of logtool.analysis now owns (with its own rule,
# the in-air data and the real output range): the section's older version is dropped.
SUPERSEDED = frozenset({'log_damaged', 'saturation', 'cg_offset', 'yaw_trim', 'weak_rotor',
                        'vibration', 'tracking_overshoot', 'identification'})
SEVERITY_OF = {3: 'should_change', 2: 'should_change', 1: 'worth_a_look'}
MARKED = ('critical', 'should_change', 'worth_a_look')


def build_report(log: FlightLog, *, airframe: Path | None = None, mass: float | None = None,
                 progress: Progress | None = None,
                 analysis: FlightAnalysis | None = None) -> TuningReport:
    """Build the report's sections and ranked findings.

    Args:
        log: The flight.
        airframe: Airframe TOML: at least mass and rotors (the owner's file); known
            parameters in it complete what the log cannot identify.
        mass: Vehicle mass [kg] when no airframe file is given (geometry from the log).
        progress: Called with each stage's name before it runs.
        analysis: The flight's analysis when already computed (else computed here).
    """
    if analysis is None:
        frame = load_airframe(airframe) if airframe is not None else None
        analysis = analyse(log, airframe=frame, mass=mass, progress=progress)
    sections: list[Section] = []
    found: list[Finding] = []

    def add(built: tuple[Section, list[Finding]]) -> None:
        sections.append(built[0])
        found.extend(built[1])

    with time_markers(markers(analysis.findings)):
        for name, stage in STAGES:
            if progress:
                progress(name)
            add(stage(log))
        if progress:
            progress('Rendering')
        add(tracking.build(log, analysis.loops))
        add(noise.build(log, analysis.spectra, analysis.controller))
        add(actuators.build(log, analysis.actuators))
        add(identification.build(log, analysis.frame, analysis.identification,
                                 analysis.frame_why))
        sections.append(controller.build(log, analysis.model, analysis.model_sources,
                                         analysis.controller))
        add(replay.build(log, analysis.model, runs=analysis.replay))
    analysis = analysis.with_findings(from_sections(found))
    keys = {s.key for s in sections}
    findings = tuple(f if f.section in keys else _in_findings(f) for f in analysis.findings)
    sections.insert(0, Section('findings', 'Findings', paragraphs=_summary_line(analysis),
                               missing=None if findings else
                               'nothing in this log calls for a change'))
    title = f'Tuning report: {Path(log.source.path).name}'
    return TuningReport(title, log.source.path, tuple(sections), findings, analysis)


def section_code(f: Finding) -> str:
    """The code of a section's finding: its own, else derived from its section and title."""
    if f.code:
        return f.code
    title = f.title.lower()
    by_section = {
        'summary': 'log_damaged' if 'damaged' in title else
                   'log_rate' if 'faster' in title else 'summary',
        'actuators': 'saturation' if 'saturat' in title else
                     'hover_command' if 'hover throttle' in title or 'weight' in title
                     else 'cg_offset',
        'noise': 'vibration' if 'vibration' in title else 'gyro_filter',
        'tracking': 'tracking_overshoot',
        'identification': 'identification',
        'replay': 'replay',
    }
    return by_section.get(f.section, f.section)


def from_sections(found: list[Finding]) -> list[AnalysisFinding]:
    """The sections' findings as analysis findings, minus those a detector supersedes."""
    out = []
    for f in found:
        code = section_code(f)
        if code in SUPERSEDED:
            continue
        out.append(AnalysisFinding(code, SEVERITY_OF.get(f.severity, 'worth_a_look'), f.title,
                                   f.evidence, confidence=0.7, section=f.section))
    return out


def markers(findings: tuple[AnalysisFinding, ...]) -> list[tuple[float, float, str, str]]:
    """Time markers (t0, t1, label, severity) of the timed findings above info."""
    return [(f.t[0], f.t[1], f.code + (f' m{f.motor}' if f.motor else ''), f.severity)
            for f in findings if f.t is not None and f.severity in MARKED]


def _in_findings(f: AnalysisFinding) -> AnalysisFinding:
    import dataclasses

    return dataclasses.replace(f, section='findings')


def _summary_line(analysis: FlightAnalysis) -> tuple[str, ...]:
    ph = analysis.phases
    counts = {s: sum(f.severity == s for f in analysis.findings) for s in MARKED}
    flight = ('' if ph is None else
              f'{ph.in_air_s:.1f} s in the air of {ph.armed_s:.1f} s armed ({ph.source}). ')
    return (flight + f'{counts["critical"]} critical, {counts["should_change"]} to change, '
            f'{counts["worth_a_look"]} worth a look. Times mark the plots below where a '
            'finding happened.',)
