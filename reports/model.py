"""The tuning report as pure data: sections of text, tables, figures and findings."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from logtool.analysis import Finding as AnalysisFinding
    from logtool.analysis import FlightAnalysis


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
    """A section's own finding (the report converts it to a logtool.analysis.Finding).

    Attributes:
        severity: 3 = fix before flying, 2 = should change, 1 = worth a look.
        title: What to do, imperative.
        evidence: The measured quantity that says so, with numbers and units.
        section: Key of the section holding the evidence.
        code: Machine-readable code (logtool.analysis.findings.CODES); None: the report
            derives it from the section and title.
    """

    severity: int
    title: str
    evidence: str
    section: str
    code: str | None = None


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
    findings: tuple[AnalysisFinding, ...]
    analysis: FlightAnalysis | None = None

    def to_dict(self) -> dict[str, Any]:
        """Return the report's numbers and text (no figures) as JSON-ready data: the sections,
        the ranked findings in their stable form, and the flight analysis behind them."""
        analysis = self.analysis.to_dict() if self.analysis is not None else {}
        analysis.pop('findings', None)
        return {
            'title': self.title,
            'log': self.log_path,
            'sections': {s.key: {'title': s.title, 'missing': s.missing, 'data': s.data,
                                 'paragraphs': list(s.paragraphs)} for s in self.sections},
            'findings': [f.to_dict() for f in self.findings],
            'analysis': analysis,
        }
