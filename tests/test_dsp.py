"""logtool.dsp against scipy.signal (the reference) on random inputs.

Tolerance everywhere: |ours - scipy| <= 1e-12 * max|scipy| + 1e-9 * |scipy| (rtol 1e-9, atol
1e-12 scaled to the data's size). The filters and the design repeat scipy's arithmetic and in
practice agree bit for bit; the spectra differ only in rounding order (~1e-16).
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import fft as sp_fft
from scipy import signal

from logtool import dsp
from tests.conftest import REPO, fixture_log

SETTINGS = settings(max_examples=40, deadline=None)


def close(ours: object, ref: object) -> None:
    """The module's tolerance: rtol 1e-9, atol 1e-12 x the reference's largest magnitude."""
    ours, ref = np.asarray(ours), np.asarray(ref)
    assert ours.shape == ref.shape
    scale = float(np.max(np.abs(ref))) if ref.size else 0.0
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-12 * max(scale, 1e-300))


def design(order: int, kind: str, lo: float, width: float) -> dict[str, object]:
    """butter's arguments for a normalised cut-off lo (and band lo .. lo + width)."""
    if kind == 'band':
        return {'N': order, 'Wn': [lo, min(lo + width, 0.99)], 'btype': 'band'}
    return {'N': order, 'Wn': lo, 'btype': kind}


FILTERS = st.builds(design, st.integers(1, 6), st.sampled_from(['low', 'high', 'band']),
                    st.floats(0.01, 0.8), st.floats(0.02, 0.5))


@pytest.mark.parametrize('order', range(1, 9))
@pytest.mark.parametrize('btype', ['low', 'high', 'lowpass', 'highpass'])
@pytest.mark.parametrize('wn', [0.003, 0.05, 0.2, 0.5, 0.8, 0.97])
def test_butter_low_high(order: int, btype: str, wn: float) -> None:
    for output in ('ba', 'sos'):
        ours, ref = dsp.butter(order, wn, btype, output=output), \
            signal.butter(order, wn, btype, output=output)
        for o, r in zip(ours if output == 'ba' else [ours], ref if output == 'ba' else [ref],
                        strict=True):
            close(o, r)


@pytest.mark.parametrize('order', range(1, 7))
@pytest.mark.parametrize('band', [(0.01, 0.05), (0.05, 0.4), (0.3, 0.35), (0.2, 0.95)])
def test_butter_band(order: int, band: tuple[float, float]) -> None:
    close(dsp.butter(order, band, 'band', output='sos'),
          signal.butter(order, band, 'band', output='sos'))
    for o, r in zip(dsp.butter(order, band, 'bandpass'), signal.butter(order, band, 'bandpass'),
                    strict=True):
        close(o, r)


@pytest.mark.parametrize('fs', [50.0, 250.0, 1000.0, 8000.0])
def test_butter_with_fs(fs: float) -> None:
    """The call sites' forms: cut-offs in Hz with fs."""
    close(dsp.butter(2, 2.0, 'highpass', fs=fs, output='sos'),
          signal.butter(2, 2.0, 'highpass', fs=fs, output='sos'))
    close(dsp.butter(2, [0.3, min(0.25 * fs, 20.0)], btype='band', fs=fs, output='sos'),
          signal.butter(2, [0.3, min(0.25 * fs, 20.0)], btype='band', fs=fs, output='sos'))
    close(dsp.butter(4, 0.3 * fs, fs=fs, output='sos'),
          signal.butter(4, 0.3 * fs, fs=fs, output='sos'))


def test_butter_rejects_what_scipy_rejects() -> None:
    for args, kw in [((2, 1.2), {}), ((2, 0.0), {}), ((2, [0.4, 0.2], 'band'), {}),
                     ((2, 60.0), {'fs': 100.0}), ((2, [0.1, 0.2], 'low'), {})]:
        with pytest.raises(ValueError):
            signal.butter(*args, **kw)
        with pytest.raises(ValueError):
            dsp.butter(*args, **kw)


@SETTINGS
@given(FILTERS, st.integers(0, 40), st.integers(1, 3), st.sampled_from([0, 1, -1]),
       st.integers(0, 2**31))
def test_sosfiltfilt(spec: dict, extra: int, cols: int, axis: int, seed: int) -> None:
    """Lengths from just above the default padlen; 1-D and 2-D along either axis."""
    sos = signal.butter(**spec, output='sos')
    n = 3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum())) + 1 + extra
    x = np.random.default_rng(seed).normal(size=(n, cols)) * 10.0 + 3.0
    x = x.T if axis == 1 else (x[:, 0] if axis == -1 else x)          # -1: 1-D
    close(dsp.sosfiltfilt(sos, x, axis=axis), signal.sosfiltfilt(sos, x, axis=axis))


def test_sosfiltfilt_too_short_raises_like_scipy() -> None:
    sos = signal.butter(4, 0.2, output='sos')           # 2 sections: padlen 3 x 5
    x = np.ones(15)
    with pytest.raises(ValueError, match='padlen'):
        signal.sosfiltfilt(sos, x)
    with pytest.raises(ValueError, match='padlen, which is 15'):
        dsp.sosfiltfilt(sos, x)
    close(dsp.sosfiltfilt(sos, np.arange(16.0)), signal.sosfiltfilt(sos, np.arange(16.0)))


@SETTINGS
@given(FILTERS, st.integers(0, 40), st.integers(1, 3), st.sampled_from([0, 1]),
       st.integers(0, 2**31))
def test_filtfilt(spec: dict, extra: int, cols: int, axis: int, seed: int) -> None:
    b, a = signal.butter(**spec)
    n = 3 * max(len(a), len(b)) + 1 + extra
    x = np.random.default_rng(seed).normal(size=(n, cols))
    x = x.T if axis == 1 else x
    close(dsp.filtfilt(b, a, x, axis=axis), signal.filtfilt(b, a, x, axis=axis))


@SETTINGS
@given(FILTERS, st.integers(1, 300), st.integers(1, 3), st.sampled_from([0, 1]),
       st.booleans(), st.integers(0, 2**31))
def test_lfilter_and_zi(spec: dict, n: int, cols: int, axis: int, with_zi: bool,
                        seed: int) -> None:
    b, a = signal.butter(**spec)
    b, a = 3.0 * b, 3.0 * a                     # not normalised: a[0] = 3
    x = np.random.default_rng(seed).normal(size=(n, cols))
    x = x.T if axis == 1 else x
    close(dsp.lfilter_zi(b, a), signal.lfilter_zi(b, a))
    if not with_zi:
        close(dsp.lfilter(b, a, x, axis=axis), signal.lfilter(b, a, x, axis=axis))
        return
    first = x[:1] if axis == 0 else x[:, :1]
    zi = (signal.lfilter_zi(b, a)[:, None] * first if axis == 0
          else first * signal.lfilter_zi(b, a)[None, :])
    for o, r in zip(dsp.lfilter(b, a, x, axis=axis, zi=zi),
                    signal.lfilter(b, a, x, axis=axis, zi=zi), strict=True):
        close(o, r)


@pytest.mark.parametrize('b, a', [([0.3], [1.0, -0.7]), ([1.0], [1.0, -0.99]),
                                  ([0.2, 0.1, 0.05], [1.0, -0.5, 0.1]), ([0.5, 0.5], [1.0])])
def test_lfilter_call_site_forms(b: list[float], a: list[float]) -> None:
    """1-D with a one-element zi (replay.plant), 2-D along axis 0 (sim), FIR a = [1]."""
    x = np.random.default_rng(1).normal(size=(200, 3))
    close(dsp.lfilter(b, a, x, axis=0), signal.lfilter(b, a, x, axis=0))
    zi = [0.4 * x[0, 0]] * (max(len(a), len(b)) - 1)
    for o, r in zip(dsp.lfilter(b, a, x[:, 0], zi=zi), signal.lfilter(b, a, x[:, 0], zi=zi),
                    strict=True):
        close(o, r)
    close(dsp.lfilter(b, a, np.eye(1, 64)[0]), signal.lfilter(b, a, np.eye(1, 64)[0]))


@SETTINGS
@given(FILTERS, st.integers(1, 200), st.integers(1, 3), st.sampled_from([0, 1]),
       st.booleans(), st.integers(0, 2**31))
def test_sosfilt_and_zi(spec: dict, n: int, cols: int, axis: int, with_zi: bool,
                        seed: int) -> None:
    sos = signal.butter(**spec, output='sos')
    close(dsp.sosfilt_zi(sos), signal.sosfilt_zi(sos))
    x = np.random.default_rng(seed).normal(size=(n, cols))
    x = x.T if axis == 1 else x
    if not with_zi:
        close(dsp.sosfilt(sos, x, axis=axis), signal.sosfilt(sos, x, axis=axis))
        return
    shape = [len(sos), *x.shape]
    shape[axis + 1] = 2
    zi = np.random.default_rng(seed + 1).normal(size=shape)
    for o, r in zip(dsp.sosfilt(sos, x, axis=axis, zi=zi),
                    signal.sosfilt(sos, x, axis=axis, zi=zi), strict=True):
        close(o, r)


@SETTINGS
@given(FILTERS, st.floats(10.0, 2000.0), st.integers(1, 300))
def test_sosfreqz(spec: dict, fs: float, k: int) -> None:
    sos = signal.butter(**spec, output='sos')
    f = np.linspace(0.0, 0.5 * fs, k)
    for o, r in zip(dsp.sosfreqz(sos, worN=f, fs=fs), signal.sosfreqz(sos, worN=f, fs=fs),
                    strict=True):
        close(o, r)
    for o, r in zip(dsp.sosfreqz(sos, worN=k), signal.sosfreqz(sos, worN=k), strict=True):
        close(o, r)


@pytest.mark.parametrize('n', [1, 2, 3, 4, 7, 8, 63, 64, 255, 256, 1000, 1024])
def test_get_window(n: int) -> None:
    for window in ('hann', 'hann_periodic', 'hann_symmetric', ('tukey', 0.25),
                   ('tukey_periodic', 0.25), ('tukey', 0.0), ('tukey', 1.0), ('tukey', 0.7)):
        close(dsp.get_window(window, n), signal.get_window(window, n))
    close(dsp.get_window('hann', n, fftbins=False), signal.get_window('hann', n, fftbins=False))


@SETTINGS
@given(st.integers(8, 3000), st.integers(1, 3), st.sampled_from([0, 1, -1]),
       st.integers(4, 1100), st.floats(1.0, 5000.0), st.integers(0, 2**31))
def test_welch(n: int, cols: int, axis: int, nperseg: int, fs: float, seed: int) -> None:
    x = np.random.default_rng(seed).normal(size=(n, cols)) * 2.0 + 5.0
    x = x.T if axis == 1 else (x[:, 0] if axis == -1 else x)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')             # scipy's "nperseg > length" warning
        ours = dsp.welch(x, fs=fs, axis=axis, nperseg=nperseg)
        ref = signal.welch(x, fs=fs, axis=axis, nperseg=nperseg)
    for o, r in zip(ours, ref, strict=True):
        close(o, r)


def test_welch_default_nperseg() -> None:
    x = np.random.default_rng(3).normal(size=1000)
    for o, r in zip(dsp.welch(x, fs=200.0), signal.welch(x, fs=200.0), strict=True):
        close(o, r)


@SETTINGS
@given(st.integers(64, 4000), st.integers(8, 256), st.floats(0.0, 0.9), st.floats(10.0, 4000.0),
       st.integers(0, 2**31))
def test_spectrogram(n: int, nperseg: int, overlap: float, fs: float, seed: int) -> None:
    """model_noise's call: nperseg and noverlap given, every other argument scipy's default."""
    x = np.random.default_rng(seed).normal(size=n) + 1.0
    nperseg = min(nperseg, n)
    noverlap = int(overlap * nperseg)
    for o, r in zip(dsp.spectrogram(x, fs=fs, nperseg=nperseg, noverlap=noverlap),
                    signal.spectrogram(x, fs=fs, nperseg=nperseg, noverlap=noverlap),
                    strict=True):
        close(o, r)
    for o, r in zip(dsp.spectrogram(x, fs=fs, nperseg=nperseg),
                    signal.spectrogram(x, fs=fs, nperseg=nperseg), strict=True):
        close(o, r)


@SETTINGS
@given(st.integers(3, 600), st.booleans(), st.sampled_from([0.5, 1.0, 3.0, 6.0]),
       st.sampled_from([None, 1, 3.0, (1, 4)]), st.sampled_from([0.5, 0.3, 1.0]),
       st.integers(0, 2**31))
def test_find_peaks(n: int, plateaus: bool, prominence: float, width: object, rel: float,
                    seed: int) -> None:
    """Random walks, and integer walks (flat tops, equal bases) for plateaus and ties."""
    rng = np.random.default_rng(seed)
    x = rng.integers(-2, 3, n).cumsum().astype(float) if plateaus else rng.normal(size=n).cumsum()
    ours = dsp.find_peaks(x, prominence=prominence, width=width, rel_height=rel)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')             # scipy's PeakPropertyWarning
        ref = signal.find_peaks(x, prominence=prominence, width=width, rel_height=rel)
    np.testing.assert_array_equal(ours[0], ref[0])
    assert sorted(ours[1]) == sorted(ref[1])
    for key, value in ref[1].items():
        close(ours[1][key], value)


def test_find_peaks_model_noise_call() -> None:
    """dominant_peaks's call on a dB spectrum with lines: widths and prominences."""
    f = np.linspace(0, 500, 513)
    psd = 1e-6 + 1e-3 * np.exp(-0.5 * ((f - 120) / 3) ** 2) + 1e-4 * np.exp(-((f - 240) / 5) ** 2)
    db = 10 * np.log10(psd * (1 + 0.1 * np.random.default_rng(0).normal(size=f.size) ** 2))
    ours = dsp.find_peaks(db, prominence=6.0, width=1, rel_height=0.5)
    ref = signal.find_peaks(db, prominence=6.0, width=1, rel_height=0.5)
    np.testing.assert_array_equal(ours[0], ref[0])
    for key in ('prominences', 'widths'):
        close(ours[1][key], ref[1][key])


@SETTINGS
@given(st.integers(1, 500), st.integers(1, 3), st.sampled_from([0, 1, -1]),
       st.sampled_from(['linear', 'constant']), st.integers(0, 2**31))
def test_detrend(n: int, cols: int, axis: int, kind: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, cols)) + 50.0 + 3.0 * np.arange(n)[:, None]
    x = x.T if axis == 1 else (x[:, 0] if axis == -1 else x)
    scale = np.max(np.abs(x))          # the data's own scale: the trend removed is ~ x
    d = dsp.detrend(x, axis=axis, type=kind) - signal.detrend(x, axis=axis, type=kind)
    assert np.max(np.abs(d)) <= 1e-12 * scale


@SETTINGS
@given(st.integers(1, 700), st.integers(1, 700), st.integers(0, 2**31))
def test_correlate(n1: int, n2: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=n1), rng.normal(size=n2)
    close(dsp.correlate(b, a, mode='full', method='fft'),
          signal.correlate(b, a, mode='full', method='fft'))


def test_next_fast_len() -> None:
    for n in [*range(0, 3000), 10007, 65537, 999_983, 2**20 + 1, 12_345_678]:
        assert dsp.next_fast_len(n, real=True) == sp_fft.next_fast_len(n, real=True), n
        assert dsp.next_fast_len(n) == sp_fft.next_fast_len(n), n


def test_fit_highpass_is_dsp_sosfiltfilt() -> None:
    """logtool.tuning.fit's band filter runs logtool.dsp's kernel (one definition)."""
    from logtool.tuning.fit import _band_sos, _highpass

    x = np.random.default_rng(5).normal(size=(400, 6))
    for rate in (50.0, 250.0):
        close(_highpass(x, rate), signal.sosfiltfilt(_band_sos(rate), x, axis=0))
        close(_highpass(x[:, 0], rate), signal.sosfiltfilt(_band_sos(rate), x[:, 0]))


@pytest.mark.parametrize('shape, axis', [((300,), -1), ((300, 3), 0), ((3, 300), -1),
                                         ((3, 300), 1), ((2, 300, 3), 1)])
def test_filters_bitwise_with_scipys_memory_layout(shape: tuple[int, ...], axis: int) -> None:
    """The filters agree with scipy to the last bit and return its memory layout (strides),
    so reductions over their outputs sum in scipy's order and analyses reproduce exactly."""
    rng = np.random.default_rng(11)
    x = rng.normal(size=shape)
    sos = signal.butter(4, [0.1, 0.3], 'band', output='sos')
    b, a = signal.butter(2, 0.2)
    zs = list(shape)
    zs[axis] = 2
    zi = rng.normal(size=zs)
    pairs = [(dsp.sosfiltfilt(sos, x, axis=axis), signal.sosfiltfilt(sos, x, axis=axis)),
             (dsp.filtfilt(b, a, x, axis=axis), signal.filtfilt(b, a, x, axis=axis)),
             (dsp.sosfilt(sos, x, axis=axis), signal.sosfilt(sos, x, axis=axis)),
             (dsp.lfilter(b, a, x, axis=axis), signal.lfilter(b, a, x, axis=axis)),
             *zip(dsp.lfilter(b, a, x, axis=axis, zi=zi), signal.lfilter(b, a, x, axis=axis, zi=zi),
                  strict=True),
             (dsp.detrend(x, axis=axis), signal.detrend(x, axis=axis))]
    for ours, ref in pairs:
        assert ours.strides == ref.strides
        np.testing.assert_array_equal(ours, ref)


def _modules_after(code: str) -> set[str]:
    proc = subprocess.run([sys.executable, '-c', code + '\nimport sys\nprint("\\n@@" + '
                           '" ".join(sorted(m for m in sys.modules if m.startswith(("scipy", '
                           '"numba")))))'], capture_output=True, text=True, cwd=REPO,
                          timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return set(proc.stdout.rpartition('\n@@')[2].split())


def test_import_loads_numpy_only() -> None:
    """`import logtool.dsp` loads neither scipy nor numba (the kernels load on first use)."""
    assert not _modules_after('import logtool.dsp')


def test_report_never_imports_scipy_signal(tmp_path) -> None:
    """A whole `logtool report` (HTML, JSON, Markdown) on a shared log: scipy.signal unloaded."""
    log = fixture_log('px4tools_19_56_46.ulg')
    out = tmp_path / 'r.html'
    loaded = _modules_after(
        'from logtool.cli import app\n'
        f'try:\n    app(["report", {str(log)!r}, "-o", {str(out)!r}, "--json", "--md", "-q"])\n'
        'except SystemExit as e:\n    assert not e.code, e.code\n')
    assert out.exists()
    assert not {m for m in loaded if m == 'scipy.signal' or m.startswith('scipy.signal.')}
