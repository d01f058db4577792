# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
ROS processes the node benchmark runs beside the driver: a cheap subscriber and a ROS load.

``subscriber``: raw subscriptions to the given topics, taken every 5 ms without an
executor (a listener that costs almost nothing, so that what is measured is the driver);
on SIGINT it writes the header stamp of every message it got, per topic, as JSON.

``load``: a stand-in for the ROS traffic of a node like ours: 7 topics of JointState size
(7 names, 3 x 7 values), each published at ``--rate-hz`` with ``publish(bytes)`` and
taken back by raw subscriptions in the same process; on SIGINT it writes what it sent and
got. It is the load under which the echo floor is measured, the fair baseline for the node
with subscribers on its seven per-cycle topics.

Both print ``ready`` once every subscription has a publisher.
Usage: ``python ros_peers.py subscriber OUT TOPIC=TYPE...`` or ``ros_peers.py load OUT``.
"""

from __future__ import annotations

import json
import signal
import sys
import time

from geometry_msgs.msg import PoseStamped, WrenchStamped
from lwr4_fri_bridge.ros.cdr import JointStateTemplate
import rclpy
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

TYPES = {'sensor_msgs/msg/JointState': JointState, 'geometry_msgs/msg/PoseStamped': PoseStamped,
         'geometry_msgs/msg/WrenchStamped': WrenchStamped}
TAKE_EVERY_S = 0.005
LOAD_TOPICS = tuple(f'/bench_load/joints_{k}' for k in range(7))
_RUNNING = [True]


def _stamp_ns(data: bytes) -> int:
    """Return the header stamp of a serialized stamped message (CDR little-endian), ns."""
    return (int.from_bytes(data[4:8], 'little', signed=True) * 1_000_000_000
            + int.from_bytes(data[8:12], 'little'))


def _subscribe(node, topics: dict[str, type]) -> list:
    qos = QoSProfile(depth=1000)
    return [node.create_subscription(t, name, lambda _: None, qos, raw=True)
            for name, t in topics.items()]


def _take_all(subs, stamps: dict[str, list[int]]) -> None:
    for sub in subs:
        out = stamps[sub.topic_name]
        while True:
            taken = sub.handle.take_message(sub.msg_type, True)
            if taken is None:
                break
            out.append(_stamp_ns(taken[0]))


def _wait_matched(subs, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not all(s.get_publisher_count() for s in subs):
        time.sleep(0.01)
    print('ready', flush=True)


def subscriber(out: str, specs: list[str]) -> None:
    """Take every message of the topics until SIGINT; write their stamps."""
    node = rclpy.create_node('bench_subscriber')
    topics = {name: TYPES[kind] for name, kind in (spec.split('=') for spec in specs)}
    subs = _subscribe(node, topics)
    stamps: dict[str, list[int]] = {s.topic_name: [] for s in subs}
    _wait_matched(subs)
    while _RUNNING[0]:
        _take_all(subs, stamps)
        time.sleep(TAKE_EVERY_S)
    _take_all(subs, stamps)
    with open(out, 'w', encoding='utf-8') as f:
        json.dump(stamps, f)
    node.destroy_node()


def load(out: str, rate_hz: float) -> None:
    """Publish and take back 7 JointState-sized topics at ``rate_hz`` until SIGINT."""
    node = rclpy.create_node('bench_load')
    pubs = [node.create_publisher(JointState, name, QoSProfile(depth=100))
            for name in LOAD_TOPICS]
    subs = _subscribe(node, {name: JointState for name in LOAD_TOPICS})
    stamps: dict[str, list[int]] = {s.topic_name: [] for s in subs}
    template = JointStateTemplate([f'joint_{i}' for i in range(7)])
    values = [0.1 * i for i in range(7)]
    _wait_matched(subs)
    period, sent = 1.0 / rate_hz, 0
    start = time.perf_counter()
    while _RUNNING[0]:
        data = template.serialize(time.time_ns(), values, values, values)
        for pub in pubs:
            pub.publish(data)
        sent += 1
        if sent % max(1, round(TAKE_EVERY_S * rate_hz)) == 0:
            _take_all(subs, stamps)
        delay = start + sent * period - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
    _take_all(subs, stamps)
    with open(out, 'w', encoding='utf-8') as f:
        json.dump({'sent_per_topic': sent,
                   'received': {k: len(v) for k, v in stamps.items()}}, f)
    node.destroy_node()


def main() -> None:
    """Run one role until SIGINT or SIGTERM."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: _RUNNING.__setitem__(0, False))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    role, out = sys.argv[1], sys.argv[2]
    try:
        if role == 'subscriber':
            subscriber(out, sys.argv[3:])
        else:
            load(out, float(sys.argv[3]) if len(sys.argv) > 3 else 1000.0)
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
