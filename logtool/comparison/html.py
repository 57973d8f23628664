"""Self-contained HTML page of a comparison (no scripts, no network references)."""

from __future__ import annotations

from html import escape
from typing import Any

STYLE = ('body{font-family:sans-serif;margin:2em;max-width:70em}table{border-collapse:collapse;'
         'margin:1em 0}td,th{border:1px solid #ccc;padding:.3em .6em;text-align:left;'
         'vertical-align:top}th{background:#f4f4f4}.should_change{color:#b35900}'
         '.critical{color:#b00}.worth_a_look{color:#665c00}.muted{color:#666}')


def _fmt(v: Any) -> str:
    if v is None:
        return '—'
    if isinstance(v, float):
        return f'{v:.4g}'
    if isinstance(v, list):
        return ', '.join(_fmt(x) for x in v)
    return escape(str(v))


def page(title: str, body: str) -> str:
    """A complete HTML document."""
    return (f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>{escape(title)}</title>'
            f'<style>{STYLE}</style></head><body>{body}</body></html>\n')


def table(head: list[str], rows: list[list[Any]]) -> str:
    """An HTML table of formatted cells."""
    th = ''.join(f'<th>{escape(h)}</th>' for h in head)
    trs = ''.join('<tr>' + ''.join(f'<td>{_fmt(c)}</td>' for c in r) + '</tr>' for r in rows)
    return f'<table><tr>{th}</tr>{trs}</table>'


def render(data: dict[str, Any]) -> str:
    """The comparison's JSON form (Comparison.to_dict) as an HTML page."""
    parts = [f'<h1>Compare flights</h1><p>Baseline <code>{escape(data["baseline"])}</code><br>'
             f'Other <code>{escape(data["other"])}</code></p><h2>Changes</h2>']
    if data['changes']:
        parts.append('<ol>' + ''.join(
            f'<li><b class="{escape(c["severity"])}">{escape(c["title"])}</b> '
            f'<span class="muted">[{escape(c["code"])}, {escape(c["severity"])}]</span><br>'
            f'{escape(c["evidence"])}<br>{escape(c["quantity"])}: {_fmt(c["baseline"])} → '
            f'{_fmt(c["other"])}, Δ {_fmt(c["delta"])} (95 % CI {_fmt(c["delta_ci"])})</li>'
            for c in data['changes']) + '</ol>')
    else:
        parts.append('<p>No change beyond its uncertainty.</p>')
    fa, fb = data['flights'].get('baseline', {}), data['flights'].get('other', {})
    keys = sorted(set(fa) | set(fb))
    parts.append('<h2>Side by side</h2>' + table(['', 'baseline', 'other'],
                                                 [[k, fa.get(k), fb.get(k)] for k in keys]))
    parts.append('<h2>No change or not determinable</h2>' + table(
        ['quantity', 'why'], [[u.get('quantity'), u.get('why')] for u in data['unchanged']]))
    params = data['parameters_changed']
    parts.append(f'<h2>Parameters changed ({len(params)})</h2>' + table(
        ['name', 'baseline', 'other'], [[k, v[0], v[1]] for k, v in params.items()]))
    return page('logtool compare', ''.join(parts))
