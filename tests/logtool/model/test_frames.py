"""Frame conventions: NED/FRD, w-x-y-z quaternions, ZYX Euler angles."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from logtool.model.frames import (
    enu_to_ned,
    euler_to_quat,
    flu_to_frd,
    quat_to_dcm,
    quat_to_euler,
    ros_quat_to_ned_frd,
)

angles = st.tuples(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))


@given(angles)
def test_euler_quaternion_round_trip(rpy) -> None:
    q = euler_to_quat(*(np.array([a]) for a in rpy))
    np.testing.assert_allclose(quat_to_euler(q)[0], rpy, atol=1e-9)


def test_yaw_90_points_body_x_east() -> None:
    q = euler_to_quat(np.array([0.0]), np.array([0.0]), np.array([np.pi / 2]))
    np.testing.assert_allclose(quat_to_dcm(q)[0] @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_ros_identity_orientation_is_east_facing_upright_in_ned() -> None:
    # ROS identity: body FLU aligned with ENU, i.e. nose east, level. In NED/FRD: yaw +90 deg.
    q = ros_quat_to_ned_frd(np.array([[0.0, 0.0, 0.0, 1.0]]))
    np.testing.assert_allclose(quat_to_euler(q)[0], [0.0, 0.0, np.pi / 2], atol=1e-12)


@given(angles)
def test_ros_conversion_agrees_with_vector_conversions(rpy) -> None:
    # Rotate a body vector in ROS (FLU->ENU), then convert: must equal converting first.
    roll, pitch, yaw = rpy
    q_ros = euler_to_quat(np.array([roll]), np.array([pitch]), np.array([yaw]))  # w-x-y-z
    q_xyzw = np.roll(q_ros, -1, axis=1)
    v_flu = np.array([[0.3, -1.2, 0.7]])
    v_enu = (quat_to_dcm(q_ros)[0] @ v_flu[0])[None, :]
    q_ned = ros_quat_to_ned_frd(q_xyzw)
    np.testing.assert_allclose(quat_to_dcm(q_ned)[0] @ flu_to_frd(v_flu)[0], enu_to_ned(v_enu)[0],
                               atol=1e-9)
