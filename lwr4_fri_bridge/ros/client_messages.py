# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
What every client of the bridge node builds and reads (``lwr4_move``, ``lwr4_pendant``).

Goal poses from KUKA X Y Z (mm) A B C (deg), parameter values to and from the node's
parameter services, and the QoS of the latched ``~/motion_status``. Messages only: nothing
here spins, publishes or waits.
"""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped
from lwr4_fri_bridge.kinematics.pose import matrix_from_kuka, quaternion_from_matrix
from lwr4_fri_bridge.ros.conversions import time_from_ns
from rcl_interfaces.msg import ParameterType, ParameterValue
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

#: QoS of ``~/motion_status``: latched, so a client that starts late gets the last one.
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)


def pose_msg(values_mm_deg: list[float], stamp_ns: int, frame_id: str = '') -> PoseStamped:
    """Return a PoseStamped (metres, quaternion) for KUKA X Y Z (mm) A B C (deg)."""
    matrix = matrix_from_kuka(values_mm_deg)
    msg = PoseStamped()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = frame_id
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = (float(v) for v in matrix[:3, 3])
    o.x, o.y, o.z, o.w = quaternion_from_matrix(matrix)
    return msg


def format_kuka(values: tuple[float, ...]) -> str:
    """Format X, Y, Z (mm) and A, B, C (deg)."""
    return ('X {:8.2f}  Y {:8.2f}  Z {:8.2f} mm   A {:8.3f}  B {:8.3f}  C {:8.3f} deg'
            .format(*values))


def parameter_value(value) -> ParameterValue:
    """
    Return the ParameterValue for a str, a number or a list of numbers (doubles).

    A ``ParameterValue`` is returned as it is (e.g. one read back to be put back).
    """
    if isinstance(value, ParameterValue):
        return value
    if isinstance(value, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    if isinstance(value, (list, tuple)):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                              double_array_value=[float(v) for v in value])
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))


def python_value(value: ParameterValue):
    """Return the Python value of a ParameterValue (None if it is not set)."""
    kinds = {ParameterType.PARAMETER_BOOL: 'bool_value',
             ParameterType.PARAMETER_INTEGER: 'integer_value',
             ParameterType.PARAMETER_DOUBLE: 'double_value',
             ParameterType.PARAMETER_STRING: 'string_value',
             ParameterType.PARAMETER_DOUBLE_ARRAY: 'double_array_value',
             ParameterType.PARAMETER_STRING_ARRAY: 'string_array_value',
             ParameterType.PARAMETER_INTEGER_ARRAY: 'integer_array_value'}
    field = kinds.get(value.type)
    if field is None:
        return None
    out = getattr(value, field)
    return list(out) if 'array' in field else out
