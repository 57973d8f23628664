"""Report outputs are safe: valid JSON (null, never NaN), Markdown and HTML escape log text,
and the HTML makes no network request (everything inline)."""

from __future__ import annotations

import dataclasses
import json
import re
import warnings

import pytest

from logtool import LogImportWarning, open_log
from logtool.jsonutil import dumps
from logtool.model import make_messages, merge_messages
from reports import build_report, render_html, render_markdown
from reports.markdown import md_escape
from tests.conftest import BUNDLED

HOSTILE = '<script>alert(1)</script> v1.2 | *x* [l](javascript:alert(2)) <img src=x onerror=y>'
# anything that would fetch over the network when the HTML is opened
NETWORK = re.compile(r'(src|href|action|poster|data)\s*=\s*["\']?\s*(https?:)?//|url\(\s*["\']?'
                     r'\s*(https?:)?//|@import|<link\b|<script\b|<iframe\b|<object\b|<embed\b',
                     re.IGNORECASE)


def _strict(text: str) -> object:
    def bad(token: str) -> object:
        raise AssertionError(f'non-JSON token {token}')
    return json.loads(text, parse_constant=bad)


def test_json_helper_never_writes_nan() -> None:
    import numpy as np

    text = dumps({'a': float('nan'), 'b': [np.inf, np.float32(2.5)], 'c': np.array([np.nan])})
    assert _strict(text) == {'a': None, 'b': [None, 2.5], 'c': [None]}


def test_markdown_escape_neutralises_markup() -> None:
    out = md_escape(HOSTILE)
    assert '<' not in out and '>' not in out
    assert '\\|' in out and '\\*x\\*' in out and '\\[l\\]' in out
    assert md_escape('# heading\nnext', line_start=True) == '\\# heading next'
    assert md_escape('60.0 s') == '60.0 s'  # inline text (table cells) stays readable


@pytest.fixture(scope='module')
def hostile_report():
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(BUNDLED / 'sample.ulg')
    source = dataclasses.replace(log.source, software=HOSTILE, hardware=HOSTILE)
    messages = merge_messages(log.messages, make_messages([1.0], ['warning'], 'px4', [HOSTILE]))
    return build_report(dataclasses.replace(log, source=source, messages=messages))


def test_markdown_report_escapes_log_text(hostile_report) -> None:
    md = render_markdown(hostile_report)
    assert '<script' not in md and '<img' not in md
    assert re.search(r'(?<!\\)\]\(javascript', md) is None  # no live link
    assert '&lt;script&gt;' in md
    block: list[str] = []
    for line in [*md.splitlines(), '']:  # every row of a table keeps the header's cell count
        if line.startswith('|'):
            block.append(line)
            continue
        counts = {len(re.findall(r'(?<!\\)\|', row)) for row in block}
        assert len(counts) <= 1, block
        block = []


def test_html_report_escapes_log_text_and_makes_no_network_request(hostile_report) -> None:
    page = render_html(hostile_report)
    assert '<script' not in page.lower()
    assert '<img' not in page.lower()
    assert 'onerror=' not in page.replace('&lt;img src=x onerror=y&gt;', '')
    assert '&lt;script&gt;alert(1)&lt;/script&gt;' in page
    assert NETWORK.search(page) is None, NETWORK.search(page)


def test_report_json_is_valid_json(hostile_report) -> None:
    """What `report --json` writes (logtool.cli.report uses the same dumps)."""
    data = _strict(dumps(hostile_report.to_dict(), indent=2))
    assert isinstance(data, dict) and data['sections']
