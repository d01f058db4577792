# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Compliance through the real node: parameters, load topics, status, lwr4_move mode."""

from __future__ import annotations

from geometry_msgs.msg import WrenchStamped
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from test_node import _lwr4_move, Bridge

JOINT_K = 500.0
PUSH_NM = 5.0
#: As in test_compliance_loop: tau/k within 2 % plus 5e-5 rad.
DEFLECTION_TOLERANCE = 0.02
DEFLECTION_FLOOR = 5e-5


@pytest.fixture(scope='module')
def bridge():
    """Provide a simulator pushing A3 with 5 Nm the whole time, and the bridge node."""
    b = Bridge(sim_args=('--push', f'A3={PUSH_NM}@0-100000'))
    b.external: JointState | None = None
    b.node.create_subscription(JointState, f'{b.bridge}/external_joint_torques',
                               lambda m: setattr(b, 'external', m), 10)
    b.torque_pub = b.node.create_publisher(Float64MultiArray, f'{b.bridge}/additional_torque',
                                           10)
    b.wrench_pub = b.node.create_publisher(WrenchStamped, f'{b.bridge}/additional_wrench', 10)
    assert b.spin_until(lambda: b.torque_pub.get_subscription_count() > 0, 10.0)
    assert b.spin_until(lambda: b.wrench_pub.get_subscription_count() > 0, 10.0)
    yield b
    b.close()


def _wait_mode(bridge: Bridge, mode: str) -> None:
    assert bridge.spin_until(lambda: bridge.status.get('control_mode') == mode
                             and bridge.status.get('state') == 'COMMAND', 30.0), bridge.status


def _last(bridge: Bridge, what: str) -> dict[str, str]:
    assert bridge.spin_until(lambda: bridge.status.get('last_goal') == what, 10.0), bridge.status
    return dict(bridge.status)


def test_gain_and_mode_parameters_are_validated(bridge):
    """Out-of-range gains, a wrong length and an unknown mode are refused with the reason."""
    ok, reason = bridge.set_param('joint_damping', [0.7] * 6 + [1.5])
    assert not ok and 'joint_damping[6] = 1.5 is outside [0, 1]' in reason
    ok, reason = bridge.set_param('cartesian_stiffness', [100.0] * 5)
    assert not ok and 'cartesian_stiffness needs 6 values' in reason
    ok, reason = bridge.set_param('control_mode', 'gravity')
    assert not ok and 'hand_guiding' in reason
    assert bridge.set_param('joint_stiffness', [JOINT_K] * 7) == (True, '')


def test_additional_torque_is_refused_in_position_mode(bridge):
    """The torque topic outside joint_impedance: refused, named on motion_status."""
    assert bridge.status.get('control_mode') == 'position'
    bridge.torque_pub.publish(Float64MultiArray(data=[1.0] * 7))
    status = _last(bridge, 'additional_torque')
    assert status['last_outcome'] == 'FAILED'
    assert 'only in joint_impedance' in status['last_reason']


def test_joint_impedance_deflects_and_the_node_reports_torque_and_gains(bridge):
    """lwr4_move mode joint_impedance: A3 sits tau/k off its set-point; 5 Nm reported."""
    assert bridge.set_param('joint_stiffness', [JOINT_K] * 7) == (True, '')
    result = _lwr4_move(bridge, 'mode', 'joint_impedance')
    assert result.returncode == 0 and 'joint_impedance active' in result.stdout, result
    _wait_mode(bridge, 'joint_impedance')

    def settled() -> bool:
        js = bridge.joint_states[-1] if bridge.joint_states else None
        return (js is not None and bridge.commanded is not None and bridge.external is not None
                and max(abs(v) for v in js.velocity) < 1e-4
                and abs(js.position[3] - bridge.commanded.position[3]) > 0.005)
    assert bridge.spin_until(settled, 30.0)
    deflection = bridge.joint_states[-1].position[3] - bridge.commanded.position[3]
    print(f'node, joint impedance: deflection {deflection:.6f} rad, tau/k '
          f'{PUSH_NM / JOINT_K:.6f} rad')
    assert deflection == pytest.approx(PUSH_NM / JOINT_K, rel=DEFLECTION_TOLERANCE,
                                       abs=DEFLECTION_FLOOR)
    assert bridge.external.effort[3] == pytest.approx(PUSH_NM, abs=1e-3)
    assert bridge.status['joint_stiffness'] == ' '.join(['500'] * 7)
    assert bridge.status['joint_damping'] == ' '.join(['0.7'] * 7)

    def diagnosed_mode() -> str | None:
        keys = {kv.key: kv.value for array in bridge.diagnostics[-3:]
                for status in array.status for kv in status.values}
        return keys.get('control_mode')
    # /diagnostics comes at its own rate: a loaded machine may not have sent one since.
    assert bridge.spin_until(lambda: diagnosed_mode() == 'joint_impedance', 10.0), \
        diagnosed_mode()
    wrench = WrenchStamped()
    wrench.wrench.force.z = 1.0
    bridge.wrench_pub.publish(wrench)
    status = _last(bridge, 'additional_wrench')
    assert status['last_outcome'] == 'FAILED' and 'only in cartesian_impedance' in \
        status['last_reason']
    bridge.torque_pub.publish(Float64MultiArray(data=[0.0] * 7))
    assert _last(bridge, 'additional_torque')['last_outcome'] == 'SUCCEEDED'


def test_mode_switch_is_refused_while_a_goal_runs_and_lwr4_move_goes_back(bridge):
    """A running goal refuses control_mode; lwr4_move mode position ends in position."""
    if bridge.status.get('control_mode') != 'joint_impedance':  # run on its own
        assert _lwr4_move(bridge, 'mode', 'joint_impedance').returncode == 0
    _wait_mode(bridge, 'joint_impedance')
    q = list(bridge.joints())
    q[0] += 0.4
    bridge.pubs['joint_command'].publish(JointState(position=q))
    assert bridge.spin_until(lambda: bridge.status.get('motion') == 'JOINT', 10.0)
    ok, reason = bridge.set_param('control_mode', 'position')
    assert not ok and 'is running' in reason
    assert bridge.spin_until(lambda: bridge.status.get('motion') == 'IDLE', 30.0)
    result = _lwr4_move(bridge, 'mode', 'position')
    assert result.returncode == 0, result
    _wait_mode(bridge, 'position')


def test_teach_services_record_clear_and_replay(bridge):
    """Record two waypoints, replay them (goal teach/replay), clear; replay without refused."""
    bridge.call(Trigger, 'teach/clear', Trigger.Request())
    first = bridge.call(Trigger, 'teach/record', Trigger.Request())
    assert first.success and first.message.startswith('waypoint 1:')
    q0 = list(bridge.joints())
    q1 = list(q0)
    q1[0] += 0.2
    bridge.pubs['joint_command'].publish(JointState(position=q1))
    assert bridge.spin_until(lambda: abs(bridge.joints()[0] - q1[0]) < 1e-6
                             and bridge.status.get('motion') == 'IDLE', 30.0)
    assert bridge.call(Trigger, 'teach/record', Trigger.Request()).message.startswith(
        'waypoint 2:')
    replay = bridge.call(Trigger, 'teach/replay', Trigger.Request())
    assert replay.success, replay.message
    status = _last(bridge, 'teach/replay')
    assert bridge.spin_until(lambda: bridge.status.get('last_goal') == 'teach/replay'
                             and bridge.status.get('last_outcome') == 'SUCCEEDED', 60.0), status
    assert abs(bridge.joints()[0] - q1[0]) < 1e-3
    assert bridge.call(Trigger, 'teach/clear', Trigger.Request()).message == '2 waypoints cleared'
    empty = bridge.call(Trigger, 'teach/replay', Trigger.Request())
    assert not empty.success and 'no waypoints' in empty.message
