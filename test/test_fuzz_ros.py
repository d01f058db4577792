# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Bounded, deterministic fuzzing of every ROS input of the node, through the node's own path.

A :class:`~lwr4_fri_bridge.ros.node.BridgeNode` runs in this process (loop in a thread)
against a simulator whose drives are off from the start, so nothing can ever move. Each
hypothesis example (derandomized) is one input as its subscription, service or parameter
service hands it over: joint goals, streamed targets, joint and Cartesian jogs, Cartesian
goals, trajectories, the two planning services, run-time parameter changes. Nothing may
escape the callback; each input is either taken (a goal the node tracks, a parameter set)
or refused with a reason, and an input that is plainly invalid (a NaN, a wrong count, an
unknown frame) is always refused. Start-up parameters are fuzzed through
``declare_parameters`` and ``read_startup``: a value is taken or refused with ConfigError,
ValueError or rclpy's ParameterException, the types ``main`` reports as one line.
"""

from __future__ import annotations

from collections import Counter
import math

from geometry_msgs.msg import PoseStamped, TwistStamped
from hypothesis import given, HealthCheck, settings, strategies as st
from lwr4_fri_bridge.errors import ConfigError
from lwr4_fri_bridge.ros.goal_status import GoalState
from lwr4_fri_bridge.ros.node import BridgeNode
from lwr4_fri_bridge.ros.parameters import (declare_parameters, DEFAULT_JOINT_NAMES,
                                            read_startup, RUN_TIME_PARAMETERS)
from lwr4_fri_bridge.sim.config import SimulatorConfig
from lwr4_fri_bridge.sim.faults import FaultConfig
from lwr4_fri_bridge.sim.simulator import RobotSimulator
from nav_msgs.srv import GetPlan
from node_helpers import free_port
import pytest
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

BASE = 'lwr_base_link'
FRAMES = ('', BASE, 'world', 'flange', 'tool1', 'lwr_base_link ', 'map')
_ODD = st.sampled_from((math.nan, math.inf, -math.inf, 1e308, -0.0, 2.97, -2.97, 3.2e38))
#: Mostly joint angles in reach, now and then anything a float64 holds.
ANGLES = st.one_of(st.floats(-3.0, 3.0), _ODD, st.floats())
SMALL = st.one_of(st.floats(-0.3, 0.3), _ODD, st.floats())
NAMES = st.one_of(st.just([]), st.just([]), st.permutations(list(DEFAULT_JOINT_NAMES)),
                  st.lists(st.sampled_from(list(DEFAULT_JOINT_NAMES) + ['', 'a1']),
                           max_size=8))
FUZZ = settings(max_examples=700, derandomize=True, database=None, deadline=None,
                suppress_health_check=list(HealthCheck))


def _vector(values: st.SearchStrategy, valid: float) -> st.SearchStrategy:
    """Seven values within +-valid, seven of ``values``, or any number of them."""
    return st.one_of(st.lists(st.floats(-valid, valid), min_size=7, max_size=7),
                     st.lists(values, min_size=7, max_size=7), st.lists(values, max_size=9))


def _pose(frame: str, p: list[float], o: list[float]) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = p
    o_ = msg.pose.orientation
    o_.x, o_.y, o_.z, o_.w = o
    return msg


POSES = st.builds(_pose, st.sampled_from(FRAMES),
                  st.one_of(st.tuples(st.floats(0.3, 0.6), st.floats(-0.3, 0.3),
                                      st.floats(0.3, 0.8)).map(list),
                            st.lists(st.one_of(st.floats(-1.0, 1.0), _ODD), min_size=3,
                                     max_size=3)),
                  st.lists(st.one_of(st.floats(-1.0, 1.0), _ODD), min_size=4, max_size=4))


def _twist(frame: str, v: list[float]) -> TwistStamped:
    msg = TwistStamped()
    msg.header.frame_id = frame
    t = msg.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = v
    return msg


def _trajectory(names: list[str], points: list[tuple[list[float], int, int]]
                ) -> JointTrajectory:
    msg = JointTrajectory(joint_names=names)
    for q, sec, nanosec in points:
        point = JointTrajectoryPoint(positions=q)
        point.time_from_start.sec, point.time_from_start.nanosec = sec, nanosec
        msg.points.append(point)
    return msg


def _finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


def _joint_ok(msg: JointState, values) -> bool:
    """Whether a JointState field may be taken at all: 7 finite values, names all or none."""
    names = list(msg.name)
    named = not names or sorted(names) == sorted(DEFAULT_JOINT_NAMES)
    return len(values) == 7 and named and _finite(values)


def _pose_ok(msg: PoseStamped) -> bool:
    p, o = msg.pose.position, msg.pose.orientation
    quat = (o.x, o.y, o.z, o.w)
    return (msg.header.frame_id in ('', BASE, 'world') and _finite((p.x, p.y, p.z) + quat)
            and sum(v * v for v in quat) > 1e-20)


#: (input, strategy, call(node, msg), may_take(msg)): may_take False means must be refused.
INPUTS = (
    ('joint_command', st.builds(lambda n, q: JointState(name=n, position=q), NAMES,
                                _vector(ANGLES, 1.5)),
     lambda node, m: node._on_joint_command(m), lambda m: _joint_ok(m, m.position)),
    ('commands', st.builds(lambda q: Float64MultiArray(data=q), _vector(ANGLES, 1.5)),
     lambda node, m: node._on_commands(m), lambda m: len(m.data) == 7 and _finite(m.data)),
    ('jog/joint', st.builds(lambda n, v: JointState(name=n, velocity=v), NAMES,
                            _vector(SMALL, 0.3)),
     lambda node, m: node._on_jog_joint(m), lambda m: _joint_ok(m, m.velocity)),
    ('jog/twist', st.builds(_twist, st.sampled_from(FRAMES),
                            st.lists(SMALL, min_size=6, max_size=6)),
     lambda node, m: node._on_jog_twist(m),
     lambda m: m.header.frame_id in ('', BASE, 'flange', 'tool1') and _finite(
         (m.twist.linear.x, m.twist.linear.y, m.twist.linear.z, m.twist.angular.x,
          m.twist.angular.y, m.twist.angular.z))),
    ('cartesian_goal', POSES, lambda node, m: node._on_cartesian_goal(m), _pose_ok),
    ('move_to_pose', POSES, lambda node, m: node._handle_move_to_pose(
        GetPlan.Request(goal=m), GetPlan.Response()), _pose_ok),
    ('move_linear', POSES, lambda node, m: node._handle_move_linear(
        GetPlan.Request(goal=m), GetPlan.Response()), _pose_ok),
    ('joint_trajectory', st.builds(_trajectory, NAMES, st.lists(st.tuples(
        _vector(ANGLES, 1.5), st.integers(-2, 20), st.integers(0, 999_999_999)), max_size=4)),
     lambda node, m: node._on_joint_trajectory(m),
     lambda m: bool(m.points) and all(_finite(pt.positions) for pt in m.points)),
)
PARAMETER_VALUES = st.one_of(
    st.floats(0.0, 1.2), _ODD, st.text(max_size=8), st.sampled_from(['tool1', 'flange']),
    st.integers(-5, 5), st.booleans(), st.lists(st.floats(0.01, 40.0), min_size=7,
                                                max_size=7),
    st.lists(st.one_of(st.floats(-1.0, 40.0), _ODD), max_size=8))
PARAMETERS = st.builds(lambda name, value: Parameter(name, value=value),
                       st.sampled_from(sorted(RUN_TIME_PARAMETERS) + ['fri_port']),
                       PARAMETER_VALUES)


@pytest.fixture
def bridge():
    """Yield a node (loop in a thread) at a simulated KRC whose drives never come on."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = BridgeNode(context=context, parameter_overrides=[
        Parameter('fri_port', value=free_port()), Parameter('bind_address', value='127.0.0.1'),
        Parameter('loop_in_process', value=False),
        Parameter('command_mode_timeout_s', value=0.5)])
    sim = RobotSimulator(SimulatorConfig(remote=('127.0.0.1', node._client.address[1]),
                                         cycle_ms=4, record=True,
                                         faults=FaultConfig(drives_off_at_s=0.0)))
    sim.start()
    try:
        node._client.wait_for(lambda s: True, 10.0)
        yield node, sim
    finally:
        sim.stop()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_every_ros_input_is_taken_or_refused_with_a_reason_and_nothing_moves(bridge):
    """700 inputs over every kind: no exception escapes, bad inputs are always refused."""
    node, sim = bridge
    counts: Counter = Counter()
    kinds = st.one_of(*(st.tuples(st.just(k), strategy) for k, (_, strategy, _, _)
                        in enumerate(INPUTS)), st.tuples(st.just(-1), PARAMETERS))

    @FUZZ
    @given(kinds)
    def feed(example) -> None:
        index, msg = example
        if index < 0:
            result, = node.set_parameters([msg])
            taken = result.successful
            assert taken or result.reason, msg
            counts['parameter', taken] += 1
            return
        what, _, call, may_take = INPUTS[index]
        before = node._goals._last
        call(node, msg)
        after = node._goals._last
        refused = after is not before and after.state is GoalState.REFUSED
        assert not refused or (after.what == what and after.reason), after
        assert refused or may_take(msg), (what, msg)
        counts[what, not refused] += 1

    feed()
    assert counts.total() >= 700
    for what in [i[0] for i in INPUTS] + ['parameter']:
        assert counts[what, False] > 0, (what, counts)
    for what in ('joint_command', 'commands', 'jog/joint', 'jog/twist', 'parameter'):
        assert counts[what, True] > 0, (what, counts)
    krc = sim.snapshot()
    assert krc.sessions == 0, 'the KRC went into command mode'
    record = sim.recording()
    assert abs(record['krc_cmd_jnt_pos'] - record['krc_cmd_jnt_pos'][0]).max() == 0.0


STARTUP = {
    'joint_names': st.one_of(st.permutations([f'j{i}' for i in range(7)]), st.lists(
        st.sampled_from(list(DEFAULT_JOINT_NAMES) + ['x', '']), max_size=8)),
    'tool_names': st.lists(st.sampled_from(['flange', 'tool1', 'tool2', 'tool3', '']),
                           max_size=4),
    'tools.tool1': _vector(_ODD, 0.2).map(lambda v: v[:6]),
    'world_offset': _vector(_ODD, 1.0).map(lambda v: v[:6]),
    'active_tool': st.sampled_from(['flange', 'tool1', 'tool3', '']),
    'state_ring_slots': st.one_of(st.integers(0, 70000), st.sampled_from([16, 4096])),
    'loop_scheduling': st.sampled_from(['auto', 'isolated', 'shared', 'fast', '']),
    'loop_cpu': st.integers(-3, 5000),
    'loop_realtime_priority': st.integers(-3, 120),
    'link_timeout_s': st.one_of(st.floats(-1.0, 20.0), _ODD),
    'jog_timeout_s': st.one_of(st.floats(-1.0, 3.0), _ODD),
    'max_joint_velocity': _vector(_ODD, 1.9).map(lambda v: [abs(x) for x in v]),
    'speed_override': st.one_of(st.floats(0.0, 1.5), _ODD),
    'fri_port': st.one_of(st.integers(-1, 70000), st.integers(1024, 65535), st.just('x')),
    'publish_period_s': st.one_of(st.floats(0.0, 1.0), st.floats(0.001, 0.1), st.just(1)),
}


def test_startup_parameters_are_taken_or_refused_with_one_documented_error():
    """300 sets of overrides: read_startup takes them or raises what main reports."""
    context = rclpy.Context()
    rclpy.init(context=context)
    counts: Counter = Counter()

    @settings(FUZZ, max_examples=300)
    @given(st.fixed_dictionaries({}, optional=STARTUP))
    def start(overrides: dict) -> None:
        node = Node('lwr4_fri_bridge', context=context, parameter_overrides=[
            Parameter(name, value=value) for name, value in overrides.items()])
        try:
            declare_parameters(node)
            start = read_startup(node)
            counts['taken'] += 1
            assert len(set(start.joint_names)) == 7 and start.ring_slots >= 16
        except (ConfigError, ValueError, ParameterException) as err:
            assert str(err), overrides
            counts[type(err).__name__] += 1
        finally:
            node.destroy_node()

    try:
        start()
    finally:
        rclpy.try_shutdown(context=context)
    assert counts['taken'] > 0 and counts.total() - counts['taken'] > 0, counts
