"""The independent EKF's drag on sweep flights with gusts, turbulence and 0.5-2 g of blade-pass
vibration (bench/sweep_identify.py): claimed where its posterior decides, within 1.5x the
least-squares tolerance and 3 of its stated errors; z drag never claimed."""

from __future__ import annotations

import pytest

from tests.identification.sweep_flights import identify_sweep_case

EKF_DRAG_TOL = 0.225   # 1.5x the 15 % drag tolerance of issue 13


@pytest.mark.slow
@pytest.mark.parametrize(('suffix', 'seed'), [('.ulg', 1000), ('.bin', 2005), ('.bin', 2084)])
def test_ekf_drag_does_not_run_away(suffix: str, seed: int) -> None:
    """.ulg 1000 had C_d_x +1455 % (z 27) and C_d_y +2365 %, .bin 2005 C_d_x +962 % (z 12):
    the aliased vibration in the body x / y specific force at 125-250 Hz ran the drag states to
    20-40x their prior within 0.2 s. As 10 Hz block means, with the gusts' force as process
    noise, both came out within 7 % (1000: +6.3 / +7.0 %; 2005: -0.1 / +0.7 %). .bin 2084,
    with no unmodelled force on north, had its wind run to -22 m/s and claimed C_d_x -91 % at
    z -148; with the least force walk 0.02 it is +7.6 % (C_d_y +13.8 %)."""
    p, truth = identify_sweep_case(suffix, seed, method='ekf')
    for name in ('C_d_x', 'C_d_y'):
        est = p[name]
        assert est.identifiable, f'{name}: {est.reason}'
        err = est.value - truth[name]
        assert abs(err) <= EKF_DRAG_TOL * truth[name], (name, est.value / truth[name] - 1)
        assert abs(err) <= 3.0 * est.stderr, (name, err / est.stderr)
    assert not p['C_d_z'].identifiable


def test_implausible_wind_refuses_drag() -> None:
    """A wind beyond WIND_MAX is the drag-wind trade: the drag it came with is not claimed."""
    import numpy as np

    from identification.ekf import WIND_MAX, _implausible_wind
    from identification.estimate import estimated

    out = {n: estimated(n, 0.01, 0.001, method='ekf') for n in ('C_d_x', 'C_d_y', 'c_T')}
    _implausible_wind(out, np.array([WIND_MAX * 0.8, WIND_MAX * 0.8]))
    assert out['c_T'].identifiable
    for name in ('C_d_x', 'C_d_y'):
        assert not out[name].identifiable and 'wind ran to' in out[name].reason
    kept = {'C_d_x': estimated('C_d_x', 0.01, 0.001, method='ekf')}
    _implausible_wind(kept, np.array([4.0, -3.0]))
    assert kept['C_d_x'].identifiable
