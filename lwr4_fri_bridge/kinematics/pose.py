# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Conversions between 4x4 homogeneous matrices, KUKA X, Y, Z, A, B, C and quaternions.

KUKA orientation angles: ``R = Rz(A) Ry(B) Rx(C)`` (rotations about Z, then the new Y', then
the new X''). The SI functions (``*_xyzabc``) use metres and radians, as the configuration
does; the ``*_kuka`` functions use millimetres and degrees, as the KRC pendant shows them, and
belong only at user-facing edges. Quaternions are ``(x, y, z, w)`` as in ROS
``geometry_msgs/Quaternion``, returned with ``w >= 0``.

At B = +-90 deg (gimbal lock) only A - C (or A + C) is defined; the conversion then returns
C = 0 and puts the whole rotation about the vertical into A, a continuous choice.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from lwr4_fri_bridge.kinematics.frames import Frame12
from lwr4_fri_bridge.robot_types import FloatArray
import numpy as np

#: Below this ``cos B`` the A, B, C conversion treats the rotation as gimbal-locked.
GIMBAL_EPS = 1e-12


def _six(values: Sequence[float], name: str) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if len(out) != 6 or not all(math.isfinite(v) for v in out):
        raise ValueError(f'{name} needs 6 finite numbers (x, y, z, a, b, c), got {values!r}')
    return out


def _matrix(pose: Sequence[Sequence[float]] | FloatArray) -> FloatArray:
    arr = np.asarray(pose, dtype=np.float64)
    if arr.shape not in ((4, 4), (3, 3)) or not np.all(np.isfinite(arr)):
        raise ValueError(f'expected a finite 4x4 transform or 3x3 rotation, got {arr.shape}')
    return arr


def rotation_from_abc(a: float, b: float, c: float) -> FloatArray:
    """
    Return ``Rz(a) Ry(b) Rx(c)`` as a 3x3 matrix.

    :param a: rotation about Z, rad
    :param b: rotation about the new Y', rad
    :param c: rotation about the new X'', rad
    """
    ca, sa, cb, sb, cc, sc = (math.cos(a), math.sin(a), math.cos(b), math.sin(b),
                              math.cos(c), math.sin(c))
    return np.array([[ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc],
                     [sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc],
                     [-sb, cb * sc, cb * cc]])


def abc_from_rotation(rot: Sequence[Sequence[float]] | FloatArray) -> tuple[float, float, float]:
    """
    Return KUKA (A, B, C) of a rotation matrix (or of a 4x4 transform's rotation), rad.

    A and C are in (-pi, pi], B in [-pi/2, pi/2]. At gimbal lock C = 0.

    :param rot: 3x3 rotation or 4x4 transform
    :raises ValueError: if ``rot`` is not a finite 3x3 or 4x4 array
    """
    r = _matrix(rot)
    cb = math.hypot(r[0, 0], r[1, 0])
    b = math.atan2(-r[2, 0], cb)
    if cb > GIMBAL_EPS:
        return math.atan2(r[1, 0], r[0, 0]), b, math.atan2(r[2, 1], r[2, 2])
    # Gimbal lock: R = Rz(A) Ry(+-90) with C = 0, so A from the second column.
    return math.atan2(-r[0, 1], r[1, 1]), b, 0.0


def matrix_from_xyzabc(values: Sequence[float]) -> FloatArray:
    """
    Return the 4x4 transform of ``(x, y, z, a, b, c)`` in metres and radians.

    :param values: position (m) and KUKA A, B, C (rad)
    :raises ValueError: unless six finite numbers are given
    """
    x, y, z, a, b, c = _six(values, 'xyzabc')
    out = np.eye(4)
    out[:3, :3] = rotation_from_abc(a, b, c)
    out[:3, 3] = (x, y, z)
    return out


def xyzabc_from_matrix(pose: Sequence[Sequence[float]] | FloatArray) -> tuple[float, ...]:
    """
    Return ``(x, y, z, a, b, c)`` of a 4x4 transform, in metres and radians.

    :param pose: 4x4 homogeneous transform
    :raises ValueError: if ``pose`` is not a finite 4x4 array
    """
    arr = _matrix(pose)
    if arr.shape != (4, 4):
        raise ValueError(f'expected a 4x4 transform, got {arr.shape}')
    return (float(arr[0, 3]), float(arr[1, 3]), float(arr[2, 3])) + abc_from_rotation(arr)


def matrix_from_kuka(values: Sequence[float]) -> FloatArray:
    """
    Return the 4x4 transform (metres) of a KUKA frame ``(X, Y, Z, A, B, C)`` in mm and degrees.

    :param values: X, Y, Z in millimetres, A, B, C in degrees
    :raises ValueError: unless six finite numbers are given
    """
    x, y, z, a, b, c = _six(values, 'KUKA frame')
    return matrix_from_xyzabc((x * 1e-3, y * 1e-3, z * 1e-3, math.radians(a), math.radians(b),
                               math.radians(c)))


def kuka_from_matrix(pose: Sequence[Sequence[float]] | FloatArray) -> tuple[float, ...]:
    """
    Return the KUKA frame ``(X, Y, Z, A, B, C)`` of a 4x4 transform, in mm and degrees.

    :param pose: 4x4 homogeneous transform, metres
    :raises ValueError: if ``pose`` is not a finite 4x4 array
    """
    x, y, z, a, b, c = xyzabc_from_matrix(pose)
    return (x * 1e3, y * 1e3, z * 1e3, math.degrees(a), math.degrees(b), math.degrees(c))


def quaternion_from_frame(frame: Frame12) -> tuple[float, float, float, float]:
    """
    Return the unit quaternion ``(x, y, z, w)``, ``w >= 0``, of a 12-float frame.

    The scalar fast path (Python floats, no numpy) behind :func:`quaternion_from_matrix`,
    cheap enough to convert every pose published at the FRI rate. Uses the largest of the
    four diagonal combinations (Shepperd's method), so it is accurate for every rotation.

    :param frame: ``[r00 r01 r02 px r10 r11 r12 py r20 r21 r22 pz]``
        (:data:`~lwr4_fri_bridge.kinematics.frames.Frame12`, the FRI frame layout)
    """
    m00, m01, m02, _, m10, m11, m12, _, m20, m21, m22, _ = frame
    trace = m00 + m11 + m22
    if trace >= max(m00, m11, m22):
        s = 2.0 * math.sqrt(max(0.0, 1.0 + trace))
        x, y, z, w = (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s
    elif m00 >= m11 and m00 >= m22:
        s = 2.0 * math.sqrt(max(0.0, 1.0 + m00 - m11 - m22))
        x, y, z, w = 0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s
    elif m11 >= m22:
        s = 2.0 * math.sqrt(max(0.0, 1.0 + m11 - m00 - m22))
        x, y, z, w = (m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s
    else:
        s = 2.0 * math.sqrt(max(0.0, 1.0 + m22 - m00 - m11))
        x, y, z, w = (m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if w < 0.0:
        norm = -norm
    return x / norm, y / norm, z / norm, w / norm


def quaternion_from_matrix(pose: Sequence[Sequence[float]] | FloatArray
                           ) -> tuple[float, float, float, float]:
    """
    Return the unit quaternion ``(x, y, z, w)``, ``w >= 0``, of a rotation or transform.

    :param pose: 3x3 rotation or 4x4 transform
    :raises ValueError: if ``pose`` is not a finite 3x3 or 4x4 array
    """
    r = _matrix(pose)
    frame = (r[0, 0], r[0, 1], r[0, 2], 0.0, r[1, 0], r[1, 1], r[1, 2], 0.0,
             r[2, 0], r[2, 1], r[2, 2], 0.0)
    return quaternion_from_frame(tuple(float(v) for v in frame))


def matrix_from_quaternion(quaternion: Sequence[float],
                           position: Sequence[float] = (0.0, 0.0, 0.0)) -> FloatArray:
    """
    Return the 4x4 transform of a quaternion ``(x, y, z, w)`` and a position in metres.

    The quaternion is normalised first.

    :param quaternion: (x, y, z, w)
    :param position: (x, y, z), metres
    :raises ValueError: if the quaternion is not four finite numbers with a non-zero norm
    """
    quat = tuple(float(v) for v in quaternion)
    pos = tuple(float(v) for v in position)
    norm = math.sqrt(sum(v * v for v in quat)) if len(quat) == 4 else 0.0
    if not (math.isfinite(norm) and norm > 1e-12) or len(pos) != 3 or not all(
            math.isfinite(v) for v in pos):
        raise ValueError(f'need a finite non-zero quaternion (x, y, z, w) and a position '
                         f'(x, y, z), got {quaternion!r}, {position!r}')
    x, y, z, w = (v / norm for v in quat)
    out = np.eye(4)
    out[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                   [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                   [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    out[:3, 3] = pos
    return out
