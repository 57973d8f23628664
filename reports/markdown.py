"""Render a TuningReport as Markdown (same numbers as the HTML, no figures)."""

from __future__ import annotations

from reports.html import SEVERITY
from reports.model import TuningReport


def render_markdown(report: TuningReport) -> str:
    """Return the report as a Markdown document."""
    lines = [f'# {report.title}', '', f'`{report.log_path}`', '']
    for section in report.sections:
        lines += [f'## {section.title}', '']
        if section.missing:
            lines += [f'Not available: {section.missing}.', '']
        lines += [p + '\n' for p in section.paragraphs]
        for table in section.tables:
            lines.append('| ' + ' | '.join(table.columns) + ' |')
            lines.append('|' + '---|' * len(table.columns))
            lines += ['| ' + ' | '.join(row) + ' |' for row in table.rows]
            lines.append('')
        if section.key == 'findings':
            lines += [f'{i}. **[{SEVERITY[f.severity]}]** `{f.code}` {f.title}. Evidence: '
                      f'{f.evidence}' + (f' (t = {f.t[0]:.2f}-{f.t[1]:.2f} s)' if f.t else '')
                      + (f' (motor {f.motor})' if f.motor else '') + '.'
                      for i, f in enumerate(report.findings, 1)]
            lines.append('')
    return '\n'.join(lines)
