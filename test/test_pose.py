# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Round trips and known values of the KUKA X, Y, Z, A, B, C and quaternion conversions."""

import math

from lwr4_fri_bridge.kinematics.pose import (abc_from_rotation, kuka_from_matrix, matrix_from_kuka,
                                             matrix_from_quaternion, matrix_from_xyzabc,
                                             quaternion_from_matrix, rotation_from_abc,
                                             xyzabc_from_matrix)
import numpy as np
import pytest


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(b):
    c, s = math.cos(b), math.sin(b)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rx(c_):
    c, s = math.cos(c_), math.sin(c_)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def test_abc_is_z_then_new_y_then_new_x():
    """R = Rz(A) Ry(B) Rx(C)."""
    a, b, c = 0.3, -0.7, 1.9
    np.testing.assert_allclose(rotation_from_abc(a, b, c), _rz(a) @ _ry(b) @ _rx(c),
                               atol=1e-15)


def test_abc_round_trip():
    """A, B, C -> matrix -> A, B, C is exact for B inside (-90, 90) deg."""
    rng = np.random.default_rng(1)
    for _ in range(500):
        a, c = rng.uniform(-math.pi, math.pi, 2)
        b = rng.uniform(-1.5, 1.5)
        np.testing.assert_allclose(abc_from_rotation(rotation_from_abc(a, b, c)), (a, b, c),
                                   atol=1e-12)


def test_gimbal_lock_keeps_the_rotation():
    """At B = +-90 deg, C comes back 0 and the rotation is unchanged."""
    for b in (math.pi / 2, -math.pi / 2):
        rot = rotation_from_abc(0.4, b, 0.9)
        a2, b2, c2 = abc_from_rotation(rot)
        assert c2 == 0.0
        assert b2 == pytest.approx(b)
        np.testing.assert_allclose(rotation_from_abc(a2, b2, c2), rot, atol=1e-12)


def test_kuka_frame_in_mm_and_degrees():
    """The thesis pose X 550 Y 120 Z 650 A 50 B -10 C 100 converts both ways."""
    frame = (550.0, 120.0, 650.0, 50.0, -10.0, 100.0)
    pose = matrix_from_kuka(frame)
    np.testing.assert_allclose(pose[:3, 3], (0.55, 0.12, 0.65))
    np.testing.assert_allclose(pose[:3, :3], _rz(math.radians(50)) @ _ry(math.radians(-10))
                               @ _rx(math.radians(100)), atol=1e-15)
    np.testing.assert_allclose(kuka_from_matrix(pose), frame, atol=1e-9)
    np.testing.assert_allclose(xyzabc_from_matrix(matrix_from_xyzabc((0.1, 0.2, 0.3, 0.4, 0.5,
                                                                      0.6))),
                               (0.1, 0.2, 0.3, 0.4, 0.5, 0.6), atol=1e-12)


def test_quaternion_known_values():
    """A quarter turn about z is (0, 0, sin 45, cos 45); identity is (0, 0, 0, 1)."""
    assert quaternion_from_matrix(np.eye(4)) == pytest.approx((0.0, 0.0, 0.0, 1.0))
    h = math.sqrt(0.5)
    assert quaternion_from_matrix(_rz(math.pi / 2)) == pytest.approx((0.0, 0.0, h, h))
    np.testing.assert_allclose(matrix_from_quaternion((0.0, 0.0, h, h), (1.0, 2.0, 3.0))[:3],
                               np.hstack((_rz(math.pi / 2), [[1.0], [2.0], [3.0]])),
                               atol=1e-15)


def test_quaternion_round_trip_with_w_positive():
    """Matrix -> quaternion -> matrix is exact, also near 180 deg turns, and w >= 0."""
    rng = np.random.default_rng(2)
    angles = list(rng.uniform(-math.pi, math.pi, (300, 3)))
    angles += [(math.pi, 0.0, 0.0), (0.0, 0.0, math.pi), (math.pi / 2, 0.0, math.pi)]
    for a, b, c in angles:
        rot = rotation_from_abc(a, b, c)
        quat = quaternion_from_matrix(rot)
        assert quat[3] >= 0.0
        assert math.fsum(v * v for v in quat) == pytest.approx(1.0)
        np.testing.assert_allclose(matrix_from_quaternion(quat)[:3, :3], rot, atol=1e-12)


def test_quaternion_is_normalised_and_checked():
    """A scaled quaternion is normalised; a zero or NaN one raises ValueError."""
    np.testing.assert_allclose(matrix_from_quaternion((0.0, 0.0, 0.0, 5.0)), np.eye(4))
    for bad in ((0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0), (1.0, 0.0, 0.0)):
        with pytest.raises(ValueError, match='quaternion'):
            matrix_from_quaternion(bad)


def test_bad_inputs_raise_value_error():
    """Wrong lengths or shapes raise ValueError."""
    with pytest.raises(ValueError, match='6 finite'):
        matrix_from_kuka((1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match='6 finite'):
        matrix_from_xyzabc((0.0, 0.0, 0.0, 0.0, 0.0, math.inf))
    with pytest.raises(ValueError, match='4x4'):
        kuka_from_matrix(np.eye(3))
