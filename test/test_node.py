# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The ROS 2 node end to end: real rclpy, the node and the simulator as separate processes."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped
from lwr4_fri_bridge.kinematics import forward_kinematics
from lwr4_fri_bridge.kinematics.pose import (kuka_from_matrix, matrix_from_kuka,
                                             quaternion_from_matrix)
from lwr4_fri_bridge.ros.conversions import matrix_from_pose, ns_from_time, time_from_ns
from nav_msgs.srv import GetPlan
from node_helpers import free_port, spin_until, stop_processes
import numpy as np
from process_helpers import pause
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
import rclpy
from rclpy._rclpy_pybind11 import NodeNameNonExistentError
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from sim_helpers import sim_command
from sim_process import SimProcess
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

CYCLE_MS = 4  # see test_control_loop.py for why not 1 ms
BRIDGE = '/lwr4_fri_bridge'
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
INTERFACE_DOC = Path(__file__).resolve().parent.parent / 'msg_docs' / 'ros_interface.md'
NAMES = ['lwr_a1_joint', 'lwr_a2_joint', 'lwr_e1_joint', 'lwr_a3_joint', 'lwr_a4_joint',
         'lwr_a5_joint', 'lwr_a6_joint']


class Bridge:
    """The simulator and the bridge node as processes, plus a client node in this process."""

    def __init__(self, sim_args: tuple[str, ...] = (), namespace: str = '',
                 node_log: Path | None = None, pushable: bool = False) -> None:
        """
        Start both processes and the client; wait for the first joint_states.

        :param node_log: write the node's stderr (its log) to this file
        :param pushable: run the simulator as a ``sim_process.SimProcess`` (``self.pusher``:
            the test sets the external load when it wants; ``sim_args`` are not used)
        """
        port = free_port()
        env = dict(os.environ)
        remap = ['-r', f'__ns:={namespace}'] if namespace else []
        self.node_proc = subprocess.Popen(
            [sys.executable, '-m', 'lwr4_fri_bridge.ros.node', '--ros-args', *remap,
             '-p', f'fri_port:={port}', '-p', 'bind_address:=127.0.0.1'], env=env,
            stderr=node_log.open('w') if node_log else None)
        bridge = f'{namespace}{BRIDGE}'
        self.bridge = bridge
        if pushable:
            self.pusher = SimProcess(port, CYCLE_MS)
            self.sim = self.pusher.process
        else:
            self.sim = subprocess.Popen(sim_command(port, CYCLE_MS, *sim_args), env=env)
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node('test_client', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.joint_states: list[JointState] = []
        self.raw_joint_states: list[tuple[int, bytes]] = []
        self.commanded: JointState | None = None
        self.tcp: PoseStamped | None = None
        self.status: dict[str, str] = {}
        self.diagnostics: list[DiagnosticArray] = []
        n = self.node
        # 4 s of cycles queued: a stalled test process must not drop any.
        n.create_subscription(JointState, f'{namespace}/joint_states', self._on_js, 1000)
        n.create_subscription(JointState, f'{namespace}/joint_states', self._on_raw, 1000,
                              raw=True)
        n.create_subscription(JointState, f'{bridge}/commanded_joint_states',
                              lambda m: setattr(self, 'commanded', m), 10)
        n.create_subscription(PoseStamped, f'{bridge}/tcp_pose',
                              lambda m: setattr(self, 'tcp', m), 10)
        n.create_subscription(DiagnosticStatus, f'{bridge}/motion_status', self._on_status,
                              LATCHED)
        n.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 10)
        self.pubs = {
            'joint_command': n.create_publisher(JointState, f'{bridge}/joint_command', 10),
            'commands': n.create_publisher(Float64MultiArray, f'{bridge}/commands', 10),
            'trajectory': n.create_publisher(JointTrajectory, f'{bridge}/joint_trajectory',
                                             10),
            'cartesian': n.create_publisher(PoseStamped, f'{bridge}/cartesian_goal', 10),
            'jog_joint': n.create_publisher(JointState, f'{bridge}/jog/joint', 10),
            'jog_twist': n.create_publisher(TwistStamped, f'{bridge}/jog/twist', 10),
        }
        assert self.spin_until(lambda: self.commanded is not None, 30.0), 'no bridge'
        for pub in self.pubs.values():
            assert self.spin_until(lambda p=pub: p.get_subscription_count() > 0, 10.0)
        self._until_the_node_hears_goals()

    def _until_the_node_hears_goals(self) -> None:
        """
        Send an empty joint goal until the node refuses it: then it hears this client.

        That our publisher sees the node's reader does not mean the reader has matched our
        publisher yet; a goal sent in between is dropped (a volatile reader gets no history).
        """
        stamp = time.time_ns()
        empty = JointState()
        empty.header.stamp = time_from_ns(stamp)

        def refused() -> bool:
            return (self.status.get('last_goal_stamp_ns') == str(stamp)
                    and self.status.get('last_outcome') == 'REFUSED')
        for _ in range(60):
            self.pubs['joint_command'].publish(empty)
            if self.spin_until(refused, 0.5):
                return
        raise AssertionError(f'the node never answered a goal: {self.status}')

    def _on_js(self, msg: JointState) -> None:
        self.joint_states.append(msg)

    def _on_raw(self, data: bytes) -> None:
        self.raw_joint_states.append((time.time_ns(), data))

    def _on_status(self, msg: DiagnosticStatus) -> None:
        self.status = {kv.key: kv.value for kv in msg.values}

    def spin_until(self, predicate, timeout_s: float) -> bool:
        """Spin the client until ``predicate()``; False on timeout."""
        return spin_until(self.executor, predicate, timeout_s)

    def spin_for(self, seconds: float) -> None:
        """Spin the client for a while."""
        self.spin_until(lambda: False, seconds)

    def call(self, srv_type, name: str, request, timeout_s: float = 20.0):
        """Call a service of the bridge and return the response."""
        client = self.node.create_client(srv_type, f'{self.bridge}/{name}')
        assert client.wait_for_service(timeout_sec=10.0), name
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout_s), f'{name} did not answer'
        return future.result()

    def outcome(self, stamp_ns: int, timeout_s: float = 30.0) -> dict[str, str]:
        """Wait for motion_status to report the goal with this stamp as ended."""
        def ended() -> bool:
            return (self.status.get('last_goal_stamp_ns') == str(stamp_ns)
                    and self.status.get('last_outcome') in ('SUCCEEDED', 'FAILED',
                                                            'CANCELLED', 'REFUSED'))
        assert self.spin_until(ended, timeout_s), self.status
        return dict(self.status)

    def set_param(self, name: str, value) -> tuple[bool, str]:
        """Set one parameter on the bridge; return (successful, reason)."""
        pv = ParameterValue()
        if isinstance(value, str):
            pv.type, pv.string_value = ParameterType.PARAMETER_STRING, value
        elif isinstance(value, list):
            pv.type, pv.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, value
        else:
            pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, float(value)
        result = self.call(SetParameters, 'set_parameters',
                           SetParameters.Request(parameters=[Parameter(name=name, value=pv)]))
        return result.results[0].successful, result.results[0].reason

    def joints(self) -> np.ndarray:
        """Return the latest commanded joints."""
        self.spin_for(0.05)
        return np.array(self.commanded.position)

    def close(self) -> None:
        """Stop everything; never raises."""
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        if hasattr(self, 'pusher'):
            stop_processes((self.node_proc,))
            self.pusher.stop()
        else:
            stop_processes((self.node_proc, self.sim))


@pytest.fixture(scope='module')
def bridge():
    """One simulator + bridge for the module's tests (each test moves relative to now)."""
    b = Bridge()
    yield b
    b.close()


def _joint_goal(bridge: Bridge, deltas_deg: dict[int, float]) -> list[float]:
    q = list(bridge.joints())
    for i, d in deltas_deg.items():
        q[i] += math.radians(d)
    return q


def _publish_goal(bridge: Bridge, q: list[float], names=()) -> int:
    stamp = time.time_ns()
    msg = JointState(name=list(names), position=list(q))
    msg.header.stamp = time_from_ns(stamp)
    bridge.pubs['joint_command'].publish(msg)
    return stamp


def test_joint_states_arrive_at_the_fri_rate_with_increasing_stamps(bridge):
    """
    joint_states comes every FRI cycle, named, stamped in increasing order.

    Judged by the stamps (the receipt time of each measurement), not by how fast this
    client takes them: the typical gap between two is one cycle. (A loaded machine delays
    the simulated KRC's own clock now and then; test_node_cycles counts every cycle.)
    """
    bridge.joint_states.clear()
    assert bridge.spin_until(lambda: len(bridge.joint_states) >= 500, 30.0)
    msgs = list(bridge.joint_states)[:500]
    stamps = [ns_from_time(m.header.stamp) for m in msgs]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    period_ms = float(np.median(np.diff(stamps))) * 1e-6
    assert 0.75 * CYCLE_MS < period_ms < 1.25 * CYCLE_MS, period_ms
    assert list(msgs[-1].name) == NAMES
    assert len(msgs[-1].position) == len(msgs[-1].velocity) == len(msgs[-1].effort) == 7


def test_joint_command_moves_the_arm(bridge):
    """A JointState goal (named, shuffled order) is reached and reported on motion_status."""
    goal = _joint_goal(bridge, {0: 10.0, 3: -5.0})
    order = [3, 0, 1, 2, 6, 5, 4]
    stamp = _publish_goal(bridge, [goal[i] for i in order], [NAMES[i] for i in order])
    status = bridge.outcome(stamp)
    assert status['last_outcome'] == 'SUCCEEDED', status
    np.testing.assert_allclose(bridge.joints(), goal, atol=1e-6)
    bridge.spin_for(0.1)
    np.testing.assert_allclose(bridge.joint_states[-1].position, goal, atol=1e-3)


def test_streamed_commands_are_followed(bridge):
    """Float64MultiArray targets at 50 Hz are followed smoothly to the last one."""
    q0 = bridge.joints()
    for k in range(50):
        target = q0.copy()
        target[0] += 0.15 * math.sin(math.pi * k / 49)
        target[5] += 0.1 * k / 49
        bridge.pubs['commands'].publish(Float64MultiArray(data=list(target)))
        bridge.spin_for(0.02)
    assert bridge.spin_until(lambda: np.abs(bridge.joints() - target).max() < 1e-6, 10.0)


def test_move_to_pose_and_move_linear_services(bridge):
    """Call the GetPlan services: PTP to the thesis's first pose, then a LIN (plans given)."""
    assert bridge.spin_until(lambda: bridge.status.get('motion') == 'IDLE', 10.0)
    for service, values in (('move_to_pose', (550.0, 120.0, 650.0, 50.0, -10.0, 100.0)),
                            ('move_linear', (550.0, 200.0, 600.0, 50.0, -10.0, 100.0))):
        target = matrix_from_kuka(values)
        stamp = time.time_ns()
        request = GetPlan.Request()
        request.goal.header.stamp = time_from_ns(stamp)
        p, o = request.goal.pose.position, request.goal.pose.orientation
        p.x, p.y, p.z = (float(v) for v in target[:3, 3])
        o.x, o.y, o.z, o.w = quaternion_from_matrix(target)
        response = bridge.call(GetPlan, service, request)
        assert len(response.plan.poses) > 2, bridge.status
        end = matrix_from_pose(response.plan.poses[-1].pose)
        np.testing.assert_allclose(end[:3, 3], target[:3, 3], atol=1e-6)
        status = bridge.outcome(stamp)
        assert status['last_outcome'] == 'SUCCEEDED', status
        reached = forward_kinematics(bridge.joints())
        np.testing.assert_allclose(reached[:3, 3], target[:3, 3], atol=1e-5)
        np.testing.assert_allclose(reached[:3, :3], target[:3, :3], atol=1e-5)


def test_cartesian_goal_topic(bridge):
    """A PoseStamped on cartesian_goal moves the TCP there (PTP)."""
    pose = forward_kinematics(bridge.joints())
    pose[2, 3] -= 0.04
    stamp = time.time_ns()
    msg = PoseStamped()
    msg.header.stamp = time_from_ns(stamp)
    msg.header.frame_id = 'lwr_base_link'
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = pose[:3, 3]
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_matrix(pose)
    bridge.pubs['cartesian'].publish(msg)
    assert bridge.outcome(stamp)['last_outcome'] == 'SUCCEEDED'
    np.testing.assert_allclose(forward_kinematics(bridge.joints())[:3, 3], pose[:3, 3],
                               atol=1e-6)
    # The same goal given in the world frame (world_offset is zero in the default config).
    pose[2, 3] += 0.02
    stamp = time.time_ns()
    msg.header.stamp = time_from_ns(stamp)
    msg.header.frame_id = 'world'
    msg.pose.position.z = pose[2, 3]
    bridge.pubs['cartesian'].publish(msg)
    assert bridge.outcome(stamp)['last_outcome'] == 'SUCCEEDED'
    np.testing.assert_allclose(forward_kinematics(bridge.joints())[:3, 3], pose[:3, 3],
                               atol=1e-6)


def test_bad_input_is_refused_with_a_reason_and_moves_nothing(bridge):
    """NaN, wrong length, unknown names or frames, unreachable goals, bad parameters."""
    bridge.spin_until(lambda: bridge.status.get('motion') == 'IDLE', 10.0)
    before = bridge.joints()
    cases = [
        ([math.nan] * 7, (), 'finite'),
        ([0.0] * 6, (), '7 values'),
        ([0.0] * 7, ['a', 'b', 'c', 'd', 'e', 'f', 'g'], 'unknown joint names'),
        (list(before[:1]) + [math.radians(130.0)] + list(before[2:]), (), 'A2'),
    ]
    for q, names, reason in cases:
        stamp = _publish_goal(bridge, q, names)
        status = bridge.outcome(stamp)
        assert status['last_outcome'] == 'REFUSED' and reason in status['last_reason'], status
    request = GetPlan.Request()
    request.goal.header.frame_id = 'world_of_warcraft'
    request.goal.pose.orientation.w = 1.0
    stamp = time.time_ns()
    request.goal.header.stamp = time_from_ns(stamp)
    assert bridge.call(GetPlan, 'move_to_pose', request).plan.poses == []
    assert 'unknown goal frame' in bridge.outcome(stamp)['last_reason']
    request.goal.header.frame_id = ''
    request.goal.pose.position.x = 1.5
    stamp = time.time_ns()
    request.goal.header.stamp = time_from_ns(stamp)
    assert bridge.call(GetPlan, 'move_linear', request).plan.poses == []
    assert 'reach' in bridge.outcome(stamp)['last_reason']
    twist = TwistStamped()
    twist.header.frame_id = 'moon'
    bridge.pubs['jog_twist'].publish(twist)
    for name, value, reason in (('speed_override', 0.0, 'override'),
                                ('speed_override', 1.5, 'override'),
                                ('active_tool', 'hammer', 'unknown tool'),
                                ('max_joint_velocity', [5.0] * 7, 'datasheet'),
                                ('max_joint_jerk', [-1.0] * 7, 'positive')):
        ok, why = bridge.set_param(name, value)
        assert not ok and reason in why, (name, why)
    bridge.spin_for(0.3)
    np.testing.assert_array_equal(bridge.joints(), before)


def test_parameters_change_at_run_time_and_read_back(bridge):
    """speed_override and active_tool change at run time; every parameter reads back."""
    assert bridge.set_param('speed_override', 0.5) == (True, '')
    assert bridge.set_param('active_tool', 'tool1') == (True, '')
    bridge.spin_for(0.1)
    with_tool = matrix_from_pose(bridge.tcp.pose)
    flange = forward_kinematics(bridge.joints())
    np.testing.assert_allclose(with_tool[:3, 3], flange[:3, 3] + flange[:3, 2] * 0.1, atol=1e-4)
    assert bridge.set_param('active_tool', 'flange') == (True, '')
    assert bridge.set_param('speed_override', 1.0) == (True, '')
    names = ['fri_port', 'bind_address', 'krc_address', 'joint_names', 'base_frame',
             'world_offset', 'tool_names', 'active_tool', 'joint_states_decimation',
             'speed_override', 'max_joint_velocity', 'max_joint_acceleration',
             'max_joint_jerk', 'max_cartesian_speed', 'jog_timeout_s', 'link_timeout_s',
             'command_mode_timeout_s', 'loop_in_process', 'loop_realtime_priority',
             'loop_nice', 'loop_cpu_wake_latency_us', 'tools.tool1', 'tools.tool2']
    values = bridge.call(GetParameters, 'get_parameters',
                         GetParameters.Request(names=names)).values
    assert [v.type != ParameterType.PARAMETER_NOT_SET for v in values] == [True] * len(names)
    assert values[1].string_value == '127.0.0.1' and values[9].double_value == 1.0


def test_parameter_ranges_and_read_only_flags_are_described(bridge):
    """describe_parameters (what ros2 param describe shows) gives ranges and read-only flags."""
    names = ['speed_override', 'fri_port', 'joint_states_decimation', 'max_cartesian_speed',
             'active_tool']
    request = DescribeParameters.Request(names=names)
    found = {d.name: d for d in bridge.call(DescribeParameters, 'describe_parameters',
                                            request).descriptors}
    speed = found['speed_override']
    assert not speed.read_only and len(speed.floating_point_range) == 1
    assert (speed.floating_point_range[0].from_value,
            speed.floating_point_range[0].to_value) == (0.01, 1.0)
    port = found['fri_port']
    assert port.read_only and len(port.integer_range) == 1
    assert (port.integer_range[0].from_value, port.integer_range[0].to_value) == (1, 65535)
    assert found['joint_states_decimation'].integer_range[0].from_value == 1
    assert found['max_cartesian_speed'].floating_point_range[0].to_value == 2.0
    assert not found['active_tool'].read_only and not found['active_tool'].integer_range
    ok, why = bridge.set_param('speed_override', 1.5)
    assert not ok and 'out of range' in why, why
    ok, why = bridge.set_param('link_timeout_s', 0.2)
    assert not ok and 'read-only' in why, why


def test_jogging_moves_and_stops_when_the_commands_stop(bridge):
    """jog/joint at 50 Hz moves A1; silence stops the arm (dead-man)."""
    before = bridge.joints()
    for _ in range(25):
        bridge.pubs['jog_joint'].publish(JointState(velocity=[0.2, 0, 0, 0, 0, 0, 0]))
        bridge.spin_for(0.02)
    bridge.spin_for(1.0)
    after = bridge.joints()
    assert after[0] - before[0] > 0.05
    bridge.spin_for(0.2)
    np.testing.assert_array_equal(bridge.joints(), after)
    twist = TwistStamped()
    twist.twist.linear.z = -0.03
    start = forward_kinematics(after)
    for _ in range(25):
        bridge.pubs['jog_twist'].publish(twist)
        bridge.spin_for(0.02)
    bridge.spin_for(1.0)
    moved = forward_kinematics(bridge.joints())[:3, 3] - start[:3, 3]
    assert moved[2] < -0.005 and abs(moved[0]) < 1e-4 and abs(moved[1]) < 1e-4


def test_joint_trajectory_is_executed(bridge):
    """A JointTrajectory with two points is followed to its last point."""
    assert bridge.spin_until(lambda: bridge.status.get('motion') == 'IDLE', 10.0)
    q0 = bridge.joints()
    msg = JointTrajectory(joint_names=NAMES)
    stamp = time.time_ns()
    msg.header.stamp = time_from_ns(stamp)
    for t, delta in ((1.0, 0.1), (2.0, 0.0)):
        point = JointTrajectoryPoint(positions=list(q0 + np.array([delta, 0, 0, 0, 0, 0, 0])))
        point.time_from_start.sec = int(t)
        msg.points.append(point)
    bridge.pubs['trajectory'].publish(msg)
    status = bridge.outcome(stamp)
    assert status['last_outcome'] == 'SUCCEEDED', status
    np.testing.assert_allclose(bridge.joints(), q0, atol=1e-6)
    too_fast = JointTrajectory(joint_names=NAMES)
    stamp = time.time_ns()
    too_fast.header.stamp = time_from_ns(stamp)
    point = JointTrajectoryPoint(positions=list(q0 + np.array([1.0, 0, 0, 0, 0, 0, 0])))
    point.time_from_start.nanosec = 100_000_000
    too_fast.points.append(point)
    bridge.pubs['trajectory'].publish(too_fast)
    status = bridge.outcome(stamp)
    assert status['last_outcome'] == 'REFUSED' and 'needs a speed' in status['last_reason']


def test_stop_and_command_mode_services(bridge):
    """~/stop ends a motion; ~/request_command_mode false hands the arm back to the KRC."""
    stamp = _publish_goal(bridge, _joint_goal(bridge, {0: -60.0}))
    bridge.spin_for(0.3)
    result = bridge.call(Trigger, 'stop', Trigger.Request())
    assert result.success, result.message
    assert bridge.outcome(stamp)['last_outcome'] == 'CANCELLED'
    result = bridge.call(SetBool, 'request_command_mode', SetBool.Request(data=False))
    assert result.success, result.message
    assert bridge.spin_until(lambda: bridge.status.get('state') == 'MONITOR', 10.0)
    stamp = _publish_goal(bridge, _joint_goal(bridge, {0: 5.0}))
    assert bridge.outcome(stamp)['last_outcome'] == 'SUCCEEDED'


def test_status_and_diagnostics_go_on_while_the_krc_is_silent(tmp_path):
    """
    With the KRC silent, ~/stop answers, and motion_status and /diagnostics go on.

    The simulated KRC is paused mid-motion: the loop hears nothing, the goal in flight fails
    on the link timeout and the loop brakes it from its last setpoint, so a stop sent then
    is answered (the arm is no longer moving) instead of waiting for a KRC that is gone.
    The failure must reach motion_status (20 Hz timer), and /diagnostics (1 Hz) must keep
    coming and say that the link is lost.
    """
    log = tmp_path / 'node.log'
    b = Bridge(namespace='/paused_arm', node_log=log)

    def own_diagnostics() -> list[DiagnosticStatus]:  # the module's bridge publishes too
        return [a.status[0] for a in b.diagnostics
                if a.status[0].name == 'paused_arm/lwr4_fri_bridge: FRI link']
    try:
        stamp = _publish_goal(b, _joint_goal(b, {0: 60.0}))
        assert b.spin_until(lambda: b.status.get('motion') == 'JOINT', 10.0), b.status
        assert b.status['active_goal_stamp_ns'] == str(stamp)
        client = b.node.create_client(Trigger, f'{b.bridge}/stop')
        assert client.wait_for_service(timeout_sec=10.0)
        pause(b.sim.pid)
        before = len(own_diagnostics())
        future = client.call_async(Trigger.Request())
        waiting = []  # (motion_status, /diagnostics received) after the KRC went silent

        def seen() -> bool:  # the stop answered, and the KRC seen gone on both topics
            waiting.append((dict(b.status), own_diagnostics()[before:]))
            diagnostics = waiting[-1][1]
            return (future.done() and waiting[-1][0].get('state') == 'WAITING'
                    and bool(diagnostics) and diagnostics[-1].level == DiagnosticStatus.ERROR)
        assert b.spin_until(seen, 20.0), ('stop did not answer, no /diagnostics came or '
                                          f'motion_status never said WAITING: {waiting[-1]}')
        result = future.result()
        assert result.success and 'not moving' in result.message, result.message
        reported = [s for s, _ in waiting if s.get('last_goal_stamp_ns') == str(stamp)]
        assert reported and reported[0]['last_outcome'] == 'FAILED', waiting[-1]
        assert 'no measurement from the KRC' in reported[0]['last_reason']
        assert 'WAITING' in {s['state'] for s, _ in waiting}, waiting[-1][0]
        diagnostics = waiting[-1][1]
        assert diagnostics[-1].level == DiagnosticStatus.ERROR, diagnostics[-1].message
        assert 'no measurement for' in diagnostics[-1].message
        lines = log.read_text().splitlines()
        lost = [line for line in lines if 'FRI link lost' in line]
        assert len(lost) == 1 and '[ERROR]' in lost[0], lines
        failed = [line for line in lines if 'goal joint_command failed' in line]
        assert len(failed) == 1 and 'no measurement from the KRC' in failed[0], lines
    finally:
        os.kill(b.sim.pid, signal.SIGCONT)
        b.close()


def _lwr4_move(bridge: Bridge, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'lwr4_fri_bridge.ros.move_cli',
                           '--bridge', bridge.bridge, *args],
                          capture_output=True, text=True, timeout=120)


def test_lwr4_move_waits_for_its_goal_and_says_why_not(bridge):
    """lwr4_move reaches a joint goal (exit 0); an unreachable pose is refused (3), with why."""
    assert bridge.spin_until(lambda: bridge.status.get('motion') == 'IDLE', 10.0)
    goal = _joint_goal(bridge, {0: 4.0, 5: -3.0})
    result = _lwr4_move(bridge, 'joints', '--rad', *(f'{v:.12f}' for v in goal))
    assert result.returncode == 0 and 'done' in result.stdout, result
    assert 'reached' in result.stdout, result
    np.testing.assert_allclose(bridge.joints(), goal, atol=1e-6)
    result = _lwr4_move(bridge, 'pose', '1500', '0', '300', '0', '0', '0')
    assert result.returncode == 3, result
    assert 'refused' in result.stderr and 'reach' in result.stderr, result.stderr
    assert 'reached' not in result.stdout, result.stdout
    result = _lwr4_move(bridge, 'joints', '400', '0', '0', '0', '0', '0', '0')
    assert result.returncode == 3 and 'refused' in result.stderr, result
    assert 'reached' not in result.stdout, result.stdout


def test_lwr4_move_exit_codes_tell_scripts_what_happened(bridge):
    """Usage 2 with a clear count, cancelled 1, timed out 4, no such node 5; --help lists them."""
    result = _lwr4_move(bridge, 'pose', '1', '2', '3', '4', '5')
    assert result.returncode == 2, result
    assert 'pose needs 6 numbers' in result.stderr and 'got 5' in result.stderr, result.stderr
    assert result.stderr.count('X Y Z A B C') == 1, result.stderr
    help_text = _lwr4_move(bridge, '--help').stdout
    for line in ('0    the goal was reached', '1    the motion failed', '3    the bridge refused',
                 '4    the bridge did not answer', '5    no bridge node'):
        assert line in help_text, help_text
    result = subprocess.run([sys.executable, '-m', 'lwr4_fri_bridge.ros.move_cli', '--bridge',
                             '/no_such_arm', '--timeout', '1', 'stop'],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 5 and '/no_such_arm' in result.stderr, result
    assert 'Traceback' not in result.stderr, result.stderr
    assert bridge.spin_until(lambda: bridge.status.get('motion') == 'IDLE', 10.0)
    far = [f'{math.degrees(v):.9f}' for v in _joint_goal(bridge, {0: -40.0})]
    result = _lwr4_move(bridge, '--motion-timeout', '0.5', 'joints', '--speed', '10', *far)
    assert result.returncode == 4 and 'did not end within' in result.stderr, result
    assert bridge.call(Trigger, 'stop', Trigger.Request()).success
    assert bridge.spin_until(lambda: bridge.status.get('motion') == 'IDLE', 10.0)
    mover = subprocess.Popen([sys.executable, '-m', 'lwr4_fri_bridge.ros.move_cli', '--bridge',
                              bridge.bridge, 'joints', '--speed', '10',
                              *(f'{math.degrees(v):.9f}' for v in
                                _joint_goal(bridge, {0: 40.0}))],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert bridge.spin_until(lambda: bridge.status.get('motion') == 'JOINT', 30.0), \
            bridge.status
        assert bridge.call(Trigger, 'stop', Trigger.Request()).success
        out, err = mover.communicate(timeout=60)
    finally:
        if mover.poll() is None:
            mover.kill()
    assert mover.returncode == 1 and 'the motion was cancelled' in err, (out, err)
    assert 'reached' not in out and 'stopped at' in out, out
    assert _param(bridge, 'speed_override') == 1.0


def _param(bridge: Bridge, name: str):
    value = bridge.call(GetParameters, 'get_parameters',
                        GetParameters.Request(names=[name])).values[0]
    return value.double_value if value.type == ParameterType.PARAMETER_DOUBLE \
        else value.string_value


def test_lwr4_move_speed_and_tool_apply_to_that_goal_only(bridge):
    """--speed and --tool act on their goal, and the node's parameters are as before after."""
    assert bridge.spin_until(lambda: bridge.status.get('motion') == 'IDLE', 10.0)
    assert (_param(bridge, 'speed_override'), _param(bridge, 'active_tool')) == (1.0, 'flange')
    result = _lwr4_move(bridge, 'joints', '--speed', '50',
                        *(f'{math.degrees(v):.9f}' for v in _joint_goal(bridge, {0: 3.0})))
    assert result.returncode == 0, result
    assert _param(bridge, 'speed_override') == 1.0
    tool1 = matrix_from_pose(bridge.tcp.pose) @ matrix_from_kuka([0.0, 0.0, 100.0, 0, 0, 0])
    target = tool1.copy()
    target[0, 3] += 0.02
    xyzabc = kuka_from_matrix(target)
    result = _lwr4_move(bridge, 'pose', '--tool', 'tool1', *(f'{v:.9f}' for v in xyzabc))
    assert result.returncode == 0, result
    assert _param(bridge, 'active_tool') == 'flange'
    bridge.spin_for(0.1)
    reached = matrix_from_pose(bridge.tcp.pose) @ matrix_from_kuka([0.0, 0.0, 100.0, 0, 0, 0])
    np.testing.assert_allclose(reached[:3, 3], target[:3, 3], atol=1e-5)


def test_diagnostics_report_the_link(bridge):
    """/diagnostics (1 Hz) carries the FRI state, quality and the KRC's statistics."""
    def own() -> list[DiagnosticStatus]:  # a second arm would publish its own entries
        return [a.status[0] for a in bridge.diagnostics
                if a.status[0].name == 'lwr4_fri_bridge: FRI link']
    bridge.diagnostics.clear()
    assert bridge.spin_until(lambda: len(own()) >= 2, 5.0)
    status = own()[-1]
    keys = {kv.key: kv.value for kv in status.values}
    for key in ('FRI state', 'quality', 'KRC answer rate', 'KRC latency [ms]',
                'KRC jitter [ms]', 'KRC miss rate', 'KRC miss counter', 'receive period [ms]',
                'answer time [us]', 'lost measurements', 'guard trips', 'drive power'):
        assert key in keys, key
    assert float(keys['KRC answer rate']) > 0.9
    assert abs(float(keys['receive period [ms]']) - CYCLE_MS) < CYCLE_MS


def test_a_bad_parameter_stops_the_node_at_start_naming_it():
    """joint_states_decimation 0 or an unknown active tool: exit 1, one line that says why."""
    for param, reason in (('joint_states_decimation:=0', 'joint_states_decimation out of range'),
                          ('active_tool:=hammer', 'hammer')):
        result = subprocess.run(
            [sys.executable, '-m', 'lwr4_fri_bridge.ros.node', '--ros-args', '-p', param,
             '-p', f'fri_port:={free_port()}', '-p', 'bind_address:=127.0.0.1'],
            capture_output=True, text=True, timeout=60)
        assert result.returncode == 1, result
        assert reason in result.stderr and 'Traceback' not in result.stderr, result.stderr


def test_a_bad_parameter_file_stops_the_node_with_one_line(tmp_path):
    """Not YAML, missing, or a value of the wrong type: exit 1 and one line, no traceback."""
    broken = tmp_path / 'broken.yaml'
    broken.write_text('lwr4_fri_bridge:\n  ros__parameters:\n    fri_port: [1, 2\n')
    wrong = tmp_path / 'wrong.yaml'
    wrong.write_text('lwr4_fri_bridge:\n  ros__parameters:\n    fri_port: "abc"\n')
    for path, reason in ((broken, 'line 3'), (tmp_path / 'missing.yaml', 'No such file'),
                         (wrong, "'fri_port' to 'abc'")):
        result = subprocess.run(
            [sys.executable, '-m', 'lwr4_fri_bridge.ros.node', '--ros-args',
             '--params-file', str(path), '-p', 'bind_address:=127.0.0.1'],
            capture_output=True, text=True, timeout=60)
        assert result.returncode == 1, result
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith('lwr4_bridge: '), result.stderr
        assert reason in lines[0], lines


def test_ctrl_c_ends_the_node_and_its_loop_process_without_a_traceback(tmp_path):
    """SIGINT to the node's process group (a terminal's Ctrl-C) ends both quietly, exit 0."""
    log = tmp_path / 'node.log'
    with log.open('w') as stderr:
        proc = subprocess.Popen(
            [sys.executable, '-m', 'lwr4_fri_bridge.ros.node', '--ros-args',
             '-p', f'fri_port:={free_port()}', '-p', 'bind_address:=127.0.0.1'],
            stderr=stderr, start_new_session=True)
    try:
        deadline = time.monotonic() + 30.0
        while 'waiting for the KRC' not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert 'loop process' in log.read_text(), log.read_text()
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    text = log.read_text()
    assert 'Traceback' not in text and 'KeyboardInterrupt' not in text, text


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_shutting_down_in_command_mode_stops_and_hands_the_arm_back(tmp_path, sig):
    """
    SIGINT or SIGTERM mid-motion: the node stops the arm, asks for monitor mode, then exits.

    The simulated KRC's summary shows the session ending with STOP_REQUESTED (a normal
    friStop), not a fallback on missed answers.
    """
    summary_path = tmp_path / 'summary.json'
    b = Bridge(('--summary', str(summary_path)), namespace='/stopping_arm')
    try:
        stamp = _publish_goal(b, _joint_goal(b, {0: 30.0}))
        assert b.spin_until(lambda: b.status.get('active_goal_stamp_ns') == str(stamp)
                            and b.status.get('state') == 'COMMAND', 20.0), b.status
        b.spin_for(0.2)  # moving
        b.node_proc.send_signal(sig)
        assert b.node_proc.wait(timeout=20) == 0
        b.sim.send_signal(signal.SIGINT)
        assert b.sim.wait(timeout=20) == 0
    finally:
        b.close()
    summary = json.loads(summary_path.read_text())
    reasons = [t['reason'] for t in summary['transitions']]
    assert 'STOP_REQUESTED' in reasons, summary['transitions']
    assert not {'MISSED_ANSWERS', 'SPEED_LIMIT', 'KRC_FALLBACK'} & set(reasons), reasons
    ended = reasons.index('STOP_REQUESTED')
    assert summary['transitions'][ended - 1]['state'] == 'CMD', summary['transitions']


def _documented(section: str) -> dict[str, str]:
    """Return name -> type of the rows of one table of ros_interface.md, as written there."""
    text = INTERFACE_DOC.read_text()
    table = text.split(f'\n## {section}\n', 1)[1].split('\n## ', 1)[0]
    return dict(re.findall(r'^\| `([^`]+)` \| ([^ |]+) \|', table, re.MULTILINE))


def _as_in_graph(section: str, kind: str) -> dict[str, str]:
    """Return the documented topics or services as the ROS graph names them, with types."""
    rows = {}
    for name, type_name in _documented(section).items():
        if name.startswith('~/'):
            name = f'{BRIDGE}/{name[2:]}'
        package, *_, leaf = type_name.split('/')
        rows[name if name.startswith('/') else f'/{name}'] = f'{package}/{kind}/{leaf}'
    return rows


def test_the_interface_is_what_ros_interface_md_documents(bridge):
    """Every documented topic, service and parameter exists, and nothing else; same types."""
    node, name = bridge.node, BRIDGE.lstrip('/')
    expected = {'published': _as_in_graph('Published', 'msg'),
                'inputs': _as_in_graph('Inputs (topics)', 'msg'),
                'services': _as_in_graph('Services', 'srv')}
    standard = ('/rosout', '/parameter_events', 'rcl_interfaces/', 'type_description_interfaces/')

    def graph() -> dict[str, dict[str, str]] | None:
        try:
            found = {
                'published': node.get_publisher_names_and_types_by_node(name, '/'),
                'inputs': node.get_subscriber_names_and_types_by_node(name, '/'),
                'services': node.get_service_names_and_types_by_node(name, '/'),
            }
        except NodeNameNonExistentError:  # not discovered by name yet
            return None
        return {kind: {topic: types[0] for topic, types in entries
                       if not any(topic == s or types[0].startswith(s) for s in standard)}
                for kind, entries in found.items()}
    bridge.spin_until(lambda: graph() == expected, 10.0)
    assert graph() == expected
    names = set(bridge.call(ListParameters, 'list_parameters',
                            ListParameters.Request()).result.names)
    names -= {'use_sim_time', 'start_type_description_service'}  # every rclpy node's
    documented = set(_documented('Parameters')) - {'tools.<name>'}
    assert names == documented | {'tools.tool1', 'tools.tool2'}


def test_joint_states_written_to_a_rosbag2_file_read_back_intact(bridge, tmp_path):
    """Serialized joint_states go into a rosbag2 (rosbags library) and come back equal."""
    from rosbags.rosbag2 import Reader, Writer
    from rosbags.typesys import get_typestore, Stores
    typestore = get_typestore(Stores.ROS2_JAZZY)
    bridge.raw_joint_states.clear()
    bridge.spin_for(0.5)
    recorded = list(bridge.raw_joint_states)
    assert len(recorded) > 100
    path = tmp_path / 'bag'
    with Writer(path, version=9) as writer:
        conn = writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState',
                                     typestore=typestore)
        for stamp, data in recorded:
            writer.write(conn, stamp, data)
    with Reader(path) as reader:
        back = [(stamp, bytes(data)) for _, stamp, data in reader.messages()]
    assert back == recorded
    first = deserialize_message(back[0][1], JointState)
    decoded = typestore.deserialize_cdr(back[0][1], 'sensor_msgs/msg/JointState')
    assert list(decoded.position) == list(first.position) and list(first.name) == NAMES


def test_fallback_to_monitor_is_reported_and_recovered(tmp_path):
    """
    A KRC fallback fails the goal with the reason; the next goal works, no restart.

    This bridge runs in a namespace next to the module's one: two arms side by side.
    """
    log = tmp_path / 'node.log'
    b = Bridge(('--monitor-at', '3.0'), namespace='/second_arm', node_log=log)
    try:
        assert b.set_param('speed_override', 0.2) == (True, '')
        stamp = _publish_goal(b, _joint_goal(b, {0: 90.0}))
        status = b.outcome(stamp)
        assert status['last_outcome'] == 'FAILED', status
        assert 'forced monitor' in status['last_reason']
        assert b.set_param('speed_override', 1.0) == (True, '')
        stamp = _publish_goal(b, _joint_goal(b, {0: -5.0}))
        assert b.outcome(stamp)['last_outcome'] == 'SUCCEEDED'
        b.spin_for(0.2)  # the log lines come from the 20 Hz status timer
        lines = log.read_text().splitlines()
        fallbacks = [line for line in lines if 'command mode ended: the KRC fell back' in line]
        assert len(fallbacks) == 1 and '[ERROR]' in fallbacks[0], lines
        assert 'forced monitor' in fallbacks[0], fallbacks
        failed = [line for line in lines if 'goal joint_command failed' in line]
        assert len(failed) == 1 and '[ERROR]' in failed[0], lines
        again = [line for line in lines if 'command mode again' in line]
        assert len(again) == 1 and '[WARN]' in again[0], lines
        names = {array.status[0].name for array in b.diagnostics}
        assert 'second_arm/lwr4_fri_bridge: FRI link' in names, names
    finally:
        b.close()
