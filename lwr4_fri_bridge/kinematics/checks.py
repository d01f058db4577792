# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Limit checks, argument checks and the error texts of the inverse kinematics solvers.

Joint vectors are FRI order (A1, A2, E1, A3, A4, A5, A6), radians; limits are
:class:`~lwr4_fri_bridge.robot_types.JointLimits`.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from lwr4_fri_bridge.errors import KinematicsError
from lwr4_fri_bridge.kinematics.chain import D_EW, D_SE
from lwr4_fri_bridge.kinematics.srs import DEFAULT_WEIGHTS, Family, Geometry
from lwr4_fri_bridge.robot_types import JOINT_NAMES_FRI, JointLimits, N_JOINTS


def limit_excess(q: Sequence[float], limits: JointLimits) -> tuple[int, float]:
    """
    Return the joint (FRI index) that breaks its limit most, and by how much (0 if none).

    :param q: joint vector, rad
    :param limits: the joint limits to check
    """
    worst, excess = -1, 0.0
    for i in range(N_JOINTS):
        over = max(limits.lower[i] - q[i], q[i] - limits.upper[i])
        if over > excess:
            worst, excess = i, over
    return worst, excess


def within(q: Sequence[float], limits: JointLimits) -> bool:
    """Return True if every joint of ``q`` is within ``limits`` (bounds included)."""
    lo, hi = limits.lower, limits.upper
    return (lo[0] <= q[0] <= hi[0] and lo[1] <= q[1] <= hi[1] and lo[2] <= q[2] <= hi[2]
            and lo[3] <= q[3] <= hi[3] and lo[4] <= q[4] <= hi[4] and lo[5] <= q[5] <= hi[5]
            and lo[6] <= q[6] <= hi[6])


def describe_excess(q: Sequence[float], family: Family, limits: JointLimits) -> str:
    """Return 'A2 at 125.3 deg is 5.3 deg beyond its limit 120.0 deg (family +1 -1 +1)'."""
    joint, excess = limit_excess(q, limits)
    value = q[joint]
    bound = limits.upper[joint] if value > limits.upper[joint] else limits.lower[joint]
    return (f'{JOINT_NAMES_FRI[joint]} at {math.degrees(value):.1f} deg is '
            f'{math.degrees(excess):.1f} deg beyond its limit {math.degrees(bound):.1f} deg '
            f'(family shoulder {family.shoulder:+d}, elbow {family.elbow:+d}, '
            f'wrist {family.wrist:+d})')


def a3_limit_message(g: Geometry, limits: JointLimits) -> str | None:
    """Return why A3 alone rules the pose out, or None if one elbow sign is within limits."""
    if g.t4 <= limits.upper[3] or -g.t4 >= limits.lower[3]:
        return None
    bound = min(limits.upper[3], -limits.lower[3])
    nearest = math.sqrt(D_SE ** 2 + D_EW ** 2 + 2.0 * D_SE * D_EW * math.cos(bound))
    return (f'A3 would need +-{math.degrees(g.t4):.1f} deg, beyond its limit '
            f'{math.degrees(bound):.1f} deg: the wrist centre is {g.dist:.3f} m from the '
            f'shoulder, nearer than the {nearest:.3f} m the limit allows')


def check_redundancy_args(elbow_angle: float | None, e1: float | None) -> None:
    """Raise ValueError unless at most one finite redundancy value is given."""
    if elbow_angle is not None and e1 is not None:
        raise ValueError('give elbow_angle or e1, not both')
    for name, value in (('elbow_angle', elbow_angle), ('e1', e1)):
        if value is not None and not math.isfinite(value):
            raise ValueError(f'{name} must be finite, got {value!r}')


def check_weights(weights: Sequence[float] | None) -> tuple[float, ...]:
    """Return the weights as seven non-negative floats (the defaults for None)."""
    if weights is None:
        return DEFAULT_WEIGHTS
    w = tuple(float(v) for v in weights)
    if len(w) != N_JOINTS or not all(math.isfinite(v) and v >= 0.0 for v in w):
        raise ValueError(f'weights must be {N_JOINTS} finite non-negative numbers, '
                         f'got {weights!r}')
    return w


def no_e1_message(e1: float) -> KinematicsError:
    """Return the error for an E1 value that no elbow angle produces."""
    return KinematicsError(f'no elbow angle gives E1 = {math.degrees(e1):.1f} deg for this '
                           f'pose; try another e1 or give elbow_angle instead')
