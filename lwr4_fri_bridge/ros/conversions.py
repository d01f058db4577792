# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Conversions between ROS 2 messages and the core's types (no rclpy, messages only).

Frames are :data:`~lwr4_fri_bridge.kinematics.frames.Frame12` tuples (3x4 row-major
``[R|p]``, the FRI layout); poses in messages are metres
and unit quaternions ``(x, y, z, w)``. FRI wrenches are ordered Fx, Fy, Fz, Tz, Ty, Tx and
are reordered here. Every ``*_from_msg`` function raises ``ValueError`` with a message
naming the bad field; nothing here spins or publishes.
"""

from __future__ import annotations

import math
from typing import Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, PoseStamped, WrenchStamped
from lwr4_fri_bridge.kinematics.frames import Frame12
from lwr4_fri_bridge.kinematics.pose import matrix_from_quaternion, quaternion_from_frame
from lwr4_fri_bridge.robot_types import N_JOINTS
import numpy as np
from sensor_msgs.msg import JointState


def time_from_ns(stamp_ns: int) -> Time:
    """Return a ``builtin_interfaces/Time`` for nanoseconds since the epoch."""
    return Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


def ns_from_time(stamp: Time) -> int:
    """Return nanoseconds since the epoch of a ``builtin_interfaces/Time``."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def fill_pose(pose: Pose, frame: Frame12) -> None:
    """Write a 12-float frame (metres) into a ``geometry_msgs/Pose``."""
    pose.position.x, pose.position.y, pose.position.z = frame[3], frame[7], frame[11]
    o = pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_frame(frame)


def fill_wrench(msg: WrenchStamped, fri_wrench: Sequence[float]) -> None:
    """Write an FRI wrench (Fx, Fy, Fz, Tz, Ty, Tx; N, Nm) into a WrenchStamped."""
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = fri_wrench[0], fri_wrench[1], fri_wrench[2]
    t.x, t.y, t.z = fri_wrench[5], fri_wrench[4], fri_wrench[3]


def matrix_from_pose(pose: Pose) -> np.ndarray:
    """
    Return the 4x4 transform of a ``geometry_msgs/Pose``.

    :raises ValueError: non-finite values or a zero quaternion
    """
    p, o = pose.position, pose.orientation
    return matrix_from_quaternion((o.x, o.y, o.z, o.w), (p.x, p.y, p.z))


def pose_stamped(frame: Frame12, frame_id: str, stamp_ns: int) -> PoseStamped:
    """Build a PoseStamped from a 12-float frame."""
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp = time_from_ns(stamp_ns)
    fill_pose(msg.pose, frame)
    return msg


def joint_vector_from_msg(values: Sequence[float], names: Sequence[str],
                          joint_names: Sequence[str], what: str) -> tuple[float, ...]:
    """
    Return seven values in FRI order from a JointState field, reordered by name if named.

    :param values: the message's positions or velocities
    :param names: the message's joint names (empty: values are in FRI order)
    :param joint_names: the configured joint names, FRI order
    :param what: field name for error messages
    :raises ValueError: wrong count, unknown or missing names, non-finite values
    """
    values = list(values)
    if names:
        if len(names) != len(values):
            raise ValueError(f'{what}: {len(names)} names but {len(values)} values')
        unknown = [n for n in names if n not in joint_names]
        if unknown:
            raise ValueError(f'{what}: unknown joint names {unknown}; expected '
                             f'{list(joint_names)}')
        if len(set(names)) != len(names) or len(names) != N_JOINTS:
            raise ValueError(f'{what}: need each of the {N_JOINTS} joints exactly once, '
                             f'got {list(names)}')
        by_name = dict(zip(names, values))
        values = [by_name[n] for n in joint_names]
    if len(values) != N_JOINTS:
        raise ValueError(f'{what}: need {N_JOINTS} values, got {len(values)}')
    out = tuple(float(v) for v in values)
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f'{what}: values must be finite, got {out}')
    return out


def new_joint_state(joint_names: Sequence[str]) -> JointState:
    """Return a JointState with the names set (reused for every publish)."""
    msg = JointState()
    msg.name = list(joint_names)
    return msg


def trajectory_from_msg(msg, joint_names: Sequence[str]
                        ) -> tuple[list, list | None, list | None]:
    """
    Return the points of a ``trajectory_msgs/JointTrajectory`` in FRI order, for the loop.

    :returns: ``(points, velocities, accelerations)``: ``(positions rad, time_from_start s)``
        per point; the velocities (rad/s) if every point has them, else None; the
        accelerations (rad/s^2) if every point has velocities and accelerations, else None
    :raises ValueError: a point's field of the wrong size, unknown names, non-finite values
    """
    names = list(msg.joint_names)
    points = [(joint_vector_from_msg(pt.positions, names, joint_names, f'points[{i}].positions'),
               ns_from_time(pt.time_from_start) * 1e-9) for i, pt in enumerate(msg.points)]
    derived = []
    for field in ('velocities', 'accelerations'):
        if not msg.points or not all(len(getattr(pt, field)) for pt in msg.points):
            derived.append(None)
            continue
        derived.append([joint_vector_from_msg(getattr(pt, field), names, joint_names,
                                              f'points[{i}].{field}')
                        for i, pt in enumerate(msg.points)])
    velocities, accelerations = derived
    return points, velocities, accelerations if velocities is not None else None
