"""Next parameters to fly, in the autopilot's own names: current -> proposed, with the rule and
the predicted effect (loop figures of current and proposed gains on the identified plant).

Design rules (choices, stated as such):
- rate loop: phase margin >= PM_TARGET_DEG and gain margin >= GM_TARGET_DB on the identified
  plant with the autopilot's own D/error filters; within that, the largest P (highest
  crossover: with the identified delay d and lag tau, the crossover lands near
  (90 - PM - lag phase) / d). I keeps the flown I/P ratio; D cancels the identified lag
  (D/P = tau) on roll and pitch where the lag is resolved, else keeps the flown D/P (zero stays
  zero); every candidate is judged with the values the limits below would fly;
- angle loop: P_angle = crossover / ATT_RATIO (outer loop 4x slower than the rate loop);
- no parameter moves by more than MAX_FACTOR (x or /) in one flight, or outside its documented
  range (logtool.tuning.ranges), or by less than DEADBAND (5 %); a zero gain stays zero; no
  change where the model is not identified, not validated
  in closed loop, the delay is not resolved, or the axis saturated (no increase then);
- gyro low-pass: at most PHASE_BUDGET_DEG of phase at the crossover; a notch only for a gyro
  noise peak that no active filter (dynamic notch, static notch, low-pass) attends to;
- hover command from the identified thrust map.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from logtool.control.px4_rate import param_float
from logtool.tuning import filters as flt
from logtool.tuning.closed_loop import LoopController, loop_rate_hz
from logtool.tuning.loop import LoopFigures, figures, margins
from logtool.tuning.plant import AXES, RateModel
from logtool.tuning.ranges import RANGES, clip
from logtool.tuning.validate import R2_TARGET, fitted_plant

PM_TARGET_DEG = 45.0
GM_TARGET_DB = 6.0
MAX_FACTOR = 2.0
DEADBAND = 0.05           # a change smaller than 5 % is not worth a flight: kept as flown
ATT_RATIO = 4.0
SATURATION_MAX = 0.05     # in-air fraction at a motor limit above which no gain is raised
PX4_AXES = {'roll': ('MC_ROLLRATE_', 'MC_ROLL_P'), 'pitch': ('MC_PITCHRATE_', 'MC_PITCH_P'),
            'yaw': ('MC_YAWRATE_', 'MC_YAW_P')}
AP_AXES = {'roll': ('ATC_RAT_RLL_', 'ATC_ANG_RLL_P'), 'pitch': ('ATC_RAT_PIT_', 'ATC_ANG_PIT_P'),
           'yaw': ('ATC_RAT_YAW_', 'ATC_ANG_YAW_P')}


@dataclass(frozen=True, slots=True)
class Proposal:
    """One parameter: current and proposed value (equal when unchanged) and why."""

    name: str
    current: float
    proposed: float
    rule: str
    axis: str | None = None
    integer: bool = False

    @property
    def changed(self) -> bool:
        """True if the proposal differs from the flown value."""
        return not np.isclose(self.proposed, self.current, rtol=1e-6, atol=1e-9)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, with the documented range."""
        lo, hi, unit, src = RANGES.get(self.name, (None, None, '', ''))
        return {**asdict(self), 'changed': self.changed, 'min': lo, 'max': hi, 'unit': unit,
                'range_source': src}


@dataclass(frozen=True, slots=True)
class Recommendation:
    """Proposals for one flight, with the predicted loop figures per axis."""

    autopilot: str
    proposals: tuple[Proposal, ...]
    predicted: dict[str, dict[str, LoopFigures | None]]
    notes: tuple[str, ...] = ()
    rules: tuple[str, ...] = field(default_factory=lambda: rules())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {'autopilot': self.autopilot, 'proposals': [p.to_dict() for p in self.proposals],
                'predicted': {ax: {k: (None if v is None else v.to_dict()) for k, v in d.items()}
                              for ax, d in self.predicted.items()},
                'notes': list(self.notes), 'rules': list(self.rules),
                'design': {'phase_margin_deg': PM_TARGET_DEG, 'gain_margin_db': GM_TARGET_DB,
                           'max_factor': MAX_FACTOR, 'attitude_ratio': ATT_RATIO,
                           'gyro_phase_budget_deg': flt.PHASE_BUDGET_DEG}}


def rules() -> tuple[str, ...]:
    """The design rules in words, with their numbers."""
    return (f'rate loop: the largest P with phase margin >= {PM_TARGET_DEG:g} deg and gain '
            f'margin >= {GM_TARGET_DB:g} dB on the identified plant with the autopilot\'s own '
            'filters; I keeps the flown I/P; D/P = the identified lag on roll and pitch where it '
            'is resolved, else as flown (a zero D stays zero); each P judged with the values '
            'the limits below let it fly',
            f'angle loop: angle P = rate crossover / {ATT_RATIO:g}',
            f'no parameter moves by more than x/÷{MAX_FACTOR:g} per flight or outside its '
            f'documented range; changes under {100 * DEADBAND:.0f} % are not proposed; a zero '
            'gain stays zero',
            'no gain change on an axis whose model is not identified, whose delay is not '
            f'resolved, or whose closed-loop validation R² is below {R2_TARGET:g}; no gain '
            f'increase when motors sat at a limit over {100 * SATURATION_MAX:.0f} % of the flight',
            f'gyro low-pass: at most {flt.PHASE_BUDGET_DEG:g} deg of phase at the crossover; a '
            f'notch only for a gyro noise peak (>= {flt.NOTCH_MIN_DB:g} dB) that no active filter '
            'attends to',
            'hover command = g / (thrust per command) from the voltage-scaled collective')


def _limit(name: str, current: float, value: float) -> float:
    """Within MAX_FACTOR of current (when current > 0) and the documented range; 4 digits."""
    if current > 0:
        value = min(max(value, current / MAX_FACTOR), current * MAX_FACTOR)
    value, _ = clip(name, value)
    return float(f'{value:.4g}')


def _keep(params: Mapping[str, Any], name: str, rule: str, axis: str | None = None) -> Proposal:
    return Proposal(name, param_float(params, name, 0.0), param_float(params, name, 0.0), rule,
                    axis, isinstance(params.get(name), int))


def _design_axis(ctrl: LoopController, model: RateModel, j: int, saturated: bool,
                 applied: Callable[[np.ndarray], np.ndarray]) -> tuple[np.ndarray | None, str]:
    """Effective gains (P, I, D) meeting the margins with the largest P, or None and why.

    Each candidate is judged as it would be flown: `applied` maps the designed (P, I, D) to
    the values the proposal rules allow (factor per flight, range, 4 digits, a zero gain
    stays zero), so a D the rules keep at zero is not counted on for phase."""
    plant = fitted_plant(model)
    kp0, ki0, kd0 = (float(ctrl.gains[i, j]) for i in range(3))
    if kp0 <= 0:
        return None, 'the flown P is zero: no ratio to scale from'
    ax = model.axes[AXES[j]]
    if kd0 <= 0:
        rd, d_rule = 0.0, 'D zero as flown (it stays zero)'
    elif j < 2 and ax.delay_resolved and (ax.tau_s or 0) > 0.004:
        rd, d_rule = float(ax.tau_s), f'D/P = identified lag {1000 * float(ax.tau_s):.0f} ms'
    else:
        rd, d_rule = kd0 / kp0, 'D/P as flown'
    best, best_pm = None, None
    for kp in kp0 * np.geomspace(1 / MAX_FACTOR, MAX_FACTOR, 41):
        if saturated and kp > kp0:
            break
        g = ctrl.gains.copy()
        g[:3, j] = applied(np.array([kp, kp * ki0 / kp0, kp * rd]))
        wc, pm, gm, _ = margins(replace(ctrl, gains=g), plant, j)
        if wc is None or pm is None:
            continue
        if pm >= PM_TARGET_DEG and (gm is None or gm >= GM_TARGET_DB):
            best = g[:3, j].copy()
        if best_pm is None or pm > best_pm[0]:
            best_pm = (pm, g[:3, j].copy())
    if best is not None:
        return best, (f'largest P with phase margin >= {PM_TARGET_DEG:g} deg and gain margin >= '
                      f'{GM_TARGET_DB:g} dB on the identified plant; I/P as flown; {d_rule}')
    if best_pm is not None:
        return best_pm[1], (f'no P within x/÷{MAX_FACTOR:g} meets the margins: the one with the '
                            f'most phase margin ({best_pm[0]:.0f} deg)')
    return None, 'no crossover found on the identified plant'


def _axis_blocked(model: RateModel, axis: str, validation: Mapping[str, Any] | None) -> str | None:
    a = model.axes[axis]
    if not a.identifiable:
        return f'model not identified on {axis}: {a.reason}'
    if not a.delay_resolved:
        return f'{axis}: {a.reason}'
    if validation is not None:
        r2 = (validation.get('axes', {}).get(axis) or {}).get('r2')
        if r2 is None or r2 < R2_TARGET:
            return (f'{axis}: the closed-loop validation R² {r2 if r2 is None else round(r2, 2)} '
                    f'is below {R2_TARGET:g}: the model is not good enough to tune on')
    return None


def recommend(params: Mapping[str, Any], model: RateModel, *,
              validation: Mapping[str, Any] | None = None,
              peaks: Sequence[Mapping[str, float]] = ()) -> Recommendation:
    """Proposals for the autopilot of `model` from the log's parameters and its rate model.

    Args:
        params: The log's parameter list (every proposed name is taken from it): the last
            value of each (`FlightLog.final_parameters`), what the vehicle holds now.
        validation: `validate_closed_loop` output; axes below R2_TARGET get no gain change.
        peaks: Gyro noise peaks (f_hz, width_hz, prominence_db), strongest first.
    """
    ap = model.autopilot
    names = PX4_AXES if ap == 'px4' else AP_AXES if ap == 'ardupilot' else None
    if names is None:
        return Recommendation(ap, (), {}, (f'no parameter rules for autopilot {ap!r}',))
    try:
        ctrl = LoopController.from_parameters(params, ap)
    except ValueError as err:
        return Recommendation(ap, (), {}, (str(err),))
    rate_hz = loop_rate_hz(params, ap, model.rate_hz)
    plant = fitted_plant(model)
    sat = model.data is not None and float(model.data.saturated.mean()) > SATURATION_MAX
    out: list[Proposal] = []
    predicted: dict[str, dict[str, LoopFigures | None]] = {}
    notes: list[str] = []
    new_gains = ctrl.gains.copy()
    crossover: dict[str, float] = {}
    for j, axis in enumerate(AXES):
        pre, ang = names[axis]
        k = param_float(params, pre + 'K', 1.0) if ap == 'px4' and pre + 'K' in params else 1.0
        blocked = _axis_blocked(model, axis, validation)

        def applied(g3: np.ndarray, pre: str = pre, k: float = k, j: int = j) -> np.ndarray:
            """Designed effective (P, I, D) -> as the rules below would fly them."""
            out = ctrl.gains[:3, j].copy()
            for i, term in enumerate(('P', 'I', 'D')):
                cur = param_float(params, pre + term, 0.0)
                if pre + term in params and cur > 0:
                    out[i] = _limit(pre + term, cur, float(g3[i]) / k) * k
            return out

        design, why = (None, blocked) if blocked else _design_axis(ctrl, model, j, sat, applied)
        for i, term in enumerate(('P', 'I', 'D')):
            name = pre + term
            if name not in params:
                continue
            cur = param_float(params, name, 0.0)
            if design is None:
                out.append(_keep(params, name, f'no change: {why}', axis))
                continue
            if cur <= 0:   # a zero gain stays zero: no factor limit could bound its change
                out.append(_keep(params, name, 'no change: zero as flown (a change from zero '
                                 f'has no bounded factor); the design asked for '
                                 f'{float(design[i]) / k:.3g}', axis))
                continue
            value = _limit(name, cur, float(design[i]) / k)
            if abs(value / cur - 1.0) < DEADBAND:
                out.append(_keep(params, name, f'no change: the design ({value:.4g}) is within '
                                 f'{100 * DEADBAND:.0f} % of the flown value; {why}', axis))
                value = cur
            else:
                out.append(Proposal(name, cur, value, why, axis))
            new_gains[i, j] = value * k
        out.extend(_keep(params, pre + extra, 'no change: the model holds nothing that sets it '
                         '(kept as flown)', axis)
                   for extra in (['K', 'FF'] if ap == 'px4' else ['FF', 'FLTD', 'FLTT'])
                   if pre + extra in params)
        cur_fig = figures(ctrl, plant, j, rate_hz) if plant.b[j] > 0 else None
        new_ctrl = replace(ctrl, gains=new_gains)
        new_fig = figures(new_ctrl, plant, j, rate_hz) if plant.b[j] > 0 and design is not None \
            else None
        predicted[axis] = {'current': cur_fig, 'proposed': new_fig}
        wc = (new_fig or cur_fig).crossover_rad_s if (new_fig or cur_fig) else None
        if wc is not None and not blocked:
            crossover[axis] = wc
        if ang in params:
            cur = param_float(params, ang, 0.0)
            if design is None or wc is None:
                out.append(_keep(params, ang, f'no change: {why}', axis))
            else:
                value = _limit(ang, cur, wc / ATT_RATIO)
                rule = f'angle P = rate crossover {wc:.1f} rad/s / {ATT_RATIO:g}'
                out.append(Proposal(ang, cur, value, rule, axis) if cur <= 0 or
                           abs(value / cur - 1.0) >= DEADBAND else
                           _keep(params, ang, f'no change: {rule} = {value:.3g} is within '
                                 f'{100 * DEADBAND:.0f} % of the flown value', axis))
    if sat and model.data is not None:
        notes.append(f'motors at a limit on {100 * model.data.saturated.mean():.0f} % of the '
                     'in-air samples: no gain is raised')
    out.extend(_filter_proposals(params, ap, crossover, peaks, notes))
    out.extend(_thrust_proposals(params, ap, model))
    return Recommendation(ap, tuple(p for p in out if p.name in params), predicted, tuple(notes))


def _filter_proposals(params: Mapping[str, Any], ap: str, crossover: Mapping[str, float],
                      peaks: Sequence[Mapping[str, float]], notes: list[str]) -> list[Proposal]:
    active = flt.gyro_filters(params, ap)
    notes.append('active gyro filters: ' + ('; '.join(f.text for f in active) or 'none'))
    out = []
    lp_name = 'IMU_GYRO_CUTOFF' if ap == 'px4' else 'INS_GYRO_FILTER'
    wc = max(crossover.values()) if crossover else None
    cur = param_float(params, lp_name, 0.0)
    if lp_name in params:
        lag = flt.GyroFilter('lowpass2', cur, None, {}, '').phase_deg(wc) if wc else None
        lowest = min((p['f_hz'] for p in peaks), default=None)
        if wc is None or lag is None or cur <= 0:
            out.append(_keep(params, lp_name, 'no change: no validated crossover to judge it by'))
        elif lag > flt.PHASE_BUDGET_DEG:
            fc = cur
            while flt.GyroFilter('lowpass2', fc, None, {}, '').phase_deg(wc) > \
                    flt.PHASE_BUDGET_DEG and fc < MAX_FACTOR * cur:
                fc *= 1.05
            if lowest is not None and fc > 0.7 * lowest:
                out.append(_keep(params, lp_name, f'no change: {lag:.0f} deg at the crossover '
                                 f'exceeds the {flt.PHASE_BUDGET_DEG:g} deg budget, but a noise '
                                 f'peak at {lowest:.0f} Hz forbids raising it'))
            else:
                out.append(Proposal(lp_name, cur, _limit(lp_name, cur, fc),
                                    f'{lag:.0f} deg of phase at the {wc:.0f} rad/s crossover '
                                    f'> budget {flt.PHASE_BUDGET_DEG:g} deg: raised'))
        else:
            out.append(_keep(params, lp_name, f'no change: {lag:.1f} deg at the {wc:.0f} rad/s '
                             f'crossover, within the {flt.PHASE_BUDGET_DEG:g} deg budget'))
    if ap == 'px4' and 'IMU_DGYRO_CUTOFF' in params:
        out.append(_keep(params, 'IMU_DGYRO_CUTOFF', 'no change: set by the D-term noise, '
                         'which the rate model does not hold'))
    peak = flt.notch_needed(list(peaks), active)
    folded = flt.fold_caveat(peak) if peak is not None else ''
    if peak is None or folded:
        # a peak the log may have folded down gets no static notch: set at the fold, the notch
        # would miss the motor line it stands for
        why = ('a dynamic notch is active' if flt.has_dynamic_notch(active) else
               f'the unattended gyro peak {peak["f_hz"]:.0f} Hz is not resolved{folded}'
               if peak is not None else
               'no unattended gyro noise peak' if peaks else 'no gyro spectrum above 10 Hz')
        out.extend(_keep(params, name, f'no change: {why}')
                   for name in (('IMU_GYRO_NF0_FRQ', 'IMU_GYRO_NF0_BW') if ap == 'px4'
                                else ('INS_HNTCH_ENABLE', 'INS_HNTCH_FREQ', 'INS_HNTCH_BW'))
                   if name in params)
        return out
    f0, bw = float(peak['f_hz']), float(max(2 * peak['width_hz'], 0.2 * peak['f_hz']))
    rule = (f'notch on the unattended gyro peak {f0:.0f} Hz ({peak["prominence_db"]:.0f} dB), '
            'bandwidth max(2 x its width, 20 % of it)')
    if ap == 'px4':
        for name, v in (('IMU_GYRO_NF0_FRQ', f0), ('IMU_GYRO_NF0_BW', bw)):
            if name in params:
                out.append(Proposal(name, param_float(params, name, 0.0),
                                    float(f'{clip(name, v)[0]:.4g}'), rule))
    else:
        if param_float(params, 'INS_HNTCH_ENABLE', 0.0) < 1 and 'INS_HNTCH_ENABLE' in params:
            out.append(Proposal('INS_HNTCH_ENABLE', 0.0, 1.0, rule + f'; after the reboot set '
                                f'INS_HNTCH_FREQ = {f0:.0f}, INS_HNTCH_BW = {bw:.0f}',
                                integer=True))
        for name, v in (('INS_HNTCH_FREQ', f0), ('INS_HNTCH_BW', bw)):
            if name in params:
                out.append(Proposal(name, param_float(params, name, 0.0),
                                    float(f'{clip(name, v)[0]:.4g}'), rule))
    return out


def _thrust_proposals(params: Mapping[str, Any], ap: str, model: RateModel) -> list[Proposal]:
    th = model.thrust
    hover, curve = ('MPC_THR_HOVER', 'THR_MDL_FAC') if ap == 'px4' else \
        ('MOT_THST_HOVER', 'MOT_THST_EXPO')
    out = []
    if hover in params:
        cur = param_float(params, hover, 0.0)
        if th.identifiable and th.hover_command is not None and 'setpoint' in th.source:
            out.append(Proposal(hover, cur, _limit(hover, cur, th.hover_command),
                                f'hover command g / k = {th.hover_command:.3f} ± '
                                f'{th.hover_command_se or 0:.3f} from {th.source}'))
        else:
            out.append(_keep(params, hover, f'no change: {th.reason or "no collective setpoint"}'))
    if curve in params:
        cur = param_float(params, curve, 0.0)
        if th.curve_factor is not None and ap == 'px4':
            out.append(Proposal(curve, cur, _limit(curve, cur, th.curve_factor),
                                f'thrust-curve factor {th.curve_factor:.2f} ± '
                                f'{th.curve_factor_se or 0:.2f} fitted over the collective range'))
        else:
            out.append(_keep(params, curve, 'no change: ' + (th.curve_reason or th.reason or
                                                           'the thrust curve is not identified')))
    return out
