"""Least squares on synthetic closed-loop flights with known truth (id_synthetic.py).

Each identified case is paired with a not-identifiable one: hover-only cannot give inertia or
drag, no RPM cannot give C_r, w_b, T_m (only the combined throttle map), slow logging cannot give
T_m, echoed RPM is detected.
"""

from __future__ import annotations

import numpy as np
import pytest

from identification import identify_airframe
from tests.identification.id_synthetic import FX450, random_truth, synthetic_flight

TOL = {'C_r': 0.02, 'w_b': 0.02, 'c_T': 0.03, 'c_M_over_J_zz': 0.05, 'T_m': 0.10,
       'J_xx': 0.10, 'J_yy': 0.10, 'C_d_x': 0.20, 'C_d_y': 0.20, 'C_d_z': 0.20, 'c_M': 0.05}

CASES = [('fx450', FX450, 100.0), ('random-7', random_truth(np.random.default_rng(7)), 50.0),
         ('random-11', random_truth(np.random.default_rng(11)), 200.0)]


@pytest.mark.parametrize(('label', 'truth', 'rpm_hz'), CASES, ids=[c[0] for c in CASES])
def test_least_squares_recovers_truth(label: str, truth, rpm_hz: float) -> None:
    log = synthetic_flight(truth, duration=60.0, seed=3, rpm_hz=rpm_hz)
    result = identify_airframe(log, truth.airframe(known=('J_zz',)))
    true = truth.as_dict()
    for name, tol in TOL.items():
        est = result.parameters[name]
        assert est.identifiable, f'{label} {name}: {est.reason}'
        err = est.value - true[name]
        assert abs(err) <= tol * true[name], f'{label} {name}: {est.value:.5g} vs {true[name]:.5g}'
        assert abs(err) <= 3 * est.stderr, f'{label} {name}: {err:.3g} > 3 x {est.stderr:.3g}'
    assert result.parameters['c_M'].note and 'airframe file' in result.parameters['c_M'].note
    assert not result.parameters['J_zz'].identifiable  # c_M not given: J_zz only via c_M/J_zz
    assert result.derived['th2s'] == pytest.approx(1 / (4 * truth.C_r**2 * truth.c_T), rel=0.05)
    assert any(s.kind == 'in_air' for s in result.segments)
    assert result.parameters['J_xx'].segments


def test_hover_only_cannot_give_inertia_or_drag() -> None:
    result = identify_airframe(synthetic_flight(FX450, duration=30.0, seed=2, hover_only=True),
                               FX450.airframe())
    p = result.parameters
    for name in ('J_xx', 'J_yy', 'c_M_over_J_zz'):
        assert not p[name].identifiable
        assert 'not excited' in p[name].reason
        assert p[name].identifiability.excitation is not None
    for name in ('C_d_x', 'C_d_y', 'C_d_z'):
        assert not p[name].identifiable and 'speed peaks' in p[name].reason
    for name in ('C_r', 'w_b', 'T_m'):  # constant command: the motor line is not determined
        assert not p[name].identifiable and p[name].value is None
    assert p['c_T'].identifiable  # hover alone still gives m g = c_T sum w^2
    assert p['c_T'].value == pytest.approx(FX450.c_T, rel=0.01)
    assert result.to_json()['parameters']['J_xx']['value'] is None


def test_without_rpm_only_the_throttle_map() -> None:
    result = identify_airframe(synthetic_flight(FX450, duration=60.0, seed=4, with_rpm=False),
                               FX450.airframe())
    for name in ('C_r', 'w_b', 'T_m', 'c_T', 'J_xx', 'c_M_over_J_zz'):
        est = result.parameters[name]
        assert not est.identifiable and 'RPM' in est.reason
    tmap = result.throttle_map
    assert tmap is not None and not tmap.linear
    assert tmap.th2s == pytest.approx(1 / (4 * FX450.C_r**2 * FX450.c_T), rel=0.05)
    assert tmap.k1 / (2 * tmap.k2) == pytest.approx(FX450.w_b / FX450.C_r, rel=0.15)
    assert result.parameters['C_d_x'].identifiable  # drag on x/y needs no RPM


def test_slow_motor_logging_cannot_give_T_m() -> None:
    result = identify_airframe(synthetic_flight(FX450, duration=60.0, seed=5, motor_hz=10.0,
                                                rpm_hz=10.0), FX450.airframe())
    assert not result.parameters['T_m'].identifiable
    assert '10.0 Hz' in result.parameters['T_m'].reason
    assert {f.code for f in result.findings} >= {'slow_motor_logging', 'slow_rotor_speed_logging'}


def test_rpm_delay_is_estimated_and_removed() -> None:
    log = synthetic_flight(FX450, duration=60.0, seed=6, rpm_hz=100.0)
    rs = log.channels['rotor_speed']
    delayed = rs.set_axis(rs.index + 0.03, axis=0)
    from dataclasses import replace
    log2 = replace(log, channels={**log.channels, 'rotor_speed': delayed})
    result = identify_airframe(log2, FX450.airframe())
    assert result.alignment['rpm_behind_imu_s'] == pytest.approx(0.03, abs=0.006)
    assert result.parameters['J_xx'].value == pytest.approx(FX450.J[0], rel=0.05)
    assert result.parameters['c_T'].value == pytest.approx(FX450.c_T, rel=0.02)


def test_echoed_rpm_is_detected_not_fitted() -> None:
    log = synthetic_flight(FX450, duration=40.0, seed=8, rpm_hz=100.0)
    mot = log.channels['motor']
    fake = (mot.iloc[::2] * (6000 * 2 * np.pi / 60)).copy()
    from dataclasses import replace
    log2 = replace(log, channels={**log.channels, 'rotor_speed': fake})
    result = identify_airframe(log2, FX450.airframe())
    codes = {f.code for f in result.findings}
    assert 'rpm_echoes_command' in codes
    for name in ('C_r', 'w_b', 'T_m', 'c_T'):
        assert not result.parameters[name].identifiable
        assert 'echoes the command' in result.parameters[name].reason


def test_thrust_is_gated_on_vertical_speed() -> None:
    """Fast climbs and descents lose thrust (inflow); the c_T fit must not absorb that."""
    log = synthetic_flight(FX450, duration=60.0, seed=10, rpm_hz=100.0)
    acc = log.channels['accel'].copy()
    vel = log.channels['velocity']
    vz = np.interp(acc.index.to_numpy(), vel.index.to_numpy(), vel['z'].to_numpy())
    fast = np.abs(vz) > 2.5
    assert fast.mean() > 0.02  # the flight has fast vertical segments
    acc.loc[fast, 'z'] *= 0.9  # 10 % thrust loss above 2.5 m/s
    from dataclasses import replace
    result = identify_airframe(replace(log, channels={**log.channels, 'accel': acc}),
                               FX450.airframe())
    assert result.parameters['c_T'].value == pytest.approx(FX450.c_T, rel=0.01)
    kinds = {s.kind for s in result.segments}
    assert {'in_air', 'vertical', 'excited'} <= kinds
