"""Failsafes in the air from the autopilot's own messages, on labelled real logs."""

from __future__ import annotations

import warnings

import pandas as pd
import pytest

from logtool import LogImportWarning, open_log
from logtool.analysis import analyse
from logtool.analysis.failsafe import _action, kind_of
from tests.conftest import fixture_log


def _findings(name: str) -> list:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log(name))
    return list(analyse(log, identify=False, replay=False).findings)


@pytest.mark.parametrize(('text', 'kind'), [
    ('FAILSAFE_RADIO: FAILSAFE_OCCURRED', 'link'),     # ArduPilot ERR as imported
    ('FAILSAFE_RADIO: FAILSAFE_RESOLVED', None),
    ('FAILSAFE_GCS: FAILSAFE_OCCURRED', 'link'),
    ('FAILSAFE_BATT: FAILSAFE_OCCURRED', 'battery'),
    ('FAILSAFE_FENCE: FAILSAFE_OCCURRED', 'fence'),
    ('FAILSAFE_EKFINAV: FAILSAFE_OCCURRED', 'estimator'),
    ('THRUST_LOSS_CHECK: FAILSAFE_OCCURRED', None),    # the loss-of-control detector's
    ('EKFCHECK: BAD_VARIANCE', 'estimator'),
    ('EKFCHECK: VARIANCE_CLEARED', None),
    ('GPS: GLITCH', 'estimator'),
    ('FAILSAFE_VIBE: FAILSAFE_OCCURRED', 'vibration'),
    ('Vibration compensation ON', 'vibration'),
    ('FAILSAFE_ADSB: FAILSAFE_OCCURRED', 'other'),
    ('Battery 1 is low 10.50V used 2000 mAh', 'battery'),
    ('Radio Failsafe', 'link'),
    ('Manual control lost', 'link'),
    ('Data link lost', 'link'),
    ('Geofence violated', 'fence'),
    ('Emergency battery level, land immediately', 'battery'),
    ('[commander] Dangerous battery level!, please land!', 'battery'),
    ('[health_and_arming_checks] Preflight Fail: low battery', None),
    ('[commander] MANUAL KILL SWITCH ENGAGED', 'kill'),
    ('Kill-switch disengaged', None),
    ('Failsafe mode deactivated', None),
    ('Manual control regained after 2.1s', None),
    ('Radio Failsafe Cleared', None),
    ('[failsafe] Failsafe activated', 'other'),
    ('RTL: start return at 491 m (3 m above destination)', None),
])
def test_message_kinds(text: str, kind: str | None) -> None:
    assert kind_of(text) == kind


def test_battery_failsafe_on_a_pack_the_settings_call_empty() -> None:
    """fsyrh (PX4 v1.14 octo): low, critical and emergency battery in the air from 23.8 s at
    3.79 V per cell under load, with BAT1_V_EMPTY 3.8 V; the kill switch at 75.1 s, 1.8 s
    before the landing was detected. The arming check's "Preflight Fail: low battery" errors
    are the battery failsafe's, not a separate message finding."""
    found = _findings('fsyrh_log_61_2024-2-6.ulg')
    fired = [f for f in found if f.code == 'failsafe']
    battery = [f for f in fired if 'battery' in f.title]
    assert len(battery) == 1 and battery[0].severity == 'should_change'
    assert battery[0].t == pytest.approx((23.83, 51.65), abs=0.05)
    for text in ('Critical battery level, land now', '3.79 V per cell', 'not an empty LiPo',
                 'BAT1_V_EMPTY = 3.8', 'Failsafe activated',
                 'no flight-mode change followed within 5 s (it stayed ALTCTL)'):
        assert text in battery[0].evidence
    kill = [f for f in fired if 'kill switch' in f.title]
    assert len(kill) == 1 and kill[0].severity == 'worth_a_look'
    assert '1.8 s later' in kill[0].evidence
    assert len(fired) == 2
    assert not [f for f in found if f.code == 'autopilot_message']


def test_battery_failsafe_on_a_low_pack() -> None:
    """auterion_quadrotor_local (PX4 v1.16, 8S): "Low battery level, return advised" at 77.0 s
    in the air at 3.58 V per cell: a pack that is low, so no settings hint."""
    fired = [f for f in _findings('auterion_quadrotor_local.ulg') if f.code == 'failsafe']
    assert len(fired) == 1
    assert fired[0].t[0] == pytest.approx(77.03, abs=0.05)
    assert '3.58 V per cell' in fired[0].evidence
    assert 'not an empty LiPo' not in fired[0].evidence


def test_a_kill_switch_after_landing_is_no_failsafe() -> None:
    """toopazo (PX4 v1.7): MANUAL KILL SWITCH ENGAGED at 94.0 s, after the landing at 93.6 s,
    is how the pilot disarmed: no failsafe finding (the error message finding keeps it)."""
    found = _findings('toopazo_firefly_octocoax_log_78_2019-5-30.ulg')
    assert not [f for f in found if f.code == 'failsafe']
    assert any('KILL SWITCH ENGAGED' in f.evidence for f in found if f.code == 'autopilot_message')


@pytest.mark.parametrize('name', ['rrc_hw_quad_goodprop_hover1.BIN', 'auterion_esc_status_log.ulg',
                                  'rrc_sitl_quadx_motorfail_m1.bin'])
def test_no_failsafe_where_none_fired(name: str) -> None:
    """A clean hover, a clean flight, and a motor failure whose ERR THRUST_LOSS_CHECK
    FAILSAFE_OCCURRED is the loss of control's."""
    assert not [f for f in _findings(name) if f.code == 'failsafe']


class _Log:
    """The part of a FlightLog `_action` reads: a mode channel."""

    def __init__(self, t: list[float], modes: list[str]) -> None:
        self._mode = pd.DataFrame({'mode': modes}, index=pd.Index(t, name='t'))

    def has(self, name: str) -> bool:
        return name == 'mode'

    def channel(self, name: str) -> pd.DataFrame:
        return self._mode


class _Flight:
    def __init__(self, log: _Log) -> None:
        self.log = log


def test_the_failsafe_action_is_the_mode_change_after_it() -> None:
    fl = _Flight(_Log([0.0, 30.0, 40.0], ['POSCTL', 'AUTO_RTL', 'AUTO_LAND']))
    assert _action(fl, 28.5) == '; the flight mode went POSCTL -> AUTO_RTL at 30.0 s'   # type: ignore[arg-type]
    assert _action(fl, 20.0).startswith('; no flight-mode change followed')   # type: ignore[arg-type]
