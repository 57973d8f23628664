"""Reports render in a real headless Chromium: no console errors, no network, all sections."""

from __future__ import annotations

import warnings

import pytest

from logtool import LogImportWarning, open_log
from reports import build_report, render_html
from tests.conftest import BUNDLED, FIXTURE_LOGS
from tests.reports.webdriver import Browser, find_browser

HEADINGS = ('Flight summary', 'Tracking', 'Noise', 'Actuators', 'Identified parameters',
            'Controller settings', 'Replay', 'Findings')
SHARED = sorted(p.name for p in FIXTURE_LOGS.iterdir()
                if p.name not in {'README.md', 'manifest.json'}) if FIXTURE_LOGS.is_dir() else []


@pytest.fixture(scope='module')
def browser():
    found = find_browser()
    if found is None:
        pytest.skip('headless Chromium not installed (Debian packages chromium and '
                    'chromium-driver; .ci/run installs them)')
    b = Browser(*found)
    yield b
    b.close()


def _report(path, out):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path)
    html = render_html(build_report(log))
    out.write_text(html, encoding='utf-8')
    return html


def _check_renders(browser, page, figures: int | None = None) -> None:
    browser.log('browser')
    browser.log('performance')
    browser.open(page)
    headings = browser.run("return [...document.querySelectorAll('h2')].map(h => h.textContent)")
    for word in HEADINGS:
        assert any(word in h for h in headings), f'no <h2> containing {word!r}: {headings}'
    rendered = browser.run('return document.querySelectorAll("figure svg").length')
    expected = page.read_text().count('<figure>') if figures is None else figures
    assert rendered == expected, f'{rendered} of {expected} figures rendered as SVG'
    errors = [e for e in browser.log('browser') if e['level'] in {'SEVERE', 'WARNING'}]
    assert not errors, errors
    external = [u for u in browser.requested_urls() if not u.startswith(('file:', 'data:'))]
    assert not external, f'the report requested {external}'


def test_bundled_sample_report_renders(browser, tmp_path) -> None:
    sample = BUNDLED / 'sample.ulg'
    if not sample.exists():
        pytest.skip('fixtures/sample.ulg not generated yet')
    page = tmp_path / 'sample.html'
    html = _report(sample, page)
    assert html.count('<figure>') >= 8, 'the sample flight supports every plot'
    _check_renders(browser, page)


@pytest.mark.slow
@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', SHARED or ['(no shared logs)'])
def test_every_shared_log_report_renders(browser, tmp_path, name: str) -> None:
    if not SHARED:
        pytest.skip(f'{FIXTURE_LOGS} absent')
    page = tmp_path / 'report.html'
    html = _report(FIXTURE_LOGS / name, page)
    assert len(html) < 10 * 2**20
    _check_renders(browser, page)


def test_checker_catches_errors_and_requests(browser, tmp_path) -> None:
    """The render check itself must fail on a page with a console error or a remote request."""
    headings = ''.join(f'<h2>{h}</h2>' for h in HEADINGS)
    page = tmp_path / 'bad.html'
    page.write_text(f'<html><body>{headings}<figure><svg></svg></figure>'
                    "<script>console.error('broken')</script></body></html>")
    with pytest.raises(AssertionError, match='broken'):
        _check_renders(browser, page)
    page.write_text(f'<html><body>{headings}<figure><svg></svg></figure>'
                    '<img src="http://127.0.0.1:9/x.png"></body></html>')
    with pytest.raises(AssertionError, match=r'127\.0\.0\.1'):
        _check_renders(browser, page)
