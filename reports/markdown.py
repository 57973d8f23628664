"""Render a TuningReport as Markdown (same numbers as the HTML, no figures)."""

from __future__ import annotations

import html
import re
from typing import Final

from reports.html import SEVERITY
from reports.model import TuningReport

_INLINE: Final = re.compile(r'([\\`*_\[\]|~])')  # emphasis, code, links, table cells, strike
_LINE_START: Final = re.compile(r'^(\s*)([#+=-]|\d+(?=[.)]))')  # headings, lists, rules


def md_escape(text: object, *, line_start: bool = False) -> str:
    """Log-derived text as literal Markdown: HTML and Markdown markup escaped, one line.

    A log's version string or messages must not execute as HTML where the Markdown is rendered
    (&, <, > become entities) nor break the document (`|` splits a table row, `*`, `_`, `[`
    and backticks start markup; with `line_start`, a leading `#`, `-`, `1.` starts a block).
    """
    flat = ' '.join(str(text).split('\n'))
    flat = html.escape(flat.replace('\r', ' '), quote=False)
    flat = _INLINE.sub(r'\\\1', flat)
    if not line_start:
        return flat
    return _LINE_START.sub(lambda m: m.group(1) + (m.group(2) + '\\' if m.group(2)[0].isdigit()
                                                   else '\\' + m.group(2)), flat)


def render_markdown(report: TuningReport) -> str:
    """Return the report as a Markdown document."""
    e = md_escape
    lines = [f'# {e(report.title)}', '', e(report.log_path, line_start=True), '']
    for section in report.sections:
        lines += [f'## {e(section.title)}', '']
        if section.missing:
            lines += [f'Not available: {e(section.missing)}.', '']
        lines += [e(p, line_start=True) + '\n' for p in section.paragraphs]
        for table in section.tables:
            lines.append('| ' + ' | '.join(map(e, table.columns)) + ' |')
            lines.append('|' + '---|' * len(table.columns))
            lines += ['| ' + ' | '.join(map(e, row)) + ' |' for row in table.rows]
            lines.append('')
        if section.key == 'findings':
            lines += [f'{i}. **[{SEVERITY[f.severity]}]** `{f.code}` {e(f.title)}. Evidence: '
                      f'{e(f.evidence)}' + (f' (t = {f.t[0]:.2f}-{f.t[1]:.2f} s)' if f.t else '')
                      + (f' (motor {f.motor})' if f.motor else '') + '.'
                      for i, f in enumerate(report.findings, 1)]
            lines.append('')
    return '\n'.join(lines)
