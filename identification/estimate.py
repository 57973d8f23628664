"""Result objects of identification: one labelled estimate per parameter, with its fit quality.

Every parameter the tool can report is registered in `PARAMETERS` with its SI unit. An estimate is
either identifiable (a value and a standard error) or not (value None and the reason, with the
measured condition number or excitation level that decided it) — never a confident guess.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Final


@dataclass(frozen=True, slots=True)
class ParameterInfo:
    """What one identified parameter is: SI unit and a one-line description."""

    unit: str
    description: str


PARAMETERS: Final[dict[str, ParameterInfo]] = {
    'c_T': ParameterInfo('N/(rad/s)^2', 'thrust coefficient, T_i = c_T w_i^2 (000 eq. 3-26)'),
    'c_M': ParameterInfo('N m/(rad/s)^2', 'reaction-torque coefficient, M_i = c_M w_i^2'),
    'c_M_over_J_zz': ParameterInfo('(rad/s^2)/(rad/s)^2',
                                   'yaw effectiveness c_M / J_zz [N m/(rad/s)^2 per kg m^2]'),
    'C_r': ParameterInfo('rad/s', 'motor gain: steady speed slope per unit throttle (eq. 3-27)'),
    'w_b': ParameterInfo('rad/s', 'motor bias: steady speed at zero throttle (eq. 3-27)'),
    'T_m': ParameterInfo('s', 'motor first-order time constant (eq. 3-27)'),
    'J_r_over_J_zz': ParameterInfo('1', 'rotor inertia over yaw inertia (reaction torque '
                                   'J_r sum s_i dw_i/dt)'),
    'J_r': ParameterInfo('kg m^2', 'rotor (propeller and motor bell) moment of inertia'),
    'J_xx': ParameterInfo('kg m^2', 'roll moment of inertia'),
    'J_yy': ParameterInfo('kg m^2', 'pitch moment of inertia'),
    'J_zz': ParameterInfo('kg m^2', 'yaw moment of inertia'),
    'C_d_x': ParameterInfo('N/(m/s)^2', 'body-x quadratic drag coefficient'),
    'C_d_y': ParameterInfo('N/(m/s)^2', 'body-y quadratic drag coefficient'),
    'C_d_z': ParameterInfo('N/(m/s)^2', 'body-z quadratic drag coefficient'),
}


@dataclass(frozen=True, slots=True)
class FitQuality:
    """How well a least-squares model fits.

    Attributes:
        r2: Coefficient of determination of the regression (1 = perfect).
        rms: Root-mean-square residual, in the regressand's unit.
        condition: 2-norm condition number of the column-scaled regressor matrix.
        n: Samples used.
        n_eff: Effective number of independent samples (residual autocorrelation removed).
    """

    r2: float
    rms: float
    condition: float
    n: int
    n_eff: float

    def to_dict(self) -> dict[str, float | int]:
        """Return a JSON-ready dictionary."""
        return {'r2': _finite(self.r2), 'rms': _finite(self.rms),
                'condition': _finite(self.condition), 'n': self.n, 'n_eff': _finite(self.n_eff)}


@dataclass(frozen=True, slots=True)
class Identifiability:
    """Why a parameter can or cannot be determined from this log.

    Attributes:
        identifiable: True when the log determines the parameter.
        reason: One sentence when not identifiable (or a caveat when it is), else None.
        condition: Measured condition number of the regression, if one was run.
        excitation: Measured excitation level of the deciding signal, with its unit in `reason`.
    """

    identifiable: bool
    reason: str | None = None
    condition: float | None = None
    excitation: float | None = None


@dataclass(frozen=True, slots=True)
class ParameterEstimate:
    """One identified parameter.

    Attributes:
        name: Key of PARAMETERS.
        value: Estimate in SI units (None when not identifiable).
        stderr: One standard error in the same unit (None when not identifiable).
        method: 'ls' or 'ekf'.
        identifiability: Whether and why the log determines it.
        fit: Quality of the regression that produced it, if any.
        segments: Labels of the log segments that fed it.
        note: Extra provenance (e.g. 'c_M from c_M/J_zz with J_zz from the airframe file').
    """

    name: str
    value: float | None
    stderr: float | None
    method: str
    identifiability: Identifiability
    fit: FitQuality | None = None
    segments: tuple[str, ...] = ()
    note: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def identifiable(self) -> bool:
        """Return True when a value was determined."""
        return self.identifiability.identifiable and self.value is not None

    @property
    def unit(self) -> str:
        """Return the SI unit from the registry."""
        return PARAMETERS[self.name].unit

    @property
    def reason(self) -> str | None:
        """Return the reason it is not identifiable, or a caveat."""
        return self.identifiability.reason

    def with_method(self, method: str) -> ParameterEstimate:
        """Return a copy labelled with `method`."""
        return replace(self, method=method)

    def to_dict(self) -> dict[str, Any]:
        """Return the stable JSON form {value, stderr, unit, method, identifiable, reason, ...}."""
        out: dict[str, Any] = {
            'value': _finite(self.value) if self.identifiable else None,
            'stderr': _finite(self.stderr) if self.identifiable else None,
            'unit': self.unit, 'method': self.method, 'identifiable': self.identifiable,
            'reason': self.reason, 'segments': list(self.segments),
        }
        if self.fit is not None:
            out['fit'] = self.fit.to_dict()
        if self.identifiability.condition is not None:
            out['condition'] = _finite(self.identifiability.condition)
        if self.identifiability.excitation is not None:
            out['excitation'] = _finite(self.identifiability.excitation)
        if self.note:
            out['note'] = self.note
        out.update(self.extra)
        return out


FIT_R2_FLOOR: Final = 0.0     # a fit explaining less than the regressand's mean is no model
FIT_N_EFF_MIN: Final = 20.0   # fewer independent samples: the standard error is not trustworthy


def fit_rejection(quality: FitQuality, *, r2_applies: bool = True) -> str | None:
    """Why a least-squares fit cannot support an estimate, or None when it can: n_eff below
    FIT_N_EFF_MIN (or not finite), or, where the regressors vary (`r2_applies`), R^2 below
    FIT_R2_FLOOR. A fit through the origin on nearly constant data (a steady hover) is set by
    the means, so its R^2 says nothing; there n_eff and the standard error decide."""
    r2, n_eff = quality.r2, quality.n_eff
    if not math.isfinite(n_eff) or n_eff < FIT_N_EFF_MIN:
        return (f'only {n_eff:.1f} effective independent samples in the fit (need >= '
                f'{FIT_N_EFF_MIN:g}; R^2 {r2:.2f}): the residuals follow a pattern the model '
                'does not hold, so neither the value nor its error can be trusted')
    if r2_applies and (not math.isfinite(r2) or r2 < FIT_R2_FLOOR):
        return (f'the fit explains less than the mean does (R^2 {r2:.2f} below the floor '
                f'{FIT_R2_FLOOR:g}): the model does not describe this flight')
    return None


def estimated(name: str, value: float, stderr: float, *, method: str = 'ls',
              fit: FitQuality | None = None, segments: tuple[str, ...] = (),
              note: str | None = None, condition: float | None = None,
              excitation: float | None = None) -> ParameterEstimate:
    """Build an identifiable estimate (value and standard error in SI units)."""
    _check_name(name)
    return ParameterEstimate(name, float(value), float(stderr), method,
                             Identifiability(True, None, condition, excitation), fit, segments,
                             note)


def not_identifiable(name: str, reason: str, *, method: str = 'ls',
                     condition: float | None = None, excitation: float | None = None,
                     fit: FitQuality | None = None,
                     segments: tuple[str, ...] = ()) -> ParameterEstimate:
    """Build a not-identifiable result with the reason and the measured level that decided it."""
    _check_name(name)
    return ParameterEstimate(name, None, None, method,
                             Identifiability(False, reason, condition, excitation), fit, segments)


def relative_stderr(est: ParameterEstimate) -> float:
    """Return stderr / |value| (inf when not identifiable or the value is 0)."""
    if not est.identifiable or est.stderr is None or not est.value:
        return math.inf
    return abs(est.stderr / est.value)


def range_stderr(se: float, value: float, lo: float, hi: float) -> float:
    """`se` widened by a range [lo, hi] of values the data do not exclude (a model choice they
    cannot make, such as the thrust-curve factor): its farther end from `value` taken as a
    95 % bound."""
    return math.hypot(se, max(abs(value - lo), abs(hi - value)) / 1.96)


def more_precise(a: ParameterEstimate, b: ParameterEstimate) -> ParameterEstimate:
    """Return b where its relative stderr is smaller than a's (a not identifiable counts as
    infinite), else a: the choice between two fits of one parameter on different data."""
    return b if relative_stderr(b) < relative_stderr(a) else a


def _check_name(name: str) -> None:
    if name not in PARAMETERS:
        msg = f'unknown parameter {name!r}; known: {", ".join(PARAMETERS)}'
        raise KeyError(msg)


def _finite(x: float | None) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None
