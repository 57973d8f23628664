"""Output limits per autopilot, saturation against them, battery-normalised command."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest

from logtool import LogImportWarning, open_log
from logtool.model import (
    FlightLog,
    SourceInfo,
    make_channel,
    normalised_command,
    output_limits,
    saturated,
)
from logtool.model.pwm import px4_pwm_range
from tests.conftest import fixture_log


def _log(autopilot: str, params: dict[str, float], motor: pd.DataFrame | None = None,
         topics: dict[str, pd.DataFrame] | None = None,
         battery: pd.DataFrame | None = None) -> FlightLog:
    channels = {k: v for k, v in (('motor', motor), ('battery', battery)) if v is not None}
    return FlightLog(source=SourceInfo(format='x', path='synthetic', autopilot=autopilot,
                                       vehicle='quadrotor'),
                     topics=topics or {}, parameters=params, channels=channels)


def _motor(t: np.ndarray, values: np.ndarray) -> pd.DataFrame:
    return make_channel('motor', t, {f'm{i + 1}': values[:, i] for i in range(values.shape[1])})


def test_ardupilot_spin_limits_and_saturation_at_spin_max() -> None:
    params = {'MOT_SPIN_ARM': 0.1, 'MOT_SPIN_MIN': 0.15, 'MOT_SPIN_MAX': 0.95,
              'MOT_PWM_MIN': 1000, 'MOT_PWM_MAX': 2000}
    t = np.arange(5.0)
    # motors 1-2 pinned at MOT_SPIN_MAX (PWM 1950 -> 0.95): saturated, though below 0.98
    values = np.array([[0.95, 0.95, 0.5, 0.15]] * 5)
    log = _log('ardupilot', params, _motor(t, values))
    lim = output_limits(log)
    assert lim.ceiling == pytest.approx([0.95] * 4)
    assert lim.floor == pytest.approx([0.15] * 4)
    assert lim.idle == pytest.approx([0.10] * 4)
    sat = saturated(log.channel('motor'), lim)
    assert sat['ceiling'].mean().tolist() == [1.0, 1.0, 0.0, 0.0]
    assert sat['floor'].mean().tolist() == [0.0, 0.0, 0.0, 1.0]


def test_ardupilot_throttle_channel_range_when_mot_pwm_unset() -> None:
    params = {'MOT_PWM_MIN': 0, 'MOT_PWM_MAX': 0, 'RC3_MIN': 1100, 'RC3_MAX': 1900,
              'MOT_SPIN_MAX': 0.9}
    log = _log('ardupilot', params, _motor(np.arange(3.0), np.full((3, 4), 0.5)))
    lim = output_limits(log)
    assert lim.ceiling == pytest.approx([0.9] * 4)  # the reader used the same RC3 range
    assert 'RC3_MIN/MAX' in lim.source


def test_px4_pwm_minus_one_means_global() -> None:
    params = {'PWM_MIN': 1075, 'PWM_MAX': 1950, 'PWM_MAIN_MIN1': -1, 'PWM_MAIN_MAX1': -1,
              'PWM_MAIN_MIN2': 1100, 'PWM_MAIN_MAX2': -1}
    pwm = px4_pwm_range(params)
    assert pwm.low[0] == 1075 and pwm.high[0] == 1950
    assert pwm.low[1] == 1100 and pwm.high[1] == 1950
    assert pwm.low[5] == 1075
    # ground idle at PWM_MIN reads 0, not (1075 - 1000) / 1000
    assert pwm.normalize(np.array([1075.0]), 0)[0] == pytest.approx(0.0)


def test_px4_limits_disarmed_and_thrust_model() -> None:
    params = {'PWM_MIN': 1000, 'PWM_MAX': 2000, 'PWM_DISARMED': 900, 'THR_MDL_FAC': 0.3}
    log = _log('px4', params, _motor(np.arange(3.0), np.full((3, 4), 0.5)))
    lim = output_limits(log)
    assert lim.floor.tolist() == [0.0] * 4 and lim.ceiling.tolist() == [1.0] * 4
    assert lim.thr_mdl_fac == pytest.approx(0.3)
    assert lim.disarmed == pytest.approx([-0.1] * 4)
    motors = _log('px4', params, _motor(np.arange(3.0), np.full((3, 4), 0.5)),
                  topics={'actuator_motors': pd.DataFrame(
                      {'control[0]': [0.5] * 3}, index=pd.Index(np.arange(3.0), name='t'))})
    assert 'before THR_MDL_FAC' in output_limits(motors).source


def test_limits_on_shared_ardupilot_hover_log() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log('rrc_hw_quad_goodprop_hover1.BIN'))
    lim = output_limits(log)
    assert lim.n == 4
    # RC3 999-2000 us with MOT_SPIN_MIN/MAX 0.15/0.95 (defaults): within 0.002 of them
    assert lim.ceiling == pytest.approx([0.95] * 4, abs=0.002)
    assert lim.floor == pytest.approx([0.15] * 4, abs=0.002)


def test_battery_normalised_command() -> None:
    t = np.arange(0.0, 10.0, 1.0)
    volts = np.linspace(16.8, 14.0, len(t))
    battery = make_channel('battery', t, {'voltage': volts, 'current': np.zeros(len(t))})
    motor = _motor(t, np.full((len(t), 4), 0.5))
    log = _log('px4', {'BAT1_N_CELLS': 4}, motor, battery=battery)
    out = normalised_command(log)
    assert out.attrs['v_ref'] == pytest.approx(16.8)
    assert out['m1'].to_numpy() == pytest.approx(0.5 * volts / 16.8)
    given = normalised_command(log, v_ref=14.0)
    assert given['m2'].iloc[-1] == pytest.approx(0.5)
