# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
``lwr4_move``: move the arm from the command line through the bridge node's ROS interface.

Examples::

    lwr4_move pose 550 120 650 50 -10 100          # PTP, mm and deg (KUKA X Y Z A B C)
    lwr4_move pose 360 630 465 175 25 150 --lin    # straight line
    lwr4_move joints 0 30 0 -60 0 60 0             # degrees (--rad for radians)
    lwr4_move stop
    lwr4_move mode joint_impedance                 # switch the control mode
    lwr4_move replay-demonstration BAG --start-s 2 --end-s 30 --speed-scale 0.5

It waits for the motion to end and prints the reached pose, or the reason in plain words;
the exit code says how it ended (listed in ``--help`` and ``msg_docs/ros_interface.md``).
``--speed`` and ``--tool`` apply to this one goal: the node's ``speed_override`` and
``active_tool`` are set for it and put back as they were when the goal ends (or fails, or
the command is interrupted), so a later move without them runs as before.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from lwr4_fri_bridge.errors import BridgeError
from lwr4_fri_bridge.kinematics.pose import kuka_from_matrix
from lwr4_fri_bridge.loop.demonstration import demonstration_trajectory
from lwr4_fri_bridge.loop.modes import ControlMode
from lwr4_fri_bridge.motion import MotionLimits
from lwr4_fri_bridge.ros.client_messages import (format_kuka, LATCHED, parameter_value,
                                                 pose_msg)
from lwr4_fri_bridge.ros.conversions import matrix_from_pose, time_from_ns
from lwr4_fri_bridge.ros.goal_status import GoalReport, GoalState
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


#: Exit codes, as ``lwr4_move --help`` and ``msg_docs/ros_interface.md`` list them.
EXIT_REACHED = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_REFUSED = 3
EXIT_TIMED_OUT = 4
EXIT_NODE_NOT_FOUND = 5
EXIT_INTERRUPTED = 130


class MoveError(RuntimeError):
    """The command could not be carried out; :attr:`exit_code` says how."""

    exit_code = EXIT_FAILED


class Refused(MoveError):
    """The bridge turned a request down (a goal or a parameter value)."""

    exit_code = EXIT_REFUSED


class TimedOut(MoveError):
    """The bridge did not answer, or the motion did not end, in time."""

    exit_code = EXIT_TIMED_OUT


class BadInput(MoveError):
    """What was given cannot be sent (e.g. a bag that is no demonstration); nothing was."""

    exit_code = EXIT_USAGE


class NodeNotFound(MoveError):
    """No bridge node with the given name in this ROS domain."""

    exit_code = EXIT_NODE_NOT_FOUND


class MoveClient(Node):
    """A short-lived ROS client of one bridge node."""

    def __init__(self, bridge: str) -> None:
        """Create the clients and subscriptions for the bridge node at ``bridge``."""
        super().__init__('lwr4_move')
        self._bridge = bridge.rstrip('/')
        self.status: dict[str, str] = {}
        self.create_subscription(DiagnosticStatus, f'{self._bridge}/motion_status',
                                 self._on_status, LATCHED)
        self.joint_pub = self.create_publisher(JointState, f'{self._bridge}/joint_command', 10)

    def _on_status(self, msg: DiagnosticStatus) -> None:
        self.status = {kv.key: kv.value for kv in msg.values}
        self.status['message'] = msg.message

    def latest(self, msg_type, topic: str, timeout_s: float):
        """
        Return one message of a per-cycle topic of the bridge, or None on timeout.

        Subscribed only for this call: listening to a 1 kHz topic the whole time would cost
        the machine (and so the control loop) CPU for nothing.
        """
        got = []
        sub = self.create_subscription(msg_type, f'{self._bridge}/{topic}', got.append, 10)
        try:
            self.spin_until(lambda: bool(got), timeout_s)
        finally:
            self.destroy_subscription(sub)
        return got[-1] if got else None

    def tcp_pose(self, timeout_s: float = 5.0) -> PoseStamped | None:
        """Return the current TCP pose of the active tool (None if none arrived)."""
        return self.latest(PoseStamped, 'tcp_pose', timeout_s)

    def commanded_joints(self, timeout_s: float = 5.0) -> JointState | None:
        """Return the joint positions commanded last (None if none arrived)."""
        return self.latest(JointState, 'commanded_joint_states', timeout_s)

    def spin_until(self, predicate, timeout_s: float) -> bool:
        """Spin until ``predicate()`` holds; return False on timeout."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            rclpy.spin_once(self, timeout_sec=0.02)
        return predicate()

    def call(self, srv_type, name: str, request, timeout_s: float):
        """Call a service of the bridge; raise a MoveError saying why on failure."""
        client = self.create_client(srv_type, f'{self._bridge}/{name}')
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise NodeNotFound(f'the bridge node {self._bridge!r} does not offer {name} '
                               '(is lwr4_bridge running, in this ROS domain?)')
        future = client.call_async(request)
        if not self.spin_until(future.done, timeout_s):
            raise TimedOut(f'{name} did not answer within {timeout_s:g} s')
        return future.result()

    def get_parameter_value(self, name: str, timeout_s: float) -> ParameterValue:
        """Return the value of one parameter of the bridge, as the parameter service gives it."""
        request = GetParameters.Request(names=[name])
        return self.call(GetParameters, 'get_parameters', request, timeout_s).values[0]

    def set_parameter(self, name: str, value, timeout_s: float) -> None:
        """
        Set one parameter of the bridge; raise Refused with the node's reason.

        :param value: a str, a number, or a ``ParameterValue`` as :meth:`get_parameter_value`
            returned it
        """
        request = SetParameters.Request(
            parameters=[ParameterMsg(name=name, value=parameter_value(value))])
        result = self.call(SetParameters, 'set_parameters', request, timeout_s).results[0]
        if not result.successful:
            raise Refused(f'the bridge refused {name} = {value!r}: {result.reason}')

    def wait_goal(self, stamp_ns: int, timeout_s: float) -> GoalReport:
        """Wait until motion_status reports the goal with ``stamp_ns`` as ended; return it."""
        def ended() -> GoalReport | None:
            last = GoalReport.from_last_values(self.status)
            return last if last and last.stamp_ns == stamp_ns and last.state.done else None
        if not self.spin_until(ended, timeout_s):
            raise TimedOut(f'the motion did not end within {timeout_s:g} s '
                           f'({self.status.get("message", "no status")})')
        return ended()


def _report(client: MoveClient, goal: GoalReport) -> int:
    """Print how the goal ended and where the arm is; return the exit code."""
    if goal.state is GoalState.REFUSED:
        print(f'refused: {goal.reason or "no reason given"}', file=sys.stderr)
        return EXIT_REFUSED
    where = 'reached   ' if goal.state is GoalState.SUCCEEDED else 'stopped at'
    tcp = client.tcp_pose()
    if tcp is not None:
        print(where + format_kuka(kuka_from_matrix(matrix_from_pose(tcp.pose))))
    joints = client.commanded_joints()
    if joints is not None:
        print('joints    ' + '  '.join(f'{math.degrees(v):8.3f}' for v in joints.position)
              + ' deg')
    if goal.state is GoalState.SUCCEEDED:
        print('done')
        return EXIT_REACHED
    verb = 'was cancelled' if goal.state is GoalState.CANCELLED else 'failed'
    print(f'the motion {verb}' + (f': {goal.reason}' if goal.reason else ''), file=sys.stderr)
    return EXIT_FAILED


def _run(args: argparse.Namespace, client: MoveClient) -> int:
    """Run the command with its per-goal options, then put the node's parameters back."""
    options = {}
    if args.speed is not None:
        options['speed_override'] = args.speed / 100.0
    if getattr(args, 'tool', None):
        options['active_tool'] = args.tool
    saved = {}
    try:
        for name, value in options.items():
            before = client.get_parameter_value(name, args.timeout)
            client.set_parameter(name, value, args.timeout)
            saved[name] = before
        return _command(args, client)
    finally:
        for name, before in saved.items():
            try:
                client.set_parameter(name, before, args.timeout)
            except MoveError as err:
                print(f'could not put {name} back: {err}', file=sys.stderr)


def _switch_mode(client: MoveClient, mode: str, timeout_s: float, wait_s: float) -> int:
    """Set ``control_mode`` and wait for the switch (goal ``control_mode``) to end."""
    start = time.time_ns()
    client.set_parameter('control_mode', mode, timeout_s)

    def ended() -> GoalReport | None:
        last = GoalReport.from_last_values(client.status)
        return last if (last and last.what == 'control_mode' and last.stamp_ns >= start
                        and last.state.done) else None
    if not client.spin_until(ended, wait_s):
        raise TimedOut(f'the switch to {mode} did not end within {wait_s:g} s '
                       f'({client.status.get("message", "no status")})')
    goal = ended()
    if goal.state is GoalState.SUCCEEDED:
        print(f'control mode {mode}: {goal.reason}')
        return EXIT_REACHED
    print(f'the switch to {mode} failed: {goal.reason}', file=sys.stderr)
    return EXIT_REFUSED if goal.state is GoalState.REFUSED else EXIT_FAILED


def _command(args: argparse.Namespace, client: MoveClient) -> int:
    stamp = time.time_ns()
    if args.command == 'mode':
        return _switch_mode(client, args.mode, args.timeout, args.motion_timeout)
    if args.command == 'replay-demonstration':
        return _replay_demonstration(args, client)
    if args.command == 'stop':
        result = client.call(Trigger, 'stop', Trigger.Request(), args.timeout)
        print(result.message)
        return EXIT_REACHED if result.success else EXIT_FAILED
    if args.command == 'pose':
        target = list(args.values)
        print('target    ' + format_kuka(tuple(target)))
        request = GetPlan.Request()
        request.goal = pose_msg(target, stamp)
        service = 'move_linear' if args.lin else 'move_to_pose'
        result = client.call(GetPlan, service, request, args.timeout)
        if not result.plan.poses:
            return _report(client, client.wait_goal(stamp, args.timeout))
    else:
        values = [v if args.rad else math.radians(v) for v in args.values]
        msg = JointState(position=values)
        msg.header.stamp = time_from_ns(stamp)
        if not client.spin_until(lambda: client.joint_pub.get_subscription_count() > 0,
                                 args.timeout):
            raise NodeNotFound(f'the bridge node {args.bridge!r} does not listen on '
                               'joint_command (is lwr4_bridge running, in this ROS domain?)')
        client.joint_pub.publish(msg)
    return _report(client, client.wait_goal(stamp, args.motion_timeout))


def _replay_demonstration(args: argparse.Namespace, client: MoveClient) -> int:
    """Send the measured joints of a bag as a trajectory (~/joint_trajectory); wait for it."""
    from lwr4_fri_bridge.ros.bag_demonstration import read_joint_samples
    try:
        samples = read_joint_samples(args.bag, args.topic, args.start_s, args.end_s)
        limits = MotionLimits(**{key: tuple(client.get_parameter_value(
            f'max_joint_{key}', args.timeout).double_array_value)
            for key in ('velocity', 'acceleration', 'jerk')})
        here = client.commanded_joints()
        if here is None:
            raise TimedOut('no commanded_joint_states from the bridge')
        plan = demonstration_trajectory(samples.times, samples.positions, here.position,
                                        limits, speed_scale=args.speed_scale)
    except BridgeError as err:
        raise BadInput(str(err)) from None
    stamp = time.time_ns()
    msg = JointTrajectory(joint_names=list(samples.names))
    msg.header.stamp = time_from_ns(stamp)
    for (q, t), v, a in zip(plan.points, plan.velocities, plan.accelerations):
        msg.points.append(JointTrajectoryPoint(
            positions=list(q), velocities=list(v), accelerations=list(a),
            time_from_start=Duration(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))))
    pub = client.create_publisher(JointTrajectory, f'{args.bridge.rstrip("/")}/joint_trajectory',
                                  10)
    if not client.spin_until(lambda: pub.get_subscription_count() > 0, args.timeout):
        raise NodeNotFound(f'the bridge node {args.bridge!r} does not listen on '
                           'joint_trajectory (is lwr4_bridge running, in this ROS domain?)')
    print(f'replaying {samples.topic}: {plan.samples} samples, '
          f'{samples.times[-1] / args.speed_scale:.2f} s as {len(plan.points)} knots'
          + (f' after a {plan.approach_s:.2f} s approach' if plan.approach_s else ''))
    pub.publish(msg)
    return _report(client, client.wait_goal(stamp, max(args.motion_timeout,
                                                       plan.duration_s + 30.0)))


EPILOG = f"""\
--speed and --tool apply to this one goal only: the node's speed_override and
active_tool are set for it and put back as they were when the goal ends.

exit codes:
  {EXIT_REACHED}    the goal was reached (stop: the arm is at rest)
  {EXIT_FAILED}    the motion failed or was cancelled (the reason is printed)
  {EXIT_USAGE}    wrong command line, or a bag that cannot be replayed (nothing sent)
  {EXIT_REFUSED}    the bridge refused the goal or an option's value; nothing moved
  {EXIT_TIMED_OUT}    the bridge did not answer, or the motion did not end, in time
  {EXIT_NODE_NOT_FOUND}    no bridge node of that name in this ROS domain
  {EXIT_INTERRUPTED}  interrupted (Ctrl-C)"""
USAGE_HEAD = 'lwr4_move [--bridge BRIDGE] [--timeout S] [--motion-timeout S]'
#: How many numbers each goal command takes, and what they are.
COUNTS = {'pose': (6, 'X Y Z (mm) A B C (deg)'), 'joints': (7, 'A1 A2 E1 A3 A4 A5 A6')}
SPEED_HELP = ("speed override for this goal, percent (1..100); the node's speed_override "
              'is put back afterwards')


def build_parser() -> argparse.ArgumentParser:
    """Return the command-line parser."""
    parser = argparse.ArgumentParser(prog='lwr4_move', description=__doc__.strip().split('\n')[0],
                                     epilog=EPILOG,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--bridge', default='/lwr4_fri_bridge',
                        help='bridge node name with namespace (default /lwr4_fri_bridge)')
    parser.add_argument('--timeout', type=float, default=10.0, help='service timeout, s')
    parser.add_argument('--motion-timeout', type=float, default=120.0,
                        help='how long to wait for the motion, s')
    sub = parser.add_subparsers(dest='command', required=True)
    pose = sub.add_parser('pose', usage=f'{USAGE_HEAD} pose [-h] [--lin] [--tool TOOL] '
                          '[--speed SPEED] X Y Z A B C',
                          help='move the active tool to X Y Z (mm) A B C (deg)')
    pose.add_argument('values', type=float, nargs='+', metavar='X Y Z A B C',
                      help='X Y Z in mm, A B C in degrees (KUKA frame of the tool)')
    pose.add_argument('--lin', action='store_true', help='straight line (LIN) instead of PTP')
    pose.add_argument('--tool', help='the tool for this goal (flange, tool1, tool2); the '
                      "node's active_tool is put back afterwards")
    pose.add_argument('--speed', type=float, help=SPEED_HELP)
    joints = sub.add_parser('joints', usage=f'{USAGE_HEAD} joints [-h] [--rad] '
                            '[--speed SPEED] A1 A2 E1 A3 A4 A5 A6',
                            help='move to 7 joint angles (A1 A2 E1 A3 A4 A5 A6)')
    joints.add_argument('values', type=float, nargs='+', metavar='A1 A2 E1 A3 A4 A5 A6',
                        help='7 joint angles, degrees (--rad: radians)')
    joints.add_argument('--rad', action='store_true', help='values are radians, not degrees')
    joints.add_argument('--speed', type=float, help=SPEED_HELP)
    stop = sub.add_parser('stop', help='stop any motion')
    stop.set_defaults(speed=None)
    mode = sub.add_parser('mode', help='switch the control mode (refused while a goal runs)')
    mode.add_argument('mode', choices=[m.value for m in ControlMode])
    mode.set_defaults(speed=None)
    demo = sub.add_parser('replay-demonstration',
                          help='replay the measured joints of a recorder bag (lwr4_record)')
    demo.add_argument('bag', help='the bag directory')
    demo.add_argument('--topic', help='the JointState topic (default: the one joint_states)')
    demo.add_argument('--start-s', type=float, default=0.0,
                      help="the part's start, s after the topic's first message")
    demo.add_argument('--end-s', type=float, help="the part's end, s (default: the last)")
    demo.add_argument('--speed-scale', type=float, default=1.0,
                      help='time stretch of the replay, 0.05..2 (0.5: half as fast)')
    demo.set_defaults(speed=None)
    parser.subparsers = {'pose': pose, 'joints': joints}
    return parser


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command in COUNTS:
        count, names = COUNTS[args.command]
        if len(args.values) != count:
            parser.subparsers[args.command].error(
                f'{args.command} needs {count} numbers, {names}; got {len(args.values)}')
    if args.speed is not None and not 1.0 <= args.speed <= 100.0:
        parser.subparsers[args.command].error(f'--speed {args.speed:g} is outside 1..100 percent')
    rclpy.init()
    client = MoveClient(args.bridge)
    try:
        return _run(args, client)
    except MoveError as err:
        print(f'error: {err}', file=sys.stderr)
        return err.exit_code
    except ValueError as err:  # e.g. a pose of non-finite numbers
        print(f'error: {err}', file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    finally:
        client.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
