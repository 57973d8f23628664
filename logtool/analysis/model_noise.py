"""Noise spectra of one flight, computed once: in-air Welch spectra of the fastest gyro and the
accelerometer, their dominant peaks and the filter advice, the gyro spectrogram against
throttle, and the spectrum after the autopilot's filters where the raw gyro is logged too.

The report's noise section renders `NoiseSpectra`; the tuning plan takes its gyro peaks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from logtool._typing import Float1D
from logtool.model import FlightLog, median_rate, resample, uniform_grid
from logtool.model.intervals import runs

MIN_RATE_HZ = 50.0        # below this a spectrum says nothing about motor noise
PEAK_PROMINENCE_DB = 6.0  # a peak must stand this far above its surroundings
CONTROL_BAND_HZ = 20.0    # never advise a low-pass below the attitude loops' band
FILTERED_MIN_HZ = 20.0    # the filtered rates are often logged slower: spectrum to Nyquist
UNITS = {'gyro': 'rad/s', 'gyro_raw': 'rad/s', 'accel': 'm/s^2'}


@dataclass(frozen=True)
class Spectrum:
    """In-air spectrum of one 3-axis channel.

    Attributes:
        name: Canonical channel.
        unit: Its unit.
        rate_hz: Its median logging rate [Hz].
        f: Frequencies [Hz], shape (m,).
        psd: Welch PSD per axis [unit^2/Hz], shape (m, 3).
        peaks: Dominant peaks above 10 Hz (f_hz, width_hz, prominence_db), strongest first.
        rms: In-air standard deviation per axis [unit].
        in_air_s: In-air time the spectrum covers [s].
    """

    name: str
    unit: str
    rate_hz: float
    f: np.ndarray
    psd: np.ndarray
    peaks: list[dict[str, float]]
    rms: list[float]
    in_air_s: float


@dataclass(frozen=True)
class Spectrogram:
    """Gyro spectrogram (sum of axes) and the mean motor command at its times.

    Attributes:
        t: Segment times [s], shape (k,).
        f: Frequencies [Hz], shape (m,).
        db: Power [dB], shape (m, k).
        throttle: Mean motor command [0-1] at t, shape (k,).
    """

    t: np.ndarray
    f: np.ndarray
    db: np.ndarray
    throttle: np.ndarray


@dataclass(frozen=True)
class NoiseSpectra:
    """Everything the noise section shows, as data.

    Attributes:
        gyro: The gyro channel analysed ('gyro_raw' where it is faster, else 'gyro'); None when
            the log has no gyro.
        spectra: Channel -> its in-air spectrum (gyro first, then 'accel').
        notes: Channel -> why it has no spectrum, or a caveat (logged too slowly).
        spectrogram: Of the gyro, where the motors are logged and the gyro is fast enough.
        filtered: The 'gyro' spectrum (after the autopilot's filters) when `gyro` is gyro_raw.
    """

    gyro: str | None
    spectra: dict[str, Spectrum] = field(default_factory=dict)
    notes: dict[str, list[str]] = field(default_factory=dict)
    spectrogram: Spectrogram | None = None
    filtered: Spectrum | None = None

    @property
    def gyro_spectrum(self) -> Spectrum | None:
        """The analysed gyro's spectrum, if any."""
        return self.spectra.get(self.gyro) if self.gyro else None

    def gyro_peaks(self) -> list[dict[str, float]]:
        """In-air noise peaks of the analysed gyro; [] below MIN_RATE_HZ (not motor noise)."""
        s = self.gyro_spectrum
        return [] if s is None or s.rate_hz < MIN_RATE_HZ else s.peaks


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


def covered(samples: Float1D, grid: Float1D, rate: float) -> np.ndarray:
    """Grid points within 1.5 sample intervals of a logged sample: not inside a gap (a logger
    dropout, the pause between two batch-sampler bursts), where the resampled values are a
    straight line between the gap's ends that no Welch segment may hold."""
    if len(samples) < 2:
        return np.zeros(len(grid), dtype=bool)
    k = np.clip(np.searchsorted(samples, grid), 1, len(samples) - 1)
    near = np.minimum(np.abs(grid - samples[k - 1]), np.abs(samples[k] - grid))
    return near <= 1.5 / rate


def spectrum(values: np.ndarray, rate: float,
             nper: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD per column: (f [Hz], psd (m, k) [unit^2/Hz]), 1 s segments at most.

    scipy.signal.welch's estimate (periodic Hann window, half-overlapping segments, each
    detrended linearly, density scaling, one-sided, mean), to 1e-14, with every segment
    transformed at once (scipy's detrends segment by segment in Python)."""
    from logtool.dsp import get_window

    nper = nper or int(min(len(values), max(256, 2 ** int(np.log2(rate)))))
    x = np.asarray(values, dtype=np.float64)
    x2 = x if x.ndim == 2 else x[:, None]
    win = get_window('hann', nper)
    segs = np.lib.stride_tricks.sliding_window_view(x2, nper, axis=0)[::nper - nper // 2]
    spec = np.fft.rfft(detrend_linear(segs) * win, axis=-1)        # (segments, k, m)
    psd = (spec.real**2 + spec.imag**2).mean(axis=0).T / (rate * float(win @ win))
    psd[1:-1 if nper % 2 == 0 else None] *= 2.0                     # one-sided
    return np.fft.rfftfreq(nper, 1.0 / rate), psd if x.ndim == 2 else psd[:, 0]


def detrend_linear(d: np.ndarray) -> np.ndarray:
    """The least-squares line removed along the last axis (scipy's detrend type 'linear', to
    1e-14, without a lstsq per segment)."""
    n = d.shape[-1]
    t = np.arange(n, dtype=np.float64) - 0.5 * (n - 1)
    d = d - d.mean(axis=-1, keepdims=True)
    return d - ((d @ t) / (t @ t))[..., None] * t


def segments(mask: np.ndarray, min_len: int) -> list[slice]:
    """Contiguous True runs of a sample mask at least `min_len` samples long, as slices."""
    idx = np.arange(len(mask), dtype=np.float64)
    return [slice(int(a), int(b)) for a, b in runs(idx, mask, float(len(mask)))
            if b - a >= min_len]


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
    from logtool.dsp import find_peaks

    total = psd.sum(axis=1)
    band = f >= f_min
    if band.sum() < 5:
        return []
    db = 10 * np.log10(total[band] + 1e-20)
    idx, props = find_peaks(db, prominence=PEAK_PROMINENCE_DB, width=1, rel_height=0.5)
    df = float(f[1] - f[0])
    order = np.argsort(props['prominences'])[::-1][:limit]
    return [{'f_hz': float(f[band][idx[i]]), 'width_hz': float(props['widths'][i] * df),
             'prominence_db': float(props['prominences'][i])} for i in order]


RAW_RATE_HZ = 1000.0   # a gyro logged slower may hold motor lines folded down from above rate / 2


def folded_from(f_hz: float, rate_hz: float) -> list[float]:
    """The frequencies [Hz] up to RAW_RATE_HZ that a peak at f_hz of a log sampled at rate_hz
    may have folded down from (k rate -/+ f), at most four; [] for a log at RAW_RATE_HZ or
    faster. Motor lines sit at 50-600 Hz: a slower log cannot tell them from the fold."""
    if rate_hz >= RAW_RATE_HZ or not rate_hz > 0:
        return []
    cands = sorted({k * rate_hz + s * f_hz for k in range(1, 1 + int(RAW_RATE_HZ // rate_hz) + 1)
                    for s in (-1.0, 1.0)})
    return [round(float(x), 1) for x in cands if f_hz < x <= RAW_RATE_HZ][:4]


def recommend_filters(peaks: list[dict[str, float]], rate: float) -> dict[str, float | None]:
    """Low-pass below the first peak (never under the control band), notch on the strongest."""
    if not peaks:
        return {'lowpass_hz': None, 'notch_hz': None, 'notch_bandwidth_hz': None}
    lowest = min(p['f_hz'] for p in peaks)
    strongest = peaks[0]
    return {'lowpass_hz': float(max(CONTROL_BAND_HZ, min(0.7 * lowest, 0.25 * rate))),
            'notch_hz': strongest['f_hz'],
            'notch_bandwidth_hz': float(max(2.0 * strongest['width_hz'], 0.2 * strongest['f_hz']))}


def fastest_gyro(log: FlightLog) -> str | None:
    """'gyro_raw' or 'gyro', whichever is logged faster; None without either."""
    names = [n for n in ('gyro_raw', 'gyro') if log.has(n)]
    if not names:
        return None
    return max(names, key=lambda n: np.nan_to_num(median_rate(log.channel(n).index.to_numpy())))


def _in_air_spectrum(log: FlightLog, name: str, u: tuple[np.ndarray, np.ndarray, float],
                     notes: list[str]) -> Spectrum | None:
    t, values, rate = u
    air = log.phases.analysis_mask(t) & covered(log.channel(name).index.to_numpy(), t, rate)
    found = spectrum_in_air(values, rate, air)
    if found is None:
        notes.append(f'{name}: no in-air stretch long enough for a spectrum.')
        return None
    f, psd = found
    peaks = dominant_peaks(f, psd)
    for p in peaks:
        p['folded_from_hz'] = folded_from(p['f_hz'], rate)
    return Spectrum(name, UNITS.get(name, ''), rate, f, psd, peaks,
                    [float(v) for v in values[air].std(axis=0)], float(air.sum() / rate))


def _spectrogram(log: FlightLog, t: np.ndarray, values: np.ndarray, rate: float) -> Spectrogram:
    from logtool.dsp import spectrogram

    nper = int(min(256, len(t) // 4))
    f, tt, sxx = spectrogram(values.sum(axis=1), fs=rate, nperseg=nper, noverlap=nper // 2)
    throttle = resample(log.channel('motor'), t[0] + tt).mean(axis=1).to_numpy()
    return Spectrogram(t[0] + tt, f, 10 * np.log10(sxx + 1e-20), throttle)


def noise_spectra(log: FlightLog) -> NoiseSpectra:
    """The flight's in-air noise spectra (each channel resampled and transformed once)."""
    gyro = fastest_gyro(log)
    if gyro is None:
        return NoiseSpectra(None)
    spectra: dict[str, Spectrum] = {}
    notes: dict[str, list[str]] = {}
    gram, filtered = None, None
    for name in (gyro, 'accel'):
        said = notes.setdefault(name, [])
        if not log.has(name):
            said.append(f'No {name} channel.')
            continue
        u = uniform(log, name)
        if u is None:
            said.append(f'{name}: too few samples for a spectrum.')
            continue
        if u[2] < MIN_RATE_HZ:
            said.append(f'{name} logged at {u[2]:.0f} Hz: the spectrum ends at '
                        f'{u[2] / 2:.0f} Hz, below typical motor noise; log it faster.')
        found = _in_air_spectrum(log, name, u, said)
        if found is None:
            continue
        spectra[name] = found
        if name == gyro and log.has('motor') and u[2] >= MIN_RATE_HZ:
            gram = _spectrogram(log, *u)
        if name == 'gyro_raw' and log.has('gyro'):
            after = uniform(log, 'gyro')
            if after is not None and after[2] >= FILTERED_MIN_HZ:
                filtered = _in_air_spectrum(log, 'gyro', after, [])
    return NoiseSpectra(gyro, spectra, notes, gram, filtered)
