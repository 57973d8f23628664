"""A table without a channel mapping: the report's sections say the columns are unmapped and how
to give the mapping (--mapping FILE), never 'no gyro channel' as if the sensors were absent."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest

from logtool import LogImportWarning, open_log
from logtool.errors import ImportIssue
from logtool.model import FlightLog, SourceInfo
from reports import build_report
from reports.sections import actuators, noise, tracking
from tests.conftest import fixture_log


def _unmapped_table() -> FlightLog:
    t = np.arange(0.0, 30.0, 0.01)
    table = pd.DataFrame({'gyro_x': np.sin(t), 'motor_1': 0.5 + 0 * t},
                         index=pd.Index(t, name='t'))
    return FlightLog(SourceInfo('tabular', 'x.csv'), topics={'x': table}, channels={},
                     issues=(ImportIssue('time_unit', "no mapping file: time from 't'"),))


def test_sections_point_to_the_mapping() -> None:
    log = _unmapped_table()
    for module in (noise, actuators, tracking):
        section, _ = module.build(log)
        assert section.missing is not None
        assert '--mapping FILE' in section.missing and 'not mapped' in section.missing
        assert 'no gyro channel' not in section.missing
        assert 'no motor commands' not in section.missing


@pytest.mark.fixture_logs
def test_report_on_an_unmapped_csv_says_to_give_the_mapping() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log('ddd_quadrotor_model_sitl_iris.csv'))   # no mapping file
    sections = {s.key: s for s in build_report(log).sections}
    for key in ('tracking', 'noise', 'actuators', 'identification', 'controller', 'replay'):
        missing = sections[key].missing or ''
        assert '--mapping FILE' in missing, (key, missing)
        assert 'no gyro channel' not in missing, (key, missing)
    assert any('--mapping FILE' in p for p in sections['summary'].paragraphs)
