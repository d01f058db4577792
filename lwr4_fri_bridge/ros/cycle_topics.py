# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's per-cycle topics and their CDR bytes, built straight from state-ring records.

:data:`CYCLE_TOPICS` is the one table of the seven topics published at the FRI rate (name as
the node creates it, ROS type, what fills it); :class:`CycleSerializer` turns one record of
the state ring (:mod:`lwr4_fri_bridge.loop.ring_record`) into each topic's serialized
message without building a message object. The node publishes those bytes, ``lwr4_record``
writes them into a bag, so both carry exactly the same messages. :func:`ring_metadata` is
what the node puts in its ring for readers: resolved topic names, joint names and the frame
of poses and wrenches.
"""

from __future__ import annotations

from dataclasses import dataclass
import struct
from typing import Callable, Sequence

from lwr4_fri_bridge.kinematics.pose import quaternion_from_frame
from lwr4_fri_bridge.loop.ring_record import OFFSETS
from lwr4_fri_bridge.ros.cdr import (JointStateTemplate, PoseStampedTemplate,
                                     WrenchStampedTemplate)

JOINT_STATE = 'sensor_msgs/msg/JointState'
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
WRENCH_STAMPED = 'geometry_msgs/msg/WrenchStamped'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
DIAGNOSTIC_STATUS = 'diagnostic_msgs/msg/DiagnosticStatus'


@dataclass(frozen=True)
class CycleTopic:
    """One topic published every cycle (every ``joint_states_decimation`` cycles)."""

    #: Stable key (metadata, bag summaries).
    key: str
    #: Name as the node creates it (``~/`` is the node's private namespace).
    name: str
    #: ROS type name.
    msgtype: str


CYCLE_TOPICS = (
    CycleTopic('joint_states', 'joint_states', JOINT_STATE),
    CycleTopic('commanded_joint_states', '~/commanded_joint_states', JOINT_STATE),
    CycleTopic('krc_commanded_joint_states', '~/krc_commanded_joint_states', JOINT_STATE),
    CycleTopic('tcp_pose', '~/tcp_pose', POSE_STAMPED),
    CycleTopic('krc_tcp_pose', '~/krc_tcp_pose', POSE_STAMPED),
    CycleTopic('external_wrench', '~/external_wrench', WRENCH_STAMPED),
    CycleTopic('external_joint_torques', '~/external_joint_torques', JOINT_STATE),
)
#: The low-rate topics a recording adds (key, name as the node creates it, type).
STATUS_TOPICS = (CycleTopic('diagnostics', '/diagnostics', DIAGNOSTIC_ARRAY),
                 CycleTopic('motion_status', '~/motion_status', DIAGNOSTIC_STATUS))

Serializer = Callable[[memoryview], bytes]
_STAMP = struct.Struct('<q')
_ROWS = struct.Struct('<12d')
_WRENCH = struct.Struct('<6d')


def resolve(name: str, node: str) -> str:
    """
    Return the absolute topic name of ``name`` for the node whose full name is ``node``.

    ``~/x`` is ``<node>/x``; a relative name lives in the node's namespace.
    """
    if name.startswith('/'):
        return name
    if name.startswith('~/'):
        return f'{node.rstrip("/")}/{name[2:]}'
    namespace = node.rsplit('/', 1)[0]
    return f'{namespace}/{name}'


def ring_metadata(node: str, joint_names: Sequence[str], frame_id: str,
                  topics: dict[str, str] | None = None) -> dict:
    """
    Return the metadata the node writes into its state ring for readers such as lwr4_record.

    :param node: the node's fully qualified name, e.g. ``/lwr4_fri_bridge``
    :param joint_names: joint names, FRI order
    :param frame_id: frame of the pose and wrench topics (``base_frame``)
    :param topics: resolved topic name per key (after remapping); missing keys are resolved
        from the default names
    """
    resolved = {t.key: resolve(t.name, node) for t in CYCLE_TOPICS + STATUS_TOPICS}
    resolved.update(topics or {})
    return {'node': node, 'joint_names': list(joint_names), 'frame_id': frame_id,
            'topics': resolved}


def _cut(field: str, count: int) -> slice:
    start = OFFSETS[field]
    return slice(start, start + 8 * count)


class CycleSerializer:
    """
    Serializes each per-cycle topic from one ring record (a ``memoryview`` of its payload).

    :param joint_names: the seven joint names, FRI order
    :param frame_id: frame of the pose and wrench messages
    """

    def __init__(self, joint_names: Sequence[str], frame_id: str) -> None:
        """Build one template per topic."""
        names = list(joint_names)
        self._full = JointStateTemplate(names, ('position', 'velocity', 'effort'))
        self._cmd = JointStateTemplate(names, ('position',))
        self._krc_cmd = JointStateTemplate(names, ('position',))
        self._torques = JointStateTemplate(names, ('effort',))
        self._tcp = PoseStampedTemplate(frame_id)
        self._krc_tcp = PoseStampedTemplate(frame_id)
        self._wrench = WrenchStampedTemplate(frame_id)
        n = len(names)
        self._q, self._qd, self._tau = _cut('q_msr', n), _cut('qd_est', n), _cut('tau_msr', n)
        self._q_cmd, self._q_krc = _cut('q_cmd', n), _cut('q_krc_cmd', n)
        self._tau_ext = _cut('tau_ext', n)
        self._stamp = OFFSETS['stamp_ns']
        self.serializers: dict[str, Serializer] = {
            'joint_states': self.joint_states,
            'commanded_joint_states': self.commanded_joint_states,
            'krc_commanded_joint_states': self.krc_commanded_joint_states,
            'tcp_pose': self.tcp_pose,
            'krc_tcp_pose': self.krc_tcp_pose,
            'external_wrench': self.external_wrench,
            'external_joint_torques': self.external_joint_torques,
        }

    def stamp_ns(self, record: memoryview) -> int:
        """Return the record's receipt stamp, ns since the epoch."""
        return _STAMP.unpack_from(record, self._stamp)[0]

    def joint_states(self, record: memoryview) -> bytes:
        """Return the measured positions, estimated velocities and measured torques."""
        return self._full.serialize_raw(self.stamp_ns(record), record[self._q],
                                        record[self._qd], record[self._tau])

    def commanded_joint_states(self, record: memoryview) -> bytes:
        """Return the positions exactly as sent to the KRC."""
        return self._cmd.serialize_raw(self.stamp_ns(record), record[self._q_cmd])

    def krc_commanded_joint_states(self, record: memoryview) -> bytes:
        """Return the KRC's own command ``cmdJntPos + cmdJntPosFriOffset``."""
        return self._krc_cmd.serialize_raw(self.stamp_ns(record), record[self._q_krc])

    def external_joint_torques(self, record: memoryview) -> bytes:
        """Return the estimated external joint torques (in ``effort``)."""
        return self._torques.serialize_raw(self.stamp_ns(record), record[self._tau_ext])

    def tcp_pose(self, record: memoryview) -> bytes:
        """Return the active tool's pose from our kinematics of the measured joints."""
        return _pose(self._tcp, self.stamp_ns(record), _ROWS.unpack_from(record,
                                                                         OFFSETS['tcp']))

    def krc_tcp_pose(self, record: memoryview) -> bytes:
        """Return the KRC's ``msrCartPos``."""
        return _pose(self._krc_tcp, self.stamp_ns(record),
                     _ROWS.unpack_from(record, OFFSETS['krc_tcp']))

    def external_wrench(self, record: memoryview) -> bytes:
        """Return ``estExtTcpFT``, reordered from FRI's Fx Fy Fz Tz Ty Tx."""
        fx, fy, fz, tz, ty, tx = _WRENCH.unpack_from(record, OFFSETS['ft_ext'])
        return self._wrench.serialize(self.stamp_ns(record), (fx, fy, fz), (tx, ty, tz))


def _pose(template: PoseStampedTemplate, stamp_ns: int, rows: Sequence[float]) -> bytes:
    return template.serialize(stamp_ns, (rows[3], rows[7], rows[11]),
                              quaternion_from_frame(rows))
