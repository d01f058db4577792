# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS 2 node ``lwr4_fri_bridge``: a thin layer over the control loop.

The 1 kHz loop runs in a child process of its own (parameter ``loop_in_process``), so no
ROS callback or publish ever delays an answer to the KRC; where it runs and at what
priority is chosen per machine (``loop_scheduling``). The loop writes every cycle into a
shared-memory state ring that this node creates (its name is the read-only parameter
``state_ring``). One thread of its own, not the executor, publishes the per-cycle topics
from that ring (:class:`~lwr4_fri_bridge.ros.cycle_publisher.CyclePublisher`: the only
path from the loop's cycles to the topics, CDR bytes from templates, nothing done for a
topic nobody subscribes to, every loss counted in ``/diagnostics``); ``~/record`` writes
the same records into a bag (:class:`~lwr4_fri_bridge.ros.recorder.RingRecording`). The
status timers read the newest record (:meth:`LoopClient.latest`).

Callbacks and services only validate, plan and post requests. They run in a
multi-threaded executor, in one callback group per concern (status timers, jogs and
streams, goals, the services that wait for the arm), so a stop waiting for the arm holds
up nothing else. Every topic, service and parameter is documented in
``msg_docs/ros_interface.md``.
"""

from __future__ import annotations

from dataclasses import replace
import re
import signal
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from lwr4_fri_bridge.errors import BridgeError
from lwr4_fri_bridge.loop.client import LoopClient
from lwr4_fri_bridge.loop.handles import MotionHandle
from lwr4_fri_bridge.loop.messages import LoopState
from lwr4_fri_bridge.loop.ring import StateRing
from lwr4_fri_bridge.realtime import keep_threads_on
from lwr4_fri_bridge.ros.compliance import CompliancePort
from lwr4_fri_bridge.ros.conversions import (joint_vector_from_msg, matrix_from_pose,
                                             ns_from_time, pose_stamped, time_from_ns,
                                             trajectory_from_msg)
from lwr4_fri_bridge.ros.cycle_publisher import CyclePublisher
from lwr4_fri_bridge.ros.cycle_topics import (CYCLE_TOPICS, CycleSerializer, JOINT_STATE,
                                              POSE_STAMPED, ring_metadata, WRENCH_STAMPED)
from lwr4_fri_bridge.ros.diagnostics import (link_status, motion_status, publishing_status,
                                             seen_state)
from lwr4_fri_bridge.ros.events import EventLog, Level
from lwr4_fri_bridge.ros.goal_status import GoalTracker
from lwr4_fri_bridge.ros.node_recording import NodeRecording
from lwr4_fri_bridge.ros.parameters import (apply_changes, declare_parameters,
                                            declare_state_ring, read_startup)
from lwr4_fri_bridge.ros.teach import TeachPort
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory
import yaml

#: Frame id of goals given in the world frame (the base sits at ``world_offset`` in it).
WORLD_FRAME = 'world'
#: How long ``~/stop`` waits for the arm to come to rest, s.
STOP_WAIT_S = 5.0
#: How long ``~/request_command_mode`` waits for the loop to take the request, s.
COMMAND_MODE_WAIT_S = 2.0
#: How long shutting down waits for the arm to stop and the KRC to take it back, s.
RELEASE_WAIT_S = 2.0
#: Executor threads: one for each callback group of the node (its default group serves the
#: parameter services) and a second for the waiting services.
EXECUTOR_THREADS = 6
#: Message class of each per-cycle topic's type.
_CYCLE_TYPES = {JOINT_STATE: JointState, POSE_STAMPED: PoseStamped,
                WRENCH_STAMPED: WrenchStamped}


class BridgeNode(Node):
    """Publishes the arm's state at the FRI rate and turns goals into motions."""

    def __init__(self, **kwargs) -> None:
        """Declare parameters, start the control loop and create the ROS interfaces."""
        super().__init__('lwr4_fri_bridge', **kwargs)
        declare_parameters(self)
        start = read_startup(self)
        self._joint_names = list(start.joint_names)
        self._tools = start.tools
        self._base_frame = start.tools.base_frame
        self._goals = GoalTracker()
        self._events = EventLog()
        # One callback group per concern. A MultiThreadedExecutor runs the callbacks of one
        # mutually exclusive group one at a time, and every callback not given a group is in
        # the node's default one: a stop waiting for the arm would hold up everything else.
        #: The status timers and ~/record: never behind a goal's planning or a waiting
        #: service.
        self._report_group = MutuallyExclusiveCallbackGroup()
        #: Jogs and streamed commands: each refreshes a dead-man or a target, so it must not
        #: wait behind the planning of a goal.
        self._stream_group = MutuallyExclusiveCallbackGroup()
        #: Goals and the planning services, handled one at a time in order of arrival.
        self._goal_group = MutuallyExclusiveCallbackGroup()
        #: The services that wait for the arm (stop, command mode); they only post and wait.
        self._wait_group = ReentrantCallbackGroup()
        self._create_publishers()
        # The ring before the loop: its metadata names the topics as remapped here, for
        # lwr4_record; the loop process only writes into it.
        self._ring = StateRing(slots=start.ring_slots, metadata=ring_metadata(
            self.get_fully_qualified_name(), self._joint_names, self._base_frame,
            {key: pub.topic_name for key, pub in self._topic_publishers().items()}))
        # Attached before the loop writes its first record, so that every record is
        # published, passed over (no subscriber) or counted as lost.
        self._publisher = CyclePublisher(
            self._ring.name, self._cycle_pubs, CycleSerializer(self._joint_names,
                                                               self._base_frame),
            start.decimation, period_s=start.publish_period_s, running=self.context.ok)
        config = replace(start.loop, state_ring=self._ring.name)
        try:
            if start.loop_in_process:
                self._client = LoopClient.in_process(config)
            else:
                self._client = LoopClient.in_thread(config)
        except BaseException:
            self._publisher.close()
            self._ring.close()
            raise
        declare_state_ring(self, self._ring.name)
        self.get_logger().info(f'FRI socket bound to {self._client.address[0]}:'
                               f'{self._client.address[1]}; waiting for the KRC')
        self._client.set_override(start.speed_override)
        self._publisher.start()
        self._recording = NodeRecording(self._ring.name)
        self._create_inputs()
        self._compliance = CompliancePort(self, self._client, self._guarded, self._base_frame,
                                          self._stream_group)
        self._teach = TeachPort(self, self._client, self._guarded, self._goal_group,
                                self._ring.name)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._client.add_loop_listener(self.get_logger().error)
        placement = start.scheduling.describe()
        if start.loop_in_process:
            placement += f' ({keep_threads_on(start.scheduling.other_cpus)})'
        self.get_logger().info(f'loop scheduling {placement}; state ring {self._ring.name}')

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate run-time changes; a bad value is rejected with the reason."""
        return apply_changes(self._client, params, lambda name: self.get_parameter(name).value,
                             getattr(self, '_compliance', None))

    # -- interfaces --------------------------------------------------------------------
    def _create_publishers(self) -> None:
        qos = QoSProfile(depth=100)
        #: The per-cycle topics, by key of CYCLE_TOPICS; only the CyclePublisher publishes.
        self._cycle_pubs = {t.key: self.create_publisher(_CYCLE_TYPES[t.msgtype], t.name, qos)
                            for t in CYCLE_TOPICS}
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self._status_pub = self.create_publisher(DiagnosticStatus, '~/motion_status', latched)
        self._last_status: DiagnosticStatus | None = None
        self._diagnostic_name = self.get_fully_qualified_name().lstrip('/')
        self.create_timer(1.0, self._publish_diagnostics, callback_group=self._report_group)
        self.create_timer(0.05, self._publish_motion_status, callback_group=self._report_group)

    def _topic_publishers(self) -> dict:
        """Return every publisher a recording holds, by key (per-cycle and status topics)."""
        return {**self._cycle_pubs, 'diagnostics': self._diag_pub,
                'motion_status': self._status_pub}

    def _create_inputs(self) -> None:
        goals, stream, wait = self._goal_group, self._stream_group, self._wait_group
        for msg_type, topic, callback, group in (
                (JointState, '~/joint_command', self._on_joint_command, goals),
                (JointTrajectory, '~/joint_trajectory', self._on_joint_trajectory, goals),
                (PoseStamped, '~/cartesian_goal', self._on_cartesian_goal, goals),
                (Float64MultiArray, '~/commands', self._on_commands, stream),
                (JointState, '~/jog/joint', self._on_jog_joint, stream),
                (TwistStamped, '~/jog/twist', self._on_jog_twist, stream)):
            self.create_subscription(msg_type, topic, callback, 10, callback_group=group)
        for srv_type, name, callback, group in (
                (GetPlan, '~/move_to_pose', self._handle_move_to_pose, goals),
                (GetPlan, '~/move_linear', self._handle_move_linear, goals),
                (Trigger, '~/stop', self._handle_stop, wait),
                (SetBool, '~/request_command_mode', self._handle_command_mode, wait),
                (SetBool, '~/record', self._handle_record, self._report_group)):
            self.create_service(srv_type, name, callback, callback_group=group)

    # -- status -----------------------------------------------------------------------------
    def _refuse(self, what: str, reason: str, stamp_ns: int = 0) -> None:
        self.get_logger().error(f'{what} refused: {reason}')
        self._goals.refuse(what, reason, stamp_ns)

    def _publish_motion_status(self) -> None:
        snap, now_ns = self._client.latest(), time.time_ns()
        for level, line in self._events.observe(snap, seen_state(snap, now_ns),
                                                self._goals.take_failed(), now_ns):
            self._log_event(level, line)
        self._compliance.poll(snap)
        msg = motion_status(snap, *self._goals.poll(), now_ns=now_ns,
                            node=self._diagnostic_name)
        if msg != self._last_status:
            self._last_status = msg
            self._status_pub.publish(msg)
            self._recording.add_status('motion_status', now_ns, msg)

    def _log_event(self, level: Level, line: str) -> None:
        # One call per severity: rclpy refuses a change of severity at one call site.
        if level is Level.ERROR:
            self.get_logger().error(line)
        elif level is Level.WARN:
            self.get_logger().warning(line)
        else:
            self.get_logger().info(line)

    def _publish_diagnostics(self) -> None:
        now_ns = time.time_ns()
        name = self._diagnostic_name
        status = link_status(self._client.latest(), now_ns=now_ns, node=name)
        if not self._client.loop_alive:  # how the loop process died, while none runs
            status.level, status.message = DiagnosticStatus.ERROR, self._client.loop_failure
        array = DiagnosticArray(status=[
            status, publishing_status(self._publisher.counts(), self._recording.state(),
                                      node=name)])
        array.header.stamp = time_from_ns(now_ns)
        self._diag_pub.publish(array)
        self._recording.add_status('diagnostics', now_ns, array)

    # -- inputs -----------------------------------------------------------------------------
    def _guarded(self, what: str, stamp_ns: int, action) -> MotionHandle | None:
        try:
            handle = action()
        except (BridgeError, ValueError) as err:
            self._refuse(what, str(err), stamp_ns)
            return None
        if handle is not None:
            self._goals.track(handle, what, stamp_ns)
        return handle

    def _on_joint_command(self, msg: JointState) -> None:
        stamp = ns_from_time(msg.header.stamp)
        self._guarded('joint_command', stamp, lambda: self._client.move_joints(
            joint_vector_from_msg(msg.position, msg.name, self._joint_names, 'position')))

    def _on_commands(self, msg: Float64MultiArray) -> None:
        self._guarded('commands', 0, lambda: self._client.stream_joints(msg.data))

    def _on_joint_trajectory(self, msg: JointTrajectory) -> None:
        stamp = ns_from_time(msg.header.stamp)

        def action():
            points, velocities, accelerations = trajectory_from_msg(msg, self._joint_names)
            return self._client.move_trajectory(points, velocities, accelerations)
        self._guarded('joint_trajectory', stamp, action)

    def _on_cartesian_goal(self, msg: PoseStamped) -> None:
        stamp = ns_from_time(msg.header.stamp)
        self._guarded('cartesian_goal', stamp, lambda: self._client.move_pose(
            self._goal_matrix(msg)))

    def _on_jog_joint(self, msg: JointState) -> None:
        self._guarded('jog/joint', 0, lambda: self._client.jog_joints(
            joint_vector_from_msg(msg.velocity, msg.name, self._joint_names, 'velocity')))

    def _on_jog_twist(self, msg: TwistStamped) -> None:
        def action():
            frame = msg.header.frame_id
            if frame in ('', self._base_frame):
                ref = 'base'
            elif frame == self._tool_frame_name():
                ref = 'tool'
            else:
                raise ValueError(f'unknown jog frame {frame!r}: use "" or '
                                 f'{self._base_frame!r} (base) or '
                                 f'{self._tool_frame_name()!r} (tool)')
            t = msg.twist
            return self._client.jog_cartesian((t.linear.x, t.linear.y, t.linear.z,
                                               t.angular.x, t.angular.y, t.angular.z), ref)
        self._guarded('jog/twist', 0, action)

    def _tool_frame_name(self) -> str:
        return str(self.get_parameter('active_tool').value)

    def _goal_matrix(self, msg: PoseStamped):
        """Return a goal pose in the base frame; ``world`` goals go through world_offset."""
        frame = msg.header.frame_id
        if frame == WORLD_FRAME:
            return self._tools.to_base(matrix_from_pose(msg.pose))
        if frame not in ('', self._base_frame):
            raise ValueError(f'unknown goal frame {frame!r}: use "" or {self._base_frame!r} '
                             f'(base) or {WORLD_FRAME!r} (world_offset applies)')
        return matrix_from_pose(msg.pose)

    # -- services ---------------------------------------------------------------------------
    def _handle_move_to_pose(self, request: GetPlan.Request, response: GetPlan.Response):
        return self._plan_service('move_to_pose', request, response, linear=False)

    def _handle_move_linear(self, request: GetPlan.Request, response: GetPlan.Response):
        return self._plan_service('move_linear', request, response, linear=True)

    def _plan_service(self, what: str, request, response, *, linear: bool):
        goal = request.goal
        stamp = ns_from_time(goal.header.stamp) or time.time_ns()
        response.plan.header.frame_id = self._base_frame
        response.plan.header.stamp = time_from_ns(stamp)
        try:
            target = self._goal_matrix(goal)
            if linear:
                handle, path = self._client.move_linear(target, with_path=True)
            else:
                handle, path = self._client.move_pose(target, with_path=True)
        except (BridgeError, ValueError) as err:
            self._refuse(what, str(err), stamp)
            return response
        self._goals.track(handle, what, stamp)
        response.plan.poses = [pose_stamped(rows, self._base_frame, stamp) for rows in path]
        return response

    def _handle_stop(self, request: Trigger.Request, response: Trigger.Response):
        handle = self._client.stop()
        status = handle.wait(STOP_WAIT_S)
        response.success = handle.succeeded
        response.message = f'stop {status.name.lower()}' + (
            f': {handle.reason}' if handle.reason else '')
        return response

    def _handle_command_mode(self, request: SetBool.Request, response: SetBool.Response):
        handle = self._client.request_command_mode(request.data)
        status = handle.wait(COMMAND_MODE_WAIT_S)
        response.success = handle.succeeded
        response.message = handle.reason or status.name.lower()
        return response

    def _handle_record(self, request: SetBool.Request, response: SetBool.Response):
        if request.data:
            directory = str(self.get_parameter('record_directory').value)
            response.success, response.message = self._recording.start(directory)
            if response.success and self._last_status is not None:
                self._recording.add_status('motion_status', time.time_ns(), self._last_status)
        else:
            response.success, response.message = self._recording.stop()
        if response.success:
            self.get_logger().info(f'~/record: {response.message}')
        else:
            self.get_logger().error(f'~/record {str(request.data).lower()}: {response.message}')
        return response

    def release_arm(self, timeout_s: float = RELEASE_WAIT_S) -> None:
        """
        Hand the arm back to the KRC before the node ends: a normal stop, not a fault.

        In command mode (or on the way to it) the loop stops any motion jerk-limited and asks
        the KRL program for monitor mode (``~/request_command_mode`` false); this waits up
        to ``timeout_s`` for the KRC to be in monitor mode. Never raises.
        """
        busy = (LoopState.COMMAND, LoopState.REQUESTING)
        snap = self._client.latest()
        if snap is None or seen_state(snap, time.time_ns()) not in busy:
            return
        try:
            self._client.request_command_mode(False)
        except BridgeError as err:
            self.get_logger().warning(f'shutting down in command mode: {err}')
            return
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            snap = self._client.latest()
            if seen_state(snap, time.time_ns()) not in busy:
                return
            time.sleep(0.01)
        self.get_logger().warning(f'shutting down: the KRC did not take the arm back within '
                                  f'{timeout_s:g} s')

    def destroy_node(self) -> None:
        """
        Close down in order; never raises.

        Hand the arm back (:meth:`release_arm`), stop capturing a demonstration, finish a
        recording, stop publishing and the loop, remove the state ring, then destroy the
        node.
        """
        for what, close in (('the arm', self.release_arm),
                            ('the demonstration', self._teach.close),
                            ('the recording', self._recording.stop),
                            ('the cycle publisher', self._publisher.close),
                            ('the control loop', self._client.close),
                            ('the state ring', self._ring.close)):
            try:
                close()
            except Exception as err:  # noqa: B902 - shutdown must go on
                self.get_logger().warning(f'closing {what}: {err}')
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """
    Run the bridge node until Ctrl-C or shutdown.

    A bad parameter value or parameter file ends the process at start with exit code 1 and
    one line on stderr that names it; Ctrl-C ends it without a traceback.
    """
    for path in _params_files(sys.argv if args is None else args):
        _check_params_file(path)
    interrupted = _take_interrupts()
    try:
        rclpy.init(args=args)
    except RCLError as err:  # e.g. a params file that does not exist or is not YAML
        raise SystemExit(f'lwr4_bridge: cannot start: {_rcl_text(err)}') from None
    if interrupted:
        rclpy.try_shutdown()
        return
    node = None
    try:
        node = BridgeNode()
        executor = MultiThreadedExecutor(num_threads=EXECUTOR_THREADS)
        executor.add_node(node)
        executor.spin()
    except ExternalShutdownException:
        pass
    except (BridgeError, ValueError, ParameterException) as err:
        if node is not None:
            raise
        raise SystemExit(f'lwr4_bridge: {err}') from None
    except RCLError:
        if rclpy.ok():
            raise
        # Ctrl-C while the node was being built: rclpy shut the context under it.
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def _take_interrupts() -> list[int]:
    """
    Make SIGINT only end the spin; return the list it appends to (signals before rclpy.init).

    rclpy's own handler shuts the context down (the spin returns, the node closes in order)
    and then calls the Python handler it found. Python's default one raises
    KeyboardInterrupt wherever the main thread is, e.g. in the executor's thread pool as it
    starts a worker: that worker is never told to end, and the process hangs at exit. This
    handler raises nothing; it notes signals that come before rclpy's handler is in place.
    """
    seen: list[int] = []
    signal.signal(signal.SIGINT, lambda signum, _frame: seen.append(signum))
    return seen


def _params_files(argv: list[str]) -> list[str]:
    """Return the paths given with ``--params-file`` in a command line."""
    return [argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg == '--params-file']


def _check_params_file(path: str) -> None:
    """
    Exit with one line if ``path`` cannot be read as YAML.

    rcl would refuse it too, but with a log line of its own before the error and C source
    locations in it.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            yaml.safe_load(stream)
    except (OSError, yaml.YAMLError) as err:
        text = ' '.join(str(err).split())
        raise SystemExit(f'lwr4_bridge: parameter file {path}: {text}') from None


def _rcl_text(err: RCLError) -> str:
    """Return an rcl error without its C source locations (``, at /path/file.c:123``)."""
    return re.sub(r', at [^,]+\.c:\d+', '', str(err)).removeprefix('failed to initialize rcl: ')


if __name__ == '__main__':
    main()
