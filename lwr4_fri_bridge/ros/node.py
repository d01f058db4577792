# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS 2 node ``lwr4_fri_bridge``: a thin layer over the control loop.

The 1 kHz loop runs in a child process of its own (parameter ``loop_in_process``), so no
ROS callback or publish ever delays an answer to the KRC. Snapshots arrive in this process
on a dispatcher thread, which publishes the per-cycle topics; callbacks and services only
validate, plan and post requests. Every topic, service and parameter is documented in
``msg_docs/ros_interface.md``.
"""

from __future__ import annotations

from dataclasses import replace
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from lwr4_fri_bridge.errors import BridgeError
from lwr4_fri_bridge.kinematics.tools import FLANGE, tool_config_from_params, ToolConfig
from lwr4_fri_bridge.loop.client import LoopClient
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.handles import MotionHandle
from lwr4_fri_bridge.loop.messages import LoopState, MotionKind, Snapshot
from lwr4_fri_bridge.motion import MotionLimits
from lwr4_fri_bridge.robot_types import enum_name, FriQuality, FriState
from lwr4_fri_bridge.ros.conversions import (fill_pose, fill_wrench, joint_vector_from_msg,
                                             matrix_from_pose, new_joint_state, ns_from_time,
                                             pose_stamped, time_from_ns)
from lwr4_fri_bridge.ros.goal_status import GoalReport, GoalTracker
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

#: Frame id of goals given in the world frame (the base sits at ``world_offset`` in it).
WORLD_FRAME = 'world'
DEFAULT_JOINT_NAMES = ['lwr_a1_joint', 'lwr_a2_joint', 'lwr_e1_joint', 'lwr_a3_joint',
                       'lwr_a4_joint', 'lwr_a5_joint', 'lwr_a6_joint']


def _descriptor(text: str, read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, read_only=read_only)


class BridgeNode(Node):
    """Publishes the arm's state at the FRI rate and turns goals into motions."""

    def __init__(self, **kwargs) -> None:
        """Declare parameters, start the control loop and create the ROS interfaces."""
        super().__init__('lwr4_fri_bridge', **kwargs)
        self._declare_parameters()
        p = self.get_parameter
        self._joint_names = list(p('joint_names').value)
        if len(self._joint_names) != 7 or len(set(self._joint_names)) != 7:
            raise BridgeError(f'joint_names needs 7 distinct names, got {self._joint_names}')
        self._tools = self._read_tools()
        self._base_frame = self._tools.base_frame
        self._decimation = int(p('joint_states_decimation').value)
        self._goals = GoalTracker()
        config = LoopConfig(
            bind_address=p('bind_address').value, port=int(p('fri_port').value),
            krc_address=p('krc_address').value or None,
            link_timeout_s=float(p('link_timeout_s').value),
            command_mode_timeout_s=float(p('command_mode_timeout_s').value),
            limits=self._read_limits(),
            tools={name: _rows(self._tools.tool_transform(name))
                   for name in self._tools.tool_names},
            active_tool=self._tools.active_tool,
            jog_timeout_s=float(p('jog_timeout_s').value),
            realtime_priority=int(p('loop_realtime_priority').value),
            nice=int(p('loop_nice').value),
            cpu_wake_latency_us=int(p('loop_cpu_wake_latency_us').value))
        if p('loop_in_process').value:
            self._client = LoopClient.in_process(config)
        else:
            self._client = LoopClient.in_thread(config)
        self.get_logger().info(f'FRI socket bound to {self._client.address[0]}:'
                               f'{self._client.address[1]}; waiting for the KRC')
        self._client.set_override(float(p('speed_override').value))
        self._create_publishers()
        self._create_inputs()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._count = 0
        self._client.add_listener(self._on_snapshot)

    # -- parameters --------------------------------------------------------------------
    def _declare_parameters(self) -> None:
        d = MotionLimits.default()
        ro = True
        self.declare_parameter('fri_port', 49938, _descriptor('local UDP port of FRI', ro))
        self.declare_parameter('bind_address', '0.0.0.0',
                               _descriptor('local address of the FRI socket', ro))
        self.declare_parameter('krc_address', '',
                               _descriptor('accept measurements only from this IP; empty: '
                                           'any', ro))
        self.declare_parameter('joint_names', DEFAULT_JOINT_NAMES,
                               _descriptor('joint names, FRI order A1 A2 E1 A3 A4 A5 A6', ro))
        self.declare_parameter('base_frame', 'lwr_base_link',
                               _descriptor('frame of poses and paths', ro))
        self.declare_parameter('world_offset', [0.0] * 6,
                               _descriptor('pose of the base in the world [x y z a b c], '
                                           'm/rad', ro))
        self.declare_parameter('tool_names', [FLANGE, 'tool1', 'tool2'],
                               _descriptor('selectable tools; flange is the bare flange', ro))
        self.declare_parameter('tools.tool1', [0.0, 0.0, 0.1, 0.0, 0.0, 0.0],
                               _descriptor('TCP of tool1 in the flange [x y z a b c], m/rad',
                                           ro))
        self.declare_parameter('tools.tool2', [0.0, 0.05, 0.12, 0.0, 0.0, 0.7853981633974483],
                               _descriptor('TCP of tool2 in the flange [x y z a b c], m/rad',
                                           ro))
        self.declare_parameter('active_tool', FLANGE, _descriptor('the tool in use'))
        self.declare_parameter('joint_states_decimation', 1,
                               _descriptor('publish the per-cycle topics every N cycles', ro))
        self.declare_parameter('speed_override', 1.0,
                               _descriptor('speed override 0.01..1.0 for every motion'))
        self.declare_parameter('max_joint_velocity', list(d.velocity),
                               _descriptor('joint speed limits, rad/s (<= datasheet)'))
        self.declare_parameter('max_joint_acceleration', list(d.acceleration),
                               _descriptor('joint acceleration limits, rad/s^2'))
        self.declare_parameter('max_joint_jerk', list(d.jerk),
                               _descriptor('joint jerk limits, rad/s^3'))
        self.declare_parameter('max_cartesian_speed', d.linear_velocity,
                               _descriptor('LIN and jog linear speed limit, m/s'))
        self.declare_parameter('jog_timeout_s', 0.1, _descriptor('jog dead-man time, s', ro))
        self.declare_parameter('link_timeout_s', 0.1,
                               _descriptor('no measurement for this long: link lost, s', ro))
        self.declare_parameter('command_mode_timeout_s', 5.0,
                               _descriptor('a goal waits this long for command mode, s', ro))
        self.declare_parameter('loop_in_process', True,
                               _descriptor('run the 1 kHz loop in its own process', ro))
        self.declare_parameter('loop_realtime_priority', LoopConfig.realtime_priority,
                               _descriptor('SCHED_FIFO priority of the loop process, 0 none', ro))
        self.declare_parameter('loop_nice', LoopConfig.nice,
                               _descriptor('nice value of the loop process when '
                                           'loop_realtime_priority is 0', ro))
        self.declare_parameter('loop_cpu_wake_latency_us', LoopConfig.cpu_wake_latency_us,
                               _descriptor('CPU wake-up limit the loop process holds, us '
                                           '(0: idle CPUs poll, -1: leave alone)', ro))

    def _read_tools(self) -> ToolConfig:
        p = self.get_parameter
        names = list(p('tool_names').value)
        params = {'base_frame': p('base_frame').value,
                  'world_offset': list(p('world_offset').value),
                  'tool_names': names, 'active_tool': p('active_tool').value, 'tools': {}}
        for name in names:
            if name == FLANGE:
                continue
            key = f'tools.{name}'
            if not self.has_parameter(key):
                self.declare_parameter(key, Parameter.Type.DOUBLE_ARRAY,
                                       _descriptor(f'TCP of {name} in the flange', True))
            params['tools'][name] = list(self.get_parameter(key).value)
        return tool_config_from_params(params)

    def _read_limits(self, overrides: dict | None = None) -> MotionLimits:
        p = self.get_parameter
        values = {name: (overrides or {}).get(name, p(name).value)
                  for name in ('max_joint_velocity', 'max_joint_acceleration', 'max_joint_jerk',
                               'max_cartesian_speed')}
        return replace(MotionLimits.default(),
                       velocity=tuple(values['max_joint_velocity']),
                       acceleration=tuple(values['max_joint_acceleration']),
                       jerk=tuple(values['max_joint_jerk']),
                       linear_velocity=float(values['max_cartesian_speed']))

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate run-time changes; a bad value is rejected with the reason."""
        limit_changes = {}
        for param in params:
            name = param.name
            try:
                if name == 'speed_override':
                    self._client.set_override(float(param.value))
                elif name == 'active_tool':
                    self._client.set_tool(str(param.value))
                elif name in ('max_joint_velocity', 'max_joint_acceleration', 'max_joint_jerk',
                              'max_cartesian_speed'):
                    limit_changes[name] = param.value
            except (BridgeError, ValueError, TypeError) as err:
                return SetParametersResult(successful=False, reason=f'{name}: {err}')
        if limit_changes:
            try:
                self._client.set_limits(self._read_limits(limit_changes))
            except (BridgeError, ValueError, TypeError) as err:
                return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    # -- interfaces --------------------------------------------------------------------
    def _create_publishers(self) -> None:
        qos = QoSProfile(depth=100)
        self._joint_state_pub = self.create_publisher(JointState, 'joint_states', qos)
        self._commanded_pub = self.create_publisher(JointState, '~/commanded_joint_states', qos)
        self._krc_commanded_pub = self.create_publisher(JointState,
                                                        '~/krc_commanded_joint_states', qos)
        self._tcp_pub = self.create_publisher(PoseStamped, '~/tcp_pose', qos)
        self._krc_tcp_pub = self.create_publisher(PoseStamped, '~/krc_tcp_pose', qos)
        self._wrench_pub = self.create_publisher(WrenchStamped, '~/external_wrench', qos)
        self._ext_torque_pub = self.create_publisher(JointState, '~/external_joint_torques', qos)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self._status_pub = self.create_publisher(DiagnosticStatus, '~/motion_status', latched)
        self._js = new_joint_state(self._joint_names)
        self._cmd_js = new_joint_state(self._joint_names)
        self._krc_js = new_joint_state(self._joint_names)
        self._ext_js = new_joint_state(self._joint_names)
        self._tcp_msg = PoseStamped()
        self._tcp_msg.header.frame_id = self._base_frame
        self._krc_tcp_msg = PoseStamped()
        self._krc_tcp_msg.header.frame_id = self._base_frame
        self._wrench_msg = WrenchStamped()
        self._wrench_msg.header.frame_id = self._base_frame
        self._last_status_key = None
        self.create_timer(1.0, self._publish_diagnostics)
        self.create_timer(0.05, self._publish_motion_status)

    def _create_inputs(self) -> None:
        self.create_subscription(JointState, '~/joint_command', self._on_joint_command, 10)
        self.create_subscription(Float64MultiArray, '~/commands', self._on_commands, 10)
        self.create_subscription(JointTrajectory, '~/joint_trajectory',
                                 self._on_joint_trajectory, 10)
        self.create_subscription(PoseStamped, '~/cartesian_goal', self._on_cartesian_goal, 10)
        self.create_subscription(JointState, '~/jog/joint', self._on_jog_joint, 10)
        self.create_subscription(TwistStamped, '~/jog/twist', self._on_jog_twist, 10)
        self.create_service(GetPlan, '~/move_to_pose', self._handle_move_to_pose)
        self.create_service(GetPlan, '~/move_linear', self._handle_move_linear)
        self.create_service(Trigger, '~/stop', self._handle_stop)
        self.create_service(SetBool, '~/request_command_mode', self._handle_command_mode)

    # -- per-cycle publishing (dispatcher thread) ---------------------------------------
    def _on_snapshot(self, snap: Snapshot) -> None:
        self._count += 1
        if self._count % self._decimation or not self.context.ok():
            return
        try:
            self._publish_cycle(snap)
        except RCLError:
            if self.context.ok():  # a shutdown racing the dispatcher is fine, anything else not
                raise

    def _publish_cycle(self, snap: Snapshot) -> None:
        """Publish the per-cycle topics that have subscribers (the others cost nothing)."""
        stamp = time_from_ns(snap.stamp_ns)
        if self._joint_state_pub.get_subscription_count():
            js = self._js
            js.header.stamp = stamp
            js.position, js.velocity, js.effort = snap.q_msr, snap.qd_est, snap.tau_msr
            self._joint_state_pub.publish(js)
        for pub, msg, values, field in (
                (self._commanded_pub, self._cmd_js, snap.q_cmd, 'position'),
                (self._krc_commanded_pub, self._krc_js, snap.q_krc_cmd, 'position'),
                (self._ext_torque_pub, self._ext_js, snap.tau_ext, 'effort')):
            if pub.get_subscription_count():
                msg.header.stamp = stamp
                setattr(msg, field, values)
                pub.publish(msg)
        for pub, msg, rows in ((self._tcp_pub, self._tcp_msg, snap.tcp),
                               (self._krc_tcp_pub, self._krc_tcp_msg, snap.krc_tcp)):
            if pub.get_subscription_count():
                msg.header.stamp = stamp
                fill_pose(msg.pose, rows)
                pub.publish(msg)
        if self._wrench_pub.get_subscription_count():
            self._wrench_msg.header.stamp = stamp
            fill_wrench(self._wrench_msg, snap.ft_ext)
            self._wrench_pub.publish(self._wrench_msg)

    # -- status -----------------------------------------------------------------------------
    def _refuse(self, what: str, reason: str, stamp_ns: int = 0) -> None:
        self.get_logger().error(f'{what} refused: {reason}')
        self._goals.refuse(what, reason, stamp_ns)

    def _publish_motion_status(self) -> None:
        snap = self._client.latest()
        active, last = self._goals.poll()
        state = snap.state.name if snap else LoopState.WAITING.name
        motion = snap.motion.name if snap else MotionKind.IDLE.name
        key = (state, motion, last, active.stamp_ns if active else 0,
               snap.fault if snap else '')
        if key == self._last_status_key:
            return
        self._last_status_key = key
        msg = DiagnosticStatus(name='lwr4_fri_bridge: motion', hardware_id='lwr4')
        failed = last is not None and last.state.failed
        msg.level = DiagnosticStatus.WARN if failed else DiagnosticStatus.OK
        msg.message = (f'{state.lower()}, {motion.lower()}; last goal: '
                       + (last.summary() if last else 'none'))
        values = {'state': state, 'motion': motion,
                  'active_goal': active.what if active else '',
                  'active_goal_stamp_ns': str(active.stamp_ns) if active else '0',
                  **GoalReport.last_values(last),
                  'fault': snap.fault if snap else ''}
        msg.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        self._status_pub.publish(msg)

    def _publish_diagnostics(self) -> None:
        snap = self._client.latest()
        status = DiagnosticStatus(name='lwr4_fri_bridge: FRI link', hardware_id='lwr4')
        if snap is None:
            status.level = DiagnosticStatus.ERROR
            status.message = 'no measurement from the KRC yet'
        else:
            status.level, status.message = _link_level(snap)
            status.values = [KeyValue(key=k, value=str(v)) for k, v in _diag_values(snap)]
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        self._diag_pub.publish(array)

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
            names = list(msg.joint_names)
            points = [(joint_vector_from_msg(pt.positions, names, self._joint_names,
                                             f'points[{i}].positions'),
                       ns_from_time(pt.time_from_start) * 1e-9)
                      for i, pt in enumerate(msg.points)]
            return self._client.move_trajectory(points)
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
        status = handle.wait(5.0)
        response.success = handle.succeeded
        response.message = f'stop {status.name.lower()}' + (
            f': {handle.reason}' if handle.reason else '')
        return response

    def _handle_command_mode(self, request: SetBool.Request, response: SetBool.Response):
        handle = self._client.request_command_mode(request.data)
        status = handle.wait(2.0)
        response.success = handle.succeeded
        response.message = handle.reason or status.name.lower()
        return response

    def destroy_node(self) -> None:
        """Stop the control loop, then the node; never raises."""
        try:
            self._client.close()
        except Exception as err:  # noqa: B902 - shutdown must go on
            self.get_logger().warning(f'closing the control loop: {err}')
        super().destroy_node()


def _rows(matrix) -> tuple[float, ...] | None:
    flat = tuple(float(v) for v in matrix[:3].reshape(-1))
    identity = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    return None if flat == identity else flat


def _link_level(snap: Snapshot) -> tuple[bytes, str]:
    quality = enum_name(FriQuality, snap.quality)
    state = snap.state.name.lower()
    if snap.state is LoopState.WAITING or snap.drive_error:
        return DiagnosticStatus.ERROR, f'{state}, quality {quality}, drive error ' \
            f'0x{snap.drive_error:02x}' if snap.drive_error else f'{state}: no measurements'
    if snap.state is LoopState.FAULTED or snap.quality < FriQuality.OK:
        return DiagnosticStatus.WARN, f'{state}, quality {quality}' + (
            f': {snap.fault}' if snap.fault else '')
    return DiagnosticStatus.OK, f'{state}, quality {quality}'


def _diag_values(snap: Snapshot) -> list[tuple[str, object]]:
    fri_state = enum_name(FriState, snap.fri_state)
    return [
        ('loop state', snap.state.name), ('FRI state', fri_state),
        ('quality', snap.quality), ('KRL phase', snap.krl_phase),
        ('KRL fallback reason', snap.krl_reason),
        ('KRC answer rate', f'{snap.answer_rate:.4f}'),
        ('KRC latency [ms]', f'{snap.latency * 1e3:.3f}'),
        ('KRC jitter [ms]', f'{snap.jitter * 1e3:.3f}'),
        ('KRC miss rate', f'{snap.miss_rate:.4f}'), ('KRC miss counter', snap.miss_counter),
        ('receive period [ms]', f'{snap.rx_period_s * 1e3:.3f}'),
        ('answer time [us]', f'{snap.answer_time_s * 1e6:.1f}'),
        ('cycle [ms]', f'{snap.dt * 1e3:.1f}'),
        ('lost measurements', snap.lost), ('duplicated', snap.duplicates),
        ('out of order', snap.stale), ('rejected datagrams', snap.rejected),
        ('foreign datagrams', snap.foreign), ('link timeouts', snap.timeouts),
        ('guard trips', snap.guard_trips), ('last guard rule', snap.guard_rule),
        ('drive power', f'0x{snap.power:02x}'), ('drive errors', f'0x{snap.drive_error:02x}'),
        ('drive warnings', f'0x{snap.drive_warning:02x}'),
        ('speed override', f'{snap.override:.2f}'), ('tool', snap.tool),
        ('fault', snap.fault),
    ]


def main(args: list[str] | None = None) -> None:
    """Run the bridge node until Ctrl-C or shutdown."""
    rclpy.init(args=args)
    node = None
    try:
        node = BridgeNode()
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
