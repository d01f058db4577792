# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The URDF's link frames agree with the kinematics module to 1e-9 m."""

import math
from pathlib import Path
import xml.etree.ElementTree as ET

from lwr4_fri_bridge.kinematics import forward_kinematics, joint_frames
from lwr4_fri_bridge.robot_types import LWR4_LIMITS
import numpy as np

URDF = Path(__file__).resolve().parents[1] / 'urdf' / 'lwr4.urdf'


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), \
        math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


def _urdf_frames(q: np.ndarray) -> dict[str, np.ndarray]:
    """Compose the URDF's joints from the base link: link name -> 4x4 in the base."""
    root = ET.parse(URDF).getroot()
    frames = {'lwr_base_link': np.eye(4)}
    joints = root.findall('joint')
    movable = [j for j in joints if j.get('type') == 'revolute']
    values = dict(zip((j.get('name') for j in movable), q))
    pending = list(joints)
    while pending:
        for joint in list(pending):
            parent = joint.find('parent').get('link')
            if parent not in frames:
                continue
            origin = joint.find('origin')
            xyz = [float(v) for v in origin.get('xyz').split()]
            rpy = [float(v) for v in origin.get('rpy').split()]
            t = np.eye(4)
            t[:3, :3] = _rpy(*rpy)
            t[:3, 3] = xyz
            if joint.get('type') == 'revolute':
                axis = np.array([float(v) for v in joint.find('axis').get('xyz').split()])
                rot = np.eye(4)
                rot[:3, :3] = _axis_angle(axis, values[joint.get('name')])
                t = t @ rot
            frames[joint.find('child').get('link')] = frames[parent] @ t
            pending.remove(joint)
    return frames


def test_urdf_frames_match_kinematics():
    """Every link frame equals the DH frame of joint_frames for random joint vectors."""
    rng = np.random.default_rng(7)
    lower, upper = np.array(LWR4_LIMITS.lower), np.array(LWR4_LIMITS.upper)
    for q in [np.zeros(7)] + list(rng.uniform(lower, upper, size=(200, 7))):
        urdf = _urdf_frames(q)
        dh = joint_frames(q)
        names = ['lwr_base_link'] + [f'lwr_link_{i}' for i in range(1, 8)]
        for i, name in enumerate(names):
            np.testing.assert_allclose(urdf[name], dh[i], atol=1e-9, rtol=0)
        np.testing.assert_allclose(urdf['lwr_flange'], forward_kinematics(q), atol=1e-9, rtol=0)


def test_urdf_joint_names_and_limits():
    """The URDF names the default joints in FRI order with the datasheet limits."""
    root = ET.parse(URDF).getroot()
    movable = [j for j in root.findall('joint') if j.get('type') == 'revolute']
    assert [j.get('name') for j in movable] == [
        'lwr_a1_joint', 'lwr_a2_joint', 'lwr_e1_joint', 'lwr_a3_joint', 'lwr_a4_joint',
        'lwr_a5_joint', 'lwr_a6_joint']
    for i, joint in enumerate(movable):
        limit = joint.find('limit')
        assert float(limit.get('lower')) == LWR4_LIMITS.lower[i]
        assert float(limit.get('upper')) == LWR4_LIMITS.upper[i]
        assert float(limit.get('velocity')) == LWR4_LIMITS.velocity[i]
        assert float(limit.get('effort')) == LWR4_LIMITS.torque[i]
