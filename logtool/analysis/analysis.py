"""FlightAnalysis: everything logtool concludes about one flight, computed once, as data.

The report renders it, `report --json` writes it, and compare/fleet aggregate it. Detectors run
in a fixed order; a flight that never flew gets no tuning finding at all, and the findings that
depend on normal flight (saturation, vibration, power, tracking) use the in-air data before the
first critical event (crash, motor failure, thrust loss, loss of control).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from logtool.airframe import Airframe, load_airframe
from logtool.analysis import damage, failsafe, flight, motors, power, rotor, tuning, vibration
from logtool.analysis.context import Flight, Phases, flight_phases
from logtool.analysis.detectors.estimates import estimate_disagreement
from logtool.analysis.findings import Finding, ordered
from logtool.analysis.model_control import ControllerSettings, controller_settings
from logtool.analysis.model_noise import NoiseSpectra, noise_spectra
from logtool.analysis.model_tracking import Tracking, tracking_loops
from logtool.analysis.runs import (
    ReplayRuns,
    model_airframe,
    owner_airframe,
    run_identification,
    run_replays,
    run_what_if,
)
from logtool.background import in_background
from logtool.model import FlightLog

Progress = Callable[[str], None]
LEAD_S = 0.5   # a failure may show this long after the first attitude sign [s]
# findings that advise tuning: never on a log that never flew
TUNING_CODES = frozenset({'tracking_overshoot', 'tracking_slow', 'tracking_excitation',
                          'gyro_filter', 'hover_command', 'saturation', 'replay'})
ERROR_SEVERITIES = ('emergency', 'alert', 'critical', 'error')


@dataclass(frozen=True)
class FlightAnalysis:
    """One flight's analysis.

    Attributes:
        source: What the log is (format, path, autopilot, vehicle, sitl, duration_s).
        phases: Armed / in-air / hover intervals.
        messages: The autopilot's messages (t, severity, source, text).
        tracking: Rate-loop step estimates per axis (in the air, gated).
        noise: Vibration levels and clip counts.
        actuators: Per-motor in-air statistics against the real output range, hover trim.
        frame: The airframe identification started from (owner's file or log geometry).
        frame_why: Why there is no such airframe.
        identification: IdentificationResult, the reason it failed (str), or None (not run).
        model: The airframe with identified values filled in.
        model_sources: Parameter name -> where its value came from.
        replay: Replay results (open and closed loop, what-if flights), or None when not run.
        findings: Ranked findings.
        spectra: In-air noise spectra (gyro, accelerometer, spectrogram), or None when not run.
        controller: Tuning plan, seed controllers and airframe constants, or None when not run.
        loops: Setpoint tracking of every loop (errors, steps, deconvolved step responses), or
            None when not run.
    """

    source: Mapping[str, Any]
    phases: Phases | None
    messages: pd.DataFrame
    tracking: Mapping[str, Any] = field(default_factory=dict)
    noise: Mapping[str, Any] = field(default_factory=dict)
    actuators: Mapping[str, Any] = field(default_factory=dict)
    frame: Airframe | None = None
    frame_why: str | None = None
    identification: Any = None
    model: Airframe | None = None
    model_sources: Mapping[str, str] = field(default_factory=dict)
    replay: ReplayRuns | None = None
    findings: tuple[Finding, ...] = ()
    spectra: NoiseSpectra | None = None
    controller: ControllerSettings | None = None
    loops: Tracking | None = None

    @property
    def flew(self) -> bool:
        """True unless a no_flight finding says otherwise."""
        return not any(f.code == 'no_flight' for f in self.findings)

    def codes(self) -> set[str]:
        """The finding codes present."""
        return {f.code for f in self.findings}

    def with_findings(self, extra: Iterable[Finding]) -> FlightAnalysis:
        """A copy with more findings (e.g. the report sections'), gated like the detectors':
        a log that never flew gets no tuning finding and nothing above info; on a flight that
        crashed or lost control, whole-flight tuning findings are withheld (they include it)."""
        extra = list(extra)
        tuning = [f for f in extra if f.code in TUNING_CODES]
        extra = [f for f in extra if f.code not in TUNING_CODES]
        if not self.flew:
            extra = [f.with_severity('info') for f in extra]
        elif tuning and self.codes() & {'crash', 'loss_of_control'}:
            extra.append(Finding('tuning_withheld', 'info', 'Tuning advice withheld: the flight '
                                 'lost control', 'withheld: ' + '; '.join(f.title for f in tuning),
                                 confidence=1.0, section='findings'))
        else:
            extra += tuning
        return dataclasses.replace(self, findings=ordered([*self.findings, *extra]))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready data (NaN becomes null)."""
        ph = self.phases
        phases = None if ph is None else {
            'armed': [list(s) for s in ph.armed], 'in_air': [list(s) for s in ph.in_air],
            'takeoffs': list(ph.takeoffs), 'landings': list(ph.landings),
            'hover': [list(s) for s in ph.hover], 'armed_s': ph.armed_s,
            'in_air_s': ph.in_air_s, 'source': ph.source}
        ident = self.identification
        msgs = self.messages
        return clean({
            'source': dict(self.source), 'phases': phases,
            'messages': [{'t': float(t), 'severity': s, 'source': src, 'text': txt}
                         for t, s, src, txt in zip(msgs.index, msgs['severity'], msgs['source'],
                                                   msgs['text'], strict=True)]
            if len(msgs) else [],
            'tracking': dict(self.tracking), 'noise': dict(self.noise),
            'actuators': dict(self.actuators),
            'identification': None if ident is None else (
                {'error': ident} if isinstance(ident, str) else ident.to_json()),
            'replay': None if self.replay is None else self.replay.to_dict(),
            'findings': [f.to_dict() for f in self.findings]})


def clean(value: Any) -> Any:
    """Recursively make numpy scalars plain and non-finite floats None."""
    if isinstance(value, Mapping):
        return {str(k): clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return clean(value.tolist())
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return value


def analyse(log: FlightLog, *, airframe: Airframe | Path | str | None = None,
            mass: float | None = None, progress: Progress | None = None,
            identify: bool = True, replay: bool = True,
            phases: Phases | None = None) -> FlightAnalysis:
    """Analyse one flight: phases, detectors, identification, noise spectra, the controller
    analysis and replays; each computed once here, for the report to render.

    Args:
        log: The flight.
        airframe: The owner's airframe (object or TOML path): at least mass and rotors.
        mass: Vehicle mass [kg] when no airframe is given (geometry from the log).
        progress: Called with each stage's name before it runs.
        identify: Run airframe identification (the most expensive stage).
        replay: Run the controller analyses the report renders: loop tracking, noise
            spectra, the tuning plan (rate-loop model, closed-loop validation, next
            parameters), the replays and the what-if flights.
        phases: Flight phases to use instead of the log's own (FlightLog.phases), e.g. the
            truth of a simulated flight.
    """
    def step(name: str) -> None:
        if progress:
            progress(name)

    if isinstance(airframe, str | Path):
        airframe = load_airframe(airframe)
    step('Flight phases')
    phases = phases if phases is not None else flight_phases(log)
    frame, why = owner_airframe(log, airframe, mass)
    pending = None
    if identify and frame is not None:
        step('Identification')
        # the longest stage, in a child process where one may run beside this one
        # (logtool.background): the spectra, the tuning plan, the loop tracking and the
        # what-if flights do not need its model
        pending = in_background(run_identification, log, frame)
    spectra = plan = loops = flown = None
    grids: dict[str, Any] = {}   # the loop grids, shared by the loop tracking and detectors
    if replay:
        step('Noise spectra')
        spectra = noise_spectra(log)
        step('Controller')
        from logtool.tuning.plan import tuning_plan

        plan = tuning_plan(log, spectra.gyro_peaks())
        step('Tracking')
        loops = tracking_loops(log, grid=Flight(log, phases, cache=grids).loop_grid)
        step('Replay')
        flown = run_what_if(log)
    result = pending.result() if pending is not None else None
    model, sources = model_airframe(frame, result)
    step('Findings')
    found, data = detect(Flight(log, phases, airframe=model, cache=grids))
    runs = control = None
    if replay:
        control = controller_settings(log, frame=model, sources=sources, plan=plan)
        runs = run_replays(log, model, what_if=flown)
    found += estimate_disagreement(result)
    if result is not None and not isinstance(result, str):
        found += [Finding('identification', 'should_change' if f.blocks_rpm else 'info',
                          f'Fix the telemetry before identifying: {f.code}' if f.blocks_rpm
                          else f'Note for identification: {f.code}', f.detail,
                          confidence=0.8, section='identification')
                  for f in result.findings]
    src = log.source
    source = {'format': src.format, 'path': src.path, 'autopilot': src.autopilot,
              'vehicle': src.vehicle, 'sitl': src.sitl, 'duration_s': log.duration}
    analysis = FlightAnalysis(source, phases, log.messages, tracking=data['tracking'],
                              noise=data['noise'], actuators=data['actuators'], frame=frame,
                              frame_why=why, identification=result, model=model,
                              model_sources=sources, replay=runs, spectra=spectra,
                              controller=control, loops=loops)
    return dataclasses.replace(analysis, findings=()).with_findings(gate(found))


def detect(fl: Flight) -> tuple[list[Finding], dict[str, Any]]:
    """Run every detector on one flight; the findings and the numbers behind them."""
    data: dict[str, Any] = {'tracking': {}, 'noise': {}, 'actuators': {}}
    found = damage.log_damaged(fl)
    stop = flight.no_flight(fl)
    if stop:
        return stop + found, data
    lost = flight.first_loss(fl)
    # a failure leads a loss of control; a motor driven to its floor after the vehicle was
    # already out of control is the controller's answer, not the cause
    fail = [f for f in motors.motor_failure(fl)
            if lost is None or f.t is None or f.t[0] <= lost + LEAD_S]
    fail += [f for f in motors.thrust_loss(fl, exclude=fail)
             if lost is None or f.t is None or f.t[0] <= lost + LEAD_S]
    causes = [(f.t[0], f'{f.code.replace("_", " ")}: {f.evidence}') for f in fail if f.t]
    critical = fail + flight.crash(fl, causes=causes)
    until = min((f.t[0] for f in critical if f.t), default=None)
    found += critical
    found += rotor.weak_rotor(fl, until=until)
    found += motors.saturation(fl, until=until)
    found += vibration.vibration(fl, until=until)
    found += power.power(fl, until=until)
    fired, kinds = failsafe.failsafes(fl)
    found += fired
    found += _messages(fl, critical, fired, kinds)
    tracked, est = tuning.tracking(fl, until=until)
    found += tracked
    data['tracking'] = {'rate': est, 'until_s': until}
    data['noise'] = {'vibration': vibration.vibration_levels(fl, until=until)}
    data['actuators'] = _actuators(fl, until)
    return found, data


def gate(found: list[Finding]) -> list[Finding]:
    """On a log that never flew (its no_flight finding says why): no tuning finding, nothing
    else above info."""
    if any(f.code == 'no_flight' for f in found):
        return [f if f.code == 'no_flight' else f.with_severity('info') for f in found
                if f.code not in TUNING_CODES]
    return found


def _messages(fl: Flight, critical: list[Finding], fired: list[Finding],
              kinds: set[str]) -> list[Finding]:
    """The autopilot's error-or-worse messages that no other finding (a crash or loss of
    control, a failsafe of that kind in the air) explains."""
    msgs = fl.log.messages
    if msgs is None or not len(msgs):
        return []
    bad = msgs[msgs['severity'].isin(ERROR_SEVERITIES)]
    if not len(bad):
        return []
    said = ' '.join(f.evidence for f in critical + fired)
    explained = bool(critical)   # the crash detector already read the crash/loss messages
    rows = [(float(t), str(txt)) for t, txt in zip(bad.index, bad['text'], strict=True)
            if str(txt) not in said and not (explained and flight.is_failure_text(str(txt)))
            and not failsafe.mentions(str(txt), kinds)]
    if not rows:
        return []
    text = '; '.join(f'{t:.1f} s "{txt}"' for t, txt in rows[:4])
    more = f' and {len(rows) - 4} more' if len(rows) > 4 else ''
    return [Finding('autopilot_message', 'worth_a_look', 'The autopilot reported errors: read '
                    'them in the flight summary', text + more, (rows[0][0], rows[-1][0]),
                    confidence=1.0, section='summary')]


def _actuators(fl: Flight, until: float | None) -> dict[str, Any]:
    """The motors' numbers the report renders: on a multirotor the output range, saturation and
    the steady trim; on any vehicle with motor commands and no steady trim, the mean command
    (and trim) where every rotor lifts, before a critical event at `until` [s]."""
    if not fl.log.has('motor'):
        return {}
    air = fl.motor_in_air & (fl.motor_t < until if until is not None else True)
    out: dict[str, Any] = {'until_s': until}
    if fl.has_motors:
        u = fl.unit[air] if air.any() else fl.unit[:0]
        out |= {
            'limits': {'floor': fl.limits.floor.tolist(), 'ceiling': fl.limits.ceiling.tolist(),
                       'source': fl.limits.source},
            'live': fl.live.tolist(), 'in_air_samples': int(air.sum()),
            'at_ceiling': np.mean(u >= motors.AT_CEILING + 0.02, axis=0).tolist() if len(u)
            else [],
            'at_floor': np.mean(u <= 0.01, axis=0).tolist() if len(u) else []}
        got = rotor.hover_trim(fl, until=until)
        if got is not None:
            mean, coef, seconds, _ = got
            out['hover'] = {'seconds': seconds, 'basis': rotor.steady(fl, until)[1],
                            'mean_command': mean.tolist(), **_trim(coef)}
            return out
    # no steady window: where every rotor lifts (not a VTOL's forward flight with its lift
    # motors at the floor)
    lift = air & np.all(fl.unit > rotor.LEVEL_SPIN, axis=1)
    if lift.sum() >= 5:
        mean = np.mean(fl.motor[lift], axis=0)
        coef = rotor.split_trim(fl.rotors, mean) if fl.rotors is not None else None
        dt = np.diff(fl.motor_t, append=fl.motor_t[-1])
        out['lifting'] = {'seconds': float(dt[lift].sum()), 'mean_command': mean.tolist(),
                          'rotor_floor_share': rotor.LEVEL_SPIN,
                          **(_trim(coef) if coef is not None and coef[0] > 0.05 else {})}
    return out


def _trim(coef: np.ndarray) -> dict[str, Any]:
    """The collective and the roll/pitch/yaw trim as shares of it (rotor.split_trim's coef)."""
    return {'collective': float(coef[0]),
            'trim': dict(zip(('roll', 'pitch', 'yaw'), (coef[1:] / coef[0]).tolist(),
                             strict=True))}
