"""Airframe TOML: fixtures load, round-trip, validation names the offending key."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from logtool.airframe import (
    Airframe,
    AirframeError,
    airframe_from_dict,
    dump_airframe,
    load_airframe,
)
from logtool.control.mixer import QUAD_X_MATRIX, quad_x_matrix
from logtool.errors import LogtoolError

AIRFRAMES = Path(__file__).resolve().parents[1] / 'fixtures' / 'airframes'
ALL = sorted(p.stem for p in AIRFRAMES.glob('*.toml'))
MINIMAL = {'name': 'owner', 'mass': 1.2,
           'rotor': [{'x': 0.1, 'y': 0.1, 'direction': 'ccw'},
                     {'x': -0.1, 'y': -0.1, 'direction': 'ccw'},
                     {'x': 0.1, 'y': -0.1, 'direction': 'cw'},
                     {'x': -0.1, 'y': 0.1, 'direction': 'cw'}]}


def test_all_fixture_airframes_present():
    assert {'fx200', 'fx310', 'fx350', 'fx450', 'sunqi002', 'dfuav003', 'tiltrotor001'} <= set(ALL)


@pytest.mark.parametrize('name', ALL)
def test_fixture_loads_and_round_trips(name, tmp_path):
    frame = load_airframe(AIRFRAMES / f'{name}.toml')
    out = tmp_path / f'{name}.toml'
    out.write_text(dump_airframe(frame))
    assert load_airframe(out) == frame


def test_fx450_values_use_corrected_c_T():
    frame = load_airframe(AIRFRAMES / 'fx450.toml')
    assert frame.mass == 2.125
    assert (frame.J_xx, frame.J_yy, frame.J_zz) == (0.0211, 0.0219, 0.0366)
    assert frame.c_T == pytest.approx(1.105e-5)  # E000-23, printed 1.105e-4
    assert frame.C_r == 748.72 and frame.w_b == 176.79 and frame.T_m == 0.062
    assert frame.arm_length == pytest.approx(0.225, abs=1e-5)
    # hover throttle of the digest's table (1.15): 0.681
    w_h = math.sqrt(frame.mass * 9.8 / (4 * frame.c_T))
    assert (w_h - frame.w_b) / frame.C_r == pytest.approx(0.681, abs=2e-3)


@pytest.mark.parametrize('name', ['fx200', 'fx310', 'fx350', 'fx450'])
def test_fx_files_use_px4_quad_x_order(name):
    frame = load_airframe(AIRFRAMES / f'{name}.toml')
    m = quad_x_matrix(np.array([r.x for r in frame.rotors]), np.array([r.y for r in frame.rotors]),
                      np.array([r.spin for r in frame.rotors]))
    np.testing.assert_array_equal(m, QUAD_X_MATRIX)


def test_002_file_keeps_the_document_numbering():
    frame = load_airframe(AIRFRAMES / 'sunqi002.toml')
    first = frame.rotors[0]
    assert first.x > 0 and first.y < 0 and first.direction == 'ccw'  # 1 = front-left CCW


def test_ducted_fan_section_kept():
    frame = load_airframe(AIRFRAMES / 'dfuav003.toml')
    assert frame.n_rotors == 1 and frame.rotors[0].direction == 'cw'
    assert frame.extra['ducted_fan']['vanes']['k_delta'] == 0.0073
    assert frame.C_r is None


def test_minimal_owner_file_is_valid():
    frame = airframe_from_dict(MINIMAL)
    assert isinstance(frame, Airframe)
    assert frame.J_xx is None and frame.c_T is None
    assert frame.rotors[0].z == 0.0
    assert frame.missing(('c_T', 'mass')) == ['c_T']


def _with(**changes):
    data = {**MINIMAL, **changes}
    return data


@pytest.mark.parametrize(('data', 'key'), [
    ({k: v for k, v in MINIMAL.items() if k != 'mass'}, "'mass'"),
    (_with(mass=-1.0), "'mass'"),
    (_with(mass='heavy'), "'mass'"),
    (_with(propulsion={'c_T': -1e-5}), 'propulsion.c_T'),
    (_with(propulsion={'c_t': 1e-5}), 'propulsion'),
    (_with(inertia={'J_xx': 0.0}), 'inertia.J_xx'),
    (_with(drag={'C_d_x': float('nan')}), 'drag.C_d_x'),
    (_with(rotor=[{'x': 0.1, 'y': 0.0, 'direction': 'left'}]), 'rotor[0].direction'),
    (_with(rotor=[{'x': 0.1, 'direction': 'cw'}]), 'rotor[0].y'),
    (_with(rotor=[]), 'rotor'),
    (_with(name=''), "'name'"),
    (_with(inertia={'J_xx': 1.0, 'J_yy': 1.0, 'J_zz': 5.0}), 'inertia'),
])
def test_invalid_values_name_the_key(data, key):
    with pytest.raises(AirframeError, match=key.replace('[', r'\[').replace(']', r'\]')):
        airframe_from_dict(data)


def test_file_errors_are_logtool_errors(tmp_path):
    bad = tmp_path / 'bad.toml'
    bad.write_text('name = "x"\nmass = [\n')
    with pytest.raises(LogtoolError, match=r'bad\.toml'):
        load_airframe(bad)
    with pytest.raises(AirframeError, match='cannot read'):
        load_airframe(tmp_path / 'missing.toml')
    bad.write_text('name = "x"\nmass = 1.0\n')
    with pytest.raises(AirframeError, match=r'bad\.toml: .*rotor'):
        load_airframe(bad)


def test_require_names_missing_keys():
    frame = airframe_from_dict(MINIMAL)
    with pytest.raises(AirframeError, match='simulation needs c_T'):
        frame.require(('c_T',), purpose='simulation')
