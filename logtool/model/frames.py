"""Frame and attitude conversions. The only place ENU/FLU and quaternion orders are handled.

Canonical: world NED, body FRD, quaternion w-x-y-z rotating body FRD vectors into world NED,
Euler angles ZYX (yaw, pitch, roll) in radians.
"""

from __future__ import annotations

import numpy as np

from logtool._typing import Float1D, Float2D

_SQRT_HALF = np.sqrt(0.5)


def quat_normalize(q: Float2D) -> Float2D:
    """Return unit quaternions, shape (n, 4); zero rows become NaN."""
    q = np.asarray(q, dtype=np.float64)
    with np.errstate(invalid='ignore', divide='ignore'):
        norm = np.linalg.norm(q, axis=1, keepdims=True)
        out = q / norm
    out[(norm[:, 0] == 0) | ~np.isfinite(norm[:, 0])] = np.nan
    return out


def quat_multiply(a: Float2D, b: Float2D) -> Float2D:
    """Hamilton product a * b of (n, 4) or (4,) w-x-y-z quaternions, broadcast."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_to_euler(q: Float2D) -> Float2D:
    """Convert w-x-y-z quaternions (n, 4) to ZYX Euler angles (n, 3): roll, pitch, yaw [rad]."""
    w, x, y, z = np.asarray(q, dtype=np.float64).T
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.column_stack([roll, pitch, yaw])


def euler_to_quat(roll: Float1D, pitch: Float1D, yaw: Float1D) -> Float2D:
    """Convert ZYX Euler angles [rad], shape (n,) each, to w-x-y-z quaternions (n, 4)."""
    cr, sr = np.cos(np.asarray(roll) / 2), np.sin(np.asarray(roll) / 2)
    cp, sp = np.cos(np.asarray(pitch) / 2), np.sin(np.asarray(pitch) / 2)
    cy, sy = np.cos(np.asarray(yaw) / 2), np.sin(np.asarray(yaw) / 2)
    return np.column_stack([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def quat_to_dcm(q: Float2D) -> np.ndarray:
    """Return rotation matrices (n, 3, 3) taking body vectors to world for w-x-y-z quaternions."""
    w, x, y, z = quat_normalize(np.atleast_2d(q)).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


def enu_to_ned(v: Float2D) -> Float2D:
    """Convert world vectors (n, 3) from ENU to NED: (e, n, u) -> (n, e, -u)."""
    v = np.asarray(v, dtype=np.float64)
    return np.column_stack([v[:, 1], v[:, 0], -v[:, 2]])


def flu_to_frd(v: Float2D) -> Float2D:
    """Convert body vectors (n, 3) from FLU (ROS REP 103) to FRD: (f, l, u) -> (f, -l, -u)."""
    v = np.asarray(v, dtype=np.float64)
    return np.column_stack([v[:, 0], -v[:, 1], -v[:, 2]])


# q_ned_enu rotates ENU world vectors into NED; q_flu_frd rotates FRD body vectors into FLU.
_Q_NED_FROM_ENU = np.array([0.0, _SQRT_HALF, _SQRT_HALF, 0.0])
_Q_FLU_FROM_FRD = np.array([0.0, 1.0, 0.0, 0.0])


def ros_quat_to_ned_frd(q_xyzw: Float2D) -> Float2D:
    """Convert ROS orientations (x, y, z, w; FLU body -> ENU world) to w-x-y-z FRD -> NED."""
    q = np.asarray(q_xyzw, dtype=np.float64)
    q_enu_flu = np.column_stack([q[:, 3], q[:, 0], q[:, 1], q[:, 2]])
    q_ned_frd = quat_multiply(quat_multiply(_Q_NED_FROM_ENU, q_enu_flu), _Q_FLU_FROM_FRD)
    # Keep the scalar part non-negative so that series are continuous and comparable.
    q_ned_frd[q_ned_frd[:, 0] < 0] *= -1.0
    return q_ned_frd
