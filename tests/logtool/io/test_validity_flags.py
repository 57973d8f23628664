"""The estimator's own validity flags at the importer boundary (mapping key `valid`).

PX4's vehicle_local_position says with xy_valid / z_valid / v_xy_valid / v_z_valid whether each
estimate may be used; a flight without GPS or flow (auterion_quadrotor_local, STAB mode) logs a
horizontal velocity that dead-reckons to 19 m/s while the vehicle hovers, with v_xy_valid = 0
throughout. Those samples are NaN in the canonical channels; the valid ones are kept.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from logtool import open_log
from logtool.errors import MappingError
from logtool.io.mapping import build_channels, parse_mapping
from tests.conftest import fixture_log


def test_invalid_horizontal_estimate_is_nan_vertical_kept() -> None:
    log = open_log(fixture_log('auterion_quadrotor_local.ulg'))
    lp = log.topics['vehicle_local_position']
    assert (lp['v_xy_valid'] == 0).all() and (lp['v_z_valid'] == 1).all()
    assert lp['vx'].abs().max() > 15.0          # the raw drift the flag disowns
    vel, pos = log.channel('velocity'), log.channel('position')
    assert vel[['x', 'y']].isna().all().all() and pos[['x', 'y']].isna().all().all()
    assert np.allclose(vel['z'].to_numpy(), lp['vz'].to_numpy())
    assert np.allclose(pos['z'].to_numpy(), lp['z'].to_numpy())
    # the hover is found from the valid vertical speed, rates and thrust: it holds the
    # steady 0.66 command of the 70 s hover, not the take-off ramp alone
    mask = log.phases.hover_mask(log.channel('motor').index.to_numpy())
    hover = log.channel('motor').to_numpy()[mask].mean(axis=1)
    assert mask.sum() > 400 and 0.6 < float(np.median(hover)) < 0.7


def test_valid_estimate_is_kept_as_logged() -> None:
    log = open_log(fixture_log('auterion_esc_status_log.ulg'))
    lp = log.topics['vehicle_local_position']
    assert (lp['v_xy_valid'] == 1).all()
    assert np.allclose(log.channel('velocity')['x'].to_numpy(), lp['vx'].to_numpy())


def test_flags_mark_samples_and_missing_flag_keeps_all() -> None:
    t = pd.Index(np.arange(4) * 0.1, name='t')
    topic = pd.DataFrame({'vx': [1.0, 2.0, 3.0, 4.0], 'vy': 0.5, 'vz': -1.0,
                          'ok': [1, 0, 1, 0]}, index=t)
    table = {'velocity': {'topic': 'lp', 'x': 'vx', 'y': 'vy', 'z': 'vz',
                          'valid': {'x': 'ok', 'z': 'not_logged'}}}
    got = build_channels({'lp': topic}, parse_mapping(table, origin='m.toml'))['velocity']
    assert np.array_equal(np.isnan(got['x'].to_numpy()), [False, True, False, True])
    assert got['y'].notna().all() and got['z'].notna().all()


@pytest.mark.parametrize(('valid', 'says'), [
    ({'w': 'ok'}, 'not columns of this source'),
    ('ok', 'expected { COLUMN'),
    ({'x': 1}, 'expected { COLUMN'),
])
def test_bad_valid_key_names_file_and_key(valid: object, says: str) -> None:
    table = {'velocity': {'topic': 'lp', 'x': 'vx', 'y': 'vy', 'z': 'vz', 'valid': valid}}
    with pytest.raises(MappingError, match=r'm\.toml') as err:
        parse_mapping(table, origin='m.toml')
    assert '[[velocity]].valid' in str(err.value) and says in str(err.value)
