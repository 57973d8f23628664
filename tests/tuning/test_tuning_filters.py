"""Gyro filters as flown: parsing from parameters, phase lag, notch advice with active filters."""

from __future__ import annotations

import math

import pytest

from logtool.tuning.filters import GyroFilter, gyro_filters, has_dynamic_notch, notch_needed

PEAK = [{'f_hz': 120.0, 'width_hz': 6.0, 'prominence_db': 18.0}]


def test_px4_filters_from_parameters() -> None:
    params = {'IMU_GYRO_CUTOFF': 40.0, 'IMU_DGYRO_CUTOFF': 30.0, 'IMU_GYRO_NF0_FRQ': 0.0,
              'IMU_GYRO_NF0_BW': 20.0, 'IMU_GYRO_DNF_EN': 1, 'IMU_GYRO_DNF_HMC': 3}
    active = gyro_filters(params, 'px4')
    kinds = [f.kind for f in active]
    assert kinds == ['lowpass2', 'lowpass2', 'dynamic notch']   # NF0 at 0 Hz is off
    assert 'ESC-RPM' in active[2].text and has_dynamic_notch(active)
    assert notch_needed(PEAK, active) is None                  # the RPM notch tracks it


def test_ardupilot_harmonic_notch() -> None:
    params = {'INS_GYRO_FILTER': 20.0, 'INS_HNTCH_ENABLE': 1, 'INS_HNTCH_MODE': 1,
              'INS_HNTCH_FREQ': 80.0, 'INS_HNTCH_BW': 40.0}
    active = gyro_filters(params, 'ardupilot')
    assert [f.kind for f in active] == ['lowpass2', 'dynamic notch']
    assert 'throttle-based' in active[1].text
    assert gyro_filters({'INS_GYRO_FILTER': 20.0, 'INS_HNTCH_ENABLE': 0}, 'ardupilot')[0].kind \
        == 'lowpass2'


def test_notch_only_for_unattended_peaks() -> None:
    lp = GyroFilter('lowpass2', 80.0, None, {}, 'lp')
    assert notch_needed(PEAK, [lp]) == PEAK[0]                 # 80 Hz low-pass: 120 Hz gets by
    assert notch_needed(PEAK, [GyroFilter('lowpass2', 50.0, None, {}, 'lp')]) is None
    static = GyroFilter('notch', 118.0, 10.0, {}, 'n')
    assert notch_needed(PEAK, [lp, static]) is None
    assert notch_needed([{**PEAK[0], 'prominence_db': 5.0}], [lp]) is None


def test_phase_lag() -> None:
    lp = GyroFilter('lowpass2', 40.0, None, {}, 'lp')
    assert lp.phase_deg(2 * math.pi * 40.0) == pytest.approx(90.0, abs=0.01)
    assert 0.0 < lp.phase_deg(30.0) < lp.phase_deg(60.0) < 90.0
    notch = GyroFilter('notch', 100.0, 20.0, {}, 'n')
    assert 0.0 < notch.phase_deg(2 * math.pi * 50.0) < 20.0      # lag below the notch


def test_no_static_notch_at_a_peak_the_log_may_have_folded() -> None:
    """A 51 Hz peak in a 250 Hz log (it may be a 199 Hz line folded down) keeps
    IMU_GYRO_NF0_FRQ as flown, saying why; the same peak from a 1 kHz log gets the notch."""
    from logtool.analysis.model_noise import folded_from
    from logtool.tuning.recommend import _filter_proposals

    params = {'IMU_GYRO_CUTOFF': 80.0, 'IMU_GYRO_NF0_FRQ': 0.0, 'IMU_GYRO_NF0_BW': 20.0}
    peak = {'f_hz': 51.0, 'width_hz': 3.0, 'prominence_db': 19.0}
    slow = _filter_proposals(params, 'px4', {}, [{**peak, 'folded_from_hz':
                                                  folded_from(51.0, 250.0)}], [])
    nf0 = next(p for p in slow if p.name == 'IMU_GYRO_NF0_FRQ')
    assert nf0.proposed == nf0.current == 0.0 and '199' in nf0.rule and 'raw gyro' in nf0.rule
    fast = _filter_proposals(params, 'px4', {}, [{**peak, 'folded_from_hz': []}], [])
    assert next(p for p in fast if p.name == 'IMU_GYRO_NF0_FRQ').proposed == 51.0
