# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Small rigid-transform helpers on Python floats for the Cartesian motions.

A pose is a :data:`~lwr4_fri_bridge.kinematics.frames.Frame12` (12 floats ``[R|p]``, its
converters and checks live in :mod:`lwr4_fri_bridge.kinematics.frames`); rotations are 9
floats, row-major (:data:`Rotation9`). Rotation vectors are axis times angle, rad. Python floats
because these run every control cycle and small numpy operations cost about a microsecond each.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from lwr4_fri_bridge.kinematics.frames import Frame12
from lwr4_fri_bridge.motion.common import MotionLimits
from lwr4_fri_bridge.robot_types import JointLimits

#: A 3x3 rotation as 9 floats, row-major.
Rotation9 = tuple[float, ...]


def rotation(rows: Frame12) -> Rotation9:
    """Return the 3x3 rotation of a pose as 9 floats."""
    return (rows[0], rows[1], rows[2], rows[4], rows[5], rows[6], rows[8], rows[9], rows[10])


def translation(rows: Frame12) -> tuple[float, float, float]:
    """Return the origin of a pose."""
    return rows[3], rows[7], rows[11]


def make_frame(r: Rotation9, p: Sequence[float]) -> Frame12:
    """Return the pose with rotation ``r`` (9 floats) and origin ``p``."""
    return (r[0], r[1], r[2], p[0], r[3], r[4], r[5], p[1], r[6], r[7], r[8], p[2])


def mat_mul(a: Rotation9, b: Rotation9) -> Rotation9:
    """Return the product of two 3x3 matrices given as 9 floats."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8,
            a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8,
            a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8)


def mat_vec(a: Rotation9, x: Sequence[float]) -> tuple[float, float, float]:
    """Return the product of a 3x3 matrix (9 floats) and a 3-vector."""
    return (a[0] * x[0] + a[1] * x[1] + a[2] * x[2], a[3] * x[0] + a[4] * x[1] + a[5] * x[2],
            a[6] * x[0] + a[7] * x[1] + a[8] * x[2])


def transpose(a: Rotation9) -> Rotation9:
    """Return the transpose of a 3x3 matrix given as 9 floats."""
    return (a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8])


def axis_angle_matrix(ux: float, uy: float, uz: float, angle: float) -> Rotation9:
    """Return the rotation by ``angle`` about the unit axis ``u`` (Rodrigues), 9 floats."""
    c, s = math.cos(angle), math.sin(angle)
    t = 1.0 - c
    return (c + t * ux * ux, t * ux * uy - s * uz, t * ux * uz + s * uy,
            t * ux * uy + s * uz, c + t * uy * uy, t * uy * uz - s * ux,
            t * ux * uz - s * uy, t * uy * uz + s * ux, c + t * uz * uz)


def rotvec_matrix(rx: float, ry: float, rz: float) -> Rotation9:
    """Return the rotation of the rotation vector ``(rx, ry, rz)``, 9 floats."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-300:
        return (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    return axis_angle_matrix(rx / angle, ry / angle, rz / angle, angle)


def matrix_rotvec(r: Rotation9) -> tuple[float, float, float]:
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


def rotation_angle(a: Rotation9, b: Rotation9) -> float:
    """Return the angle of the rotation between two rotations (9 floats each), rad."""
    rx, ry, rz = matrix_rotvec(mat_mul(transpose(a), b))
    return math.sqrt(rx * rx + ry * ry + rz * rz)


def compose_rotvec(rows: Frame12, dp: Sequence[float], dr: Sequence[float],
                   tool_frame: bool) -> Frame12:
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
        return make_frame(mat_mul(r, d), (p[0] + t[0], p[1] + t[1], p[2] + t[2]))
    return make_frame(mat_mul(d, r), (p[0] + dp[0], p[1] + dp[1], p[2] + dp[2]))


def soft_joint_limits(limits: MotionLimits) -> JointLimits:
    """Return the joint range motions may use (hard limits minus the margin) for the IK."""
    hard = limits.joint_limits
    return JointLimits(lower=limits.lower, upper=limits.upper, velocity=hard.velocity,
                       torque=hard.torque)
