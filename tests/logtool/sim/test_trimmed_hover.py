"""The simulator's c_T truth for rotors whose c_T differ: the trimmed hover's."""

from __future__ import annotations

import numpy as np

from logtool.sim.flight import trimmed_hover_c_t
from logtool.sim.random_frames import random_airframe
from logtool.sim.rotors import quad_x_plant


def test_trimmed_hover_c_t() -> None:
    """Equal rotors give c_T itself; with a spread the squared speeds that zero all three
    torques weight the rotors' c_T above their harmonic mean (the yaw balance moves thrust
    between the spin directions), and below their largest."""
    frame = random_airframe(3)
    plant, _ = quad_x_plant(frame, purpose='test')
    c_m = np.full(4, frame.c_M)
    same = trimmed_hover_c_t(plant, np.full(4, frame.c_T), c_m)
    assert abs(same / frame.c_T - 1) < 1e-12
    c_t = frame.c_T * np.array([1.04, 0.97, 1.01, 0.98])
    trim = trimmed_hover_c_t(plant, c_t, c_m)
    harmonic = 4 / np.sum(1 / c_t)
    assert harmonic < trim < c_t.max()


def test_trimmed_hover_c_t_is_what_a_simulated_hover_flies() -> None:
    """In a simulated hover with a 10 % c_T spread, sum c_i w_i^2 / sum w_i^2 of the rotors'
    true speeds is the truth's c_T_trimmed_hover (3.4e-5 off), not the rotors' harmonic mean
    (6.9e-4 off)."""
    from logtool.sim import SimConfig, simulate
    from logtool.sim.realism import Realism
    from logtool.sim.rigid_body import N_BODY

    frame = random_airframe(3)
    result = simulate(frame, SimConfig(manoeuvre='hover', duration=6.0, seed=3,
                                       realism=Realism(ct_spread=0.1)))
    c_t = np.array([r['c_T'] for r in result.truth['rotors']])
    w2 = result.state[result.t > 2.0, N_BODY:N_BODY + 4] ** 2
    flown = float(np.mean(w2 @ c_t / w2.sum(axis=1)))
    trim = result.truth['c_T_trimmed_hover']
    harmonic = 4 / np.sum(1 / c_t)
    assert abs(flown / trim - 1) < 1e-4, (flown / trim - 1, harmonic / trim - 1)
    assert abs(harmonic / trim - 1) > 5e-4
