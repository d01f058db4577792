# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The pendant's ROS side: a client of one bridge node, with no UI.

It talks to the node only through its topics, services and parameters (see
``msg_docs/ros_interface.md``), so it drives the simulator and the robot alike, in any
namespace. Its own executor spins in a thread; every method may be called from any thread
(the UI's). ``joint_states`` comes at the FRI rate (1 kHz) but is shown at the view's rate:
its subscription (depth 1) belongs to a second node that no executor spins, and
:meth:`PendantClient.joints` takes the newest sample when asked. The pendant does nothing per
cycle (a callback per message cost its executor and the interpreter lock a thousand wake-ups
a second, which delayed its jog commands).
"""

from __future__ import annotations

import os
import threading
import time
from typing import Callable, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped
from lwr4_fri_bridge.kinematics import forward_kinematics
from lwr4_fri_bridge.kinematics.pose import kuka_from_matrix, matrix_from_kuka
from lwr4_fri_bridge.kinematics.tools import tool_config_from_params, ToolConfig
from lwr4_fri_bridge.ros.client_messages import (LATCHED, parameter_value, pose_msg,
                                                 python_value)
from lwr4_fri_bridge.ros.conversions import time_from_ns
from lwr4_fri_bridge.ros.goal_status import GoalReport
from lwr4_fri_bridge.ros.move_cli import MoveError, NodeNotFound, Refused, TimedOut
from lwr4_fri_bridge.ros.pendant.view import Live
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

#: The node's parameters the pendant reads at start.
SETUP_PARAMETERS = ('joint_names', 'base_frame', 'world_offset', 'tool_names', 'active_tool',
                    'speed_override', 'max_joint_velocity', 'max_cartesian_speed')
#: The node's teach services of type Trigger, under ``~/teach/``.
TEACH_TRIGGERS = ('record', 'clear', 'replay', 'replay_demonstration')
#: Speed limit of TCP rotation in a Cartesian jog at 100 %, rad/s (the motion's default).
MAX_ANGULAR_SPEED = 1.5707963267948966
#: ``/diagnostics`` comes at 1 Hz: a parameter this pendant set is shown as set for this
#: long, then as the node reports it, s.
DIAGNOSTICS_LAG_S = 2.5
#: Frame id of goals in the world frame (the node's ``world``).
WORLD_FRAME = 'world'


class PendantClient:
    """
    A ROS client of the bridge node at ``<ns>/<node>``.

    :param ns: the node's namespace (``''`` or ``/left``)
    :param node: the node's name
    :param context: the rclpy context (initialised by the caller); None: the default
    """

    def __init__(self, ns: str = '', node: str = 'lwr4_fri_bridge',
                 context: Context | None = None) -> None:
        """Create the node, its subscriptions, publishers and clients; start spinning."""
        ns = ns.rstrip('/')
        if ns and not ns.startswith('/'):
            ns = '/' + ns
        self.ns, self.bridge = ns, f'{ns}/{node}'
        self._context = context
        self._node = Node(f'lwr4_pendant_{os.getpid()}', context=context)
        self._lock = threading.Lock()
        self._joint_raw: bytes | None = None
        self._joint_lock = threading.Lock()
        self.joint_messages = 0  # joint_states samples taken
        self._status: dict[str, str] = {}
        self._link: dict[str, str] = {}
        self._link_message = ''
        self._link_name = f'{self.bridge.lstrip("/")}: FRI link'
        self.sent_stamps: set[int] = set()
        self.jogged = False  # a jog sent since the last stop
        self.teach_replayed = False  # a ~/teach replay started since the last stop
        self.last_stamp = 0  # of the last goal sent
        self._last_goal: Callable[[], int] | None = None
        self._set_at: dict[str, float] = {}  # when this pendant set a parameter last
        n, b = self._node, self.bridge
        fresh = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        # Never spun: joints() takes the newest sample itself (module docstring).
        self._joint_node = Node(f'lwr4_pendant_{os.getpid()}_joints', context=context)
        self._joint_sub = self._joint_node.create_subscription(
            JointState, f'{ns}/joint_states', lambda _: None, fresh, raw=True)
        n.create_subscription(DiagnosticStatus, f'{b}/motion_status', self._on_status,
                              LATCHED)
        n.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        self._jog_joint = n.create_publisher(JointState, f'{b}/jog/joint', 10)
        self._jog_twist = n.create_publisher(TwistStamped, f'{b}/jog/twist', 10)
        self._joint_command = n.create_publisher(JointState, f'{b}/joint_command', 10)
        self._clients = {name: n.create_client(srv, f'{b}/{name}') for srv, name in (
            (Trigger, 'stop'), (GetPlan, 'move_to_pose'), (GetPlan, 'move_linear'),
            (GetParameters, 'get_parameters'), (SetParameters, 'set_parameters'),
            *((Trigger, f'teach/{what}') for what in TEACH_TRIGGERS),
            (SetBool, 'teach/demonstration'))}
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(n)
        self._running = True
        self._thread = threading.Thread(target=self._spin, name='pendant-ros', daemon=True)
        self._thread.start()
        self.tools: ToolConfig | None = None
        self.params: dict[str, object] = {}

    # -- spinning and callbacks ------------------------------------------------------------
    def _spin(self) -> None:
        ok = (self._context.ok if self._context is not None else rclpy.ok)
        while self._running and ok():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: B902 - the context shut down under us
                if self._running and ok():
                    raise
                return

    def _on_status(self, msg: DiagnosticStatus) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        values['message'] = msg.message
        with self._lock:
            self._status = values

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == self._link_name:
                with self._lock:
                    self._link = {kv.key: kv.value for kv in status.values}
                    self._link_message = status.message

    def close(self) -> None:
        """Stop spinning and destroy the node; never raises."""
        self._running = False
        self._thread.join(timeout=2.0)
        try:
            self._executor.shutdown(timeout_sec=1.0)
            self._node.destroy_node()
            with self._joint_lock:
                self._joint_node.destroy_node()
        except Exception:  # noqa: B902 - closing must go on
            pass

    # -- services and parameters -----------------------------------------------------------
    def call(self, name: str, request, timeout_s: float = 5.0):
        """Call a service of the bridge from any thread; raise a MoveError saying why."""
        client = self._clients[name]
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise NodeNotFound(f'the bridge node {self.bridge!r} does not offer {name} '
                               '(is lwr4_bridge running, in this ROS domain?)')
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: done.set())
        if not done.wait(timeout_s):
            raise TimedOut(f'{name} did not answer within {timeout_s:g} s')
        return future.result()

    def get_parameters(self, names: Sequence[str], timeout_s: float = 5.0) -> dict:
        """Return the values of parameters of the bridge, by name."""
        result = self.call('get_parameters', GetParameters.Request(names=list(names)),
                           timeout_s)
        return {name: python_value(v) for name, v in zip(names, result.values)}

    def set_parameter(self, name: str, value, timeout_s: float = 5.0) -> None:
        """Set one parameter of the bridge; raise Refused with the node's reason."""
        request = SetParameters.Request(
            parameters=[ParameterMsg(name=name, value=parameter_value(value))])
        result = self.call('set_parameters', request, timeout_s).results[0]
        if not result.successful:
            raise Refused(f'the bridge refused {name} = {value!r}: {result.reason}')
        with self._lock:
            self.params[name] = value
            self._set_at[name] = time.monotonic()

    def read_setup(self, timeout_s: float = 10.0) -> None:
        """Read the node's joint names, frames, tools and limits (once, at start)."""
        params = self.get_parameters(SETUP_PARAMETERS, timeout_s)
        tool_names = list(params['tool_names'] or ['flange'])
        tool_values = self.get_parameters([f'tools.{t}' for t in tool_names if t != 'flange'],
                                          timeout_s) if len(tool_names) > 1 else {}
        self.tools = tool_config_from_params({
            'base_frame': params['base_frame'], 'world_offset': params['world_offset'],
            'tool_names': tool_names, 'active_tool': params['active_tool'],
            'tools': {k.removeprefix('tools.'): v for k, v in tool_values.items()}},
            source=f'parameters of {self.bridge}')
        with self._lock:
            self.params = params

    # -- what the node reports ---------------------------------------------------------------
    def joints(self) -> tuple[float, ...] | None:
        """Return the latest measured joint positions, FRI order, rad (None: none yet)."""
        sub = self._joint_sub
        with self._joint_lock:
            try:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
            except Exception:  # noqa: B902 - closed under us: the last sample stands
                taken = None
            if taken is not None:
                self._joint_raw = taken[0]
                self.joint_messages += 1
            raw = self._joint_raw
        if raw is None:
            return None
        return tuple(deserialize_message(raw, JointState).position)

    def status(self) -> dict[str, str]:
        """Return the latest ``~/motion_status`` values (plus ``message``)."""
        with self._lock:
            return dict(self._status)

    def _reported(self, name: str, key: str) -> str | None:
        """Return a parameter as ``/diagnostics`` reports it, or as set here if more recent."""
        with self._lock:
            recent = time.monotonic() - self._set_at.get(name, -1e9) < DIAGNOSTICS_LAG_S
            if key in self._link and not recent:
                return self._link[key]
            value = self.params.get(name)
            return None if value is None else str(value)

    def tool(self) -> str:
        """Return the node's active tool."""
        return self._reported('active_tool', 'tool') or ''

    def override(self) -> float | None:
        """Return the node's speed override, 0.01..1 (None: not known yet)."""
        value = self._reported('speed_override', 'speed override')
        return None if value is None else float(value)

    def tcp_base(self, joints: Sequence[float]):
        """Return the active tool's TCP in the base as a 4x4 matrix (metres)."""
        return forward_kinematics(joints, self.tools.tool_transform(self.tool()))

    def live(self) -> Live:
        """Return everything the view shows, as reported last."""
        joints = self.joints()
        base = world = None
        if joints is not None and self.tools is not None:
            tcp = self.tcp_base(joints)
            base, world = kuka_from_matrix(tcp), kuka_from_matrix(self.tools.to_world(tcp))
        with self._lock:
            link, message, status = dict(self._link), self._link_message, dict(self._status)
        return Live(joints=joints, tcp_base=base, tcp_world=world, link=link,
                    link_message=message, status=status, override=self.override(),
                    tool=self.tool())

    # -- commands ----------------------------------------------------------------------------
    def jog_joint(self, velocities: Sequence[float]) -> None:
        """Publish one joint jog command (rad/s, FRI order)."""
        self.jogged = True
        self._jog_joint.publish(JointState(velocity=[float(v) for v in velocities]))

    def jog_twist(self, twist: Sequence[float], tool_frame: bool) -> None:
        """Publish one Cartesian jog command (m/s, rad/s), in the base or the tool frame."""
        self.jogged = True
        msg = TwistStamped()
        msg.header.frame_id = self.tool() if tool_frame else ''
        t = msg.twist
        (t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y,
         t.angular.z) = (float(v) for v in twist)
        self._jog_twist.publish(msg)

    def _stamp(self) -> int:
        stamp = time.time_ns()
        self.sent_stamps.add(stamp)
        self.last_stamp = stamp
        return stamp

    def resend_last_goal(self) -> int | None:
        """
        Send the last goal again, to the same target (e.g. after a KRC fallback ended it).

        :return: its new stamp, None if no goal was sent yet
        """
        return None if self._last_goal is None else self._last_goal()

    def move_joints(self, q: Sequence[float]) -> int:
        """Send a joint goal (rad, FRI order); return its stamp (ns) for ~/motion_status."""
        q = [float(v) for v in q]

        def send() -> int:
            stamp = self._stamp()
            msg = JointState(position=q)
            msg.header.stamp = time_from_ns(stamp)
            self._joint_command.publish(msg)
            return stamp
        self._last_goal = send
        return send()

    def move_pose(self, kuka: Sequence[float], frame: str, linear: bool,
                  timeout_s: float = 10.0) -> tuple[int, bool]:
        """
        Send a Cartesian goal for the active tool: KUKA X Y Z (mm) A B C (deg).

        :param frame: ``world``, ``base`` or ``tool`` (relative to the current TCP, in its
            coordinates)
        :param linear: LIN (``~/move_linear``) instead of PTP (``~/move_to_pose``)
        :return: the goal's stamp (ns) and whether the node took it (False: refused, the
            reason comes on ``~/motion_status``)
        """
        values = list(kuka)
        frame_id = ''
        if frame == WORLD_FRAME:
            frame_id = WORLD_FRAME
        elif frame == 'tool':
            joints = self.joints()
            if joints is None:
                raise MoveError('no joint_states from the node yet: the tool frame is unknown')
            values = list(kuka_from_matrix(self.tcp_base(joints) @ matrix_from_kuka(values)))
        elif frame != 'base':
            raise ValueError(f'goal frame must be world, base or tool, got {frame!r}')
        service = 'move_linear' if linear else 'move_to_pose'

        def send() -> tuple[int, bool]:
            stamp = self._stamp()
            request = GetPlan.Request()
            request.goal = pose_msg(values, stamp, frame_id)
            return stamp, bool(self.call(service, request, timeout_s).plan.poses)
        self._last_goal = lambda: send()[0]
        return send()

    def stop(self, timeout_s: float = 6.0) -> str:
        """Stop any motion (``~/stop``); return the node's answer."""
        self.jogged = self.teach_replayed = False
        return self.call('stop', Trigger.Request(), timeout_s).message

    def teach(self, what: str, on: bool | None = None, timeout_s: float = 20.0
              ) -> tuple[bool, str]:
        """
        Call ``~/teach/<what>`` (``on``: ``~/teach/demonstration`` true or false).

        :return: the node's (success, message)
        :raises MoveError: the node does not offer it or did not answer
        """
        if on is None:
            result = self.call(f'teach/{what}', Trigger.Request(), timeout_s)
            self.teach_replayed |= what.startswith('replay') and result.success
        else:
            result = self.call('teach/demonstration', SetBool.Request(data=on), timeout_s)
        return result.success, result.message

    def stop_async(self, done: Callable[[str], None] | None = None) -> None:
        """Ask ``~/stop`` without waiting; ``done`` gets the answer (or the error) later."""
        def run() -> None:
            try:
                text = self.stop()
            except MoveError as err:
                text = str(err)
            if done is not None:
                done(text)
        threading.Thread(target=run, name='pendant-stop', daemon=True).start()

    def wait_goal(self, stamp_ns: int, timeout_s: float,
                  cancelled: Callable[[], bool] = lambda: False) -> GoalReport | None:
        """
        Wait until ``~/motion_status`` reports the goal stamped ``stamp_ns`` as ended.

        :return: how it ended; None on timeout or when ``cancelled()`` turned true
        """
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not cancelled():
            last = GoalReport.from_last_values(self.status())
            if last is not None and last.stamp_ns == stamp_ns and last.state.done:
                return last
            time.sleep(0.02)
        return None

    def moving_for_us(self) -> bool:
        """Return True if the arm runs a goal or a jog this pendant started."""
        status = self.status()
        if status.get('motion', 'IDLE') == 'IDLE' and not status.get('active_goal'):
            return False
        stamp = status.get('active_goal_stamp_ns', '0')
        active = status.get('active_goal', '')
        return ((self.jogged and active.startswith('jog/'))
                or (self.teach_replayed and active.startswith('teach/replay'))
                or (stamp.isdigit() and int(stamp) in self.sent_stamps))
