# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Forward kinematics, link frames and Jacobian of the LWR4+ against independent references."""

import math

from lwr4_fri_bridge.kinematics import (DH_ALPHA, DH_D, forward_kinematics, jacobian,
                                        joint_frames)
from lwr4_fri_bridge.types import LWR4_LIMITS
import numpy as np
import pytest

LOWER = np.array(LWR4_LIMITS.lower)
UPPER = np.array(LWR4_LIMITS.upper)


def _dh(theta, d, alpha):
    """Return the textbook standard DH matrix Rz(theta) Tz(d) Rx(alpha) (a = 0)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, 0.0],
                     [st, ct * ca, -ct * sa, 0.0],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def _reference_fk(q):
    out = np.eye(4)
    for theta, d, alpha in zip(q, DH_D, DH_ALPHA):
        out = out @ _dh(theta, d, alpha)
    return out


def _random_q(rng, n):
    return rng.uniform(LOWER, UPPER, size=(n, 7))


def _tool():
    c, s = math.cos(0.3), math.sin(0.3)
    return np.array([[c, -s, 0.0, 0.02], [s, c, 0.0, -0.01], [0.0, 0.0, 1.0, 0.12],
                     [0.0, 0.0, 0.0, 1.0]])


def test_zero_pose_is_straight_up():
    """At q = 0 the flange is 1.178 m above the base with the base orientation."""
    pose = forward_kinematics(np.zeros(7))
    expected = np.eye(4)
    expected[2, 3] = 1.178
    np.testing.assert_allclose(pose, expected, atol=1e-15)


def test_forward_kinematics_matches_dh_product():
    """The unrolled chain equals the product of the seven DH matrices."""
    rng = np.random.default_rng(1)
    for q in _random_q(rng, 200):
        np.testing.assert_allclose(forward_kinematics(q), _reference_fk(q), atol=1e-14)


def test_forward_kinematics_accepts_lists_and_tools():
    """A list works like an array; a tool transform is applied on the flange side."""
    q = [0.1, -0.4, 0.3, 1.1, -0.2, 0.7, 0.5]
    tool = _tool()
    np.testing.assert_allclose(forward_kinematics(q, tool), _reference_fk(q) @ tool,
                               atol=1e-14)
    np.testing.assert_allclose(forward_kinematics(q, tool.tolist()), _reference_fk(q) @ tool,
                               atol=1e-14)


@pytest.mark.parametrize('bad', [[0.0] * 6, [0.0] * 8, [0.0] * 6 + [math.nan],
                                 [0.0] * 6 + [math.inf], 'abcdefg'])
def test_forward_kinematics_rejects_bad_joint_vectors(bad):
    """Wrong length or non-finite values raise ValueError."""
    with pytest.raises(ValueError, match='joint vector'):
        forward_kinematics(bad)


def test_forward_kinematics_rejects_non_rigid_tool():
    """A tool that is not a rigid transform raises ValueError."""
    tool = _tool()
    tool[0, 0] = 2.0
    with pytest.raises(ValueError, match='rigid'):
        forward_kinematics(np.zeros(7), tool)
    with pytest.raises(ValueError, match='4x4'):
        forward_kinematics(np.zeros(7), np.eye(3))


def test_joint_frames_are_the_partial_products():
    """joint_frames()[i] is the product of the first i DH matrices; the last is the flange."""
    rng = np.random.default_rng(2)
    for q in _random_q(rng, 50):
        frames = joint_frames(q)
        assert frames.shape == (8, 4, 4)
        partial = np.eye(4)
        np.testing.assert_allclose(frames[0], partial)
        for i in range(7):
            partial = partial @ _dh(q[i], DH_D[i], DH_ALPHA[i])
            np.testing.assert_allclose(frames[i + 1], partial, atol=1e-14)
        np.testing.assert_allclose(frames[7], forward_kinematics(q), atol=1e-15)


def test_joint_frames_zero_pose_origins():
    """At q = 0 the shoulder, elbow and wrist centres are at 0.31, 0.71 and 1.10 m."""
    heights = joint_frames(np.zeros(7))[:, 2, 3]
    np.testing.assert_allclose(heights, [0.0, 0.31, 0.31, 0.71, 0.71, 1.10, 1.10, 1.178],
                               atol=1e-15)


def _rotation_log(rot):
    """Return the rotation vector of a rotation matrix (angle < pi)."""
    angle = math.acos(max(-1.0, min(1.0, (np.trace(rot) - 1.0) / 2.0)))
    if angle < 1e-12:
        return np.zeros(3)
    axis = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    return axis * angle / (2.0 * math.sin(angle))


@pytest.mark.parametrize('with_tool', [False, True])
def test_jacobian_matches_finite_differences(with_tool):
    """Central differences of forward_kinematics agree with the geometric Jacobian."""
    rng = np.random.default_rng(3)
    tool = _tool() if with_tool else None
    step = 1e-6
    for q in _random_q(rng, 30):
        jac = jacobian(q, tool)
        assert jac.shape == (6, 7)
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = step
            plus, minus = forward_kinematics(q + dq, tool), forward_kinematics(q - dq, tool)
            linear = (plus[:3, 3] - minus[:3, 3]) / (2.0 * step)
            angular = _rotation_log(plus[:3, :3] @ minus[:3, :3].T) / (2.0 * step)
            np.testing.assert_allclose(jac[:3, i], linear, atol=1e-8)
            np.testing.assert_allclose(jac[3:, i], angular, atol=1e-8)


def test_jacobian_zero_pose():
    """At q = 0 the axes alternate z, -y, z, y, z, -y, z and the lever arms are the heights."""
    jac = jacobian(np.zeros(7))
    axes = np.array([[0, 0, 1], [0, -1, 0], [0, 0, 1], [0, 1, 0], [0, 0, 1], [0, -1, 0],
                     [0, 0, 1]], dtype=float).T
    np.testing.assert_allclose(jac[3:], axes, atol=1e-15)
    # A2, A3 and A5 swing the flange sideways by their height below it.
    np.testing.assert_allclose(jac[0, [1, 3, 5]], [-(1.178 - 0.31), 1.178 - 0.71,
                                                   -(1.178 - 1.10)], atol=1e-15)
