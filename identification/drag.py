"""Body drag C_d per axis (000 eq. 1-15): residual specific force against v|v|.

m f_x = -C_d_x u|u|, m f_y = -C_d_y v|v|, m f_z + c_T sum w^2 = -C_d_z w|w| (body FRD, velocity
from the navigation filter rotated into the body; no wind assumed). A constant absorbs the
accelerometer bias. Both sides pass the same zero-phase low-pass.
"""

from __future__ import annotations

import numpy as np

from identification import least_squares
from identification.estimate import ParameterEstimate, estimated, not_identifiable
from identification.segments import labels_for
from identification.signals import FlightSignals, lowpass
from identification.thrust import analysis_cutoff

MIN_SPEED = 1.0     # m/s, peak |v| on the axis needed to see v|v|
MAX_REL_SE = 0.3


def fit_drag(sig: FlightSignals, use: np.ndarray, mass: float, c_T: ParameterEstimate,
             spin_axis_z: np.ndarray) -> dict[str, ParameterEstimate]:
    """Fit C_d_x, C_d_y, C_d_z on the samples `use` (in air)."""
    names = ('C_d_x', 'C_d_y', 'C_d_z')
    if sig.v_body is None:
        why = 'the log has no velocity and attitude to form the body velocity'
        return {k: not_identifiable(k, why) for k in names}
    fc = min(analysis_cutoff(sig, 'velocity', 'accel', 'attitude', cap=5.0), 5.0)
    vb = np.nan_to_num(sig.v_body)
    f = np.nan_to_num(sig.accel)
    out: dict[str, ParameterEstimate] = {}
    for axis, name in enumerate(names):
        rhs = -mass * f[:, axis]
        extra_cols: list[np.ndarray] = []
        if axis == 2:
            if sig.omega is None or not c_T.identifiable:
                out[name] = not_identifiable(name, 'z drag needs the rotor thrust: c_T and RPM')
                continue
            # thrust and drag refitted jointly over all in-air data: c_T's own error cannot leak
            extra_cols.append(lowpass(np.nan_to_num(sig.omega2) @ spin_axis_z, sig.fs, fc))
        x = lowpass(vb[:, axis] * np.abs(vb[:, axis]), sig.fs, fc)
        y = lowpass(rhs, sig.fs, fc)
        ok = use & np.isfinite(sig.v_body[:, axis])
        peak = float(np.max(np.abs(vb[ok, axis]))) if ok.any() else 0.0
        if ok.sum() < 3 * sig.fs or peak < MIN_SPEED:
            out[name] = not_identifiable(name, f'body {"xyz"[axis]} speed peaks at {peak:.2f} m/s '
                                         f'(need >= {MIN_SPEED} m/s to see v|v| drag)',
                                         excitation=peak)
            continue
        cols = [x[ok], *(c[ok] for c in extra_cols)]
        if axis != 2:
            cols.append(np.ones(ok.sum()))
        res = least_squares.fit(np.column_stack(cols), y[ok],
                                (name, 'thrust' if axis == 2 else 'bias'))
        c, ce = res[name]
        if c < 0 and abs(c) > 3 * ce:
            out[name] = not_identifiable(name, f'regression gives negative drag {c:.3g} +- '
                                         f'{ce:.2g}: model mismatch (wind? rotor drag?)',
                                         fit=res.quality, excitation=peak)
        elif ce > MAX_REL_SE * abs(c):
            out[name] = not_identifiable(name, f'poorly determined: {c:.3g} +- {ce:.2g} '
                                         f'(peak speed {peak:.1f} m/s)', fit=res.quality,
                                         excitation=peak, condition=res.quality.condition)
        else:
            out[name] = estimated(name, c, ce, fit=res.quality, excitation=peak,
                                  segments=labels_for(ok, sig, 'drag'),
                                  condition=res.quality.condition,
                                  note='no wind assumed (ground velocity = airspeed)')
    return out
