"""Rate-loop model of a flight: per-axis b, delay, lag and bias, and the collective thrust map.

`rate_model(log)` fits each body axis (logtool.tuning.fit) on the in-air, unsaturated samples,
and the collective: specific force along body -z against the collective command scaled by the
battery voltage (thrust per command, the hover command, and the thrust-curve factor where the
command spans enough of its range). Every value names the data it came from; a fit whose R^2
is below R2_FLOOR, or whose b is not determined to RELATIVE_SE_MAX, is not identifiable, with the
reason.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from logtool.geodesy import STANDARD_GRAVITY
from logtool.model import FlightLog
from logtool.tuning.closed_loop import PlantParams
from logtool.tuning.data import RateData, rate_data
from logtool.tuning.fit import fit_axis, fit_band, newey_west

AXES = ('roll', 'pitch', 'yaw')
R2_FLOOR = 0.2          # band-passed fit R^2 (in the fit's domain) below which: not identified
RELATIVE_SE_MAX = 0.3   # b must be known to 30 % (1 standard error)
MIN_AIR_S = 5.0         # in-air, unsaturated time an axis fit needs [s]
MIN_RATE_HZ = 20.0      # gyro/command rate below which delay and lag are not resolvable
CURVE_SPAN = 0.2        # collective 5-95 % span needed to fit the thrust curve
G = STANDARD_GRAVITY


@dataclass(frozen=True, slots=True)
class AxisModel:
    """One axis: dw/dt = b * lag_tau(u)(t - delay) + bias (u the normalised torque command).

    b [rad/s^2 per unit command], delay_s / tau_s [s], bias [rad/s^2]; *_se standard errors (HAC),
    None where not separately determined; r2 of the band-passed fit in its domain: 'acceleration'
    (equation error) or 'rate' (output error, chosen where the residual is white in the rate:
    gyro noise fed back through the controller would bias the equation error; see
    logtool.tuning.fit). Yaw also: lead [rad/s per unit] (+ lead d/dt lag(u): the rotors'
    reaction torque, n J_r C_r / J_zz on a multirotor), None where the data do not show it
    (not fitted on roll and pitch, where that torque does not act).
    """

    axis: str
    b: float | None
    b_se: float | None
    delay_s: float | None
    delay_se: float | None
    tau_s: float | None
    tau_se: float | None
    bias: float | None
    bias_se: float | None
    r2: float | None
    n: int
    source: str
    identifiable: bool
    reason: str | None
    delay_resolved: bool = True
    domain: str | None = None
    lead: float | None = None
    lead_se: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (None for anything not finite)."""
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in asdict(self).items()}


@dataclass(frozen=True, slots=True)
class ThrustModel:
    """Collective: -f_z = k * c * V / v_ref (specific force [m/s^2], c the collective command).

    thrust_per_command k [m/s^2 per unit at v_ref]; hover_command = g / k at v_ref;
    curve_factor: PX4 THR_MDL_FAC-style f in thrust ~ (1 - f) c + f c^2, None if the command did
    not span CURVE_SPAN.
    """

    thrust_per_command: float | None
    thrust_per_command_se: float | None
    hover_command: float | None
    hover_command_se: float | None
    v_ref: float | None
    curve_factor: float | None
    curve_factor_se: float | None
    r2: float | None
    source: str
    identifiable: bool
    reason: str | None
    curve_reason: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (None for anything not finite)."""
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in asdict(self).items()}


@dataclass(frozen=True, slots=True)
class RateModel:
    """The rate-loop model of one flight (see module docstring)."""

    autopilot: str
    axes: dict[str, AxisModel]
    thrust: ThrustModel
    rate_hz: float
    in_air_s: float
    command_source: str
    in_air_source: str
    notes: tuple[str, ...] = ()
    data: RateData | None = field(default=None, repr=False, compare=False)

    def plant(self, fallback_b: float = 0.0) -> PlantParams:
        """Per-axis PlantParams; an axis that is not identifiable gets b = fallback_b."""
        def val(ax: AxisModel, name: str, default: float) -> float:
            v = getattr(ax, name)
            return float(v) if ax.identifiable and v is not None else default
        axes = [self.axes[a] for a in AXES]
        return PlantParams(np.array([val(a, 'b', fallback_b) for a in axes]),
                           np.array([val(a, 'delay_s', 0.02) for a in axes]),
                           np.array([val(a, 'tau_s', 0.0) for a in axes]),
                           np.array([val(a, 'bias', 0.0) for a in axes]),
                           np.array([val(a, 'lead', 0.0) for a in axes]))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no arrays)."""
        return {'autopilot': self.autopilot, 'rate_hz': self.rate_hz, 'in_air_s': self.in_air_s,
                'command_source': self.command_source, 'in_air_source': self.in_air_source,
                'axes': {k: v.to_dict() for k, v in self.axes.items()},
                'thrust': self.thrust.to_dict(), 'notes': list(self.notes),
                'rules': {'r2_floor': R2_FLOOR, 'relative_se_max': RELATIVE_SE_MAX,
                          'fit_band_hz': list(fit_band(self.rate_hz)[:2]), 'min_air_s': MIN_AIR_S}}


def _not(axis: str, source: str, reason: str, n: int = 0, **known: Any) -> AxisModel:
    base = dict.fromkeys(('b', 'b_se', 'delay_s', 'delay_se', 'tau_s', 'tau_se', 'bias',
                          'bias_se', 'r2'))
    base.update(known)
    return AxisModel(axis, n=n, source=source, identifiable=False, reason=reason, **base)


def fit_axes(data: RateData) -> dict[str, AxisModel]:
    """Fit every axis of `data` (in-air and unsaturated intervals only)."""
    use = data.in_air & ~data.saturated
    ok = use[1:] & use[:-1]
    dt = np.diff(data.t)
    air_s = float(np.sum(dt[ok]))
    rates = '' if data.logged_gyro is None else f'; rates: {data.rates_source}'
    source = (f'{data.command_source}; gyro at {data.rate_hz:.0f} Hz{rates}; in air from '
              f'{data.in_air_source}; saturation against {data.limits_source}')
    out = {}
    for j, axis in enumerate(AXES):
        if air_s < MIN_AIR_S:
            out[axis] = _not(axis, source, f'only {air_s:.1f} s in air and unsaturated '
                             f'(needs {MIN_AIR_S:g} s)')
            continue
        f = fit_axis(data.t, data.gyro[:, j], data.command[:, j], ok, lead=axis == 'yaw')
        if f is None:
            out[axis] = _not(axis, source, 'too few usable samples')
            continue
        known = {'b': f.b, 'b_se': f.b_se, 'delay_s': f.delay_s, 'delay_se': f.delay_se,
                 'tau_s': f.tau_s, 'tau_se': f.tau_se, 'bias': f.bias, 'bias_se': f.bias_se,
                 'r2': f.r2, 'domain': f.domain, 'lead': f.lead, 'lead_se': f.lead_se}
        reason = None
        resolved = data.rate_hz >= MIN_RATE_HZ
        if not np.isfinite(f.r2) or f.r2 < R2_FLOOR:
            lo, hi, _ = fit_band(data.rate_hz)
            reason = (f'fit R² {f.r2:.2f} below the floor {R2_FLOOR:g} (fit band '
                      f'{lo:.2g}-{hi:.2g} Hz): too little excitation or the command '
                      'does not explain the rates' + ('' if resolved else
                      f'; logged at {data.rate_hz:.0f} Hz, the rates and the command alias '
                      f'everything above {data.rate_hz / 2:.0f} Hz (the loop\'s own dynamics, '
                      'vibration): log them faster'))
        elif f.b <= 0:
            reason = (f'b = {f.b:.3g} has the wrong sign: the command and the rate disagree '
                      '(axis or sign convention of the logged command)')
        elif f.b_se > RELATIVE_SE_MAX * abs(f.b):
            reason = (f'b = {f.b:.3g} ± {f.b_se:.2g} not determined to '
                      f'{100 * RELATIVE_SE_MAX:.0f} %')
        if reason is not None:
            out[axis] = _not(axis, source, reason, f.n, **known)
            continue
        note = None
        if not resolved:
            known.update(delay_se=None, tau_se=None)
            note = (f'b only: logged at {data.rate_hz:.0f} Hz (< {MIN_RATE_HZ:g} Hz), so the '
                    'delay and lag are effective values at that rate, not resolved')
        out[axis] = AxisModel(axis, n=f.n, source=source, identifiable=True, reason=note,
                              delay_resolved=resolved, **known)
    return out


def fit_thrust(data: RateData, autopilot: str) -> ThrustModel:
    """Thrust per (voltage-scaled) collective command, hover command and curve factor."""
    src_cmd = ('collective thrust setpoint' if autopilot in ('px4', 'ardupilot')
               else 'collective command')
    if data.collective is None or data.accel_z is None:
        return ThrustModel(None, None, None, None, None, None, None, None, src_cmd, False,
                           'needs the collective command and the accelerometer')
    use = data.in_air & np.isfinite(data.collective) & np.isfinite(data.accel_z) \
        & (data.collective > 0.02)
    if use.sum() < 50:
        return ThrustModel(None, None, None, None, None, None, None, None, src_cmd, False,
                           'fewer than 50 in-air samples with a collective command')
    c = data.collective[use]
    f = -data.accel_z[use]
    v_ref = None
    source = f'{src_cmd} and accelerometer z, in air ({data.in_air_source})'
    if data.voltage is not None and np.isfinite(data.voltage[use]).mean() > 0.9:
        v = np.nan_to_num(data.voltage[use], nan=float(np.nanmedian(data.voltage[use])))
        v_ref = float(np.median(v))
        c = c * v / v_ref
        source += f', command scaled by battery voltage / {v_ref:.2f} V'
    k = float(c @ f / (c @ c))
    r = f - k * c
    lags = max(1, int(1.0 * data.rate_hz))
    var = newey_west(c[:, None], r, lags)[0, 0]
    k_se = float(np.sqrt(max(var, 0.0)))
    ss = float(np.sum((f - f.mean()) ** 2))
    r2 = 1.0 - float(np.sum(r**2)) / ss if ss > 0 else float('nan')
    hover = G / k if k > 0 else None
    hover_se = G * k_se / k**2 if k > 0 else None
    lo, hi = np.percentile(data.collective[use], [5, 95])
    curve, curve_se, curve_reason = None, None, None
    if hi - lo < CURVE_SPAN:
        curve_reason = (f'the collective spanned {lo:.2f}-{hi:.2f} (< {CURVE_SPAN:g}): the '
                        'thrust curve is not shown by this flight')
    else:
        curve, curve_se = _curve_factor(c, f, lags)
    ok = k > 0 and k_se < 0.1 * k
    return ThrustModel(k, k_se, hover, hover_se, v_ref, curve, curve_se, r2, source, ok,
                       None if ok else f'thrust per command {k:.3g} ± {k_se:.2g} not determined',
                       curve_reason)


def _curve_factor(c: np.ndarray, f: np.ndarray, lags: int) -> tuple[float | None, float | None]:
    """f in thrust = k ((1 - f) c + f c^2): linear in (k (1 - f), k f)."""
    a = np.column_stack([c, c * c])
    coef = np.linalg.lstsq(a, f, rcond=None)[0]
    k = coef.sum()
    if k <= 0:
        return None, None
    fac = float(coef[1] / k)
    cov = newey_west(a, f - a @ coef, lags)
    grad = np.array([-coef[1], coef[0]]) / k**2
    se = float(np.sqrt(max(grad @ cov @ grad, 0.0)))
    return (fac, se) if 0.0 <= fac <= 1.0 else (None, None)


def rate_model(log: FlightLog) -> RateModel:
    """Identify the rate-loop model of a flight.

    Raises:
        TuningDataError: The log lacks the gyro or any torque command.
    """
    data = rate_data(log)
    autopilot = str(log.source.autopilot or '').lower()
    axes = fit_axes(data)
    air = data.in_air[1:] & data.in_air[:-1]
    notes = []
    if data.saturated.mean() > 0.05:
        notes.append(f'a motor was at its limit on {100 * data.saturated.mean():.0f} % of the '
                     'in-air samples (left out of the fit)')
    return RateModel(autopilot, axes, fit_thrust(data, autopilot), data.rate_hz,
                     float(np.sum(np.diff(data.t)[air])), data.command_source,
                     data.in_air_source, tuple(notes), data)
