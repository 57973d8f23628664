"""Closed loops of the two special airframes, run from `replay --mode closed --airframe`.

* 001 tilt-rotor (fixtures/airframes/tiltrotor001.toml): the yaw disturbance test of 001 Fig. 7
  (logtool.replay.yaw_experiment) with the airframe's J_zz and nozzle torque w_0; LADRC,
  MC-LADRC (w_0 known) and PID, numbers next to the paper's (PAPER_001).
* 003 ducted fan (fixtures/airframes/dfuav003.toml): INDI (logtool.control.indi.IndiRate) with
  gyroscopic compensation and priority allocation holding attitude (003's K_R attitude P, eq.
  2-23..2-26) on the nonlinear model of logtool.sim.ducted_fan against a 1 - cos gust, with
  003 section 2.4.1.2's vane biases optional. Errata resolved (digest 5.4), stated in the notes:
  - E003-08 fan speed: k_fan hovers the 1.85 kg vehicle at sqrt(m g / k_fan) = 1348.5 rad/s
    (12 878 r/min), not the reported 800 rad/s (7639 r/min, 35 % of the weight). The plant
    flies at the model-consistent hover and INDI uses the measured (filtered) fan speed, never a
    constant 800 rad/s: vane authority H_vane Omega^2 = 86.8 / 86.8 rad/s^2 per rad on roll/pitch;
  - E003-10 vane yaw arm: l_2 = 0.0066 m gives 0.070 N m of yaw from four vanes at 40 deg, below
    the fan torque k_q Omega^2 = 0.206 N m at hover, so yaw cannot be trimmed without the flap
    model that E003-09 finds unusable; the loop uses the erratum's reading l_2 = 0.066 m
    (0.70 N m, H_vane,z Omega^2 = 181 rad/s^2 per rad);
  - E003-14 K_omega: nu_f = K_w (omega_d - omega) in vane radians (feedback_in_nu), giving rate
    bandwidths K_w H_vane Omega^2 = 26 / 26 / 33 rad/s at this hover.
  Authority: the duct lip moment C_duct rho R u^2 of a gust u exceeds the vanes' largest roll /
  pitch moment 2 l_1 k_delta V_e^2 delta_max = 0.90 N m from u = 2.9 m/s (0.99 N m at 3 m/s):
  the default 2 m/s gust is holdable, 3 m/s is not (the loop then departs, as the physics says).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, Final

import numpy as np

from logtool._typing import Float1D, Float2D
from logtool.airframe import Airframe
from logtool.control.indi import IndiRate, rate_command, so3_error
from logtool.errors import LogtoolError
from logtool.replay.result import AxisReplay, ReplayResult
from logtool.replay.yaw_experiment import CONTROLLERS, yaw_disturbance_test
from logtool.sim.ducted_fan import ducted_fan_params, hover_fan_speed, simulate_ducted_fan
from logtool.sim.rigid_body import dcm

PAPER_001: Final = {'mc-ladrc': (0.2, 0.55), 'ladrc': (1.1, 1.54), 'pid': (3.42, 3.65)}
L2_RESOLVED: Final = 0.066      # m, E003-10
K_R_003: Final = (5.5, 5.5, 5.0)     # Table 2-1 [1/s]
K_W_003: Final = (0.3, 0.3, 0.18)    # Table 2-1, vane rad per rad/s (E003-14)
CTRL_DT: Final = 0.01           # s, 003's controller step
PHYS_DIV: Final = 10


def tiltrotor_result(frame: Airframe, controller: str,
                     gains: Mapping[str, Any] | None = None) -> ReplayResult:
    """001's yaw disturbance test for `controller` with the airframe's J_zz and w_0.

    gains: 'seed', 'u_max' [N m], 'tau_act' [s], 'omega_c' [rad/s] (default: tuned to 001's
    Fig. 6 settling time, logtool.replay.yaw_experiment.paper_bandwidth).

    Raises:
        LogtoolError: controller not one of pid, ladrc, mc-ladrc, or the airframe lacks J_zz.
    """
    g = dict(gains or {})
    if controller not in CONTROLLERS:
        msg = f'the 001 tilt-rotor loop flies {", ".join(CONTROLLERS)}; not {controller!r}'
        raise LogtoolError(msg)
    frame.require(('J_zz',), purpose='the 001 yaw test')
    w0 = float(frame.extra.get('tiltrotor', {}).get('w_0', -12.56))
    res = yaw_disturbance_test(controller, w0=w0, j_z=float(frame.J_zz),  # type: ignore[arg-type]
                               seed=int(g.get('seed', 0)), u_max=float(g.get('u_max', 60.0)),
                               tau_act=float(g.get('tau_act', 0.04)),
                               omega_c=g.get('omega_c'))
    paper_peak, paper_rec = PAPER_001[controller]
    axes = {'yaw': AxisReplay(-res.psi, 'u_yaw')}
    block = {'peak_deg': res.peak_deg, 'recovery_s': res.recovery_s,
             'paper_peak_deg': paper_peak, 'paper_recovery_s': paper_rec,
             'omega_c': res.omega_c, 'w0_nm': w0, 'J_zz': float(frame.J_zz)}  # type: ignore[arg-type]
    notes = (f'001 yaw disturbance test on {frame.name!r}: nozzle torque w0 = {w0:g} N m at 10 s, '
             'white torque noise of variance 25 N^2 m^2; the log is not used',
             f'{controller}: peak {res.peak_deg:.2f} deg, recovery {res.recovery_s:.2f} s '
             f'(001: {paper_peak} deg, {paper_rec} s)',
             f'J_zz = {float(frame.J_zz):g} kg m^2 is the airframe file\'s '  # type: ignore[arg-type]
             '(001 gives none, E001-17); the shape (MC-LADRC < LADRC < PID) is the comparison')
    return ReplayResult(res.t, {'u_yaw': res.torque}, {'psi': res.psi}, axes, controller,
                        mode='closed', notes=notes,
                        extra={'units': {'rms_error': 'rad', 'max_error': 'rad'},
                               'tiltrotor_001': block})


@dataclass(frozen=True, slots=True)
class GustFlight:
    """Ducted-fan closed loop: t [s], euler [rad], rates [rad/s], vanes [rad], per tick."""

    t: Float1D
    euler: Float2D
    omega: Float2D
    delta: Float2D
    alpha: Float1D
    alloc_error: Float1D
    fan: Float1D


def _resolved_frame(frame: Airframe) -> Airframe:
    extra = {k: (dict(v) if isinstance(v, dict) else v) for k, v in frame.extra.items()}
    df = dict(extra['ducted_fan'])
    df['vanes'] = {**df['vanes'], 'l_2': L2_RESOLVED}
    extra['ducted_fan'] = df
    return replace(frame, extra=extra)


def _euler(q: Float1D) -> tuple[float, float, float, Float2D]:
    r = np.array(dcm(q[0], q[1], q[2], q[3])).reshape(3, 3)
    return (math.atan2(r[2, 1], r[2, 2]), -math.asin(max(-1.0, min(1.0, r[2, 0]))),
            math.atan2(r[1, 0], r[0, 0]), r)


def fly_gust(frame: Airframe, *, duration: float = 4.0, gust_mps: float = 2.0,
             gust_start: float = 1.0, gust_len: float = 1.5, priority: bool = True,
             gyro_compensation: bool = True, bias: bool = False) -> GustFlight:
    """Hover the 003 ducted fan at attitude 0 through a north gust (1 - cos, gust_mps [m/s]).

    bias: 003 section 2.4.1.2's 25 deg bias on vane 1 and 10 deg on vane 2 from t = 1 s, with
    the limits reduced to +-15 / +-30 deg. The collective holds the vertical speed at zero
    (v_z P loop at 2 1/s on the fan speed).
    """
    fr = _resolved_frame(frame)
    d = ducted_fan_params(fr)
    mass, g, k_fan = float(d[0]), float(d[1]), float(d[8])
    jf = fr.extra['ducted_fan']
    vanes = jf['vanes']
    sigma, rho, area = float(jf['sigma_d']), float(jf['rho']), math.pi * float(jf['R']) ** 2
    k_f2 = k_fan / (sigma * rho * area)
    dmax = float(vanes['delta_max'])
    b1, b2 = np.radians(25.0), np.radians(10.0)
    lim = np.full(4, dmax)
    if bias:
        lim[0], lim[1] = dmax - b1, dmax - b2
    law = IndiRate(inertia=(float(fr.J_xx), float(fr.J_yy), float(fr.J_zz)),  # type: ignore[arg-type]
                   j_fan=float(jf['J_fan']), k_delta_kf2=float(vanes['k_delta']) * k_f2,
                   l1=float(vanes['l_1']), l2=float(vanes['l_2']), k_omega=K_W_003,
                   limits=lim, cutoff_hz=30.0, priority=priority, feedback_in_nu=True,
                   gyro_compensation=gyro_compensation)
    n = round(duration / CTRL_DT)
    hover = hover_fan_speed(fr)
    x = np.zeros(14)
    x[6] = 1.0
    x[13] = hover
    out = {k: np.zeros((n, 3)) for k in ('euler', 'omega')}
    delta_log, alpha, err, fan = np.zeros((n, 4)), np.zeros(n), np.zeros(n), np.zeros(n)
    t_sub = np.arange(PHYS_DIV + 1) * (CTRL_DT / PHYS_DIV)
    delta = np.zeros(4)
    for k in range(n):
        tk = k * CTRL_DT
        phi, theta, psi, r = _euler(x[6:10])
        out['euler'][k] = (phi, theta, psi)
        out['omega'][k] = x[10:13]
        fan[k] = x[13]
        w_d = rate_command(so3_error(r, np.eye(3)), np.asarray(K_R_003),
                           np.array([phi, theta, psi]), np.zeros(3))
        thrust = mass * (g + 2.0 * x[5]) / max(math.cos(phi) * math.cos(theta), 0.5)
        fan_d = math.sqrt(max(thrust, 0.0) / k_fan)
        res = law.run(x[10:13][None, :], w_d[None, :], np.array([x[13]]), np.array([fan_d]),
                      CTRL_DT)
        delta = np.array([res[f'delta{i}'][0] for i in range(1, 5)])
        delta_log[k], alpha[k], err[k] = delta, res['alpha'][0], res['alloc_error'][0]
        applied = delta.copy()
        if bias and tk >= 1.0:
            applied[0] += b1
            applied[1] += b2
        s = np.clip((tk + t_sub[:-1] - gust_start) / gust_len, 0.0, 1.0)
        wind = np.zeros((PHYS_DIV, 3))
        wind[:, 0] = 0.5 * gust_mps * (1.0 - np.cos(2.0 * np.pi * s))
        states = simulate_ducted_fan(fr, t_sub, np.full(PHYS_DIV, fan_d),
                                     np.tile(applied, (PHYS_DIV, 1)), wind=wind, x0=x)
        x = states[-1].copy()
    return GustFlight(np.arange(n) * CTRL_DT, out['euler'], out['omega'], delta_log, alpha,
                      err, fan)


def ducted_fan_result(frame: Airframe, controller: str,
                      gains: Mapping[str, Any] | None = None) -> ReplayResult:
    """The 003 gust test for 'indi'; gains 'priority', 'gyro_compensation', 'bias', 'gust_mps'.

    Raises:
        LogtoolError: controller is not 'indi'.
    """
    g = dict(gains or {})
    if controller != 'indi':
        msg = f'the 003 ducted-fan loop flies indi (003); not {controller!r}'
        raise LogtoolError(msg)
    f = fly_gust(frame, priority=bool(g.get('priority', True)),
                 gyro_compensation=bool(g.get('gyro_compensation', True)),
                 bias=bool(g.get('bias', False)), gust_mps=float(g.get('gust_mps', 2.0)))
    axes = {a: AxisReplay(-f.euler[:, j], f'nu_{a}') for j, a in enumerate(('roll', 'pitch'))}
    outputs = {f'delta{i + 1}': f.delta[:, i] for i in range(4)}
    states = {'alpha': f.alpha, 'alloc_error': f.alloc_error, 'fan_speed': f.fan}
    states |= {f'omega_{a}': f.omega[:, j] for j, a in enumerate('xyz')}
    notes = ('003 ducted fan holding attitude 0 through a north 1 - cos gust; the log is not used',
             'E003-08: plant and INDI at the model hover sqrt(m g / k_fan) = '
             f'{hover_fan_speed(_resolved_frame(frame)):.1f} rad/s with the measured fan speed '
             '(not a constant 800 rad/s)',
             f'E003-10: vane yaw arm l_2 = {L2_RESOLVED} m (0.0066 m cannot trim the fan torque)',
             'E003-14: K_omega maps the rate error to vane radians')
    return ReplayResult(f.t, outputs, states, axes, 'indi', mode='closed', notes=notes,
                        extra={'units': {'rms_error': 'rad', 'max_error': 'rad'},
                               'ducted_fan_003': {
                                   'peak_tilt_deg': float(np.degrees(np.max(np.abs(
                                       f.euler[:, :2])))),
                                   'yaw_drift_deg': float(np.degrees(np.max(np.abs(
                                       f.euler[:, 2])))),
                                   'min_alpha': float(np.min(f.alpha)),
                                   'max_alloc_error': float(np.max(f.alloc_error))}})
