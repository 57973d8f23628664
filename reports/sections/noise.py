"""Noise and vibration: gyro/accelerometer spectra, spectrogram vs throttle, filter advice."""

from __future__ import annotations

import numpy as np
from scipy import signal

from logtool.model import FlightLog, median_rate, resample, uniform_grid
from logtool.tuning.filters import gyro_filters, notch_needed
from reports.airborne import in_air, scope, segments
from reports.figures import COLORS, figure, to_svg
from reports.model import Figure, Finding, Section, Table

MIN_RATE_HZ = 50.0        # below this a spectrum says nothing about motor noise
PEAK_PROMINENCE_DB = 6.0  # a peak must stand this far above its surroundings
CONTROL_BAND_HZ = 20.0    # never advise a low-pass below the attitude loops' band


def uniform(log: FlightLog, name: str) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Return (t, values (n, 3), rate) of a channel on its own median-rate uniform grid."""
    frame = log.channel(name)
    t = frame.index.to_numpy()
    if len(t) < 256:
        return None
    rate = median_rate(t)
    grid = uniform_grid(t[0], t[-1], rate)  # bounded: MAX_GRID_SAMPLES
    values = resample(frame, grid).to_numpy()
    values = np.where(np.isfinite(values), values, 0.0)
    return grid, values, rate


def spectrum(values: np.ndarray, rate: float,
             nper: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD per column: (f [Hz], psd (m, k) [unit^2/Hz]), 1 s segments at most."""
    nper = nper or int(min(len(values), max(256, 2 ** int(np.log2(rate)))))
    f, psd = signal.welch(values, fs=rate, nperseg=nper, axis=0, detrend='linear')
    return f, psd


def spectrum_in_air(values: np.ndarray, rate: float,
                    air: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Welch PSD over the in-air stretches only, averaged weighted by their length.

    Stretches shorter than one Welch segment are left out (ground idle and take-off transients
    are not flight noise); None when no stretch is long enough.
    """
    longest = max((s.stop - s.start for s in segments(air, 1)), default=0)
    nper = int(min(longest, max(256, 2 ** int(np.log2(rate)))))
    parts = segments(air, nper) if nper >= 64 else []
    if not parts:
        return None
    weights = np.array([p.stop - p.start for p in parts], dtype=np.float64)
    psds = [spectrum(values[p], rate, nper) for p in parts]
    psd = sum(w * q for w, (_, q) in zip(weights, psds, strict=True)) / weights.sum()
    return psds[0][0], psd


def dominant_peaks(f: np.ndarray, psd: np.ndarray, *, f_min: float = 10.0,
                   limit: int = 3) -> list[dict[str, float]]:
    """The strongest spectral peaks above f_min [Hz]: centre, -3 dB width [Hz], height [dB]."""
    total = psd.sum(axis=1)
    band = f >= f_min
    if band.sum() < 5:
        return []
    db = 10 * np.log10(total[band] + 1e-20)
    idx, props = signal.find_peaks(db, prominence=PEAK_PROMINENCE_DB, width=1, rel_height=0.5)
    df = float(f[1] - f[0])
    order = np.argsort(props['prominences'])[::-1][:limit]
    return [{'f_hz': float(f[band][idx[i]]), 'width_hz': float(props['widths'][i] * df),
             'prominence_db': float(props['prominences'][i])} for i in order]


def recommend_filters(peaks: list[dict[str, float]], rate: float) -> dict[str, float | None]:
    """Low-pass below the first peak (never under the control band), notch on the strongest."""
    if not peaks:
        return {'lowpass_hz': None, 'notch_hz': None, 'notch_bandwidth_hz': None}
    lowest = min(p['f_hz'] for p in peaks)
    strongest = peaks[0]
    return {'lowpass_hz': float(max(CONTROL_BAND_HZ, min(0.7 * lowest, 0.25 * rate))),
            'notch_hz': strongest['f_hz'],
            'notch_bandwidth_hz': float(max(2.0 * strongest['width_hz'], 0.2 * strongest['f_hz']))}


def build(log: FlightLog) -> tuple[Section, list[Finding]]:
    """Build the noise section from the gyro and accelerometer."""
    if not log.has('gyro'):
        return Section('noise', 'Noise and vibration', missing='no gyro channel'), []
    findings: list[Finding] = []
    where = scope(log)
    if not where.usable:
        return Section('noise', 'Noise and vibration', missing=where.note), findings
    tables, figures, data, paragraphs = [], [], {}, [where.note]
    active = gyro_filters(log.parameters, str(log.source.autopilot or '').lower())
    _filter_settings(log, active, paragraphs, tables, data)
    gyro = max((n for n in ('gyro_raw', 'gyro') if log.has(n)),
               key=lambda n: np.nan_to_num(median_rate(log.channel(n).index.to_numpy())))
    for name, unit in ((gyro, 'rad/s'), ('accel', 'm/s^2')):
        if not log.has(name):
            paragraphs.append(f'No {name} channel.')
            continue
        u = uniform(log, name)
        if u is None:
            paragraphs.append(f'{name}: too few samples for a spectrum.')
            continue
        t, values, rate = u
        if rate < MIN_RATE_HZ:
            paragraphs.append(f'{name} logged at {rate:.0f} Hz: the spectrum ends at '
                              f'{rate / 2:.0f} Hz, below typical motor noise; log it faster.')
        air = in_air(log, t)
        found = spectrum_in_air(values, rate, air)
        if found is None:
            paragraphs.append(f'{name}: no in-air stretch long enough for a spectrum.')
            continue
        f, psd = found
        peaks = dominant_peaks(f, psd)
        advice = recommend_filters(peaks, rate) if name == gyro else {}
        data[name] = {'rate_hz': rate, 'peaks': peaks, **advice,
                      'rms': [float(v) for v in values[air].std(axis=0)],
                      'in_air_s': float(air.sum() / rate)}
        rows = tuple((name, f'{p["f_hz"]:.1f}', f'{p["width_hz"]:.1f}', f'{p["prominence_db"]:.1f}')
                     for p in peaks)
        if rows:
            tables.append(Table(('signal', 'peak [Hz]', 'width [Hz]', 'prominence [dB]'), rows))
        figures.append(_psd_figure(name, unit, f, psd))
        unattended = notch_needed(peaks, active) if name == gyro else None
        if name == gyro and advice.get('notch_hz') and unattended is None:
            paragraphs.append('Gyro noise peaks are attended by the filters already active '
                              '(see the filter table): no further notch is advised.')
        if name == gyro and advice.get('notch_hz') and unattended is not None:
            paragraphs.append(
                f'Gyro filter recommendation: low-pass at {advice["lowpass_hz"]:.0f} Hz (70 % of '
                f'the lowest noise peak, {min(p["f_hz"] for p in peaks):.0f} Hz, not below the '
                f'{CONTROL_BAND_HZ:.0f} Hz control band); notch at {advice["notch_hz"]:.0f} Hz, '
                f'bandwidth {advice["notch_bandwidth_hz"]:.0f} Hz (strongest peak).')
            findings.append(Finding(1, f'Set a gyro notch at {advice["notch_hz"]:.0f} Hz '
                                    f'(bandwidth {advice["notch_bandwidth_hz"]:.0f} Hz)',
                                    f'gyro noise peak {peaks[0]["prominence_db"]:.0f} dB above '
                                    f'its surroundings at {peaks[0]["f_hz"]:.0f} Hz', 'noise'))
        if name == gyro and log.has('motor') and rate >= MIN_RATE_HZ:
            figures.append(_spectrogram(log, t, values, rate))
        if name == gyro == 'gyro_raw' and (both := _before_after(log, f, psd)) is not None:
            figures.append(both[0])
            data['filter_attenuation_db'] = both[1]
    if 'accel' in data:
        vib = float(np.linalg.norm(data['accel']['rms'][:2]))
        if vib > 3.0:
            findings.append(Finding(2, 'Improve vibration isolation or balance the propellers',
                                    f'horizontal accelerometer RMS {vib:.1f} m/s^2 (> 3)', 'noise'))
    return Section('noise', 'Noise and vibration', tuple(paragraphs), tuple(tables),
                   tuple(figures), data=data), findings


def _psd_figure(name: str, unit: str, f: np.ndarray, psd: np.ndarray) -> Figure:
    with figure() as (fig, ax):
        a = ax[0][0]
        for i, axis in enumerate('xyz'):
            a.semilogy(f, psd[:, i], color=COLORS[i], label=axis)
        a.set_xlabel('frequency [Hz]')
        a.set_ylabel(f'PSD [({unit})²/Hz]')
        a.legend(loc='upper right', ncol=3)
        return Figure(to_svg(fig), f'{name} power spectral density (Welch).')


def _spectrogram(log: FlightLog, t: np.ndarray, values: np.ndarray, rate: float) -> Figure:
    nper = int(min(256, len(t) // 4))
    f, tt, sxx = signal.spectrogram(values.sum(axis=1), fs=rate, nperseg=nper,
                                    noverlap=nper // 2)
    throttle = resample(log.channel('motor'), t[0] + tt).mean(axis=1).to_numpy()
    with figure(2, height=4.2) as (fig, ax):
        ax[0][0].pcolormesh(t[0] + tt, f, 10 * np.log10(sxx + 1e-20), shading='auto',
                            cmap='viridis', rasterized=True)
        ax[0][0].set_ylabel('frequency [Hz]')
        ax[1][0].plot(t[0] + tt, throttle, color=COLORS[3])
        ax[1][0].set_ylabel('mean motor [0-1]')
        ax[1][0].set_xlabel('time [s]')
        return Figure(to_svg(fig), 'Gyro spectrogram (sum of axes, dB) against throttle.')


def gyro_peaks(log: FlightLog) -> list[dict[str, float]]:
    """In-air noise peaks of the fastest gyro (before the controller's filters where logged)."""
    names = [n for n in ('gyro_raw', 'gyro') if log.has(n)]
    if not names:
        return []
    name = max(names, key=lambda n: np.nan_to_num(median_rate(log.channel(n).index.to_numpy())))
    u = uniform(log, name)
    if u is None or u[2] < MIN_RATE_HZ:
        return []
    found = spectrum_in_air(u[1], u[2], in_air(log, u[0]))
    return [] if found is None else dominant_peaks(*found)


def _filter_settings(log: FlightLog, active: list, paragraphs: list[str], tables: list[Table],
                     data: dict) -> None:
    """The autopilot's gyro filters as flown, and their phase lag at the rate-loop crossover."""
    autopilot = str(log.source.autopilot or '').lower()
    if autopilot not in ('px4', 'ardupilot'):
        return
    if not active:
        paragraphs.append('Active gyro filters: none (every gyro filter parameter is off or '
                          'absent in the log).')
        data['active_filters'] = []
        return
    from logtool.tuning.plan import tuning_plan

    plan = tuning_plan(log, gyro_peaks(log))
    wc = None
    if plan.recommendation is not None:
        cands = [d['proposed'] or d['current'] for d in plan.recommendation.predicted.values()]
        wcs = [c.crossover_rad_s for c in cands if c is not None and c.crossover_rad_s]
        wc = max(wcs) if wcs else None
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


def _before_after(log: FlightLog, f_raw: np.ndarray,
                  psd_raw: np.ndarray) -> tuple[Figure, list[dict[str, float]]] | None:
    """Gyro spectrum before (gyro_raw) and after (gyro) the autopilot's filters, both in air."""
    if not log.has('gyro'):
        return None
    u = uniform(log, 'gyro')
    if u is None or u[2] < 20.0:     # the filtered rates are often logged slower: to Nyquist
        return None
    found = spectrum_in_air(u[1], u[2], in_air(log, u[0]))
    if found is None:
        return None
    f, psd = found
    raw_on = np.interp(f, f_raw, psd_raw.sum(axis=1))
    ratio = 10 * np.log10((psd.sum(axis=1) + 1e-20) / (raw_on + 1e-20))
    marks = [{'f_hz': float(x), 'attenuation_db': float(-np.interp(x, f, ratio))}
             for x in (10.0, 20.0, 0.4 * u[2]) if x < f[-1]]
    with figure() as (fig, ax):
        a = ax[0][0]
        a.semilogy(f_raw, psd_raw.sum(axis=1), color=COLORS[0], label='before (gyro_raw)')
        a.semilogy(f, psd.sum(axis=1), color=COLORS[1], label='after (gyro, as the controller '
                   'sees it)')
        a.set_xlabel('frequency [Hz]')
        a.set_ylabel('PSD, sum of axes [(rad/s)²/Hz]')
        a.legend(loc='upper right')
        return Figure(to_svg(fig), 'Gyro spectrum before and after the autopilot\'s filters '
                      '(in air).'), marks
