"""identify_airframe(log, airframe): the whole identification pipeline, least squares and/or EKF.

Steps: common grid and RPM-to-IMU alignment -> segment masks -> telemetry traps (echoed RPM,
pole count, slow logging) -> motor map and T_m -> c_T -> c_M/J_zz, J_xx, J_yy -> drag ->
(no RPM) combined throttle map -> derived controller constants. The EKF (method 'ekf' or
'both') re-estimates the same parameters jointly on the same samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any

import numpy as np

from identification.advice import data_used, how_to_fly
from identification.drag import fit_drag
from identification.estimate import PARAMETERS, ParameterEstimate, not_identifiable
from identification.least_squares import IdentificationError
from identification.motor import fit_motor
from identification.outputs import derived_constants, jsonable
from identification.segments import TRIM_S, Masks, Segment, in_air_mask, masks, segment_list
from identification.signals import FlightSignals, build_signals, finite_median, row_mean
from identification.telemetry import Finding, logging_rates, pole_count, rpm_echo
from identification.throttle_map import NOT_IDENTIFIABLE_WITHOUT_RPM, ThrottleMap, fit_throttle_map
from identification.thrust import fit_thrust
from identification.torque import fit_roll_pitch, fit_yaw
from logtool.airframe import Airframe
from logtool.model import FlightLog

METHODS = ('ls', 'ekf', 'both')


@dataclass
class IdentificationResult:
    """Everything identify_airframe found.

    Attributes:
        airframe: The owner's airframe that was given.
        parameters: Least-squares estimates by name (or EKF ones when method='ekf').
        ekf: EKF estimates by name when method='both', else None.
        derived: Controller constants (000 eq. 3-37, table 1), hover, thrust-to-weight.
        segments: Usable segments found.
        findings: Telemetry traps and caveats.
        throttle_map: Combined throttle-to-thrust map (no-RPM case), else None.
        alignment: Delays [s] estimated and removed.
    """

    airframe: Airframe
    parameters: dict[str, ParameterEstimate]
    ekf: dict[str, ParameterEstimate] | None
    derived: dict[str, Any]
    segments: list[Segment]
    findings: list[Finding]
    throttle_map: ThrottleMap | None = None
    alignment: dict[str, float] = field(default_factory=dict)
    method: str = 'ls'

    def to_json(self) -> dict[str, Any]:
        """Return the stable JSON document {parameters, derived, segments, ...}."""
        params: dict[str, Any] = {}
        for name in PARAMETERS:
            if name not in self.parameters:
                continue
            entry = self.parameters[name].to_dict()
            if self.ekf is not None and name in self.ekf:
                entry['ekf'] = self.ekf[name].to_dict()
            params[name] = entry
        out: dict[str, Any] = {'parameters': params, 'derived': self.derived,
                               'segments': [s.to_dict() for s in self.segments],
                               'findings': [f.to_dict() for f in self.findings],
                               'alignment': self.alignment, 'method': self.method}
        if self.throttle_map is not None:
            out['throttle_map'] = self.throttle_map.to_dict()
        out['data_used'] = data_used(self.parameters)
        out['how_to_fly'] = how_to_fly(self.parameters)
        return jsonable(out)

    @property
    def n_identified(self) -> int:
        """Return how many parameters were identified (by any method)."""
        both = [self.parameters, self.ekf or {}]
        return len({k for d in both for k, v in d.items() if v.identifiable})


def _spin_axis_z(frame: Airframe) -> np.ndarray:
    return np.array([np.cos(r.tilt) for r in frame.rotors])


def least_squares_estimates(sig: FlightSignals, m: Masks, frame: Airframe,
                            rpm_block: str | None) -> tuple[dict[str, ParameterEstimate],
                                                            ThrottleMap | None, float,
                                                            dict[str, float]]:
    """Run every least-squares estimator.

    Returns:
        Estimates by name, the throttle map (no RPM), the command-to-RPM delay [s] and the
        thrust hover check {c_T_hover, hover_sum_w2}.
    """
    out: dict[str, ParameterEstimate] = {}
    pos = np.array([[r.x, r.y, r.z] for r in frame.rotors])
    spin = np.array([float(r.spin) for r in frame.rotors])
    axis_z = _spin_axis_z(frame)
    base = m.in_air & m.rpm
    # the motor map holds on the ground too: the armed idle and the take-off give it the low
    # commands where a thrust curve bends (at idle the command is what the ESC gets)
    motor = fit_motor(sig, base | m.ground_spin, m.unsaturated | m.ground_spin)
    out.update(C_r=motor.C_r, w_b=motor.w_b, T_m=motor.T_m)
    use = base  # measured rotor speeds stay valid when a command saturates
    c_T, hover_check = fit_thrust(sig, use, frame.mass, axis_z)
    out['c_T'] = c_T
    out.update(fit_yaw(sig, use, spin, frame.J_zz, frame.c_M, frame.extra))
    out.update(fit_roll_pitch(sig, use, pos, spin, c_T))
    out.update(fit_drag(sig, m.in_air & (m.rpm | (sig.omega is None)), frame.mass, c_T, axis_z))
    tmap = None
    if sig.omega is None:
        tmap = fit_throttle_map(sig, m.in_air & m.unsaturated, m.hover, frame.mass)
        why = rpm_block or 'the log has no rotor-speed (RPM) telemetry'
        for name in NOT_IDENTIFIABLE_WITHOUT_RPM:
            if name in out and not out[name].identifiable:
                out[name] = not_identifiable(
                    name, f'{why}; only the combined throttle-to-thrust map (c_T C_r^2, '
                    'w_b/C_r, th2s) is identifiable')
    return out, tmap, motor.delay, hover_check


def identify_airframe(log: FlightLog, airframe: Airframe, *, method: str = 'ls',
                      ekf_rate_hz: float = 250.0) -> IdentificationResult:
    """Identify the airframe parameters of `log` (tables 3-6 of manual 000).

    Args:
        log: Flight log with at least gyro and accel; motor and rotor_speed for most parameters.
        airframe: Owner's airframe: mass and rotors (motor order, FRD, spin); inertia or c_M
            when given let c_M or J_zz be separated from c_M/J_zz.
        method: 'ls' (default), 'ekf' or 'both'.
        ekf_rate_hz: Rate the EKF runs at.

    Raises:
        IdentificationError: Unknown method, or the log lacks gyro/accelerometer data.
    """
    if method not in METHODS:
        msg = f'method must be one of {METHODS}, got {method!r}'
        raise IdentificationError(msg)
    if not log.has('gyro') and all(log.has(c) for c in ('attitude', 'velocity', 'rotor_speed')):
        return _odometry_result(log, airframe, method)
    sig = build_signals(log, airframe.n_rotors)
    # the ground time with the rotors spinning, by the autopilot's own arming and land detector
    phases = (log.phases.armed, log.phases.in_air) if log.phases.known else ((), ())
    m = masks(sig, *phases)
    if not m.in_air.any():
        flown = ', '.join(f'{b - a:.1f} s' for a, b in phases[1])
        msg = ('no in-air data found: ' + (
            f'the land detector reports only {flown} in the air, and each run loses '
            f'{TRIM_S:g} s at both ends (take-off and landing)' if flown and in_air_mask(sig).any()
            else 'the motor commands never rise above idle'))
        raise IdentificationError(msg)
    findings = logging_rates(sig)
    echo = rpm_echo(sig, m.in_air)
    rpm_block = None
    if echo is not None:
        findings.append(echo)
    poles = pole_count(sig, m.hover & m.rpm) if echo is None else None
    if poles is not None:
        findings.append(poles)
    blocking = [f for f in findings if f.blocks_rpm]
    if blocking:
        rpm_block = blocking[0].detail
        sig = _without_rpm(sig)
        m = masks(sig, *phases)
    pending = None
    if method in ('ekf', 'both'):
        # the EKF reads none of the least-squares results: it runs beside them, in a child
        # process where one may (logtool.background)
        from identification.ekf import ekf_estimates
        from logtool.background import in_background

        pending = in_background(partial(ekf_estimates, rate_hz=ekf_rate_hz), sig, m, airframe)
    ls, tmap, cmd_delay, hover_check = least_squares_estimates(sig, m, airframe, rpm_block)
    if rpm_block:
        for name, est in ls.items():
            if not est.identifiable and est.reason and rpm_block not in est.reason and \
                    'RPM' in est.reason:
                ls[name] = not_identifiable(name, f'{rpm_block}; {est.reason}')
    ekf = pending.result() if pending is not None else None
    primary = ekf if method == 'ekf' and ekf is not None else ls
    hover_sigma = (finite_median(row_mean(sig.sigma[m.hover]))
                   if sig.sigma is not None and m.hover.any() else None)
    derived = derived_constants(primary, airframe, hover_throttle_logged=hover_sigma,
                                gravity=sig.gravity)
    derived['c_T_hover_check'] = hover_check.get('c_T_hover')
    alignment = {'rpm_behind_imu_s': sig.rpm_delay, 'rpm_behind_command_s': cmd_delay}
    return IdentificationResult(airframe, primary, ekf if method == 'both' else None, derived,
                                segment_list(sig, m), findings, tmap, alignment, method)


def _odometry_result(log: FlightLog, airframe: Airframe, method: str) -> IdentificationResult:
    """No IMU channel: c_T and c_M/J_zz from odometry (`identification.odometry`), the rest not."""
    from identification.odometry import identify_odometry
    got = identify_odometry(log, airframe)
    why = ('the log has no IMU (gyro/accelerometer) channel; from odometry only c_T, '
           'c_M/J_zz and J_r/J_zz are identified')
    params = {k: got.get(k) or not_identifiable(k, why) for k in PARAMETERS}
    derived = derived_constants(params, airframe)
    return IdentificationResult(airframe, params, None, derived, [], [], None,
                                {}, method)


def _without_rpm(sig: FlightSignals) -> FlightSignals:
    """Drop the RPM (a blocking telemetry finding): every RPM-based fit then reports why."""
    return replace(sig, omega=None, omega2=None)
