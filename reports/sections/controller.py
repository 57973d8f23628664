"""Controller settings: tau-Sigma constants, MCC gains b, HOD/CFO/MCC, LADRC and INDI design
values and PID gains, each from a named measured (identified) quantity.

Rules (seeds digest 1.10, 1.13-1.18, 2.7-2.8, 4.10):
- tau-Sigma of 000 eq. 3-37, and the same linearised at hover (the 3-29 approximation
  under-predicts torque by k = 2 w_h / C_r);
- b = 1/J per attitude channel, 1/m (x, y), -1/m (z), 000 table 1;
- HOD and CFO are model-independent (000 table 7): the flown table-6 values, with the CFO's
  fastest pole 4 a_c kept below the rotor bandwidth (4 a_c <= 0.6 / T_m);
- loop bandwidth w_c = min(15, 0.6 / T_m) rad/s for the rates, w_c / 3 for angles (the
  simulator's PID rule); MCC c and LADRC omega_c from it, omega_o = 3 omega_c;
- INDI control effectiveness: angular acceleration per unit throttle at hover, J^-1 dtau/dsigma.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from logtool.airframe import Airframe
from logtool.control.mixer import tau_sigma_gains
from logtool.sim.flight import default_gains
from logtool.sim.rotors import hover_speed
from reports.model import Section, Table

NEEDED = ('J_xx', 'J_yy', 'J_zz', 'c_T', 'c_M', 'C_r', 'w_b', 'T_m')
HOD_FLOWN = {'attitude': 10.0, 'yaw': 8.0, 'position': 5.0}   # 000 table 6 (a_h, E000-14)
CFO_FLOWN = {'attitude': 2.3, 'yaw': 3.0, 'position': 3.0}    # 000 table 6 (a_c)


def _src(sources: Mapping[str, str], *keys: str) -> str:
    return ', '.join(f'{k} ({sources.get(k, "airframe file")})' for k in keys)


def build(frame: Airframe | None, sources: Mapping[str, str]) -> Section:
    """Build the controller-settings section from an airframe with the parameters it needs."""
    title = 'Controller settings'
    if frame is None:
        return Section('controller', title, missing='no airframe model: identification did not '
                       'run and no --airframe was given')
    missing = frame.missing(NEEDED)
    if missing:
        return Section('controller', title, missing='the airframe model lacks '
                       f'{", ".join(missing)} (neither identified from this log nor in the '
                       'airframe file)')
    J = np.array([frame.J_xx, frame.J_yy, frame.J_zz], dtype=float)
    c_T, c_M, C_r, T_m = (float(v) for v in (frame.c_T, frame.c_M, frame.C_r, frame.T_m))
    l_r, m = frame.arm_length, frame.mass
    w_h = hover_speed(frame)
    k_lin = 2.0 * w_h / C_r
    ts = tau_sigma_gains(c_T, c_M, C_r, l_r)
    wc = min(15.0, 0.6 / T_m)
    a_c_att = min(CFO_FLOWN['attitude'], 0.15 / T_m)
    c_att, c_yaw = wc / 3.0, wc / 6.0
    rows_ts = (
        ('th2s [1/N]', f'{ts.th2s:.4g}', f'{ts.th2s / k_lin:.4g}', _src(sources, 'c_T', 'C_r')),
        ('τx2s = τy2s [1/(N m)]', f'{ts.tx2s:.4g}', f'{ts.tx2s / k_lin:.4g}',
         _src(sources, 'c_T', 'C_r') + f', l_r = {l_r:.3f} m'),
        ('τz2s [1/(N m)]', f'{ts.tz2s:.4g}', f'{ts.tz2s / k_lin:.4g}',
         _src(sources, 'c_M', 'C_r')),
    )
    b = {'roll': 1 / J[0], 'pitch': 1 / J[1], 'yaw': 1 / J[2], 'x': 1 / m, 'y': 1 / m, 'z': -1 / m}
    channels = []
    for ch in ('roll', 'pitch', 'yaw', 'x', 'y', 'z'):
        kind = 'attitude' if ch in {'roll', 'pitch'} else 'yaw' if ch == 'yaw' else 'position'
        a_h = HOD_FLOWN[kind]
        a_c = a_c_att if kind == 'attitude' else CFO_FLOWN[kind]
        if kind == 'attitude':
            hod = f'3rd order a_h={a_h:g}: l_h = {3 * a_h:g}, {3 * a_h**2:g}, {a_h**3:g}'
            cfo = (f'3rd order a_c={a_c:.3g}: l_c1={9 * a_c:.3g}, l_c2={12 * a_c**2:.3g}, '
                   f'λ={4 * a_c / 3:.3g}')
            mcc = f'3rd order c={c_att:.2f}: k_p={c_att**2:.2f}, k_d={2 * c_att:.2f}'
        else:
            hod = f'2nd order (s+{a_h:g})(s+{3 * a_h:g}): l_h = {4 * a_h:g}, {3 * a_h**2:g}'
            cfo = f'2nd order a_c={a_c:g}: l_c={4 * a_c:g}, λ={0.75 * a_c:g}'
            c = c_yaw if kind == 'yaw' else 5.0
            mcc = f'2nd order k_p=c={c:.2f}'
        unit = '1/(kg m²)' if kind != 'position' else '1/kg'
        channels.append((ch, hod, cfo, mcc, f'{b[ch]:.4g} {unit}'))
    gains = default_gains(frame)
    rate = gains.rate
    rows_pid = tuple((ax, f'{rate.kp[i]:.4g}', f'{rate.ki[i]:.4g}', f'{rate.kd[i]:.4g}',
                      f'{gains.attitude.k[i]:.3g}')
                     for i, ax in enumerate(('roll', 'pitch', 'yaw')))
    ladrc = tuple((ax, f'{w:.2f}', f'{3 * w:.2f}', f'{b[ax]:.4g}')
                  for ax, w in (('roll', c_att), ('pitch', c_att), ('yaw', c_yaw)))
    effect = _indi_effectiveness(frame, J, w_h)
    rows_indi = tuple((f'm{j + 1}', *(f'{effect[i, j]:.4g}' for i in range(3)))
                      for j in range(effect.shape[1]))
    paragraphs = (
        f'Design basis: rotor time constant T_m = {1000 * T_m:.1f} ms ({_src(sources, "T_m")}) '
        f'limits the rate-loop bandwidth to w_c = min(15, 0.6/T_m) = {wc:.2f} rad/s; hover '
        f'rotor speed w_h = {w_h:.0f} rad/s from m = {m:.3f} kg and c_T.',
        'τ–Σ: the eq. 3-37 value assumes ω² ≈ C_r²σ (3-29); linearised at hover the torque per '
        f'unit Σ is k = 2ω_h/C_r = {k_lin:.2f} times larger, so start from the "at hover" column '
        'and retune in flight as manual 000 §4.4 says.',
        'HOD and CFO are model-independent (000 table 7): the flown table-6 bandwidths, with the '
        f'attitude CFO capped so that its fastest pole 4a_c ≤ 0.6/T_m ({4 * a_c_att:.2f} rad/s).',
    )
    return Section(
        'controller', title, paragraphs,
        (Table(('constant', 'eq. 3-37', 'at hover', 'from'), rows_ts, 'τ–Σ conversion gains.'),
         Table(('channel', 'HOD', 'CFO', 'MCC', 'b'), tuple(channels),
               'MCC of manual 000: HOD, CFO and control law per channel.'),
         Table(('axis', 'ω_c [rad/s]', 'ω_o [rad/s]', 'b0 [1/(kg m²)]'), ladrc,
               'LADRC / MC-LADRC (paper 001): controller and observer bandwidths.'),
         Table(('axis', 'rate P [N m s/rad]', 'rate I [N m/rad]', 'rate D [N m s²/rad]',
                'angle P [1/s]'), rows_pid,
               'Cascaded PID of notes 002 for this plant (torque gains, before τ–Σ).'),
         Table(('motor', 'roll [rad/s² per unit]', 'pitch', 'yaw'), rows_indi,
               'INDI control effectiveness at hover: angular acceleration per unit throttle.')),
        data={'tau_sigma': {'th2s': ts.th2s, 'tx2s': ts.tx2s, 'ty2s': ts.ty2s, 'tz2s': ts.tz2s,
                            'hover_linearisation_factor': k_lin},
              'b': b, 'bandwidth_rad_s': wc, 'mcc_c': {'attitude': c_att, 'yaw': c_yaw},
              'cfo_a_c_attitude': a_c_att,
              'pid_rate': {'kp': list(rate.kp), 'ki': list(rate.ki), 'kd': list(rate.kd)},
              'indi_effectiveness': effect.tolist(), 'sources': dict(sources)})


def _indi_effectiveness(frame: Airframe, J: np.ndarray, w_h: float) -> np.ndarray:
    """d(angular acceleration)/d(sigma_j) at hover [rad/s² per unit throttle], shape (3, n)."""
    dT = 2.0 * float(frame.c_T) * w_h * float(frame.C_r)   # thrust per unit throttle [N]
    dQ = 2.0 * float(frame.c_M) * w_h * float(frame.C_r)   # reaction torque per unit [N m]
    # thrust along -z at (x, y): torque (-y T, x T); CCW rotors yaw the body clockwise (+)
    cols = [(-r.y * dT * math.cos(r.tilt), r.x * dT * math.cos(r.tilt), r.spin * dQ)
            for r in frame.rotors]
    return np.array(cols).T / J[:, None]
