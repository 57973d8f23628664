"""Body drag C_d per axis (000 eq. 1-15) with the wind as an unknown per flight segment.

m f_x = -C_d_x u_r|u_r| + b_x, m f_y = -C_d_y v_r|v_r| + b_y, m f_z = -k sum w^2 - C_d_z w_r|w_r|
(body FRD; f the accelerometer's specific force, b an accelerometer bias, k the thrust
coefficient refitted with it). The air-relative body velocity is v_r = R^T (v_NED - W_s): the
navigation filter's ground velocity less the wind W_s, constant over each in-air segment s of
about SEGMENT_S seconds (north, east, down). C_d, b, k and every W_s are fitted jointly by
nonlinear least squares on the low-passed, decimated data; the covariance is the HAC one of the
linearised problem at the optimum, with the change of C_d when the pieces are half as long
(a gust inside a piece: on simulated flights a 1.1-1.7 m/s gust during the 6 m/s north leg
put C_d_x +13-26 % off at z 2-5 with 30 s pieces alone). Drag is told apart from the wind
only where the body's speed through the air changes within segments (legs flown in different
directions, speed changes); in a hover the drag of a constant wind is a constant force like
the bias, and C_d is not identifiable, with that reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import cast

import numpy as np
from scipy import sparse

from identification import least_squares
from identification.estimate import (
    ParameterEstimate,
    estimated,
    more_precise,
    not_identifiable,
)
from identification.segments import labels_for
from identification.signals import FlightSignals, lowpass, nav_specific_force
from identification.thrust import analysis_cutoff

MIN_SPEED = 1.0      # m/s, ground speed change on a body axis needed to see v|v|
MIN_SPEED_Z = 2.0    # m/s, on body z: thrust and z drag separate only in fast climbs/descents
MAX_REL_SE = 0.2   # relative standard error above which C_d is not determined (sweep)
# z drag is ~0.2 % of the thrust beside it at 1.8 m/s: its error is accelerometer / RPM noise over
# the few seconds of fast vertical flight (on random-23, 10 flights: z-scores -0.8..+2.3 at
# 11-17 % stated error, so 1 in 10 misses 20 %); claimed only where its 95 % interval lies within
# the 15 % drag target of the identification sweep
MAX_REL_SE_Z = 0.075
SEGMENT_S = 30.0     # s, wind held constant over each segment
FIT_RATE_HZ = 10.0   # decimated rate of the nonlinear fit
NAMES = ('C_d_x', 'C_d_y', 'C_d_z')


def _segments(ok: np.ndarray, t: np.ndarray, length: float = SEGMENT_S) -> np.ndarray:
    """Segment index (-1: unused) of each sample: in-air runs cut into ~`length` s pieces."""
    seg = np.full(len(ok), -1)
    k = 0
    idx = np.flatnonzero(ok)
    if not len(idx):
        return seg
    breaks = np.flatnonzero(np.diff(idx) > 1)
    for run in np.split(idx, breaks + 1):
        dur = t[run[-1]] - t[run[0]]
        pieces = max(1, round(dur / length))
        edges = np.linspace(t[run[0]], t[run[-1]] + 1e-9, pieces + 1)
        seg[run] = k + np.clip(np.searchsorted(edges, t[run], side='right') - 1, 0, pieces - 1)
        k += pieces
    return seg


def _levenberg_marquardt(resid: Callable[[np.ndarray], np.ndarray],
                         jac: Callable[[np.ndarray], sparse.csr_matrix], x0: np.ndarray, *,
                         iterations: int = 30) -> np.ndarray:
    """Minimise ||resid||^2 with a sparse Jacobian: the normal equations are only
    (6 + 3 segments)^2, so each step is one small dense solve (damped, never uphill)."""
    x, lam = x0.copy(), 1e-3
    r = resid(x)
    cost = float(r @ r)
    for _ in range(iterations):
        J = jac(x)
        A = (J.T @ J).toarray()
        g = J.T @ r
        d = np.maximum(np.diag(A), 1e-300)
        for _ in range(10):
            try:
                step = np.linalg.solve(A + lam * np.diag(d), -g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            r_new = resid(x + step)
            c_new = float(r_new @ r_new)
            if c_new < cost:
                x, r, lam = x + step, r_new, max(lam / 3.0, 1e-9)
                done = cost - c_new < 1e-10 * cost
                cost = c_new
                break
            lam *= 10.0
        else:
            break
        if done:
            break
    return x


def _solve(Ro: np.ndarray, fo: np.ndarray, so: np.ndarray, velo: np.ndarray,
           sego: np.ndarray, n_seg: int, mass: float, have_z: bool, k0: float,
           covariance: bool = True) -> tuple[np.ndarray, least_squares.LsResult | None]:
    """Fit theta = (C_d (3), bias x, y, thrust k, wind (3 per segment)) by Levenberg-Marquardt
    on the in-air rows (attitude Ro, specific force fo, sum of w^2 so, NED velocity velo, each
    row's segment sego); return it and the linearised fit (HAC covariance; None without
    `covariance`)."""
    y = -mass * fo                                   # (n, 3): drag + thrust - bias

    # theta: C_d (3), bias x, y (2), thrust k (1), wind (3 per segment)
    def model(th: np.ndarray) -> np.ndarray:
        wind = th[6:].reshape(n_seg, 3)[sego]
        vr = np.einsum('nji,nj->ni', Ro, velo - wind)
        out = th[:3] * vr * np.abs(vr)
        out[:, 0] -= th[3]
        out[:, 1] -= th[4]
        out[:, 2] += th[5] * so
        return out

    def resid(th: np.ndarray) -> np.ndarray:
        r = y - model(th)
        if not have_z:
            r[:, 2] = 0.0
        return r.ravel()

    rows_z = 1.0 if have_z else 0.0

    n_rows = len(fo)
    row = np.arange(3 * n_rows).reshape(n_rows, 3)

    # sparsity of d resid / d theta: each row touches C_d, its bias (or the thrust), and the
    # wind of its own segment; the pattern is fixed, so the CSR structure is built once
    w_axis = np.array([1.0, 1.0, rows_z])
    rr = np.broadcast_to(row.T[:, :, None], (3, n_rows, 5)).ravel()   # entry (a, n, c)
    cols = np.empty((3, n_rows, 5), dtype=np.int64)
    for a in range(3):
        cols[a, :, 0] = a
        cols[a, :, 1] = 3 + a if a < 2 else 5
        cols[a, :, 2:] = 6 + 3 * sego[:, None] + np.arange(3)[None, :]
    pattern = sparse.csr_matrix((np.arange(1, len(rr) + 1, dtype=np.float64),
                                 (rr, cols.reshape(-1))), shape=(3 * n_rows, 6 + 3 * n_seg))
    order = pattern.data.astype(np.int64) - 1   # CSR slot -> entry of the value list below

    def jac(th: np.ndarray) -> sparse.csr_matrix:
        """d resid / d theta, analytic and sparse."""
        wind = th[6:].reshape(n_seg, 3)[sego]
        vr = np.einsum('nji,nj->ni', Ro, velo - wind)
        vals = np.empty((3, n_rows, 5))
        for a in range(3):
            w = w_axis[a]
            vals[a, :, 0] = -w * vr[:, a] * np.abs(vr[:, a])
            vals[a, :, 1] = w if a < 2 else -w * so
            slope = 2.0 * th[a] * np.abs(vr[:, a])   # vr_a = sum_j R[j, a] (v_j - W_j)
            vals[a, :, 2:] = (w * slope)[:, None] * Ro[:, :, a]
        return sparse.csr_matrix((vals.reshape(-1)[order], pattern.indices, pattern.indptr),
                                 shape=pattern.shape)

    x0 = np.r_[np.full(3, 0.01 * mass), 0.0, 0.0, k0, np.zeros(3 * n_seg)]
    th = _levenberg_marquardt(resid, jac, x0)
    if not covariance:
        return th, None
    J = -jac(th).toarray()
    keep_cols = np.ones(len(th), dtype=bool)
    if not have_z:
        keep_cols[[2, 5]] = False
        keep_cols[6 + 3 * np.arange(n_seg) + 2] = False
    names = [*NAMES, 'bias_x', 'bias_y', 'thrust', *(f'wind{i}' for i in range(3 * n_seg))]
    r = resid(th)
    rows = np.ones(len(r), dtype=bool) if have_z else np.tile([True, True, False], len(fo))
    # the linearised problem (J dtheta ~ r + J theta) gives the HAC covariance
    lin = least_squares.fit(J[rows][:, keep_cols], (r + J @ th)[rows],
                            [n for n, k in zip(names, keep_cols, strict=True) if k])
    return th, lin


def fit_drag(sig: FlightSignals, use: np.ndarray, mass: float, c_T: ParameterEstimate,
             spin_axis_z: np.ndarray) -> dict[str, ParameterEstimate]:
    """Fit C_d_x, C_d_y, C_d_z and the wind per segment on the samples `use` (in air), once
    with the accelerometer's specific force and once with the specific force the navigation
    velocity's derivative gives, R^T (v' - g); per axis the one with the smaller relative
    stderr is kept (`specific_force_source` in extra). A blade-pass vibration aliased into the
    band by the IMU's sampling is an in-band accelerometer error that no filter removes; the
    velocity does not carry it (simulated random airframes with 0.5-2 g aliased vibration:
    C_d from the accelerometer not separable from the wind, from the velocity 2-9 % off)."""
    if sig.v_body is None or sig.vel_ned is None or sig.R is None:
        why = 'the log has no velocity and attitude to form the body velocity'
        return {k: not_identifiable(k, why) for k in NAMES}
    acc = _fit_drag(sig, use, mass, c_T, spin_axis_z, sig.accel,
                    'the accelerometer')
    nav = _fit_drag(sig, use, mass, c_T, spin_axis_z, nav_specific_force(sig),
                    "the navigation velocity's derivative")
    return {name: more_precise(acc[name], nav[name]) for name in NAMES}


def _fit_drag(sig: FlightSignals, use: np.ndarray, mass: float, c_T: ParameterEstimate,
              spin_axis_z: np.ndarray, force: np.ndarray, source: str
              ) -> dict[str, ParameterEstimate]:
    """fit_drag on one specific force [m/s^2, body FRD] on the grid, NaN where missing, named
    by `source`."""
    fc = min(analysis_cutoff(sig, 'velocity', 'accel', 'attitude', cap=5.0), 5.0)
    have_z = sig.omega is not None and c_T.identifiable
    step = max(1, int(sig.fs / FIT_RATE_HZ))
    vel = lowpass(np.nan_to_num(sig.vel_ned), sig.fs, fc)[::step]
    f = lowpass(np.nan_to_num(force), sig.fs, fc)[::step]
    R = sig.R[::step]
    s2 = (lowpass(np.nan_to_num(sig.omega2) @ spin_axis_z, sig.fs, fc)[::step] if have_z
          else np.zeros(len(f)))
    finite = np.all(np.isfinite(sig.v_body), axis=1) & np.all(np.isfinite(force), axis=1)
    ok = (use & finite)[::step]
    ok &= np.all(np.isfinite(R.reshape(len(R), -1)), axis=1)
    t = sig.t[::step]
    seg = _segments(ok, t)
    n_seg = int(seg.max()) + 1
    vb_ground = np.einsum('nji,nj->ni', R, vel)
    spread = [float(np.ptp(vb_ground[ok, a])) if ok.any() else 0.0 for a in range(3)]
    peak = [float(np.max(np.abs(vb_ground[ok, a]))) if ok.any() else 0.0 for a in range(3)]
    if ok.sum() < 3 * FIT_RATE_HZ or n_seg < 1:
        why = f'only {ok.sum() / FIT_RATE_HZ:.1f} s of in-air data with velocity and attitude'
        return {k: not_identifiable(k, why) for k in NAMES}
    Ro, fo, so, velo = R[ok], f[ok], s2[ok], vel[ok]
    k0 = float(c_T.value) if have_z else 0.0  # type: ignore[arg-type]
    th, fitted = _solve(Ro, fo, so, velo, seg[ok], n_seg, mass, have_z, k0)
    lin = cast(least_squares.LsResult, fitted)
    # the wind is a step function of SEGMENT_S pieces: a gust inside one is drag error the
    # residuals do not show. The fit with pieces half as long follows the wind closer; the
    # change of C_d between the two is in the stated error
    seg_alt = _segments(ok, t, SEGMENT_S / 2)
    alt = _solve(Ro, fo, so, velo, seg_alt[ok], int(seg_alt.max()) + 1, mass, have_z, k0,
                 covariance=False)[0]
    piece = np.abs(th[:3] - alt[:3])
    winds = th[6:].reshape(n_seg, 3)
    wind_note = (f'wind fitted per segment ({n_seg} of ~{SEGMENT_S:.0f} s), NED mean '
                 f'{np.round(winds.mean(axis=0), 2).tolist()} m/s')
    out: dict[str, ParameterEstimate] = {}
    for axis, name in enumerate(NAMES):
        if axis == 2 and not have_z:
            out[name] = not_identifiable(name, 'z drag needs the rotor thrust: c_T and RPM')
            continue
        need = MIN_SPEED_Z if axis == 2 else MIN_SPEED
        if spread[axis] < need:
            out[name] = not_identifiable(
                name, f'body {"xyz"[axis]} speed peaks at {peak[axis]:.2f} m/s and varies by '
                f'{spread[axis]:.2f} m/s (need >= {need} m/s to see v|v| drag apart from '
                'the wind and the thrust); fly fast forward legs (x, y) or fast climbs and '
                'descents (z)', excitation=spread[axis])
            continue
        c, ce = lin[name]
        ce = float(np.hypot(ce, piece[axis]))
        if not math.isfinite(ce) or ce > MAX_REL_SE * abs(c) or c <= 0:
            out[name] = not_identifiable(
                name, f'drag and wind cannot be separated on body {"xyz"[axis]}: {c:.3g} +- '
                f'{ce:.2g} with the wind unknown per segment (speed through the air must change '
                'within a segment: fly ' + ('fast climbs and descents, >= '
                                            f'{MIN_SPEED_Z:g} m/s' if axis == 2 else
                                            'fast legs in opposite directions')
                + ', not only hover)',
                fit=lin.quality, excitation=spread[axis], condition=lin.quality.condition)
            continue
        if axis == 2 and ce > MAX_REL_SE_Z * c:
            out[name] = not_identifiable(
                name, f'z drag {c:.3g} +- {ce:.2g} ({ce / c:.0%}, need <= {MAX_REL_SE_Z:.1%}): '
                'at climb speeds it is a fraction of a percent of the thrust, below the '
                'accelerometer and RPM noise over the fast climbs and descents flown; fly '
                'longer or faster vertical legs', fit=lin.quality, excitation=spread[axis],
                condition=lin.quality.condition)
            continue
        out[name] = estimated(name, c, ce, fit=lin.quality, excitation=spread[axis],
                              segments=labels_for(use, sig, 'drag'),
                              condition=lin.quality.condition,
                              note=f'relative airspeed, specific force from {source}: '
                                   f'{wind_note}; the stderr includes +-{piece[axis]:.2g} '
                                   f'for the wind pieces\' length (the fit with '
                                   f'{SEGMENT_S / 2:.0f} s pieces: a gust inside one)')
        out[name].extra['wind_ned_m_s'] = [np.round(w, 3).tolist() for w in winds]
        out[name].extra['specific_force_source'] = source
    return out
