# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's per-cycle path end to end: every cycle in the ring reaches the topics and bags.

A real node and simulator (separate processes, 4 ms FRI cycle as in test_node.py) and a
client in this process with raw subscriptions. The client reads the node's state ring
itself (its name from the node's ``state_ring`` parameter): what arrived is compared with
what the loop wrote, record by record.
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from cycle_messages import node_messages
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from lwr4_fri_bridge.loop.ring import RingReader
from lwr4_fri_bridge.loop.ring_record import decode
from lwr4_fri_bridge.ros.cycle_topics import (CYCLE_TOPICS, CycleSerializer, JOINT_STATE,
                                              POSE_STAMPED, resolve)
from node_helpers import free_port, spin_until, stop_processes
from process_helpers import pause
import pytest
from rcl_interfaces.srv import GetParameters, SetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState
from sim_helpers import sim_command
from std_srvs.srv import SetBool
import yaml

CYCLE_MS = 4
NAMES = ['lwr_a1_joint', 'lwr_a2_joint', 'lwr_e1_joint', 'lwr_a3_joint', 'lwr_a4_joint',
         'lwr_a5_joint', 'lwr_a6_joint']
FRAME = 'lwr_base_link'
TYPES = {JOINT_STATE: JointState, POSE_STAMPED: PoseStamped,
         'geometry_msgs/msg/WrenchStamped': WrenchStamped}
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))


class Rig:
    """Node + simulator processes and a client node that subscribes raw."""

    def __init__(self, namespace: str, *params: str, topics=CYCLE_TOPICS) -> None:
        port = free_port()
        self.node_name = f'{namespace}/lwr4_fri_bridge'
        args = [f'{p}' for param in ('fri_port:=' + str(port), 'bind_address:=127.0.0.1',
                                     *params) for p in ('-p', param)]
        self.node_proc = subprocess.Popen(
            [sys.executable, '-m', 'lwr4_fri_bridge.ros.node', '--ros-args',
             '-r', f'__ns:={namespace}', *args], env=ENV)
        self.sim = subprocess.Popen(sim_command(port, CYCLE_MS), env=ENV)
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node('cycles_client', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[bytes]] = {t.key: [] for t in topics}
        self.diagnostics: list[DiagnosticArray] = []
        self.subscriptions = {}
        for topic in topics:
            self.subscriptions[topic.key] = self.node.create_subscription(
                TYPES[topic.msgtype], resolve(topic.name, self.node_name),
                self.received[topic.key].append, QoSProfile(depth=1000), raw=True)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      10)
        assert self.spin_until(lambda: all(self.received.values()), 30.0), 'no topics'
        self.ring = self.parameter('state_ring').string_value
        assert self.ring.startswith('lwr4_fri_state.'), self.ring

    def _on_diagnostics(self, array: DiagnosticArray) -> None:
        if array.status and array.status[0].name.startswith(self.node_name.lstrip('/')):
            self.diagnostics.append(array)

    def publishing(self) -> tuple[DiagnosticStatus, dict[str, str]]:
        """Return the last ``publishing`` status and its values."""
        status = self.diagnostics[-1].status[1]
        assert status.name.endswith('lwr4_fri_bridge: publishing'), status.name
        return status, {kv.key: kv.value for kv in status.values}

    def spin_until(self, predicate, timeout_s: float) -> bool:
        return spin_until(self.executor, predicate, timeout_s)

    def call(self, srv_type, name: str, request):
        client = self.node.create_client(srv_type, f'{self.node_name}/{name}')
        assert client.wait_for_service(timeout_sec=10.0), name
        future = client.call_async(request)
        assert self.spin_until(future.done, 30.0), f'{name} did not answer'
        return future.result()

    def parameter(self, name: str):
        return self.call(GetParameters, 'get_parameters',
                         GetParameters.Request(names=[name])).values[0]

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        stop_processes((self.node_proc, self.sim))


@pytest.fixture(scope='module')
def rig():
    made = Rig('/cycles')
    yield made
    made.close()


def _ring_records(ring: str) -> dict[int, tuple[int, bytes]]:
    """Return stamp -> (record number, payload) of every record still in the ring."""
    reader = RingReader(ring, from_oldest=True)
    try:
        out = {}
        for record in reader.read():
            snap = decode(record)
            out[snap.stamp_ns] = (int.from_bytes(record[:8], 'little'), bytes(record))
        return out
    finally:
        reader.close()


def test_every_cycle_reaches_every_topic_as_the_messages_rclpy_builds(rig):
    """
    600 cycles at 4 ms: each topic got each record in order, the bytes of our templates.

    The client takes what arrives until it has 600 of each (a loaded machine slows this
    process down, not the node: the subscriptions queue 4 s), well within the ring's 16 s.
    """
    for messages in rig.received.values():
        messages.clear()
    assert rig.spin_until(lambda: min(map(len, rig.received.values())) >= 600, 30.0), {
        key: len(got) for key, got in rig.received.items()}
    records = _ring_records(rig.ring)
    serializer = CycleSerializer(NAMES, FRAME)
    for topic in CYCLE_TOPICS:
        got = rig.received[topic.key]
        msgtype = TYPES[topic.msgtype]
        stamps = [_stamp(deserialize_message(data, msgtype)) for data in got]
        numbers = [records[s][0] for s in stamps]
        assert len(numbers) >= 600, topic.key
        assert numbers == list(range(numbers[0], numbers[0] + len(numbers))), topic.key
        for data, stamp in zip(got, stamps):
            record = memoryview(records[stamp][1])
            assert data == serializer.serializers[topic.key](record), topic.key
            expected = node_messages(decode(record), NAMES, FRAME)[topic.key]
            assert deserialize_message(data, msgtype) == expected, topic.key


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_cycles_lost_between_the_loop_and_the_publisher_are_counted(tmp_path):
    """
    A node stalled longer than its ring counts every cycle it lost, and says so.

    16 slots hold 64 ms at 4 ms; the node is stopped for 0.5 s while its loop process
    goes on. Afterwards every record the loop wrote was either published, passed over
    (nobody subscribed yet) or counted lost, and the subscriber got every published one.
    """
    stalled = Rig('/stalled', 'state_ring_slots:=16', topics=CYCLE_TOPICS[:1])
    try:
        pause(stalled.node_proc.pid)
        time.sleep(0.5)
        os.kill(stalled.node_proc.pid, signal.SIGCONT)
        stalled.spin_until(lambda: False, 0.5)
        pause(stalled.sim.pid)  # no more cycles
        head = _wait_for_head(stalled.ring)
        stalled.diagnostics.clear()
        assert stalled.spin_until(lambda: len(stalled.diagnostics) >= 2, 5.0)
        status, values = stalled.publishing()
        lost, read = int(values['cycles lost in the hand-off']), int(values['cycles read'])
        assert lost > 0.3 / (CYCLE_MS * 1e-3), values
        assert status.level == DiagnosticStatus.WARN
        assert f'{lost} cycles lost between the loop and the publisher' in status.message
        assert read + int(values['cycles with no subscriber']) + lost == head
        assert int(values['published joint_states']) == read
        assert len(stalled.received['joint_states']) == read
        assert int(values['publish failures']) == 0
    finally:
        stalled.close()


def _wait_for_head(ring: str) -> int:
    """Return the ring's head once it stays put (the simulator stopped)."""
    reader = RingReader(ring)
    try:
        head = reader.head
        while True:
            time.sleep(0.1)
            if reader.head == head:
                return head
            head = reader.head
    finally:
        reader.close()


def _check_bag(path: Path) -> tuple[int, dict]:
    """Every cycle topic holds the same, gap-free cycles; return their count and topics."""
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    custom = meta['custom_data']
    assert custom['lwr4_fri_bridge.ring_lost'] == '0'
    first, last = int(custom['lwr4_fri_bridge.first_record']), int(
        custom['lwr4_fri_bridge.last_record'])
    count = int(custom['lwr4_fri_bridge.ring_records'])
    assert count == last - first + 1 > 0
    stamps: dict[str, list[int]] = {}
    with Reader(path) as reader:
        for conn, log_ns, _ in reader.messages():
            stamps.setdefault(conn.topic, []).append(log_ns)
    for topic in CYCLE_TOPICS:
        got = stamps.pop(resolve(topic.name, '/cycles/lwr4_fri_bridge'))
        assert len(got) == count and got == sorted(got), topic.key
    return count, stamps


def test_lwr4_record_of_the_node_reads_back_every_cycle(rig, tmp_path):
    """lwr4_record --node: 3 s, every cycle of every topic in the bag, plus the status."""
    result = subprocess.run(
        [sys.executable, '-m', 'lwr4_fri_bridge.ros.recorder', '-o', str(tmp_path / 'bag'),
         '--node', rig.node_name, '--duration-s', '3'],
        capture_output=True, text=True, timeout=120, env=ENV)
    assert result.returncode == 0, result.stderr
    count, others = _check_bag(tmp_path / 'bag')
    assert count > 0.8 * 3.0 / (CYCLE_MS * 1e-3), count
    assert others['/diagnostics'] and others['/cycles/lwr4_fri_bridge/motion_status']


def test_the_record_service_writes_the_same_bag(rig, tmp_path):
    """~/record true/false: a bag in record_directory; refusals say why."""
    assert rig.call(SetBool, 'record', SetBool.Request(data=False)).message == 'not recording'
    result = rig.call(SetParameters, 'set_parameters', SetParameters.Request(parameters=[
        Parameter('record_directory', value=str(tmp_path)).to_parameter_msg()]))
    assert result.results[0].successful
    started = rig.call(SetBool, 'record', SetBool.Request(data=True))
    assert started.success and started.message.startswith(f'recording into {tmp_path}/lwr4_')
    again = rig.call(SetBool, 'record', SetBool.Request(data=True))
    assert not again.success and 'already recording' in again.message
    rig.diagnostics.clear()
    rig.spin_until(lambda: len(rig.diagnostics) >= 2, 5.0)
    _, values = rig.publishing()
    path = Path(started.message.split(' into ', 1)[1])
    assert values['recording'] == str(path) and int(values['recorded cycles']) > 0
    stopped = rig.call(SetBool, 'record', SetBool.Request(data=False))
    assert stopped.success and ' 0 lost (0 torn)' in stopped.message, stopped.message
    count, others = _check_bag(path)
    assert f'{count} cycles' in stopped.message
    assert len(others['/diagnostics']) >= 2
    assert others['/cycles/lwr4_fri_bridge/motion_status']
    rig.spin_until(lambda: len(rig.diagnostics) >= 4, 5.0)
    _, values = rig.publishing()
    assert values['recording'] == '' and values['last recording'] == str(path)


def test_nothing_is_published_without_a_subscriber():
    """No subscriber: cycles are passed over, none published, none lost."""
    quiet = Rig('/quiet', topics=CYCLE_TOPICS[:1])
    try:
        quiet.node.destroy_subscription(quiet.subscriptions['joint_states'])
        time.sleep(1.0)
        quiet.diagnostics.clear()
        assert quiet.spin_until(lambda: len(quiet.diagnostics) >= 2, 5.0)
        first = quiet.publishing()[1]
        assert quiet.spin_until(lambda: len(quiet.diagnostics) >= 3, 5.0)
        status, values = quiet.publishing()
        assert status.message == 'no subscriber: nothing published', values
        assert values['subscribed topics'] == ''
        assert values['published joint_states'] == first['published joint_states']
        assert int(values['cycles with no subscriber']) > int(first['cycles with no subscriber'])
        assert values['cycles lost in the hand-off'] == '0'
    finally:
        quiet.close()
