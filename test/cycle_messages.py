# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Test helper: the per-cycle messages as rclpy builds them from a Snapshot, field by field."""

from __future__ import annotations

from typing import Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from lwr4_fri_bridge.loop.messages import Snapshot
from lwr4_fri_bridge.ros.conversions import fill_pose, fill_wrench, new_joint_state


def node_messages(snap: Snapshot, joint_names: Sequence[str], frame_id: str) -> dict:
    """Return each per-cycle topic's message (by key) built the rclpy way, as the node once did."""
    stamp = Time(sec=snap.stamp_ns // 1_000_000_000, nanosec=snap.stamp_ns % 1_000_000_000)
    msgs = {}
    for key, fields in (('joint_states', {'position': snap.q_msr, 'velocity': snap.qd_est,
                                          'effort': snap.tau_msr}),
                        ('commanded_joint_states', {'position': snap.q_cmd}),
                        ('krc_commanded_joint_states', {'position': snap.q_krc_cmd}),
                        ('external_joint_torques', {'effort': snap.tau_ext})):
        msg = new_joint_state(list(joint_names))
        msg.header.stamp = stamp
        for name, values in fields.items():
            setattr(msg, name, values)
        msgs[key] = msg
    for key, rows in (('tcp_pose', snap.tcp), ('krc_tcp_pose', snap.krc_tcp)):
        msg = PoseStamped()
        msg.header.stamp, msg.header.frame_id = stamp, frame_id
        fill_pose(msg.pose, rows)
        msgs[key] = msg
    msg = WrenchStamped()
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    fill_wrench(msg, snap.ft_ext)
    msgs['external_wrench'] = msg
    return msgs
