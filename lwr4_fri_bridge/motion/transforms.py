# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Small rigid-transform helpers on Python floats for the Cartesian motions.

A pose is held as 12 floats, the top three rows of the 4x4 homogeneous matrix, row-major
(the layout :mod:`lwr4_fri_bridge.kinematics.chain` uses); rotations as 9 floats, row-major.
Rotation vectors are axis times angle, rad. Python floats because these run every control cycle and
small numpy operations cost about a microsecond each.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from lwr4_fri_bridge.motion.common import MotionLimits
from lwr4_fri_bridge.robot_types import FloatArray, JointLimits
import numpy as np

Rows = tuple[float, ...]

#: Tolerance of the rigid-transform check of user poses.
RIGID_TOL = 1e-6


def pose_rows(pose: Sequence[Sequence[float]] | FloatArray, name: str = 'pose') -> Rows:
    """
    Return a 4x4 rigid transform as 12 floats after checking it.

    :param pose: 4x4 homogeneous transform (nested sequence or array), metres
    :param name: what the pose is, for the error message
    :raises ValueError: if it is not a finite 4x4 rigid transform
    """
    try:
        m = np.asarray(pose, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f'{name} must be a 4x4 transform, got {pose!r}') from err
    if m.shape != (4, 4):
        raise ValueError(f'{name} must be a 4x4 transform, got shape {m.shape}')
    if not np.all(np.isfinite(m)):
        raise ValueError(f'{name} must be finite, got {m.tolist()!r}')
    if not np.allclose(m[3], (0.0, 0.0, 0.0, 1.0), atol=RIGID_TOL):
        raise ValueError(f'{name} must have last row 0 0 0 1, got {m[3].tolist()!r}')
    r = m[:3, :3]
    if (not np.allclose(r.T @ r, np.eye(3), atol=RIGID_TOL)
            or not np.linalg.det(r) > 0.0):
        raise ValueError(f'{name} rotation is not orthonormal with det +1: {r.tolist()!r}')
    # Re-orthonormalise so that later products stay rigid to float precision.
    u, _, vt = np.linalg.svd(r)
    r = u @ vt
    out = np.hstack((r, m[:3, 3:4]))
    return tuple(float(x) for x in out.ravel())


def rows_matrix(rows: Rows) -> list[list[float]]:
    """Return 12 floats as a 4x4 nested list (the cheapest input of the IK)."""
    return [list(rows[0:4]), list(rows[4:8]), list(rows[8:12]), [0.0, 0.0, 0.0, 1.0]]


def rows_from_matrix(pose: FloatArray) -> Rows:
    """Return the top three rows of a 4x4 array as 12 floats (no checks)."""
    return tuple(float(x) for x in np.asarray(pose)[:3, :4].ravel())


def rotation(rows: Rows) -> Rows:
    """Return the 3x3 rotation of a pose as 9 floats."""
    return (rows[0], rows[1], rows[2], rows[4], rows[5], rows[6], rows[8], rows[9], rows[10])


def translation(rows: Rows) -> tuple[float, float, float]:
    """Return the origin of a pose."""
    return rows[3], rows[7], rows[11]


def make_rows(r: Rows, p: Sequence[float]) -> Rows:
    """Return the pose with rotation ``r`` (9 floats) and origin ``p``."""
    return (r[0], r[1], r[2], p[0], r[3], r[4], r[5], p[1], r[6], r[7], r[8], p[2])


def mat_mul(a: Rows, b: Rows) -> Rows:
    """Return the product of two 3x3 matrices given as 9 floats."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8,
            a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8,
            a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8)


def mat_vec(a: Rows, x: Sequence[float]) -> tuple[float, float, float]:
    """Return the product of a 3x3 matrix (9 floats) and a 3-vector."""
    return (a[0] * x[0] + a[1] * x[1] + a[2] * x[2], a[3] * x[0] + a[4] * x[1] + a[5] * x[2],
            a[6] * x[0] + a[7] * x[1] + a[8] * x[2])


def transpose(a: Rows) -> Rows:
    """Return the transpose of a 3x3 matrix given as 9 floats."""
    return (a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8])


def axis_angle_matrix(ux: float, uy: float, uz: float, angle: float) -> Rows:
    """Return the rotation by ``angle`` about the unit axis ``u`` (Rodrigues), 9 floats."""
    c, s = math.cos(angle), math.sin(angle)
    t = 1.0 - c
    return (c + t * ux * ux, t * ux * uy - s * uz, t * ux * uz + s * uy,
            t * ux * uy + s * uz, c + t * uy * uy, t * uy * uz - s * ux,
            t * ux * uz - s * uy, t * uy * uz + s * ux, c + t * uz * uz)


def rotvec_matrix(rx: float, ry: float, rz: float) -> Rows:
    """Return the rotation of the rotation vector ``(rx, ry, rz)``, 9 floats."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-300:
        return (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    return axis_angle_matrix(rx / angle, ry / angle, rz / angle, angle)


def matrix_rotvec(r: Rows) -> tuple[float, float, float]:
    """
    Return the rotation vector of a rotation (9 floats): axis times angle in [0, pi].

    Uses the quaternion of the matrix, which is accurate at every angle including pi.
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    trace = r00 + r11 + r22
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        w, x, y, z = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        w, x, y, z = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        w, x, y, z = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-300:
        return 0.0, 0.0, 0.0
    angle = 2.0 * math.atan2(n, w)
    return x / n * angle, y / n * angle, z / n * angle


def rotation_angle(a: Rows, b: Rows) -> float:
    """Return the angle of the rotation between two rotations (9 floats each), rad."""
    rx, ry, rz = matrix_rotvec(mat_mul(transpose(a), b))
    return math.sqrt(rx * rx + ry * ry + rz * rz)


def compose_rotvec(rows: Rows, dp: Sequence[float], dr: Sequence[float], tool_frame: bool) -> Rows:
    """
    Return a pose moved by a small displacement (translation ``dp``, rotation vector ``dr``).

    In the base frame the rotation turns about the pose's origin with base axes
    (``R <- Rot(dr) R``, ``p <- p + dp``); in the tool frame both are in the pose's own axes
    (``R <- R Rot(dr)``, ``p <- p + R dp``).

    :param rows: the pose, 12 floats
    :param dp: translation, m
    :param dr: rotation vector, rad
    :param tool_frame: True for the tool frame, False for the base frame
    """
    r = rotation(rows)
    p = translation(rows)
    d = rotvec_matrix(dr[0], dr[1], dr[2])
    if tool_frame:
        t = mat_vec(r, dp)
        return make_rows(mat_mul(r, d), (p[0] + t[0], p[1] + t[1], p[2] + t[2]))
    return make_rows(mat_mul(d, r), (p[0] + dp[0], p[1] + dp[1], p[2] + dp[2]))


def soft_joint_limits(limits: MotionLimits) -> JointLimits:
    """Return the joint range motions may use (hard limits minus the margin) for the IK."""
    hard = limits.joint_limits
    return JointLimits(lower=limits.lower, upper=limits.upper, velocity=hard.velocity,
                       torque=hard.torque)
