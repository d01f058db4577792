# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""lwr4_record: every ring record of a 1 kHz writer process back from the bag, nothing lost."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from lwr4_fri_bridge.loop.ring import StateRing
from lwr4_fri_bridge.ros.cycle_topics import CYCLE_TOPICS, ring_metadata
from process_helpers import pause
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ring_helpers import FRAME_ID, JOINT_NAMES, synthetic_snapshot, WriterProcess
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
import yaml

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
NODE = '/rec_test/lwr4_fri_bridge'
RECORD = [sys.executable, '-m', 'lwr4_fri_bridge.ros.recorder']


class FakeBridge:
    """A node with the bridge's name, ring parameter and status topics (spun in a thread)."""

    def __init__(self, ring_name: str, topics: dict) -> None:
        rclpy.init()
        self.node = rclpy.create_node('lwr4_fri_bridge', namespace='/rec_test',
                                      parameter_overrides=[
                                          Parameter('state_ring', value=ring_name)],
                                      automatically_declare_parameters_from_overrides=True)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.status = self.node.create_publisher(DiagnosticStatus, topics['motion_status'],
                                                 latched)
        self.diagnostics = self.node.create_publisher(DiagnosticArray, topics['diagnostics'],
                                                      10)
        self.diag_sent = 0
        self.node.create_timer(0.1, self._publish_diagnostics)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _publish_diagnostics(self) -> None:
        array = DiagnosticArray(status=[DiagnosticStatus(name='rec test', message='fine')])
        self.diagnostics.publish(array)
        self.diag_sent += 1

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown()


class Rig:
    """A ring with its writer process, the fake bridge node and the recorders started."""

    def __init__(self, slots: int) -> None:
        self.metadata = ring_metadata(NODE, JOINT_NAMES, FRAME_ID)
        self.topics = self.metadata['topics']
        self.ring = StateRing(slots=slots, metadata=self.metadata)
        self.bridge = FakeBridge(self.ring.name, self.topics)
        self.writer = WriterProcess(self.ring.name)
        self._recorders: list[subprocess.Popen] = []

    def start_recorder(self, *args: str) -> subprocess.Popen:
        """Start lwr4_record and wait until it records."""
        proc = subprocess.Popen(RECORD + list(args), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True,
                                env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
        self._recorders.append(proc)
        line = proc.stdout.readline()
        assert 'recording ring' in line, line + proc.stderr.read()
        return proc

    def close(self) -> None:
        for proc in self._recorders:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        self.writer.close()
        self.bridge.close()
        self.ring.close()


@pytest.fixture
def rig(request):
    made = Rig(getattr(request, 'param', 4096))
    yield made
    made.close()


def _read_bag(path) -> tuple[dict, dict, dict]:
    """Return topic -> [(log time, decoded message)], topic -> type, the custom data."""
    messages: dict[str, list] = {}
    with Reader(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, log_ns, data in reader.messages():
            messages.setdefault(conn.topic, []).append(
                (log_ns, TYPESTORE.deserialize_cdr(data, conn.msgtype)))
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 8 and meta['storage_identifier'] == 'mcap'
    return messages, types, meta['custom_data']


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _check_cycle(messages: dict, topics: dict, numbers: range) -> None:
    """Every per-cycle topic holds exactly the records ``numbers``, values as written."""
    for topic in CYCLE_TOPICS:
        got = messages[topics[topic.key]]
        assert len(got) == len(numbers), topic.key
        for (log_ns, msg), n in zip(got, numbers):
            snap = synthetic_snapshot(n)
            assert log_ns == _stamp_ns(msg) == snap.stamp_ns
            if topic.key == 'joint_states':
                assert msg.name == JOINT_NAMES and msg.header.frame_id == ''
                assert msg.position.tolist() == list(snap.q_msr)
                assert msg.velocity.tolist() == list(snap.qd_est)
                assert msg.effort.tolist() == list(snap.tau_msr)
            elif topic.key == 'commanded_joint_states':
                assert msg.position.tolist() == list(snap.q_cmd) and len(msg.effort) == 0
            elif topic.key == 'external_joint_torques':
                assert msg.effort.tolist() == list(snap.tau_ext) and len(msg.position) == 0
            elif topic.key == 'tcp_pose':
                p, q = msg.pose.position, msg.pose.orientation
                assert (p.x, p.y, p.z) == (snap.tcp[3], snap.tcp[7], snap.tcp[11])
                half = -n * 1e-3 / 2  # synthetic tcp: rotation of -n ms about z
                assert q.z == pytest.approx(math.sin(half)) and q.w == pytest.approx(
                    math.cos(half)) and msg.header.frame_id == FRAME_ID
            elif topic.key == 'external_wrench':
                w = msg.wrench
                assert (w.force.x, w.force.z, w.torque.x, w.torque.z) == (
                    snap.ft_ext[0], snap.ft_ext[2], snap.ft_ext[5], snap.ft_ext[3])


def test_every_cycle_of_a_1khz_writer_comes_back_from_the_bag(rig, tmp_path):
    topics = rig.topics
    rig.bridge.status.publish(DiagnosticStatus(name='lwr4_fri_bridge: motion',
                                               values=[KeyValue(key='state', value='monitor')]))
    rig.writer.command('write 5 0')  # before the recording: not in the bag
    recorder = rig.start_recorder('-o', str(tmp_path / 'bag'), '--ring', rig.ring.name)
    assert rig.writer.command('write 3000 0.001') == 3005
    recorder.send_signal(signal.SIGINT)
    out, err = recorder.communicate(timeout=60)
    assert recorder.returncode == 0, err
    assert '3000 cycles (records 6..3005), 0 lost (0 torn)' in out
    messages, types, custom = _read_bag(tmp_path / 'bag')
    _check_cycle(messages, topics, range(6, 3006))
    assert types[topics['joint_states']] == 'sensor_msgs/msg/JointState'
    assert types[topics['tcp_pose']] == 'geometry_msgs/msg/PoseStamped'
    assert types[topics['external_wrench']] == 'geometry_msgs/msg/WrenchStamped'
    assert topics['joint_states'] == '/rec_test/joint_states'
    assert topics['tcp_pose'] == '/rec_test/lwr4_fri_bridge/tcp_pose'
    assert custom['lwr4_fri_bridge.ring_lost'] == '0'
    assert custom['lwr4_fri_bridge.ring_records'] == '3000'
    [(_, status)] = messages[topics['motion_status']]  # latched: published before the start
    assert status.name == 'lwr4_fri_bridge: motion' and status.values[0].value == 'monitor'
    diagnostics = [m for _, m in messages['/diagnostics'] if m.status[0].name == 'rec test']
    assert diagnostics and types['/diagnostics'] == 'diagnostic_msgs/msg/DiagnosticArray'


def test_the_ring_is_found_through_the_node_and_the_duration_ends_the_recording(rig,
                                                                                tmp_path):
    recorder = rig.start_recorder('-o', str(tmp_path / 'bag'), '--node', NODE,
                                  '--duration-s', '3')
    assert rig.writer.command('write 200 0.001') == 200
    out, err = recorder.communicate(timeout=60)
    assert recorder.returncode == 0, err
    assert '200 cycles (records 1..200), 0 lost' in out
    messages, _, custom = _read_bag(tmp_path / 'bag')
    _check_cycle(messages, rig.topics, range(1, 201))
    assert custom['lwr4_fri_bridge.ring_lost'] == '0'


@pytest.mark.parametrize('rig', [16], indirect=True)
def test_cycles_a_stalled_recorder_missed_are_counted_in_the_bag(rig, tmp_path):
    recorder = rig.start_recorder('-o', str(tmp_path / 'bag'), '--ring', rig.ring.name)
    pause(recorder.pid)
    assert rig.writer.command('write 100 0') == 100
    recorder.send_signal(signal.SIGCONT)
    recorder.send_signal(signal.SIGINT)
    out, err = recorder.communicate(timeout=60)
    assert recorder.returncode == 0, err
    assert '16 cycles (records 85..100), 84 lost (0 torn)' in out
    assert 'WARNING: 84 cycles were lost' in err
    messages, _, custom = _read_bag(tmp_path / 'bag')
    _check_cycle(messages, rig.topics, range(85, 101))
    assert custom['lwr4_fri_bridge.ring_lost'] == '84'


def test_a_missing_ring_or_node_is_reported(tmp_path):
    missing = subprocess.run(RECORD + ['-o', str(tmp_path / 'a'), '--ring',
                                       'lwr4_fri_state.0.0'],
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode == 2 and 'is the node running' in missing.stderr
    silent = subprocess.run(RECORD + ['-o', str(tmp_path / 'b'), '--node', '/nobody_here',
                                      '--timeout-s', '0.5'],
                            capture_output=True, text=True, timeout=60)
    assert silent.returncode == 2 and 'does not answer' in silent.stderr
    assert not (tmp_path / 'a').exists() and not (tmp_path / 'b').exists()
