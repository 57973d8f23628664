"""logtool's own signal processing: the scipy.signal functions logtool uses, same semantics
and numbers (scipy's algorithms, ported), without importing scipy.signal (~0.7 s of every
report / identify process). Only the arguments logtool passes are implemented; float64.

Importing this package loads numpy only; the numba kernels (logtool.dsp.kernels) load on
the first filter or peak search.
"""

from logtool.dsp.design import butter, sosfreqz
from logtool.dsp.filters import (
    filtfilt,
    lfilter,
    lfilter_zi,
    sos_padlen,
    sosfilt,
    sosfilt_zi,
    sosfiltfilt,
)
from logtool.dsp.peaks import find_peaks
from logtool.dsp.spectral import (
    correlate,
    detrend,
    get_window,
    next_fast_len,
    spectrogram,
    welch,
)

__all__ = ['butter', 'correlate', 'detrend', 'filtfilt', 'find_peaks', 'get_window', 'lfilter',
           'lfilter_zi', 'next_fast_len', 'sos_padlen', 'sosfilt', 'sosfilt_zi', 'sosfiltfilt',
           'sosfreqz', 'spectrogram', 'welch']
