# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Kinematic chain of the KUKA LWR4+: DH table, forward kinematics, link frames, Jacobian.

Model (standard Denavit-Hartenberg, ``T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``, all
``a_i = 0``; joints in FRI order A1, A2, E1, A3, A4, A5, A6; radians and metres)::

    joint   d [m]   alpha [deg]
    A1      0.310   +90
    A2      0       -90
    E1      0.400   -90
    A3      0       +90
    A4      0.390   +90
    A5      0       -90
    A6      0.078     0

The zero pose is the arm straight up: flange at (0, 0, 1.178) m with the base orientation.
Frame ``i`` (1..7) is the frame after joint ``i``; frame 0 is the robot base, frame 7 the
flange. Joint ``i`` turns about the z axis of frame ``i - 1``. The shoulder centre S (origin of
frames 1 and 2), the elbow E (frames 3 and 4) and the wrist centre W (frames 5 and 6) are the
points the inverse kinematics works with.

Every function here runs a hand-unrolled chain on Python floats: a 1 kHz control loop calls
them once per cycle, and small numpy operations cost about a microsecond each. numpy appears
only to build the returned arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from lwr4_fri_bridge.kinematics.frames import (compose_frames, Frame12, matrix_from_frame,
                                               rigid_frame)
from lwr4_fri_bridge.robot_types import FloatArray, N_JOINTS
import numpy as np

#: Link offsets d_i of the DH table, metres.
DH_D = (0.310, 0.0, 0.400, 0.0, 0.390, 0.0, 0.078)
#: Twists alpha_i of the DH table, radians.
DH_ALPHA = tuple(math.radians(a) for a in (90.0, -90.0, -90.0, 90.0, 90.0, -90.0, 0.0))
#: Link lengths a_i of the DH table (all zero on the LWR4+), metres.
DH_A = (0.0,) * N_JOINTS

D_BS = DH_D[0]   # base to shoulder centre
D_SE = DH_D[2]   # shoulder centre to elbow (upper arm)
D_EW = DH_D[4]   # elbow to wrist centre (forearm)
D_WF = DH_D[6]   # wrist centre to flange


def joint_floats(q: Sequence[float] | FloatArray) -> tuple[float, ...]:
    """
    Return ``q`` as a tuple of seven finite Python floats.

    :param q: joint vector, FRI order, rad
    :raises ValueError: if ``q`` does not hold seven finite numbers
    """
    values = q.tolist() if isinstance(q, np.ndarray) else q
    try:
        floats = tuple(float(v) for v in values)
    except (TypeError, ValueError) as err:
        raise ValueError(f'joint vector must hold {N_JOINTS} numbers, got {q!r}') from err
    if len(floats) != N_JOINTS:
        raise ValueError(f'joint vector must hold {N_JOINTS} values, got {len(floats)}')
    total = sum(floats)
    if total - total != 0.0:  # NaN or infinity somewhere
        raise ValueError(f'joint vector must be finite, got {floats!r}')
    return floats


def _frames(q: tuple[float, ...]) -> list[Frame12]:
    """
    Return frames 1..7 as 12-float tuples (columns x, y, z, then origin p).

    Each step is ``X, Y <- Rz(theta) (X, Y)`` then the twist: alpha = +90 deg maps
    ``(Y, Z) <- (Z, -Y)``, alpha = -90 deg maps ``(Y, Z) <- (-Z, Y)``.
    """
    c, s = math.cos(q[0]), math.sin(q[0])
    # Frame 1 (alpha +90): X = (c, s, 0), Y = z0, Z = (s, -c, 0), p = S.
    x1 = (c, s, 0.0)
    y1 = (0.0, 0.0, 1.0)
    z1 = (s, -c, 0.0)
    p1 = (0.0, 0.0, D_BS)
    # Frame 2 (alpha -90, d = 0).
    c, s = math.cos(q[1]), math.sin(q[1])
    x2 = (c * x1[0] + s * y1[0], c * x1[1] + s * y1[1], c * x1[2] + s * y1[2])
    y2 = (-z1[0], -z1[1], -z1[2])
    z2 = (c * y1[0] - s * x1[0], c * y1[1] - s * x1[1], c * y1[2] - s * x1[2])
    p2 = p1
    # Frame 3 (alpha -90, d = upper arm along z2).
    c, s = math.cos(q[2]), math.sin(q[2])
    p3 = (p2[0] + D_SE * z2[0], p2[1] + D_SE * z2[1], p2[2] + D_SE * z2[2])
    x3 = (c * x2[0] + s * y2[0], c * x2[1] + s * y2[1], c * x2[2] + s * y2[2])
    y3 = (-z2[0], -z2[1], -z2[2])
    z3 = (c * y2[0] - s * x2[0], c * y2[1] - s * x2[1], c * y2[2] - s * x2[2])
    # Frame 4 (alpha +90, d = 0).
    c, s = math.cos(q[3]), math.sin(q[3])
    x4 = (c * x3[0] + s * y3[0], c * x3[1] + s * y3[1], c * x3[2] + s * y3[2])
    y4 = z3
    z4 = (s * x3[0] - c * y3[0], s * x3[1] - c * y3[1], s * x3[2] - c * y3[2])
    p4 = p3
    # Frame 5 (alpha +90, d = forearm along z4).
    c, s = math.cos(q[4]), math.sin(q[4])
    p5 = (p4[0] + D_EW * z4[0], p4[1] + D_EW * z4[1], p4[2] + D_EW * z4[2])
    x5 = (c * x4[0] + s * y4[0], c * x4[1] + s * y4[1], c * x4[2] + s * y4[2])
    y5 = z4
    z5 = (s * x4[0] - c * y4[0], s * x4[1] - c * y4[1], s * x4[2] - c * y4[2])
    # Frame 6 (alpha -90, d = 0).
    c, s = math.cos(q[5]), math.sin(q[5])
    x6 = (c * x5[0] + s * y5[0], c * x5[1] + s * y5[1], c * x5[2] + s * y5[2])
    y6 = (-z5[0], -z5[1], -z5[2])
    z6 = (c * y5[0] - s * x5[0], c * y5[1] - s * x5[1], c * y5[2] - s * x5[2])
    p6 = p5
    # Frame 7, the flange (alpha 0, d along z6).
    c, s = math.cos(q[6]), math.sin(q[6])
    p7 = (p6[0] + D_WF * z6[0], p6[1] + D_WF * z6[1], p6[2] + D_WF * z6[2])
    x7 = (c * x6[0] + s * y6[0], c * x6[1] + s * y6[1], c * x6[2] + s * y6[2])
    y7 = (c * y6[0] - s * x6[0], c * y6[1] - s * x6[1], c * y6[2] - s * x6[2])
    return [x1 + y1 + z1 + p1, x2 + y2 + z2 + p2, x3 + y3 + z3 + p3, x4 + y4 + z4 + p4,
            x5 + y5 + z5 + p5, x6 + y6 + z6 + p6, x7 + y7 + z6 + p7]


def flange_rows(q: tuple[float, ...]) -> Frame12:
    """
    Return the flange pose as 12 floats, the top three rows of the 4x4 matrix row-major.

    This is the scalar fast path behind :func:`forward_kinematics` (about 4 us in CPython).

    :param q: seven joint angles as Python floats, rad
    """
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c3, s3 = math.cos(q[2]), math.sin(q[2])
    c4, s4 = math.cos(q[3]), math.sin(q[3])
    # Frame 2 columns: X2 = c2 X1 + s2 Y1, Y2 = -Z1, Z2 = c2 Y1 - s2 X1 (X1, Y1, Z1 as in _frames).
    x2x, x2y, x2z = c2 * c1, c2 * s1, s2
    y2x, y2y = -s1, c1
    z2x, z2y, z2z = -s2 * c1, -s2 * s1, c2
    # Frame 3.
    x3x, x3y, x3z = c3 * x2x + s3 * y2x, c3 * x2y + s3 * y2y, c3 * x2z
    y3x, y3y, y3z = -z2x, -z2y, -z2z
    z3x, z3y, z3z = c3 * y2x - s3 * x2x, c3 * y2y - s3 * x2y, -s3 * x2z
    ex, ey, ez = D_SE * z2x, D_SE * z2y, D_BS + D_SE * z2z
    # Frame 4.
    x4x, x4y, x4z = c4 * x3x + s4 * y3x, c4 * x3y + s4 * y3y, c4 * x3z + s4 * y3z
    y4x, y4y, y4z = z3x, z3y, z3z
    z4x, z4y, z4z = s4 * x3x - c4 * y3x, s4 * x3y - c4 * y3y, s4 * x3z - c4 * y3z
    return _wrist_rows(q, x4x, x4y, x4z, y4x, y4y, y4z, z4x, z4y, z4z, ex, ey, ez)


def _wrist_rows(q: tuple[float, ...], x4x: float, x4y: float, x4z: float, y4x: float,
                y4y: float, y4z: float, z4x: float, z4y: float, z4z: float,
                ex: float, ey: float, ez: float) -> Frame12:
    """Continue :func:`flange_rows` from frame 4 (columns and the elbow point E)."""
    c5, s5 = math.cos(q[4]), math.sin(q[4])
    c6, s6 = math.cos(q[5]), math.sin(q[5])
    c7, s7 = math.cos(q[6]), math.sin(q[6])
    wx, wy, wz = ex + D_EW * z4x, ey + D_EW * z4y, ez + D_EW * z4z
    # Frame 5.
    x5x, x5y, x5z = c5 * x4x + s5 * y4x, c5 * x4y + s5 * y4y, c5 * x4z + s5 * y4z
    y5x, y5y, y5z = z4x, z4y, z4z
    z5x, z5y, z5z = s5 * x4x - c5 * y4x, s5 * x4y - c5 * y4y, s5 * x4z - c5 * y4z
    # Frame 6.
    x6x, x6y, x6z = c6 * x5x + s6 * y5x, c6 * x5y + s6 * y5y, c6 * x5z + s6 * y5z
    y6x, y6y, y6z = -z5x, -z5y, -z5z
    z6x, z6y, z6z = c6 * y5x - s6 * x5x, c6 * y5y - s6 * x5y, c6 * y5z - s6 * x5z
    # Flange.
    x7x, x7y, x7z = c7 * x6x + s7 * y6x, c7 * x6y + s7 * y6y, c7 * x6z + s7 * y6z
    y7x, y7y, y7z = c7 * y6x - s7 * x6x, c7 * y6y - s7 * x6y, c7 * y6z - s7 * x6z
    return (x7x, y7x, z6x, wx + D_WF * z6x, x7y, y7y, z6y, wy + D_WF * z6y,
            x7z, y7z, z6z, wz + D_WF * z6z)


def forward_kinematics(q: Sequence[float] | FloatArray,
                       tool: Sequence[Sequence[float]] | FloatArray | None = None) -> FloatArray:
    """
    Return the flange (or tool) pose in the robot base frame.

    :param q: joint vector, FRI order (A1, A2, E1, A3, A4, A5, A6), rad
    :param tool: 4x4 transform flange -> tool centre point, metres; None for the flange
    :return: 4x4 homogeneous transform base -> flange (or tool), metres
    :raises ValueError: if ``q`` or ``tool`` is malformed
    """
    rows = flange_rows(joint_floats(q))
    if tool is not None:
        rows = compose_frames(rows, rigid_frame(tool, 'tool'))
    return np.array(matrix_from_frame(rows))


def joint_frames(q: Sequence[float] | FloatArray) -> FloatArray:
    """
    Return every link frame of the chain in the base frame.

    Element ``i`` is frame ``i`` of the DH table: 0 is the base (identity), 1..6 the frames
    after A1 .. A5, and 7 the flange. Joint ``i + 1`` turns about the z axis of element ``i``.
    The origins of elements 1/2, 3/4 and 5/6 are the shoulder centre, the elbow and the
    wrist centre.

    :param q: joint vector, FRI order, rad
    :return: array of shape (8, 4, 4), metres
    :raises ValueError: if ``q`` is malformed
    """
    out = np.zeros((N_JOINTS + 1, 4, 4))
    out[:, 3, 3] = 1.0
    out[0, :3, :3] = np.eye(3)
    frames = np.array(_frames(joint_floats(q)))  # (7, 12): x, y, z columns, then p
    out[1:, :3, :3] = frames[:, :9].reshape(N_JOINTS, 3, 3).transpose(0, 2, 1)
    out[1:, :3, 3] = frames[:, 9:]
    return out


def link_frames(q: Sequence[float]) -> list[Frame12]:
    """
    Return the frames of links 1..7 in the base frame as 12 floats each.

    Each frame holds its x, y and z axes (unit vectors) and then its origin, metres, all in
    base coordinates: ``(xx, xy, xz, yx, yy, yz, zx, zy, zz, px, py, pz)``; this is not the
    row-major ``[R|p]`` layout of :data:`Frame12` poses but its column order, the cheapest
    for the Jacobian. Python floats: the scalar path for callers that run every cycle.

    :param q: seven joint angles as Python floats, rad
    """
    return _frames(q)


def jacobian_rows(frames: Sequence[Sequence[float]], point: tuple[float, float, float]
                  ) -> tuple[list[float], ...]:
    """
    Return the six rows of the geometric Jacobian of ``point`` from :func:`link_frames`.

    Rows are the linear velocity x, y, z of ``point`` (m/s per rad/s) and then the angular
    velocity x, y, z (rad/s per rad/s), base coordinates, seven joints each.

    :param frames: :func:`link_frames` of the joint angles
    :param point: the point whose velocity the rows map to, base coordinates, metres
    """
    px, py, pz = point
    lin_x, lin_y, lin_z = [], [], []
    ang_x, ang_y, ang_z = [], [], []
    zx, zy, zz, ox, oy, oz = 0.0, 0.0, 1.0, 0.0, 0.0, 0.0
    for f in frames:
        rx, ry, rz = px - ox, py - oy, pz - oz
        lin_x.append(zy * rz - zz * ry)
        lin_y.append(zz * rx - zx * rz)
        lin_z.append(zx * ry - zy * rx)
        ang_x.append(zx)
        ang_y.append(zy)
        ang_z.append(zz)
        zx, zy, zz, ox, oy, oz = f[6], f[7], f[8], f[9], f[10], f[11]
    return lin_x, lin_y, lin_z, ang_x, ang_y, ang_z


def jacobian(q: Sequence[float] | FloatArray,
             tool: Sequence[Sequence[float]] | FloatArray | None = None) -> FloatArray:
    """
    Return the geometric Jacobian of the flange (or tool centre point) in the base frame.

    Column ``i`` maps the speed of joint ``i`` to the twist of the flange: rows 0-2 are the
    linear velocity of the flange (or tool) origin, m/s per rad/s, and rows 3-5 the angular
    velocity, rad/s per rad/s, both in base coordinates.

    :param q: joint vector, FRI order, rad
    :param tool: 4x4 transform flange -> tool centre point, metres; None for the flange
    :return: array of shape (6, 7)
    :raises ValueError: if ``q`` or ``tool`` is malformed
    """
    frames = _frames(joint_floats(q))
    f7 = frames[6]
    px, py, pz = f7[9], f7[10], f7[11]
    if tool is not None:
        t = rigid_frame(tool, 'tool')
        tx, ty, tz = t[3], t[7], t[11]
        # The tool origin in base coordinates: p7 + R7 t (R7 columns are x7, y7, z7).
        px += f7[0] * tx + f7[3] * ty + f7[6] * tz
        py += f7[1] * tx + f7[4] * ty + f7[7] * tz
        pz += f7[2] * tx + f7[5] * ty + f7[8] * tz
    return np.array(jacobian_rows(frames, (px, py, pz)))
