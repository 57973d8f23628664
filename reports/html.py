"""Render a TuningReport as one self-contained HTML file (inline CSS and SVG, no network)."""

from __future__ import annotations

import html

from reports.model import Section, Table, TuningReport

CSS = """
body{font:14px/1.45 system-ui,-apple-system,'Segoe UI',sans-serif;margin:0;color:#1d2330;
background:#f6f7f9}
main{max-width:1000px;margin:0 auto;padding:24px}
h1{font-size:22px;margin:0 0 4px}
h2{font-size:18px;border-bottom:2px solid #d5d9e0;padding-bottom:4px;margin-top:32px}
section{background:#fff;border-radius:6px;padding:4px 18px 14px;margin:16px 0;
box-shadow:0 1px 2px rgba(0,0,0,.06)}
table{border-collapse:collapse;margin:10px 0;font-size:13px}
th,td{border-bottom:1px solid #e3e6ea;padding:3px 10px;text-align:left}
th{background:#f0f2f5}
caption{caption-side:bottom;font-size:12px;color:#5b6270;text-align:left;padding-top:4px}
figure{margin:12px 0}
figcaption{font-size:12px;color:#5b6270}
figure svg{max-width:100%;height:auto}
.missing{color:#8a5a00;background:#fff6e0;padding:6px 10px;border-radius:4px}
.sev-critical{color:#fff;background:#b00020;font-weight:600}
.sev-should_change{color:#fff;background:#c45f00}.sev-worth_a_look{color:#fff;background:#607d8b}
.sev-info{color:#37474f;background:#e3e6ea}
.sev{padding:1px 6px;border-radius:3px;font-size:12px;white-space:nowrap}
ol.findings li{margin:6px 0}.fmeta{color:#5b6270;font-size:12px}
nav a{margin-right:12px}
"""
SEVERITY = {'critical': 'critical', 'should_change': 'should change',
            'worth_a_look': 'worth a look', 'info': 'info'}


def render_html(report: TuningReport) -> str:
    """Return the whole report as an HTML document string."""
    nav = ' '.join(f'<a href="#{s.key}">{html.escape(s.title)}</a>' for s in report.sections)
    body = '\n'.join(_section(s, report) for s in report.sections)
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width,initial-scale=1">'
            f'<title>{html.escape(report.title)}</title><style>{CSS}</style></head>'
            f'<body><main><h1>{html.escape(report.title)}</h1>'
            f'<p>{html.escape(report.log_path)}</p><nav>{nav}</nav>\n{body}</main></body></html>\n')


def _table(table: Table) -> str:
    head = ''.join(f'<th>{html.escape(c)}</th>' for c in table.columns)
    rows = ''.join('<tr>' + ''.join(f'<td>{html.escape(c)}</td>' for c in row) + '</tr>'
                   for row in table.rows)
    caption = f'<caption>{html.escape(table.caption)}</caption>' if table.caption else ''
    return f'<table>{caption}<thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>'


def _section(section: Section, report: TuningReport) -> str:
    parts = [f'<section id="{section.key}"><h2>{html.escape(section.title)}</h2>']
    if section.missing:
        parts.append(f'<p class="missing">Not available: {html.escape(section.missing)}.</p>')
    parts += [f'<p>{html.escape(p)}</p>' for p in section.paragraphs]
    parts += [_table(t) for t in section.tables]
    parts += [f'<figure>{f.svg}<figcaption>{html.escape(f.caption)}</figcaption></figure>'
              for f in section.figures]
    if section.key == 'findings' and report.findings:
        parts.append(f'<ol class="findings">{"".join(_finding(f) for f in report.findings)}</ol>')
    parts.append('</section>')
    return ''.join(parts)


def _finding(f: object) -> str:
    """One finding: severity badge, title, evidence, when/which motor/axis, link to its section."""
    meta = []
    if f.t is not None:
        meta.append(f't = {f.t[0]:.2f} s' if f.t[1] - f.t[0] < 0.01 else
                    f't = {f.t[0]:.2f}-{f.t[1]:.2f} s')
    if f.motor is not None:
        meta.append(f'motor {f.motor}')
    if f.axis is not None:
        meta.append(f.axis)
    meta.append(f'confidence {f.confidence:.2f}')
    meta.append(f'<code>{html.escape(f.code)}</code>')
    link = f' <a href="#{f.section}">see {html.escape(f.section)}</a>' \
        if f.section != 'findings' else ''
    return (f'<li><span class="sev sev-{f.severity}">{SEVERITY[f.severity]}</span> '
            f'<strong>{html.escape(f.title)}</strong>.{link}<br>{html.escape(f.evidence)}'
            f'<br><span class="fmeta">{" · ".join(meta)}</span></li>')
