"""The independent EKF on motor commands logged as 50 Hz snapshots of the simulator's faster
loop (bench/sweep_identify.py flight .bin 2057, true T_m 36 ms): its T_m came out +30 % at z
4.6, so it is refused with the reason; the motor map and c_T stay claimed."""

from __future__ import annotations

import pytest

from tests.identification.sweep_flights import identify_sweep_case


@pytest.mark.slow
def test_ekf_refuses_t_m_from_sparse_command_snapshots() -> None:
    p, truth = identify_sweep_case('.bin', 2057, method='ekf')
    t_m = p['T_m']
    assert not t_m.identifiable
    assert 'snapshots' in t_m.reason and 'every 20 ms' in t_m.reason
    for name in ('C_r', 'c_T'):
        est = p[name]
        assert est.identifiable, f'{name}: {est.reason}'
        assert abs(est.value - truth[name]) <= 3.0 * est.stderr, name
