# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated arm: servo, limits, brakes, gravity and mass matrix (pure)."""

import math

from lwr4_fri_bridge import kinematics
from lwr4_fri_bridge.robot_types import LWR4_LIMITS
from lwr4_fri_bridge.sim.arm_model import (ArmModel, dynamics, link_dynamics, link_frames,
                                           LINK_MASSES_KG, SERVO_TIME_CONSTANT_S,
                                           wire_jacobian)
import numpy as np
import pytest

Q0 = tuple(math.radians(v) for v in (0, 30, 0, -60, 0, 60, 0))


def _potential(q) -> float:
    origins = kinematics.joint_frames(q)[:, :3, 3]
    centres = 0.5 * (origins[1:] + np.vstack((origins[2:], origins[-1:])))
    return 9.81 * float(np.dot(LINK_MASSES_KG, centres[:, 2]))


def test_servo_is_a_first_order_lag():
    """After one time constant the joint has covered 1 - 1/e of a step."""
    arm = ArmModel(Q0)
    target = list(Q0)
    target[2] += 0.1
    dt = SERVO_TIME_CONSTANT_S / 4
    for _ in range(4):
        arm.step(target, dt, True)
    assert (arm.q[2] - Q0[2]) / 0.1 == pytest.approx(1 - math.exp(-1), rel=1e-9)


def test_servo_stays_inside_the_limits_and_brakes_hold():
    """A command beyond the end stop parks the joint on it; drives off freeze the arm."""
    arm = ArmModel(Q0)
    target = list(Q0)
    target[0] = 4.0
    for _ in range(200):
        arm.step(target, 0.001, True)
    assert arm.q[0] == LWR4_LIMITS.upper[0]
    frozen = tuple(arm.q)
    arm.step(Q0, 0.001, False)
    assert arm.q == frozen


def test_gravity_is_the_gradient_of_the_potential_energy():
    """The holding torque equals dV/dq of the point-mass model (finite differences)."""
    q = np.array(Q0) + 0.1
    gravity, _ = dynamics(kinematics.joint_frames(q))
    eps = 1e-6
    numeric = [(_potential(q + eps * e) - _potential(q - eps * e)) / (2 * eps)
               for e in np.eye(7)]
    np.testing.assert_allclose(gravity, numeric, atol=1e-6)


def test_mass_matrix_is_symmetric_positive_definite():
    """M = sum m J^T J + rotor inertia."""
    _, mass = dynamics(kinematics.joint_frames(np.array(Q0) - 0.3))
    np.testing.assert_allclose(mass, mass.T, atol=1e-12)
    assert np.linalg.eigvalsh(mass).min() > 0.0


def test_cycle_kinematics_are_the_kinematics_module_numbers_exactly():
    """The numpy-free Jacobian and model terms equal kinematics' to the last bit."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        q = tuple(rng.uniform(-2.0, 2.0, 7).tolist())
        rows = kinematics.jacobian(q).tolist()
        assert wire_jacobian(link_frames(q)) == tuple(rows[0] + rows[1] + rows[2] + rows[5]
                                                      + rows[4] + rows[3])
        for ours, theirs in zip(link_dynamics(link_frames(q)),
                                dynamics(kinematics.joint_frames(q))):
            np.testing.assert_array_equal(ours, theirs)


def test_rejects_a_start_outside_the_limits():
    """An initial pose outside the datasheet limits raises ValueError."""
    with pytest.raises(ValueError, match='joint 2'):
        ArmModel((0.0, 2.2, 0, 0, 0, 0, 0))
