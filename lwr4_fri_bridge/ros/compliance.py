# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Compliance on the ROS side: the control-mode and gain parameters, the additional loads.

Run-time parameters (``msg_docs/compliance.md``): ``control_mode`` (``position``,
``joint_impedance``, ``cartesian_impedance``, ``hand_guiding``), ``joint_stiffness`` (7,
Nm/rad, 0..5000), ``joint_damping`` (7, 0..1), ``cartesian_stiffness`` (6: x y z N/m
0..5000, rx ry rz Nm/rad 0..300) and ``cartesian_damping`` (6, 0..1). A change of
``control_mode`` is refused at once while a goal runs; otherwise the switch starts and is
followed as the goal ``control_mode`` in ``~/motion_status``; if it fails, the parameter
goes back to the mode the arm is in. Topics: ``~/additional_torque``
(``std_msgs/Float64MultiArray``, 7 Nm, only in joint_impedance) and
``~/additional_wrench`` (``geometry_msgs/WrenchStamped`` in the base frame, N and Nm, only
in cartesian_impedance); refused otherwise, as goals are.
"""

from __future__ import annotations

import time
from typing import Callable, Mapping

from geometry_msgs.msg import WrenchStamped
from lwr4_fri_bridge.errors import BridgeError
from lwr4_fri_bridge.loop.client import LoopClient
from lwr4_fri_bridge.loop.handles import MotionHandle
from lwr4_fri_bridge.loop.messages import GoalStatus, MotionKind, Snapshot
from lwr4_fri_bridge.loop.modes import ControlMode, Gains
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

_DEFAULT = Gains()
#: (name, default, description, run-time) of the compliance parameters.
COMPLIANCE_PARAMETERS = (
    ('control_mode', ControlMode.POSITION.value,
     'position, joint_impedance, cartesian_impedance or hand_guiding (switched at run time; '
     'refused while a goal runs)'),
    ('joint_stiffness', list(_DEFAULT.joint_stiffness),
     'joint impedance stiffness per joint, Nm/rad, 0..5000 (ramped)'),
    ('joint_damping', list(_DEFAULT.joint_damping),
     'joint impedance damping ratio per joint, 0..1'),
    ('cartesian_stiffness', list(_DEFAULT.cartesian_stiffness),
     'Cartesian stiffness x y z (N/m, 0..5000) rx ry rz (Nm/rad, 0..300), base frame (ramped)'),
    ('cartesian_damping', list(_DEFAULT.cartesian_damping),
     'Cartesian damping ratio x y z rx ry rz, 0..1'),
)
NAMES = frozenset(name for name, _, _ in COMPLIANCE_PARAMETERS)
_GAINS = ('joint_stiffness', 'joint_damping', 'cartesian_stiffness', 'cartesian_damping')
#: ``control_mode`` follows the loop's mode once they have differed this long, s.
FOLLOW_AFTER_S = 1.0
#: ``Snapshot.control_mode`` -> the parameter's value.
MODE_VALUES = tuple(mode.value for mode in ControlMode)
#: The keys :func:`mode_values` adds to ``~/motion_status`` and ``/diagnostics``, in order.
MODE_KEYS = ('control_mode', 'joint_stiffness', 'joint_damping', 'cartesian_stiffness',
             'cartesian_damping', 'additional_torque', 'additional_wrench')
Guarded = Callable[[str, int, Callable[[], MotionHandle]], MotionHandle | None]


def gains_from(value: Callable[[str], object]) -> Gains:
    """Return the validated gains of the parameter values ``value(name)``."""
    return Gains(*(tuple(float(v) for v in value(name)) for name in _GAINS)).validated()


def mode_values(snap: Snapshot | None) -> dict[str, str]:
    """Return the control mode and the gains sent, as ``~/motion_status`` lists them."""
    def text(values: tuple[float, ...]) -> str:
        return ' '.join(f'{v:g}' for v in values)
    if snap is None:
        return dict.fromkeys(MODE_KEYS, '')
    return {'control_mode': MODE_VALUES[snap.control_mode],
            'joint_stiffness': text(snap.jnt_stiffness), 'joint_damping': text(snap.jnt_damping),
            'cartesian_stiffness': text(snap.cart_stiffness),
            'cartesian_damping': text(snap.cart_damping),
            'additional_torque': text(snap.add_jnt_trq),
            'additional_wrench': text(snap.add_tcp_ft)}


class CompliancePort:
    """
    The node's compliance interface: parameter changes, the load topics, the revert.

    :param node: the bridge node (its parameters and subscriptions)
    :param client: the control loop
    :param guarded: the node's ``_guarded`` (calls an action, tracks or refuses the goal)
    :param base_frame: the frame an additional wrench must be given in ('' is taken as it)
    :param group: the callback group of the load topics
    """

    def __init__(self, node: Node, client: LoopClient, guarded: Guarded, base_frame: str,
                 group) -> None:
        """Subscribe the load topics."""
        self._node = node
        self._client = client
        self._guarded = guarded
        self._base_frame = base_frame
        self._switch: MotionHandle | None = None
        self._differs_since: float | None = None
        self._reverting = False
        node.create_subscription(Float64MultiArray, '~/additional_torque', self._on_torque, 10,
                                 callback_group=group)
        node.create_subscription(WrenchStamped, '~/additional_wrench', self._on_wrench, 10,
                                 callback_group=group)

    def apply(self, changes: Mapping[str, object], current: Callable[[str], object]) -> str:
        """
        Take run-time changes of the compliance parameters; return why they are refused ('').

        :param changes: the new values by name (only compliance parameters)
        :param current: the value of a parameter now, by name
        """
        if self._reverting:
            return ''
        try:
            if NAMES.intersection(changes) - {'control_mode'}:
                self._client.set_gains(gains_from(lambda n: changes.get(n, current(n))))
            if 'control_mode' in changes:
                return self._switch_to(str(changes['control_mode']))
        except (BridgeError, ValueError, TypeError) as err:
            return str(err)
        return ''

    def _switch_to(self, value: str) -> str:
        if value not in MODE_VALUES:
            return f'control_mode {value!r} is not one of {", ".join(MODE_VALUES)}'
        snap = self._client.latest()
        if snap is not None and (snap.goal_id or snap.motion is not MotionKind.IDLE):
            return (f'refused: goal {snap.goal_id} is running; stop it before switching the '
                    'control mode')
        if self._switch is not None and not self._switch.done:
            return 'refused: a control-mode switch is under way'
        self._switch = self._guarded('control_mode', self._node.get_clock().now().nanoseconds,
                                     lambda: self._client.set_control_mode(value))
        return '' if self._switch is not None else 'refused (the reason is on ~/motion_status)'

    def poll(self, snap: Snapshot | None) -> None:
        """
        Keep ``control_mode`` on the arm's mode (status timer).

        After a failed switch it goes back at once; otherwise it follows the loop once they
        have differed for :data:`FOLLOW_AFTER_S` (a loop process started again begins in
        position; a snapshot may lag the end of a switch by a cycle or two).
        """
        switch = self._switch
        if snap is None or (switch is not None and not switch.done):
            return
        actual = MODE_VALUES[snap.control_mode]
        if self._node.get_parameter('control_mode').value == actual:
            self._switch, self._differs_since = None, None
            return
        failed = switch is not None and switch.status is not GoalStatus.SUCCEEDED
        now = time.monotonic()
        if self._differs_since is None:
            self._differs_since = now
        if not failed and now - self._differs_since < FOLLOW_AFTER_S:
            return
        self._switch, self._differs_since = None, None
        why = f'the switch failed: {switch.reason}' if failed else 'the loop runs it'
        self._node.get_logger().error(f'control_mode is {actual} again: {why}')
        self._reverting = True
        try:
            self._node.set_parameters([Parameter('control_mode', value=actual)])
        finally:
            self._reverting = False

    def _on_torque(self, msg: Float64MultiArray) -> None:
        self._guarded('additional_torque', 0,
                      lambda: self._client.set_additional_load('torque', msg.data))

    def _on_wrench(self, msg: WrenchStamped) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        frame = msg.header.frame_id

        def action() -> MotionHandle:
            if frame and frame != self._base_frame:
                raise ValueError(f'an additional wrench must be in {self._base_frame!r}, '
                                 f'not {frame!r}')
            f, t = msg.wrench.force, msg.wrench.torque
            return self._client.set_additional_load('wrench', (f.x, f.y, f.z, t.x, t.y, t.z))
        self._guarded('additional_wrench', stamp, action)
