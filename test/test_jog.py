# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Jogs from random poses (issue 14): they move as far as the limits allow and never trip the guard.

Start poses: random joint vectors within 85 % of the joint range whose Jacobian's smallest
singular value is at least 0.05. A jog at speed ``v`` for ``T`` must travel at least 90 % of
``v T`` less the distance its start ramp costs, wherever the path ahead is clear. "Clear" and
"the ramp" are judged here, independently of the jog's code, from the inverse kinematics along
the straight path: clear means every pose within the commanded distance (plus 1 cm) is
reachable within the joint range, 2 cm inside it (sampled every 0.13 mm, each solution seeded
with the one before), keeps A2 and A5 0.02 rad from 0 (the singularities of the elbow-angle
inverse kinematics), and needs at most half of each joint's
speed, acceleration and jerk limit at ``v`` (``|q'| v``, ``|q''| v^2``, ``|q'''| v^3``); the ramp
is the time-optimal one within the Cartesian limits and the joint limits at the start
(``|q'| a + |q''| v^2 <= A``, ``|q'| j + 3 |q''| v a <= J``). Every command passes a
CommandGuard with the motion's limits, which must never fire; on a clear path the jog's own
guard (its last line behind the inverse kinematics) must not fire either.
"""

import math

from lwr4_fri_bridge.errors import KinematicsError, MotionError
from lwr4_fri_bridge.kinematics import forward_kinematics, inverse_kinematics, jacobian
from lwr4_fri_bridge.motion import (cartesian_step, CartesianJog, CommandGuard, joint_step,
                                    JointJog, MotionLimits)
from lwr4_fri_bridge.motion.transforms import soft_joint_limits
from lwr4_fri_bridge.robot_types import LWR4_LIMITS
import numpy as np
import pytest

LIMITS = MotionLimits.default()
IK_LIMITS = soft_joint_limits(LIMITS)
SPEED = 0.05                         # m/s
DURATION = 0.6                       # s of commands
AXES = [np.array(v, dtype=float) for v in
        ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))]
_CACHE: dict = {}


def start_poses(n, seed=1414):
    """Return ``n`` joint vectors within 85 % of the range, away from singularities."""
    rng = np.random.default_rng(seed)
    lower, upper = np.array(LWR4_LIMITS.lower), np.array(LWR4_LIMITS.upper)
    out = []
    while len(out) < n:
        q = rng.uniform(0.85 * lower, 0.85 * upper)
        if np.linalg.svd(jacobian(q), compute_uv=False).min() >= 0.05:
            out.append(q)
    return out


def ramp_loss(speed, acc, jerk):
    """Return the distance a time-optimal ramp from rest to ``speed`` loses against cruising."""
    t = 2.0 * math.sqrt(speed / jerk) if speed * jerk <= acc * acc else speed / acc + acc / jerk
    return 0.5 * speed * t


def expectation(q0, axis, frame='base'):
    """Return (clear, distance the jog must at least travel in DURATION)."""
    key = (tuple(q0), tuple(axis), frame)
    if key in _CACHE:
        return _CACHE[key]
    start = forward_kinematics(q0)
    direction = axis if frame == 'base' else start[:3, :3] @ axis
    dist = SPEED * DURATION + 0.01
    n = 301
    path, seed = [], q0
    for s in np.linspace(0.0, dist, n):
        pose = start.copy()
        pose[:3, 3] += s * direction
        try:
            seed = inverse_kinematics(pose, seed, limits=IK_LIMITS)
        except KinematicsError:
            _CACHE[key] = (False, 0.0)
            return _CACHE[key]
        path.append(seed)
    path = np.array(path)
    h, v = dist / (n - 1), SPEED
    clear = bool(np.all(np.minimum(path - IK_LIMITS.lower, IK_LIMITS.upper - path) >= 0.02))
    # A2 or A5 near 0: there the elbow-angle parametrisation the IK runs on turns A1 and E1
    # (A4 and A6) by up to pi within a hair of psi: a singularity of that IK, if not of the arm.
    clear = clear and bool(np.all(np.abs(np.sin(path[:, [1, 5]])) >= 0.02))
    for order, lim in ((1, LIMITS.velocity), (2, LIMITS.acceleration), (3, LIMITS.jerk)):
        need = np.abs(np.diff(path, order, axis=0)) / h ** order * v ** order
        clear = clear and bool(np.all(need <= 0.5 * np.array(lim)))
    # The start ramp the Cartesian and the joint limits allow.
    d1 = np.abs(path[1] - path[0]) / h
    d2 = np.abs(path[2] - 2.0 * path[1] + path[0]) / h ** 2
    acc, jerk = LIMITS.linear_acceleration, LIMITS.linear_jerk
    for i in range(7):
        if d1[i] > 0.0:
            acc = min(acc, (LIMITS.acceleration[i] - d2[i] * v * v) / d1[i])
    for i in range(7):
        if d1[i] > 0.0:
            jerk = min(jerk, (LIMITS.jerk[i] - 3.0 * d2[i] * v * acc) / d1[i])
    want = 0.9 * (SPEED * DURATION - ramp_loss(SPEED, acc, jerk)) if acc > 0 and jerk > 0 \
        else 0.0
    _CACHE[key] = (clear and want > 0.0, want)
    return _CACHE[key]


def run_jog(jog, command, steps_commanded, dt, settle_s=0.4):
    """Command every 20 ms for ``steps_commanded`` cycles, then release; return the stream."""
    guard = CommandGuard(LIMITS, dt)
    guard.reset(list(jog.setpoint.q))
    every = max(1, int(round(0.02 / dt)))
    stream = [list(jog.setpoint.q)]
    for k in range(steps_commanded + int(round(settle_s / dt))):
        if k < steps_commanded and k % every == 0:
            command(jog)
        sp = jog.step()
        _, result = guard.check(sp.q)
        assert result.ok, f'guard fired at cycle {k}: {result.message}'
        stream.append(list(sp.q))
        if k > steps_commanded and jog.done:
            break
    return np.array(stream)


@pytest.mark.parametrize('dt, frame', [(0.001, 'base'), (0.004, 'base'), (0.004, 'tool')])
def test_cartesian_jog_travels_wherever_the_path_is_clear(dt, frame):
    """+-X, +-Y, +-Z at 0.05 m/s for 0.6 s from 60 poses (20 in the tool frame, at 4 ms)."""
    steps = int(round(DURATION / dt))
    short = []
    clear_count = 0
    for q0 in start_poses(60 if frame == 'base' else 20):
        start = forward_kinematics(q0)
        for axis in AXES:
            clear, want = expectation(q0, axis, frame)
            jog = CartesianJog(LIMITS, dt, q0, frame=frame)
            stream = run_jog(jog, lambda m: m.command(list(SPEED * axis) + [0.0] * 3),
                             steps, dt)
            direction = axis if frame == 'base' else start[:3, :3] @ axis
            travel = float((forward_kinematics(stream[steps])[:3, 3] - start[:3, 3])
                           @ direction)
            if clear:
                clear_count += 1
                if travel < want or jog._guard.trips:
                    short.append((np.round(q0, 3), axis, travel, want, jog.blocked,
                                  jog._guard.trips))
            elif travel < want:
                # Not clear ahead: it may stop short, but then it says so or slowed down.
                assert jog.blocked or jog.last_halt or jog.speed_scale < 1.0, (q0, axis, travel)
    assert clear_count >= (300 if frame == 'base' else 100)
    assert not short, short


@pytest.mark.parametrize('dt', [0.001, 0.004])
def test_joint_jog_travels_until_the_end_of_the_range(dt):
    """Every joint, both ways, at 0.3 rad/s for 0.6 s from 20 poses: travel as commanded."""
    steps = int(round(DURATION / dt))
    speed = 0.3
    for q0 in start_poses(20, seed=7):
        for joint in range(7):
            for sign in (1.0, -1.0):
                jog = JointJog(LIMITS, dt, q0)
                cmd = [0.0] * 7
                cmd[joint] = sign * speed
                stream = run_jog(jog, lambda m: m.command(cmd), steps, dt)
                travel = sign * (stream[steps][joint] - q0[joint])
                room = (LIMITS.upper[joint] - q0[joint] if sign > 0
                        else q0[joint] - LIMITS.lower[joint])
                want = 0.9 * (speed * DURATION - ramp_loss(
                    speed, LIMITS.acceleration[joint], LIMITS.jerk[joint]))
                if room > speed * DURATION + 0.1:
                    assert travel >= want, (q0, joint, sign, travel, want)
                    assert not jog.blocked
                else:
                    assert travel >= min(want, room) - 1e-6 or jog.blocked


def test_joint_jog_at_the_end_of_its_range_says_so():
    """A joint jog held at the range end reports it (the loop's goal outcome reads this)."""
    jog = JointJog(LIMITS, 0.004, [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0])
    run_jog(jog, lambda m: m.command([0, 0, 0, 0, 0, 2.0, 0]), 1500, 0.004)
    assert jog.blocked.startswith('joint jog stopped: A5 at its upper end')


def test_cartesian_jog_that_cannot_move_says_why():
    """Straight up out of the workspace: it stops within the limits, with the reason."""
    jog = CartesianJog(LIMITS, 0.004, [0.1, 0.6, 0.2, -1.3, 0.3, 0.9, 0.1])
    run_jog(jog, lambda m: m.command([0, 0, 0.2, 0, 0, 0]), 2500, 0.004)
    assert jog.blocked.startswith('jog ')
    assert jog.done


@pytest.mark.parametrize('dt', [0.001, 0.004])
def test_step_jogs_reach_their_increment(dt):
    """cartesian_step by 3 cm along each axis and joint_step by 0.1 rad, from 20 poses."""
    for q0 in start_poses(20, seed=11):
        for axis in AXES:
            clear, _ = expectation(q0, axis)
            try:
                motion = cartesian_step(LIMITS, dt, q0, tuple(0.03 * axis))
            except (KinematicsError, MotionError) as err:
                assert not clear, (q0, axis, str(err))  # refused only when not clear
                continue
            stream = run_jog(motion, lambda m: None, 0, dt, settle_s=30.0)
            assert motion.done
            moved = forward_kinematics(stream[-1])[:3, 3] - forward_kinematics(q0)[:3, 3]
            np.testing.assert_allclose(moved, 0.03 * axis, atol=1e-5)
        for joint in range(7):
            increment = [0.0] * 7
            increment[joint] = 0.1 if q0[joint] < 0.0 else -0.1
            motion = joint_step(LIMITS, dt, q0, increment, speed=0.5)
            stream = run_jog(motion, lambda m: None, 0, dt, settle_s=5.0)
            np.testing.assert_allclose(stream[-1], np.add(q0, increment), atol=1e-9)
