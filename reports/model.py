"""The tuning report as pure data: sections of text, tables, figures and findings."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True, slots=True)
class Table:
    """A small table: column headers and rows of already-formatted cells."""

    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    caption: str = ''


@dataclass(frozen=True, slots=True)
class Figure:
    """A figure as inline SVG markup, with a caption."""

    svg: str
    caption: str


@dataclass(frozen=True, slots=True)
class Finding:
    """One thing to change before the next flight, with its evidence.

    Attributes:
        severity: 3 = fix before flying, 2 = should change, 1 = worth a look.
        title: What to do, imperative.
        evidence: The measured quantity that says so, with numbers and units.
        section: Key of the section holding the evidence.
    """

    severity: int
    title: str
    evidence: str
    section: str


@dataclass(frozen=True, slots=True)
class Section:
    """One report section. `missing` says, in one line, what data it needed and did not get."""

    key: str
    title: str
    paragraphs: tuple[str, ...] = ()
    tables: tuple[Table, ...] = ()
    figures: tuple[Figure, ...] = ()
    missing: str | None = None
    data: dict[str, Any] = field(default_factory=dict)  # the numbers, for JSON/Markdown


@dataclass(frozen=True, slots=True)
class TuningReport:
    """A whole report, ready to render as HTML, Markdown or JSON."""

    title: str
    log_path: str
    sections: tuple[Section, ...]
    findings: tuple[Finding, ...]

    def to_dict(self) -> dict[str, Any]:
        """Return the report's numbers and text (no figures) as JSON-ready data."""
        return {
            'title': self.title,
            'log': self.log_path,
            'sections': {s.key: {'title': s.title, 'missing': s.missing, 'data': s.data,
                                 'paragraphs': list(s.paragraphs)} for s in self.sections},
            'findings': [{'severity': f.severity, 'title': f.title, 'evidence': f.evidence,
                          'section': f.section} for f in self.findings],
        }
