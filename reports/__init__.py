"""Tuning reports: pure report data, then HTML / Markdown / JSON renderings."""

from reports.build import build_report
from reports.html import render_html
from reports.markdown import render_markdown
from reports.model import Figure, Finding, Section, Table, TuningReport

__all__ = ['Figure', 'Finding', 'Section', 'Table', 'TuningReport', 'build_report',
           'render_html', 'render_markdown']
