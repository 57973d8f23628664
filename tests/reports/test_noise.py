"""Noise analysis: peaks and filter advice on synthetic gyro signals with known content."""

from __future__ import annotations

import numpy as np
import pytest

from reports.sections.noise import CONTROL_BAND_HZ, dominant_peaks, recommend_filters, spectrum


def test_motor_peak_found_and_notched() -> None:
    rate = 1000.0
    t = np.arange(0, 20, 1 / rate)
    rng = np.random.default_rng(1)
    gyro = np.column_stack([0.2 * np.sin(2 * np.pi * 137.0 * t) + 0.01 * rng.normal(size=len(t))
                            for _ in range(3)])
    f, psd = spectrum(gyro, rate)
    peaks = dominant_peaks(f, psd)
    assert peaks and peaks[0]['f_hz'] == pytest.approx(137.0, abs=1.5)
    advice = recommend_filters(peaks, rate)
    assert advice['notch_hz'] == pytest.approx(137.0, abs=1.5)
    assert CONTROL_BAND_HZ <= advice['lowpass_hz'] < 137.0


def test_white_noise_has_no_peaks_and_no_advice() -> None:
    rng = np.random.default_rng(2)
    f, psd = spectrum(rng.normal(size=(20000, 3)), 1000.0)
    assert dominant_peaks(f, psd) == []
    assert recommend_filters([], 1000.0)['notch_hz'] is None


def test_a_slow_logs_peak_names_the_lines_it_may_fold_from() -> None:
    """A 199 Hz blade-pass line sampled at 250 Hz (no anti-alias filter) shows at 51 Hz: the
    peak says it may come from 199, 301, 449 or 551 Hz, and the notch advice says to confirm it
    on the raw gyro; a 1 kHz log resolves its peaks and says nothing."""
    from logtool.analysis.model_noise import folded_from
    from logtool.tuning.filters import fold_caveat

    t = np.arange(0, 20, 1 / 250.0)
    gyro = np.column_stack([0.2 * np.sin(2 * np.pi * 199.0 * t)] * 3)
    f, psd = spectrum(gyro, 250.0)
    peak = dominant_peaks(f, psd)[0]
    assert peak['f_hz'] == pytest.approx(51.0, abs=1.0)
    assert folded_from(51.0, 250.0) == [199.0, 301.0, 449.0, 551.0]
    said = fold_caveat({**peak, 'folded_from_hz': folded_from(51.0, 250.0)}, 250.0)
    assert '199' in said and 'raw gyro' in said and 'static notch' in said
    assert folded_from(137.0, 1000.0) == []
    assert fold_caveat({'f_hz': 137.0, 'folded_from_hz': []}) == ''
