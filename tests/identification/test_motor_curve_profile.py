"""The motor map's thrust-curve factor on a complete 250 Hz DataFlash sweep flight
(bench/sweep_identify.py .bin 2093, true f 0.879): the coarse profile grid's parabola put f at
0.889 +- 0.0005 and w_b +6.7 % (z 5.9); the bounded search finds the residual's minimum."""

from __future__ import annotations

import pytest

from tests.identification.sweep_flights import identify_sweep_case


@pytest.mark.slow
def test_thrust_curve_profile_finds_the_minimum() -> None:
    p, truth = identify_sweep_case('.bin', 2093)
    for name, tol in (('w_b', 0.01), ('C_r', 0.005)):
        est = p[name]
        assert est.identifiable, f'{name}: {est.reason}'
        err = est.value - truth[name]
        assert abs(err) <= tol * truth[name], (name, est.value / truth[name] - 1)
        assert abs(err) <= 2.5 * est.stderr, (name, err / est.stderr)
    assert abs(p['w_b'].extra['thrust_curve_factor'] - 0.8787) < 0.003
