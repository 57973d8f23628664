"""The report opens with the findings, links each to its section, marks their times on the plots,
and writes them in the stable JSON form."""

from __future__ import annotations

import json
import warnings

import pytest

from logtool import LogImportWarning, open_log
from logtool.analysis import CODES, SEVERITIES
from reports import build_report, render_html, render_markdown
from tests.conftest import fixture_log

KEYS = {'code', 'severity', 'title', 'evidence', 't', 'motor', 'axis', 'confidence'}


@pytest.fixture(scope='module')
def motor_failure_report():
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log('rrc_sitl_quadx_motorfail_m1.bin'))
    return build_report(log)


@pytest.mark.fixture_logs
def test_findings_come_first_ranked_and_stable(motor_failure_report) -> None:
    report = motor_failure_report
    assert report.sections[0].key == 'findings'
    data = json.loads(json.dumps(report.to_dict()))
    findings = data['findings']
    assert findings and all(set(f) >= KEYS for f in findings)
    assert all(f['code'] in CODES and f['severity'] in SEVERITIES for f in findings)
    ranks = [SEVERITIES.index(f['severity']) for f in findings]
    assert ranks == sorted(ranks)
    top = {(f['code'], f['motor']) for f in findings if f['severity'] == 'critical'}
    assert {('motor_failure', 1), ('crash', None)} <= top
    assert all(f['t'] is None or (len(f['t']) == 2 and f['t'][0] <= f['t'][1])
               for f in findings)
    assert data['analysis']['phases']['in_air_s'] > 20


@pytest.mark.fixture_logs
def test_html_links_findings_and_marks_plots(motor_failure_report) -> None:
    html = render_html(motor_failure_report)
    assert html.index('id="findings"') < html.index('id="summary"')
    assert 'href="#actuators"' in html                     # motor_failure -> actuators
    assert 'motor_failure m1' in html                       # the time marker's label on plots
    md = render_markdown(motor_failure_report)
    assert md.index('## Findings') < md.index('## Flight summary')
    assert '`motor_failure`' in md


@pytest.mark.fixture_logs
def test_log_that_never_flew_says_so_and_nothing_above_info() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log('px4tools_19_56_46.ulg'))
    report = build_report(log)
    assert report.findings[0].code == 'no_flight'
    assert {f.severity for f in report.findings} == {'info'}


@pytest.mark.fixture_logs
@pytest.mark.parametrize(('name', 'said'), [
    ('rrc_hw_quad_goodprop_hover1.BIN', ['LOG_BITMASK bit 0 ', 'LOG_BITMASK bit 12 ',
                                         'INS_LOG_BAT_MASK = 1', 'LOG_BITMASK = 176126']),
    ('fsyrh_log_61_2024-2-6.ulg', ['SDLOG_PROFILE bit 4 ', 'SDLOG_PROFILE bit 8 ',
                                   'SDLOG_PROFILE = 1'])])
def test_slow_gyro_advice_names_the_autopilots_unset_logging_bits(name: str,
                                                                  said: list[str]) -> None:
    """ArduCopter 4.1 logging RATE at 10 Hz (LOG_BITMASK 176126: ATTITUDE_FAST and PID unset,
    no batch sampler) and PX4 on the default profile (SDLOG_PROFILE 1) are told which bits to
    set, with the value the log had."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log(name))
    found = [f for f in build_report(log).findings if f.code == 'log_rate']
    assert found and all(s in found[0].evidence for s in said), found
