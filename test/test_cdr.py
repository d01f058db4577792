# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""CDR templates against rclpy's and rosbags' serializers, and over real DDS."""

from __future__ import annotations

import random
import time

from builtin_interfaces.msg import Time
from cycle_messages import node_messages
from geometry_msgs.msg import PoseStamped, WrenchStamped
from lwr4_fri_bridge.loop.ring import RingReader, RingWriter, StateRing
from lwr4_fri_bridge.ros.cdr import (JointStateTemplate, PoseStampedTemplate,
                                     WrenchStampedTemplate)
from lwr4_fri_bridge.ros.cycle_topics import CYCLE_TOPICS, CycleSerializer
import numpy as np
import pytest
import rclpy
from rclpy.serialization import deserialize_message, serialize_message
from ring_helpers import FRAME_ID, JOINT_NAMES, synthetic_snapshot
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState

RNG = random.Random(15)
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
FIELD_SETS = (('position', 'velocity', 'effort'), ('position',), ('effort',),
              ('velocity', 'effort'))
SPECIAL = (0.0, -0.0, 1e308, -1e-308, float('inf'), -float('inf'), 5e-324)


def _text(max_len: int = 17) -> str:
    return ''.join(RNG.choice('abcxyz_019é') for _ in range(RNG.randrange(max_len)))


def _value() -> float:
    return RNG.choice(SPECIAL) if RNG.random() < 0.1 else RNG.uniform(-1e3, 1e3)


def _stamp_ns() -> int:
    return RNG.randrange(2**31) * 1_000_000_000 + RNG.randrange(1_000_000_000)


def _stamp(stamp_ns: int) -> Time:
    return Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


def _same_as_rclpy(template, ours: bytes, msg) -> None:
    """Every byte but the padding rmw_fastrtps leaves uninitialised, and the same message."""
    reference = serialize_message(msg)
    assert len(ours) == template.size <= len(reference)
    padding = {i for cut in template.padding for i in cut}
    differ = [i for i in range(len(ours)) if i not in padding and ours[i] != reference[i]]
    assert differ == [], f'bytes {differ} differ from rclpy'
    assert all(ours[i] == 0 for i in padding)
    assert deserialize_message(ours, type(msg)) == msg


def _same_as_rosbags(ours: bytes, msgtype: str):
    """Byte-for-byte what rosbags serializes (it zeroes padding, adds nothing)."""
    decoded = TYPESTORE.deserialize_cdr(ours, msgtype)
    assert bytes(TYPESTORE.serialize_cdr(decoded, msgtype)) == ours
    return decoded


@pytest.mark.parametrize('fields', FIELD_SETS)
def test_joint_state_bytes_equal_rclpy_and_rosbags(fields):
    for _ in range(150):
        names = [_text() for _ in range(RNG.randrange(1, 9))]
        frame = _text()
        template = JointStateTemplate(names, fields, frame)
        for _ in range(3):  # the template is reused: nothing of the last message remains
            stamp = _stamp_ns()
            arrays = [[_value() for _ in names] for _ in fields]
            ours = template.serialize(stamp, *arrays)
            msg = JointState(name=names, **dict(zip(fields, arrays)))
            msg.header.stamp, msg.header.frame_id = _stamp(stamp), frame
            _same_as_rclpy(template, ours, msg)
            decoded = _same_as_rosbags(ours, 'sensor_msgs/msg/JointState')
            assert decoded.name == names and decoded.header.frame_id == frame
            assert decoded.header.stamp.sec * 1_000_000_000 + decoded.header.stamp.nanosec \
                == stamp
            for field, values in zip(fields, arrays):
                assert getattr(decoded, field).tolist() == values
            raw = template.serialize_raw(stamp, *(np.array(a).tobytes() for a in arrays))
            assert raw == ours


def test_pose_and_wrench_bytes_equal_rclpy_and_rosbags():
    for _ in range(300):
        frame, stamp = _text(30), _stamp_ns()
        position, orientation = [_value() for _ in range(3)], [_value() for _ in range(4)]
        ours = PoseStampedTemplate(frame).serialize(stamp, position, orientation)
        msg = PoseStamped()
        msg.header.stamp, msg.header.frame_id = _stamp(stamp), frame
        p, o = msg.pose.position, msg.pose.orientation
        p.x, p.y, p.z = position
        o.x, o.y, o.z, o.w = orientation
        _same_as_rclpy(PoseStampedTemplate(frame), ours, msg)
        decoded = _same_as_rosbags(ours, 'geometry_msgs/msg/PoseStamped')
        q = decoded.pose.orientation
        assert [q.x, q.y, q.z, q.w] == orientation and decoded.header.frame_id == frame

        force, torque = [_value() for _ in range(3)], [_value() for _ in range(3)]
        ours = WrenchStampedTemplate(frame).serialize(stamp, force, torque)
        msg = WrenchStamped()
        msg.header.stamp, msg.header.frame_id = _stamp(stamp), frame
        f, t = msg.wrench.force, msg.wrench.torque
        f.x, f.y, f.z = force
        t.x, t.y, t.z = torque
        _same_as_rclpy(WrenchStampedTemplate(frame), ours, msg)
        decoded = _same_as_rosbags(ours, 'geometry_msgs/msg/WrenchStamped')
        assert [decoded.wrench.torque.x, decoded.wrench.torque.y, decoded.wrench.torque.z] \
            == torque


def test_wrong_counts_are_refused():
    template = JointStateTemplate(JOINT_NAMES, ('position',))
    with pytest.raises(ValueError, match='7 values'):
        template.serialize(0, [1.0] * 6)
    with pytest.raises(ValueError, match='fills'):
        template.serialize(0, [1.0] * 7, [1.0] * 7)
    with pytest.raises(ValueError):
        template.serialize_raw(0, b'\0' * 48)
    with pytest.raises(ValueError, match='bad fields'):
        JointStateTemplate(JOINT_NAMES, ('torque',))


def test_each_cycle_topic_from_a_ring_record_is_the_message_the_node_builds():
    serializer = CycleSerializer(JOINT_NAMES, FRAME_ID)
    assert set(serializer.serializers) == {t.key for t in CYCLE_TOPICS}
    with StateRing(slots=64) as ring:
        writer, reader = RingWriter(ring.name), RingReader(ring.name)
        snaps = [synthetic_snapshot(n * 37) for n in range(1, 51)]
        for snap in snaps:
            writer.write(snap)
        records = reader.read()
        assert len(records) == len(snaps)
        for record, snap in zip(records, snaps):
            for key, msg in node_messages(snap, JOINT_NAMES, FRAME_ID).items():
                ours = serializer.serializers[key](record)
                assert len(ours) <= len(serialize_message(msg))
                assert deserialize_message(ours, type(msg)) == msg, key
        writer.close()
        reader.close()


def test_published_bytes_arrive_as_the_message_over_dds():
    rclpy.init()
    try:
        node = rclpy.create_node('cdr_test')
        received = []
        node.create_subscription(JointState, 'cdr_test_joints', received.append, 100)
        pub = node.create_publisher(JointState, 'cdr_test_joints', 100)
        template = JointStateTemplate(JOINT_NAMES, ('position', 'effort'), 'f')
        sent = []
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        for i in range(20):
            q, tau = [_value() for _ in range(7)], [_value() for _ in range(7)]
            stamp = _stamp_ns()
            pub.publish(template.serialize(stamp, q, tau))
            msg = JointState(name=JOINT_NAMES, position=q, effort=tau)
            msg.header.stamp, msg.header.frame_id = _stamp(stamp), 'f'
            sent.append(msg)
        while len(received) < len(sent) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        assert received == sent
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
