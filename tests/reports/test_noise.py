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


@pytest.mark.parametrize('suffix', ['.bin', '.ulg'])
def test_raw_gyro_logging_resolves_the_blade_pass_line_a_250_hz_log_folds(tmp_path,
                                                                          suffix: str) -> None:
    """A simulated hover with blade-pass vibration on the gyro (1 kHz raw IMU, IMU logged at
    250 Hz): with the raw gyro logged (DataFlash GYR, ULog sensor_gyro_fifo) the spectrum is
    at 1 kHz and its peak is the blade-pass line itself; without, the peak is that line folded
    to 31 Hz, and it names the true line first among the ones it may fold from."""
    import warnings

    from logtool import open_log
    from logtool.airframe import load_airframe
    from logtool.analysis.model_noise import noise_spectra
    from logtool.errors import LogImportWarning
    from logtool.sim import SensorConfig, SimConfig, save_flight, simulate
    from logtool.sim.faults import Faults
    from logtool.sim.realism import Realism
    from tests.conftest import REPO

    frame = load_airframe(REPO / 'fixtures' / 'airframes' / 'fx450.toml')
    for raw in (True, False):
        cfg = SimConfig(manoeuvre='hover', duration=12.0, seed=3, log_rate_hz=250.0,
                        sensors=SensorConfig(imu_rate_hz=250.0, raw_gyro_log=raw),
                        realism=Realism(imu_sample_rate_hz=1000.0),
                        faults=Faults(vibration_gyro=0.3))
        res = simulate(frame, cfg)
        path, _ = save_flight(res, tmp_path / f'{raw}{suffix}', groundtruth=False)
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', LogImportWarning)
            spectrum = noise_spectra(open_log(path)).gyro_spectrum
        line = res.truth['imu']['blade_pass_hz_hover']
        peak = spectrum.peaks[0]
        if raw:
            assert spectrum.rate_hz == pytest.approx(1000.0, rel=0.01)
            assert peak['f_hz'] == pytest.approx(line, abs=3.0) and peak['folded_from_hz'] == []
        else:
            assert peak['f_hz'] == pytest.approx(250.0 - line, abs=3.0)
            assert peak['folded_from_hz'][0] == pytest.approx(line, abs=3.0)
