"""Noise and vibration: gyro/accelerometer spectra, spectrogram vs throttle, filter advice.

The spectra are computed once per flight (logtool.analysis.model_noise.noise_spectra, in
`analyse`); this section renders them.
"""

from __future__ import annotations

import numpy as np

from logtool.analysis.model_control import ControllerSettings
from logtool.analysis.model_noise import (
    CONTROL_BAND_HZ,
    MIN_RATE_HZ,
    PEAK_PROMINENCE_DB,
    NoiseSpectra,
    Spectrogram,
    Spectrum,
    dominant_peaks,
    noise_spectra,
    recommend_filters,
    spectrum,
    spectrum_in_air,
    uniform,
)
from logtool.model import FlightLog
from logtool.tuning.filters import fold_caveat, gyro_filters, notch_needed
from reports.airborne import missing_channels, scope
from reports.figures import COLORS, decimate, figure, to_svg
from reports.model import Figure, Finding, Section, Table

__all__ = ['CONTROL_BAND_HZ', 'MIN_RATE_HZ', 'PEAK_PROMINENCE_DB', 'build', 'dominant_peaks',
           'gyro_peaks', 'recommend_filters', 'spectrum', 'spectrum_in_air', 'uniform']
TITLE = 'Noise and vibration'


def build(log: FlightLog, spectra: NoiseSpectra | None = None,
          controller: ControllerSettings | None = None) -> tuple[Section, list[Finding]]:
    """Build the noise section from the flight's spectra and controller analysis (computed
    here when not given: noise_spectra, and the tuning plan where gyro filters are active)."""
    if not log.has('gyro'):
        return Section('noise', TITLE, missing=missing_channels(log, 'no gyro channel')), []
    findings: list[Finding] = []
    where = scope(log)
    if not where.usable:
        return Section('noise', TITLE, missing=where.note), findings
    spectra = spectra if spectra is not None else noise_spectra(log)
    tables, figures, data, paragraphs = [], [], {}, [where.note]
    active = gyro_filters(log.parameters, str(log.source.autopilot or '').lower())
    _filter_settings(log, active, paragraphs, tables, data, spectra, controller)
    gyro = spectra.gyro
    for name in (gyro, 'accel'):
        paragraphs += spectra.notes.get(name, [])
        sp = spectra.spectra.get(name)
        if sp is None:
            continue
        peaks = sp.peaks
        advice = recommend_filters(peaks, sp.rate_hz) if name == gyro else {}
        data[name] = {'rate_hz': sp.rate_hz, 'peaks': peaks, **advice, 'rms': sp.rms,
                      'in_air_s': sp.in_air_s}
        rows = tuple((name, f'{p["f_hz"]:.1f}', f'{p["width_hz"]:.1f}', f'{p["prominence_db"]:.1f}')
                     for p in peaks)
        if rows:
            tables.append(Table(('signal', 'peak [Hz]', 'width [Hz]', 'prominence [dB]'), rows))
        figures.append(_psd_figure(sp))
        unattended = notch_needed(peaks, active) if name == gyro else None
        if name == gyro and advice.get('notch_hz') and unattended is None:
            paragraphs.append('Gyro noise peaks are attended by the filters already active '
                              '(see the filter table): no further notch is advised.')
        if name == gyro and advice.get('notch_hz') and unattended is not None:
            folded = fold_caveat(peaks[0], sp.rate_hz)
            paragraphs.append(
                f'Gyro filter recommendation: low-pass at {advice["lowpass_hz"]:.0f} Hz (70 % of '
                f'the lowest noise peak, {min(p["f_hz"] for p in peaks):.0f} Hz, not below the '
                f'{CONTROL_BAND_HZ:.0f} Hz control band); notch at {advice["notch_hz"]:.0f} Hz, '
                f'bandwidth {advice["notch_bandwidth_hz"]:.0f} Hz (strongest peak){folded}.')
            title = (f'Confirm the gyro noise peak at {advice["notch_hz"]:.0f} Hz on a raw-rate '
                     'log before notching it: this log may fold a motor line onto it' if folded
                     else f'Set a gyro notch at {advice["notch_hz"]:.0f} Hz (bandwidth '
                     f'{advice["notch_bandwidth_hz"]:.0f} Hz)')
            findings.append(Finding(1, title, f'gyro noise peak {peaks[0]["prominence_db"]:.0f} '
                                    f'dB above its surroundings at {peaks[0]["f_hz"]:.0f} Hz'
                                    + folded, 'noise'))
        if name == gyro and spectra.spectrogram is not None:
            figures.append(_spectrogram(spectra.spectrogram))
        if name == gyro == 'gyro_raw' and spectra.filtered is not None:
            fig, marks = _before_after(sp, spectra.filtered)
            figures.append(fig)
            data['filter_attenuation_db'] = marks
    if 'accel' in data:
        vib = float(np.linalg.norm(data['accel']['rms'][:2]))
        if vib > 3.0:
            findings.append(Finding(2, 'Improve vibration isolation or balance the propellers',
                                    f'horizontal accelerometer RMS {vib:.1f} m/s^2 (> 3)', 'noise'))
    return Section('noise', TITLE, tuple(paragraphs), tuple(tables),
                   tuple(figures), data=data), findings


def _psd_figure(sp: Spectrum) -> Figure:
    with figure() as (fig, ax):
        a = ax[0]
        for i, axis in enumerate('xyz'):
            a.semilogy(sp.f, sp.psd[:, i], color=COLORS[i], label=axis)
        a.set_xlabel('frequency [Hz]')
        a.set_ylabel(f'PSD [({sp.unit})²/Hz]')
        a.legend(loc='upper right', ncol=3)
        return Figure(to_svg(fig), f'{sp.name} power spectral density (Welch).')


def _spectrogram(gram: Spectrogram) -> Figure:
    """Spectrogram as one image (uniform time and frequency steps: the cells pcolormesh would
    draw, resampled to the figure's pixels with antialiasing, at a fraction of the cost)."""
    t, f = gram.t, gram.f
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    df = float(f[1] - f[0]) if len(f) > 1 else 1.0
    with figure(2, height=4.2) as (fig, ax):
        ax[0].imshow(gram.db, origin='lower', aspect='auto', cmap='viridis',
                        extent=(t[0] - dt / 2, t[-1] + dt / 2, f[0] - df / 2, f[-1] + df / 2))
        ax[0].set_ylabel('frequency [Hz]')
        ax[1].plot(*decimate(t, gram.throttle), color=COLORS[3])
        ax[1].set_ylabel('mean motor [0-1]')
        ax[1].set_xlabel('time [s]')
        return Figure(to_svg(fig), 'Gyro spectrogram (sum of axes, dB) against throttle.')


def gyro_peaks(log: FlightLog) -> list[dict[str, float]]:
    """In-air noise peaks of the fastest gyro (before the controller's filters where logged)."""
    return noise_spectra(log).gyro_peaks()


def _filter_settings(log: FlightLog, active: list, paragraphs: list[str], tables: list[Table],
                     data: dict, spectra: NoiseSpectra,
                     controller: ControllerSettings | None) -> None:
    """The autopilot's gyro filters as flown, and their phase lag at the rate-loop crossover."""
    autopilot = str(log.source.autopilot or '').lower()
    if autopilot not in ('px4', 'ardupilot'):
        return
    if not active:
        paragraphs.append('Active gyro filters: none (every gyro filter parameter is off or '
                          'absent in the log).')
        data['active_filters'] = []
        return
    if controller is None:
        from logtool.analysis.model_control import controller_settings

        controller = controller_settings(log, spectra.gyro_peaks())
    wc = controller.crossover_rad_s
    rows = []
    for f in active:
        lag = f'{f.phase_deg(wc):.1f}' if wc and f.applies_to == 'rates' else '-'
        rows.append((f.text, ', '.join(f'{k} = {v:g}' if isinstance(v, int | float) else
                                      f'{k} = {v}' for k, v in f.parameters.items()), lag))
    paragraphs.append('Active gyro filters (from the log\'s parameters): '
                      + '; '.join(f.text for f in active) + '.'
                      + (f' Phase lag at the rate-loop crossover {wc:.0f} rad/s '
                         f'({wc / (2 * np.pi):.1f} Hz) in the table.' if wc else
                         ' No validated crossover: phase lag not stated.'))
    tables.append(Table(('filter', 'parameters', 'phase lag at crossover [deg]'), tuple(rows),
                        'Gyro filters as flown.'))
    data['active_filters'] = [{'text': f.text, 'kind': f.kind, 'freq_hz': f.freq_hz,
                               'bandwidth_hz': f.bandwidth_hz, 'parameters': f.parameters,
                               'phase_at_crossover_deg': f.phase_deg(wc) if wc else None}
                              for f in active]
    data['crossover_rad_s'] = wc


def _before_after(raw: Spectrum, after: Spectrum) -> tuple[Figure, list[dict[str, float]]]:
    """Gyro spectrum before (gyro_raw) and after (gyro) the autopilot's filters, both in air."""
    f, psd = after.f, after.psd
    raw_sum = raw.psd.sum(axis=1)
    raw_on = np.interp(f, raw.f, raw_sum)
    ratio = 10 * np.log10((psd.sum(axis=1) + 1e-20) / (raw_on + 1e-20))
    marks = [{'f_hz': float(x), 'attenuation_db': float(-np.interp(x, f, ratio))}
             for x in (10.0, 20.0, 0.4 * after.rate_hz) if x < f[-1]]
    with figure() as (fig, ax):
        a = ax[0]
        a.semilogy(raw.f, raw_sum, color=COLORS[0], label='before (gyro_raw)')
        a.semilogy(f, psd.sum(axis=1), color=COLORS[1], label='after (gyro, as the controller '
                   'sees it)')
        a.set_xlabel('frequency [Hz]')
        a.set_ylabel('PSD, sum of axes [(rad/s)²/Hz]')
        a.legend(loc='upper right')
        return Figure(to_svg(fig), 'Gyro spectrum before and after the autopilot\'s filters '
                      '(in air).'), marks
