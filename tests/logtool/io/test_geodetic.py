"""The geodetic channel (latitude, longitude [rad], altitude above sea level [m]) from every
format's global position, and the receivers' 0 deg N 0 deg E "no fix" left out."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from logtool import open_log
from logtool.sim import SimConfig, save_flight, simulate
from logtool.sim.random_frames import random_airframe
from logtool.sim.realism import Realism, RealismError
from tests.conftest import fixture_log

# (log, latitude [deg], longitude [deg], altitude [m]) at the median fix: ArduPilot SITL's
# default home (Canberra), the px4plot flight near Tokyo, the stifael flight in Zurich
SHARED = [('danigitman_uavsysid_00000001.BIN', -35.3633, 149.1652, 584.0),
          ('danigitman_uavsysid_mav.tlog', -35.3633, 149.1652, 584.0),
          ('px4plot_sample.px4log', 35.7494, 139.8940, 5.6),
          ('stifael_14_19_29.ulg', 47.3977, 8.5456, 488.0)]


@pytest.mark.fixture_logs
@pytest.mark.parametrize(('name', 'lat', 'lon', 'alt'), SHARED)
def test_geodetic_from_shared_logs(name: str, lat: float, lon: float, alt: float) -> None:
    geo = open_log(fixture_log(name)).channel('geodetic')
    assert list(geo.columns) == ['lat', 'lon', 'alt']
    med = geo.median()
    assert math.degrees(med['lat']) == pytest.approx(lat, abs=1e-3)
    assert math.degrees(med['lon']) == pytest.approx(lon, abs=1e-3)
    assert med['alt'] == pytest.approx(alt, abs=2.0)


@pytest.mark.fixture_logs
def test_no_fix_is_no_channel() -> None:
    """auterion_quadrotor_local logs vehicle_gps_position at 0 deg N 0 deg E throughout (no
    fix): there is no geodetic channel rather than a vehicle in the Gulf of Guinea."""
    log = open_log(fixture_log('auterion_quadrotor_local.ulg'))
    assert not log.has('geodetic')


@pytest.mark.parametrize('suffix', ['.ulg', '.bin'])
def test_simulated_home_round_trips(tmp_path: Path, suffix: str) -> None:
    """Realism.home is logged as PX4 vehicle_global_position / ArduPilot POS and read back."""
    frame = random_airframe(7)
    cfg = SimConfig(manoeuvre='hover', duration=6.0, seed=3,
                    realism=Realism(home=(-33.5, 151.25, 420.0)))
    path, _ = save_flight(simulate(frame, cfg), tmp_path / f'f{suffix}', groundtruth=False)
    log = open_log(path)
    geo, z = log.channel('geodetic'), log.channel('position')['z']
    assert np.degrees(geo['lat'].iloc[0]) == pytest.approx(-33.5, abs=1e-5)
    assert np.degrees(geo['lon'].iloc[0]) == pytest.approx(151.25, abs=1e-5)
    # home is the local NED origin: the altitude is its own less the NED z
    alt = np.interp(geo.index, z.index, 420.0 - z.to_numpy())
    np.testing.assert_allclose(geo['alt'], alt, atol=0.05)


def test_home_out_of_range_is_refused() -> None:
    with pytest.raises(RealismError, match='home'):
        Realism(home=(95.0, 0.0, 0.0))
