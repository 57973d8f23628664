"""Motor layouts of ArduPilot's AP_MotorsMatrix and PX4's legacy mixers
(logtool.control.motor_layouts): counts, balance, and the two autopilots' tables agreeing where
they describe the same frame."""

from __future__ import annotations

import numpy as np
import pytest

from logtool.control.motor_layouts import (
    ARDUPILOT,
    ardupilot_factors,
    ardupilot_frame,
    px4_legacy_layout,
)
from logtool.io.vehicle import ARDUPILOT_FRAME_CLASSES


@pytest.mark.parametrize('key', sorted(ARDUPILOT))
def test_every_ardupilot_table_is_balanced_and_has_its_class_count(key: tuple[int, int]) -> None:
    f = ardupilot_factors(*key)
    assert f is not None
    assert len(f) == ARDUPILOT_FRAME_CLASSES[key[0]][1]
    assert abs(f[:, 2].sum()) < 1e-9                      # no yaw torque at equal thrust
    assert abs(f[:, 0].sum()) < 1e-9                      # no roll torque at equal thrust
    if key not in ((1, 4), (1, 5)):                       # V/A-tail: pitch trims by design
        assert abs(f[:, 1].sum()) < 0.05                  # octa V's table: 0.04


def _unit(layout: np.ndarray) -> np.ndarray:
    """Signs of x, y and the spin per motor: the layout without its scale (ArduPilot's Y6
    factors place the arms at 63 deg where PX4's hex_cox has 60)."""
    return np.sign(np.round(layout, 6))


@pytest.mark.parametrize(('autostart', 'frame'), [(4001, (1, 1)), (5001, (1, 0)), (6001, (2, 1)),
                                                  (7001, (2, 0)), (9001, (3, 0)),
                                                  (10016, (1, 1)), (11001, (5, 10)),
                                                  (12001, (4, 1))])
def test_px4_legacy_mixers_match_ardupilots_tables(autostart: int, frame: tuple[int, int]) -> None:
    """Two independent sources: PX4's geometry files and AP_MotorsMatrix number and spin the
    same frames' motors alike (hex_cox is ArduPilot's Y6B, octa_cox its octa-quad X)."""
    px4 = np.array(px4_legacy_layout(autostart))
    f = ardupilot_factors(*frame)
    assert f is not None
    ap = np.column_stack([f[:, 1], -f[:, 0], f[:, 2]])     # (x, y) = (pitch, -roll)
    np.testing.assert_array_equal(_unit(px4), _unit(ap))


def test_frame_parameters_of_copter_quadplane_and_copter_3_4() -> None:
    assert ardupilot_frame({'FRAME_CLASS': 2, 'FRAME_TYPE': 1}) == (2, 1)
    assert ardupilot_frame({'Q_ENABLE': 1, 'Q_FRAME_CLASS': 3, 'Q_FRAME_TYPE': 1}) == (3, 1)
    assert ardupilot_frame({'Q_ENABLE': 0, 'Q_FRAME_CLASS': 3}) is None
    assert ardupilot_frame({'FRAME': 1}, 4) == (1, 1)
    assert ardupilot_frame({'FRAME': 10}, 6) == (5, 10)
    assert ardupilot_frame({'FRAME': 1}) is None
    assert ardupilot_factors(5, 0) is not None             # Y6's default table
    assert ardupilot_factors(7, 0) is None                 # tricopter: not a matrix frame
    assert px4_legacy_layout(8001) is None


def test_a_layout_whose_motor_count_is_not_the_logs_is_refused() -> None:
    """PX4's 10xxx group is the quadrotor wide, but 10040 is a hexarotor (ISIR): with the log's
    six motors the quad layout is refused, naming both counts."""
    from identification.geometry import rotors_from_log

    px4 = {'MC_ROLLRATE_P': 0.15, 'SYS_AUTOSTART': 10040}
    rotors, missing = rotors_from_log(px4, arm_length=1.0, n_motors=6)
    assert rotors is None and 'give 4 motors, the log drives 6' in missing[0]
    rotors, _ = rotors_from_log(px4, arm_length=1.0, n_motors=4)
    assert rotors is not None and rotors[0].x > 0 and rotors[0].y > 0


@pytest.mark.parametrize('key', sorted(ARDUPILOT))
def test_a_weak_rotor_is_named_right_or_not_at_all_on_every_frame(key: tuple[int, int]) -> None:
    """The weak-rotor test (logtool.analysis.rotor: roll/pitch trim within cosine 0.9 of one
    rotor's signature, the yaw trim 0.4-3x its pattern) on each frame's layout, one rotor at a
    time needing 10 % more command: it names that rotor and no other. (Y4 leaves its motors 1
    and 4 unnamed; frames whose motors make no yaw torque have no layout.)"""
    from identification.geometry import rotors_from_log
    from logtool.analysis.rotor import WEAK_COSINE, YAW_RATIO, rotor_signatures, split_trim

    n = len(ARDUPILOT[key])
    rotors, _ = rotors_from_log({'FRAME_CLASS': key[0], 'FRAME_TYPE': key[1]}, arm_length=1.0,
                                n_motors=n)
    if rotors is None:
        pytest.skip('no yaw torque on some motors: no layout')
    g = rotor_signatures(rotors)
    for i in range(n):
        mean = np.full(n, 0.5)
        mean[i] += 0.05
        c = split_trim(rotors, mean)
        assert c is not None
        cos = g[:, 1:3] @ c[1:3] / (np.linalg.norm(g[:, 1:3], axis=1) * np.linalg.norm(c[1:3]))
        with np.errstate(divide='ignore', invalid='ignore'):   # Y4's motors 1, 4: no yaw
            ratio = c[3] / (g[:, 3] * 0.05)
        named = set(np.flatnonzero((cos >= WEAK_COSINE) & (ratio >= YAW_RATIO[0])
                                   & (ratio <= YAW_RATIO[1])))
        assert named <= {i}, (key, i + 1, sorted(j + 1 for j in named))
