"""estimate_disagreement (logtool.analysis.detectors.estimates) on a simulated flight.

On a synthetic flight that follows the estimators' model (id_synthetic.py) least squares and
the EKF agree within their uncertainties: no finding. The same result with the EKF's c_T moved
by 10 combined standard errors (an estimator whose model the flight does not follow) gives one
finding on c_T in the stable JSON form. Without identification the detector says nothing.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from identification import identify_airframe
from logtool.analysis import CODES
from logtool.analysis.detectors.estimates import (
    COMPARED,
    estimate_disagreement,
    sigma_limit,
)
from tests.identification.id_synthetic import FX450, synthetic_flight


@pytest.fixture(scope='module')
def result():
    log = synthetic_flight(FX450, duration=60.0, seed=3, rpm_hz=100.0)
    return identify_airframe(log, FX450.airframe(known=('J_zz',)), method='both')


def test_agreeing_estimates_give_no_finding(result) -> None:
    assert result.ekf['c_T'].identifiable and result.parameters['c_T'].identifiable
    assert estimate_disagreement(result) == []


def test_disagreement_beyond_the_combined_uncertainty_is_a_finding(result) -> None:
    ls, ekf = result.parameters['c_T'], result.ekf['c_T']
    comb = math.hypot(ls.stderr, ekf.stderr)
    moved = dict(result.ekf, c_T=dataclasses.replace(ekf, value=ls.value + 10 * comb))
    found = estimate_disagreement(dataclasses.replace(result, ekf=moved))
    assert [f.code for f in found] == ['estimate_disagreement']
    d = found[0].to_dict()
    assert set(d) >= {'code', 'severity', 'title', 'evidence', 't', 'motor', 'axis',
                      'confidence'}
    assert 'c_T' in d['title'] and '10.0 x' in d['evidence'] and d['code'] in CODES
    assert d['axis'] is None and d['motor'] is None and 0 < d['confidence'] <= 1
    # just inside the limit: no finding; the limit is the family-wise one over the parameters
    # both identify, above the 1.96 of a single comparison
    both = sum(1 for k in COMPARED if result.parameters[k].identifiable
               and result.ekf[k].identifiable)
    limit = sigma_limit(both)
    assert 2.3 < limit < 3.1 and sigma_limit(1) == pytest.approx(1.96, abs=0.01)
    assert f'limit {limit:.2f} x' in d['evidence']
    inside = dict(result.ekf, c_T=dataclasses.replace(ekf, value=ls.value + 0.99 * limit * comb))
    assert estimate_disagreement(dataclasses.replace(result, ekf=inside)) == []


def test_no_identification_no_finding(result) -> None:
    assert estimate_disagreement(None) == []
    assert estimate_disagreement('no in-air data found') == []
    assert estimate_disagreement(dataclasses.replace(result, ekf=None)) == []
