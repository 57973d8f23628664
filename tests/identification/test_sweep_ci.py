"""CI slice of the identification sweep (bench/sweep_identify.py runs the full 20 + 20).

One random airframe per format with every realism switch on (rotor inertia, thrust curve, c_T
spread, motor delay, 1 kHz IMU, wind with gust and turbulence, vibration, logging drawn in
50-250 Hz), the 60 s identification flight. Every parameter is either not identifiable with a
reason, or within 3x the issue-13 tolerance and 4 standard errors of the truth; the yaw and
roll/pitch effectiveness and the motor gain C_r (also from 50 Hz command logs) are identified.
The full sweep's table is in /work/coord/s9/ls_sweep.md.
"""

from __future__ import annotations

import sys

import pytest

from tests.conftest import REPO

sys.path.insert(0, str(REPO / 'bench'))
from sweep_identify import TOLERANCE, run_case, summarise

MUST = ('c_T', 'c_M_over_J_zz', 'J_xx', 'J_yy', 'T_m', 'C_r')


# 1006 logs motor commands and RPM at 50 Hz: the motor map comes from the window integrals
@pytest.mark.parametrize(('suffix', 'seed'), [('.ulg', 1000), ('.bin', 2005), ('.ulg', 1006)])
def test_realism_case_is_identified_or_says_why(suffix: str, seed: int) -> None:
    case = run_case(suffix, seed)
    rows = case['rows']
    for name, tol in TOLERANCE.items():
        row = rows[name]
        if not row['identified']:
            assert name not in MUST, f'{name} not identified: {row["reason"]}'
            assert row['reason'], name
            continue
        assert abs(row['error']) <= 3 * tol, f'{name}: error {row["error"]:+.2%} ({case})'
        assert abs(row['z']) <= 4.0, f'{name}: {row["z"]:+.1f} standard errors off ({case})'
    table = summarise([case])
    assert {r['parameter'] for r in table} == set(TOLERANCE)


def test_inertia_from_a_gyro_logged_slower_than_the_grid() -> None:
    """Sweep case .ulg 1012 logs its rates at 50 Hz beside a 125 Hz IMU (the grid): the
    angular acceleration then carries the gyro stream's sample-and-interpolate low-pass, and
    the torque regressors must pass it too (identification.signals.match_stream). Measured
    J_xx / J_yy +0.38 / +0.32 % at z +1.4 / +1.3 (+0.92 / +0.91 % at z +3.4 / +3.5 without)."""
    rows = run_case('.ulg', 1012)['rows']
    for name in ('J_xx', 'J_yy'):
        assert rows[name]['identified'], rows[name]
        assert abs(rows[name]['error']) < 0.006 and abs(rows[name]['z']) < 2.0, rows[name]
