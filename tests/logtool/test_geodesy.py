"""Local gravity from the logged position: the WGS84 normal gravity and its fallback."""

from __future__ import annotations

import math

import numpy as np
import pytest

from logtool.geodesy import (
    ANOMALY_SD,
    STANDARD_GRAVITY,
    UNKNOWN_PLACE_SD,
    local_gravity,
    normal_gravity,
)


def test_normal_gravity_at_the_equator_the_poles_and_altitude() -> None:
    """WGS84 (NIMA TR8350.2): 9.7803253 m/s^2 at the equator, 9.8321849 at the poles; the
    free-air gradient takes 3.086e-3 m/s^2 per km; 45 deg at sea level is 9.80620."""
    assert normal_gravity(0.0) == pytest.approx(9.7803253359, abs=1e-9)
    assert normal_gravity(math.pi / 2) == pytest.approx(9.8321849379, abs=1e-9)
    assert normal_gravity(-math.pi / 2) == pytest.approx(normal_gravity(math.pi / 2))
    assert normal_gravity(math.radians(45.0)) == pytest.approx(9.80620, abs=1e-5)
    assert normal_gravity(0.3, 1000.0) == pytest.approx(normal_gravity(0.3) - 3.086e-3)
    lat = np.radians([0.0, 30.0, 60.0])
    np.testing.assert_allclose(normal_gravity(lat), [normal_gravity(x) for x in lat])


def test_local_gravity_from_fixes_and_without_one() -> None:
    """The median fix gives the normal gravity there, with the anomaly's error; NaN rows (no
    fix) are left out; a log without a fix gets the standard gravity and the spread over the
    Earth."""
    lat = np.array([np.nan, math.radians(47.4), math.radians(47.4), math.radians(47.4)])
    alt = np.array([np.nan, 488.0, 490.0, 489.0])
    g, sd, why = local_gravity(lat, alt)
    assert g == pytest.approx(normal_gravity(math.radians(47.4), 489.0))
    assert sd == ANOMALY_SD and '47.40 deg' in why and '489 m' in why
    for no_fix in ((None, None), (np.full(3, np.nan), np.full(3, np.nan))):
        g, sd, why = local_gravity(*no_fix)
        assert (g, sd) == (STANDARD_GRAVITY, UNKNOWN_PLACE_SD) and 'no position fix' in why
