"""`info --json` flight and messages keys, on shared logs through the CLI."""

from __future__ import annotations

import json
import warnings

import pytest
from typer.testing import CliRunner

from logtool import LogImportWarning, open_log
from logtool.cli import app
from tests.conftest import fixture_log

runner = CliRunner()


def _reject(constant: str) -> None:
    msg = f'{constant} is not JSON'
    raise ValueError(msg)


def _info(name: str) -> dict:
    result = runner.invoke(app, ['info', '--json', str(fixture_log(name))])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout, parse_constant=_reject)


@pytest.mark.parametrize(('name', 'in_air_s'), [
    ('rrc_hw_quad_goodprop_hover1.BIN', 81.65 - 12.10),   # EV 28 -> EV 18
    ('stifael_14_19_29.ulg', 53.57 - 44.89),               # vehicle_land_detected
    ('pyulog_sample.ulg', 0.0),                            # never armed
])
def test_info_json_flight_and_messages(name: str, in_air_s: float) -> None:
    out = _info(name)
    flight = out['flight']
    assert set(flight) == {'armed_s', 'in_air_s', 'in_air'}
    assert flight['in_air_s'] == pytest.approx(in_air_s, abs=2.0)
    assert sum(b - a for a, b in flight['in_air']) == pytest.approx(flight['in_air_s'], abs=0.01)
    if in_air_s == 0.0:
        assert flight['armed_s'] == 0.0 and flight['in_air'] == []
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log(name))
    assert isinstance(out['messages'], int) and out['messages'] == len(log.messages)


def test_info_text_has_a_flight_line() -> None:
    result = runner.invoke(app, ['info', str(fixture_log('rrc_hw_quad_goodprop_hover1.BIN'))])
    assert result.exit_code == 0, result.output
    assert 'flight: armed' in result.stdout and 'in the air 69.5 s' in result.stdout
