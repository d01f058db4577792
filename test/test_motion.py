# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Motions, stepped offline at 1 ms: goals reached, and every stream within every limit.

Each stream is checked twice: in float64 against the limits (plus float64 rounding), and
rounded to float32 as on the FRI wire against the limits plus ``quantisation_tolerance``.
Each also runs through a CommandGuard, which must never fire on a motion's output.
"""

import math
import pickle

from lwr4_fri_bridge.errors import JointLimitError, MotionError, UnreachableError
from lwr4_fri_bridge.kinematics import elbow_angle, forward_kinematics, inverse_kinematics
from lwr4_fri_bridge.kinematics.pose import matrix_from_kuka
from lwr4_fri_bridge.motion import (cartesian_step, cartesian_step_path, CartesianJog,
                                    CommandGuard, joint_step, JointJog, JointMotion,
                                    JointStream, LinearMotion, LinearPath, MotionLimits,
                                    MotionState, plan_linear, plan_linear_path, Setpoint,
                                    StopMotion, stream_violations)
from lwr4_fri_bridge.motion.trajectory import plan_trajectory
from lwr4_fri_bridge.motion.transforms import matrix_rotvec, rotvec_matrix
from lwr4_fri_bridge.robot_types import LWR4_LIMITS, N_JOINTS
import numpy as np
import pytest

LIMITS = MotionLimits.default()
DT = 0.001
Q0 = [0.1, 0.6, 0.2, -1.3, 0.3, 0.9, 0.1]
GOAL = [1.0, -0.5, 0.8, 0.5, 1.5, -0.5, 2.0]


def run(motion, steps, hook=None, until_done=True, limits=LIMITS):
    """Step ``motion``; return the command stream (start included) after checking it."""
    start = list(motion.setpoint.q)
    guard = CommandGuard(limits, motion.dt)
    guard.reset(start)
    stream = [start]
    for k in range(steps):
        if hook is not None:
            hook(k, motion)
        sp = motion.step()
        q, result = guard.check(sp.q)
        assert result.ok, f'guard fired at step {k}: {result.message}'
        stream.append(list(sp.q))
        if until_done and hook is None and motion.done:
            break
    stream = np.array(stream)
    assert_within_limits(stream, motion.dt, limits)
    return stream


def assert_within_limits(stream, dt, limits=LIMITS):
    """Motion range, velocity, acceleration and jerk: float64 and as float32 on the wire."""
    lower = [x - 1e-9 for x in limits.lower]
    upper = [x + 1e-9 for x in limits.upper]
    assert stream_violations(stream, dt, limits, lower=lower, upper=upper) == []
    assert stream_violations(stream, dt, limits, quantised=True, lower=lower,
                             upper=upper) == []


def velocity(stream, dt=DT):
    return np.diff(stream, axis=0) / dt


# -- limits ------------------------------------------------------------------------------


def test_default_limits_follow_the_datasheet():
    """Velocity = datasheet speed, acceleration 2.5 x, jerk 25 x that, per joint."""
    lim = MotionLimits.default()
    assert lim.velocity == LWR4_LIMITS.velocity
    for v, a, j in zip(lim.velocity, lim.acceleration, lim.jerk):
        assert a == pytest.approx(2.5 * v) and j == pytest.approx(25.0 * a)
    assert lim.upper[0] == pytest.approx(LWR4_LIMITS.upper[0] - math.radians(2.0))
    assert lim.guard_upper[0] == pytest.approx(LWR4_LIMITS.upper[0] - math.radians(0.3))


def test_scaled_limits_keep_the_path_shape():
    """Override x: velocity x, acceleration x^2, jerk x^3; margins unchanged."""
    s = LIMITS.scaled(0.5)
    assert s.velocity[0] == pytest.approx(0.5 * LIMITS.velocity[0])
    assert s.acceleration[0] == pytest.approx(0.25 * LIMITS.acceleration[0])
    assert s.jerk[0] == pytest.approx(0.125 * LIMITS.jerk[0])
    assert s.linear_jerk == pytest.approx(0.125 * LIMITS.linear_jerk)
    assert s.lower == LIMITS.lower
    for bad in (0.0, 0.005, 1.5, math.nan):
        with pytest.raises(ValueError, match='override'):
            LIMITS.scaled(bad)


@pytest.mark.parametrize('changes, match', [
    ({'velocity': (1.0,) * 6}, 'velocity needs 7'),
    ({'acceleration': (1.0,) * 6 + (-1.0,)}, r'acceleration\[A6\]'),
    ({'jerk': (math.nan,) * 7}, r'jerk\[A1\]'),
    ({'linear_velocity': 0.0}, 'linear_velocity'),
    ({'position_margin': 0.001}, 'position_margin'),
    ({'guard_margin': -0.1}, 'guard_margin'),
])
def test_bad_limits_are_refused(changes, match):
    """Every field is checked; the message names it."""
    base = {'velocity': LIMITS.velocity, 'acceleration': LIMITS.acceleration,
            'jerk': LIMITS.jerk}
    base.update(changes)
    with pytest.raises(ValueError, match=match):
        MotionLimits(**base)


# -- joint moves -------------------------------------------------------------------------


def test_joint_move_reaches_its_goal_synchronised():
    """All joints arrive together on the straight joint-space line; stream within limits."""
    motion = JointMotion(LIMITS, DT, Q0, GOAL)
    stream = run(motion, 5000)
    assert motion.done and motion.state is MotionState.FINISHED
    np.testing.assert_allclose(stream[-1], GOAL, atol=1e-9)
    # Phase synchronisation: every sample on the line from Q0 to GOAL.
    d = np.array(GOAL) - np.array(Q0)
    frac = (stream - Q0) @ d / (d @ d)
    np.testing.assert_allclose(stream, np.array(Q0) + frac[:, None] * d, atol=1e-9)
    # Time-optimal for the slowest joint: it reaches its speed limit.
    v = np.abs(velocity(stream)).max(axis=0)
    assert v.max() / LIMITS.velocity[int(np.argmax(v / LIMITS.velocity))] > 0.99


def test_retarget_mid_motion_blends_without_a_stop():
    """A new goal at 300 ms: no stop, no jump, new goal reached, within limits."""
    other = [-0.8, 0.9, -0.6, -0.4, -1.2, 0.7, -1.5]
    motion = JointMotion(LIMITS, DT, Q0, GOAL)

    def hook(k, m):
        if k == 300:
            m.set_target(other)
    stream = run(motion, 6000, hook)
    np.testing.assert_allclose(stream[-1], other, atol=1e-9)
    v = np.linalg.norm(velocity(stream), axis=1)
    assert v[295:310].min() > 0.1  # still moving through the re-target


def test_override_changes_retime_smoothly():
    """Override 100 % -> 20 % -> 70 % mid-motion: within limits, slower, goal reached."""
    fast = JointMotion(LIMITS, DT, Q0, GOAL)
    n_fast = len(run(fast, 10000))
    motion = JointMotion(LIMITS, DT, Q0, GOAL)

    def hook(k, m):
        if k == 200:
            m.set_override(0.2)
        if k == 1500:
            m.set_override(0.7)
    stream = run(motion, 20000, hook)
    done_at = int(np.argmax(np.all(np.abs(stream - GOAL) < 1e-9, axis=1)))
    assert done_at > n_fast + 500
    np.testing.assert_allclose(stream[-1], GOAL, atol=1e-9)
    assert motion.done


def test_low_override_from_the_start_is_slower_by_its_factor():
    """At 25 % the same move takes four times as long (time scaling)."""
    n_full = len(run(JointMotion(LIMITS, DT, Q0, GOAL), 20000))
    n_slow = len(run(JointMotion(LIMITS, DT, Q0, GOAL, override=0.25), 20000))
    assert n_slow == pytest.approx(4 * n_full, rel=0.01)


def test_stop_mid_motion():
    """stop() at 400 ms: jerk-limited, at rest short of the goal, on the path."""
    motion = JointMotion(LIMITS, DT, Q0, GOAL)
    stream = run(motion, 3000, lambda k, m: m.stop() if k == 400 else None)
    assert motion.done
    np.testing.assert_array_equal(stream[-1], stream[-2])
    assert np.linalg.norm(stream[-1] - GOAL) > 0.5
    d = np.array(GOAL) - np.array(Q0)
    frac = (stream[-1] - Q0) @ d / (d @ d)
    np.testing.assert_allclose(stream[-1], np.array(Q0) + frac * d, atol=1e-6)


@pytest.mark.parametrize('dt', [0.002, 0.004, 0.012, 0.1])
def test_joint_move_at_other_cycle_times(dt):
    """Any FRI cycle time works: goal reached, within limits."""
    motion = JointMotion(LIMITS, dt, Q0, GOAL)
    stream = run(motion, int(20 / dt))
    np.testing.assert_allclose(stream[-1], GOAL, atol=1e-9)


def test_joint_move_refuses_bad_targets():
    """Out-of-range, NaN and wrong-length targets raise before anything moves."""
    far = list(GOAL)
    far[1] = 2.1  # A2 range 120 deg = 2.094 rad
    with pytest.raises(JointLimitError, match='joint A2') as info:
        JointMotion(LIMITS, DT, Q0, far)
    assert info.value.joint == 1
    with pytest.raises(ValueError, match='finite'):
        JointMotion(LIMITS, DT, Q0, [math.nan] * N_JOINTS)
    with pytest.raises(ValueError, match='7 values'):
        JointMotion(LIMITS, DT, Q0, GOAL[:6])
    motion = JointMotion(LIMITS, DT, Q0)
    with pytest.raises(JointLimitError):
        motion.set_target(far)
    assert motion.done and list(motion.step().q) == Q0  # nothing moved
    with pytest.raises(ValueError, match='cycle time'):
        JointMotion(LIMITS, 0.2, Q0, GOAL)


def test_blend_from_a_moving_motion():
    """A new motion started from a moving setpoint continues the curve (no jump)."""
    _, stream = run_chain(JointMotion(LIMITS, DT, Q0, GOAL), 350,
                          lambda m: JointMotion(LIMITS, DT, m.setpoint, Q0))
    np.testing.assert_allclose(stream[-1], Q0, atol=1e-9)


def run_chain(first, steps, make_next, limits=LIMITS):
    """Step ``first`` for ``steps``, then the motion ``make_next(first)`` until done."""
    guard = CommandGuard(limits, first.dt)
    guard.reset(first.setpoint.q)
    stream = [list(first.setpoint.q)]
    motion = first
    for k in range(100000):
        if k == steps:
            motion = make_next(first)
        q, result = guard.check(motion.step().q)
        assert result.ok, f'guard fired at step {k}: {result.message}'
        stream.append(list(q))
        if k > steps and motion.done:
            break
    stream = np.array(stream)
    assert_within_limits(stream, first.dt, limits)
    return motion, stream


@pytest.mark.parametrize('goal', [GOAL, [0.3, 0.6, 0.2, -1.3, 0.3, 0.9, 0.1]])
def test_stop_motion_from_a_moving_state(goal):
    """Stop from a moving state (StopMotion): within limits, ends at final_position."""
    predicted = []

    def make_stop(m):
        stop = StopMotion(LIMITS, DT, m.setpoint)
        predicted.append(stop.final_position)
        return stop
    stop, stream = run_chain(JointMotion(LIMITS, DT, Q0, goal), 150, make_stop)
    np.testing.assert_allclose(stream[-1], predicted[0], atol=1e-12)
    assert np.abs(stream[-1] - stream[151]).max() > 0.01  # it did travel while stopping
    assert stop.done


def test_stop_motion_from_independent_joints():
    """A stop from a jog (joints not on one line): within limits, at final_position."""
    jog = JointJog(LIMITS, DT, Q0)
    jog.command([0.5, -1.0, 0.2, 0.0, 1.5, 0.0, -0.3])
    predicted = []

    def make_stop(m):
        stop = StopMotion(LIMITS, DT, m.setpoint)
        predicted.append(stop.final_position)
        return stop
    stop, stream = run_chain(jog, 60, make_stop)  # still accelerating, unequally
    np.testing.assert_allclose(stream[-1], predicted[0], atol=1e-12)
    assert stop.done


@pytest.mark.parametrize('dt', [0.004, 0.1])
def test_lin_and_stream_at_other_cycle_times(dt):
    """LIN and a 100 Hz stream at 4 ms and 100 ms cycles: on the line / within limits."""
    motion = lin(Q0, lin_goal(), dt)
    assert_on_segment(motion, run(motion, int(30 / dt)))
    stream = JointStream(LIMITS, dt, Q0)
    every = max(1, round(0.01 / dt))

    def hook(k, m):
        if k % every == 0 and k * dt < 4.0:
            m.set_target([stream_signal(k * dt, i) for i in range(N_JOINTS)])
    run(stream, int(6 / dt), hook)
    assert stream.done


def test_joint_step_jog():
    """A step jog moves by the increment, no faster than the given speed."""
    inc = [0.0, 0.0, 0.1, 0.0, 0.0, 0.0, -0.05]
    motion = joint_step(LIMITS, DT, Q0, inc, speed=0.2)
    stream = run(motion, 5000)
    np.testing.assert_allclose(stream[-1], np.array(Q0) + inc, atol=1e-9)
    assert np.abs(velocity(stream)).max() <= 0.2 * (1 + 1e-6)


# -- streams -----------------------------------------------------------------------------


def stream_signal(t, i, amp=0.2, freq=0.25, jump=0.0):
    """Return a Servo-like stream: from Q0, ramped-in sinusoid, optional step at 2.5 s."""
    r = min(1.0, t)
    ramp = r * r * (3.0 - 2.0 * r)
    return Q0[i] + ramp * amp * math.sin(2.0 * math.pi * freq * t + 0.3 * i) + (
        jump if t > 2.5 else 0.0)


@pytest.mark.parametrize('period', [5, 10, 33])
def test_stream_targets_are_followed_smoothly(period):
    """Targets at 200 / 100 / 30 Hz: within limits, close behind, last target reached."""
    motion = JointStream(LIMITS, DT, Q0)
    last = None

    def hook(k, m):
        nonlocal last
        if k % period == 0 and k < 4000:
            last = [stream_signal(k * DT, i) for i in range(N_JOINTS)]
            m.set_target(last)
    stream = run(motion, 5000, hook)
    # One stream period behind the targets, tracked closely once the stream is smooth.
    ref = np.array([[stream_signal((k - period) * DT, i) for i in range(N_JOINTS)]
                    for k in range(len(stream))])
    err = np.abs(stream - ref)[1500:4000].max()
    assert err < (1e-3 if period <= 10 else 3e-3)
    np.testing.assert_allclose(stream[-1], last, atol=1e-9)
    assert motion.done and motion.tracking


def test_a_stream_started_from_a_moving_setpoint_blends_and_follows():
    """A stream that takes over a moving joint motion continues its curve, then follows."""
    target = [0.2, 0.5, 0.3, -1.2, 0.4, 0.8, 0.2]

    def make_stream(m):
        stream = JointStream(LIMITS, DT, m.setpoint)
        stream.set_target(target)
        return stream
    motion, stream = run_chain(JointMotion(LIMITS, DT, Q0, GOAL), 300, make_stream)
    np.testing.assert_allclose(stream[-1], target, atol=1e-9)
    assert motion.done and not motion.error


def test_stream_with_a_jump_and_beyond_the_range():
    """A step in the stream and targets beyond the range: within limits, clamped, settles."""
    motion = JointStream(LIMITS, DT, Q0)

    def hook(k, m):
        if k % 10 == 0 and k < 4000:
            q = [stream_signal(k * DT, i, jump=0.3) for i in range(N_JOINTS)]
            if k > 3000:
                q[1] = 3.0  # beyond A2's range
            m.set_target(q)
    stream = run(motion, 7000, hook)
    assert motion.clamped > 0
    assert stream[-1][1] == pytest.approx(LIMITS.upper[1], abs=1e-9)
    assert motion.done


def test_stream_override_change():
    """Override 100 -> 30 % while streaming: within limits, then within the new speed."""
    motion = JointStream(LIMITS, DT, Q0)
    last = []

    def hook(k, m):
        if k % 10 == 0 and k < 3000:
            last[:] = [stream_signal(k * DT, i, amp=0.3, freq=0.5) for i in range(7)]
            m.set_target(last)
        if k == 1500:
            m.set_override(0.3)
    stream = run(motion, 8000, hook)
    slow = 0.3 * np.array(LIMITS.velocity)
    assert np.all(np.abs(velocity(stream)[2500:]) <= slow * (1 + 1e-6))
    np.testing.assert_allclose(stream[-1], last, atol=1e-9)
    assert motion.done


# -- jogs --------------------------------------------------------------------------------


def test_joint_jog_dead_man_release():
    """Jog commands every 20 ms, then silence: it stops jerk-limited right after timeout_s."""
    motion = JointJog(LIMITS, DT, Q0, timeout_s=0.1)
    cmd = [0.5, -0.5, 1.0, 0.0, 0.0, 0.0, 1.5]

    def hook(k, m):
        if k < 800 and k % 20 == 0:
            m.command(cmd)
    stream = run(motion, 3000, hook)
    v = velocity(stream)
    np.testing.assert_allclose(v[700], cmd, atol=1e-6)  # cruising at the commanded speed
    stopped = int(np.argmax(np.all(np.abs(v[800:]) < 1e-12, axis=1))) + 800
    # Last command at k = 780: dead-man at 880, then a stop from 1.5 rad/s (A6).
    a6 = 1.5
    t_stop = a6 / LIMITS.acceleration[6] + LIMITS.acceleration[6] / LIMITS.jerk[6]
    assert 880 < stopped <= 880 + int(t_stop / DT) + 5
    assert motion.done


def test_joint_jog_stops_at_the_end_of_the_range():
    """Jogging into a limit: it slows down and stops exactly at the range end."""
    motion = JointJog(LIMITS, DT, Q0)
    stream = run(motion, 6000, lambda k, m: m.command([0, 0, 0, 0, 0, 2.0, 0]))
    assert stream[-1][5] == pytest.approx(LIMITS.upper[5], abs=1e-9)


def test_joint_jog_override_and_reversal():
    """Override change and a reversal mid-jog stay within limits."""
    motion = JointJog(LIMITS, DT, Q0)

    def hook(k, m):
        if k % 20 == 0 and k < 2500:
            m.command([1.0, 0, 0, 0, 0, 0, 0] if k < 1200 else [-1.0, 0, 0, 0, 0, 0, 0.5])
        if k == 600:
            m.set_override(0.3)
    run(motion, 4000, hook)
    with pytest.raises(ValueError, match='finite'):
        motion.command([math.nan] * N_JOINTS)


@pytest.mark.parametrize('frame, twist', [
    ('base', [0.1, 0.0, 0.05, 0.0, 0.0, 0.2]),
    ('tool', [0.0, 0.0, 0.1, 0.3, 0.0, 0.0]),
])
def test_cartesian_jog_moves_the_tcp_and_stops_on_release(frame, twist):
    """The TCP moves along the twist in its frame; silence stops it; the elbow held if asked."""
    motion = CartesianJog(LIMITS, DT, Q0, frame=frame, elbow=elbow_angle(Q0))
    start = forward_kinematics(Q0)

    def hook(k, m):
        if k < 600 and k % 20 == 0:
            m.command(twist)
    stream = run(motion, 3000, hook)
    assert motion.done and not motion.blocked
    end = forward_kinematics(stream[-1])
    moved = end[:3, 3] - start[:3, 3]
    lin = np.array(twist[:3]) if frame == 'base' else start[:3, :3] @ twist[:3]
    cos = moved @ lin / (np.linalg.norm(moved) * np.linalg.norm(lin))
    assert cos > 0.99 if frame == 'base' else cos > 0.9
    assert np.linalg.norm(moved) == pytest.approx(np.linalg.norm(lin) * 0.7, rel=0.2)
    assert elbow_angle(stream[-1]) == pytest.approx(elbow_angle(Q0), abs=1e-9)


def test_cartesian_jog_override_and_stop():
    """Override 100 -> 20 -> 100 % while jogging, then stop(): within limits, at rest."""
    motion = CartesianJog(LIMITS, DT, Q0, frame='tool')

    def hook(k, m):
        if k < 1400 and k % 20 == 0:
            m.command([0.05, 0.0, 0.05, 0.0, 0.2, 0.0])
        if k == 100:
            m.set_override(0.2)
        if k == 900:
            m.set_override(1.0)
        if k == 1400:
            m.stop()
    stream = run(motion, 4000, hook)
    assert motion.done and not motion.blocked
    np.testing.assert_array_equal(stream[-1], stream[-2])


def test_cartesian_jog_into_the_reach_limit_halts_within_limits():
    """Jogging up out of the workspace: it slows down, halts with a reason, within limits."""
    motion = CartesianJog(LIMITS, DT, Q0)
    run(motion, 6000, lambda k, m: m.command([0, 0, 0.5, 0, 0, 0]) if k % 20 == 0 else None)
    assert motion.blocked.startswith('jog halted')
    assert motion.speed_scale < 0.5
    with pytest.raises(ValueError, match='6 finite'):
        motion.command([0.0] * 5)


# -- LIN ---------------------------------------------------------------------------------


def lin_goal(q0=Q0, dp=(0.15, -0.25, 0.1), rot=(0.3, -0.2, 0.4), tool=None):
    start = forward_kinematics(q0, tool)
    goal = start.copy()
    goal[:3, 3] += dp
    goal[:3, :3] = np.array(rotvec_matrix(*rot)).reshape(3, 3) @ start[:3, :3]
    return goal


def lin(q0, goal, dt=DT, limits=LIMITS, **kwargs):
    """Plan a LIN path (holding the elbow) and return its player."""
    return LinearMotion(LinearPath.plan(limits, q0, goal, **kwargs), dt)


def assert_on_segment(motion, stream, tool=None):
    """Every command (float32, as sent) on the segment and on the slerp, goal reached."""
    path = motion.path
    p0, p1 = path.start_pose[:3, 3], path.goal_pose[:3, 3]
    r0, r1 = path.start_pose[:3, :3], path.goal_pose[:3, :3]
    axis_angle = np.array(matrix_rotvec(tuple((r0.T @ r1).ravel())))
    length = np.linalg.norm(p1 - p0)
    worst_line, worst_rot = 0.0, 0.0
    for q in stream.astype(np.float32).astype(np.float64):
        pose = forward_kinematics(q, tool)
        x = pose[:3, 3]
        s = np.clip((x - p0) @ (p1 - p0) / length ** 2, 0.0, 1.0)
        worst_line = max(worst_line, np.linalg.norm(x - (p0 + s * (p1 - p0))))
        # The orientation the slerp prescribes at that point of the segment.
        r_s = r0 @ np.array(rotvec_matrix(*(s * axis_angle))).reshape(3, 3)
        err = np.array(matrix_rotvec(tuple((r_s.T @ pose[:3, :3]).ravel())))
        worst_rot = max(worst_rot, np.linalg.norm(err))
    assert worst_line < 0.05e-3
    assert math.degrees(worst_rot) < 0.01
    end = forward_kinematics(stream[-1], tool)
    assert np.linalg.norm(end[:3, 3] - p1) < 1e-5


def test_lin_is_straight_slerped_and_within_limits():
    """LIN with translation and rotation: on the line, on the slerp, goal within 1e-5 m."""
    motion = lin(Q0, lin_goal())
    stream = run(motion, 20000)
    assert motion.done
    assert_on_segment(motion, stream)
    assert elbow_angle(stream[-1]) == pytest.approx(motion.path.elbow, abs=1e-9)


def test_plan_linear_turns_the_elbow_when_holding_it_breaks_a_limit():
    """The thesis's pose 1 -> pose 2 LIN: held elbow refused, free elbow straight and valid."""
    p1 = matrix_from_kuka([550.0, 120.0, 650.0, 50.0, -10.0, 100.0])
    p2 = matrix_from_kuka([360.0, 630.0, 465.0, 175.0, 25.0, 150.0])
    sim_start = [math.radians(v) for v in (0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0)]
    # The configuration with the start's elbow angle (the nearest one, the default IK's
    # answer, holds its elbow to pose 2).
    q1 = inverse_kinematics(p1, sim_start, elbow_angle=elbow_angle(sim_start))
    with pytest.raises(JointLimitError, match='elbow angle held'):
        LinearPath.plan(LIMITS, q1, p2)
    motion = plan_linear(LIMITS, DT, q1, p2)
    assert motion.path.elbow_goal != motion.path.elbow
    stream = run(motion, 40000)
    assert motion.done
    assert_on_segment(motion, stream)
    assert elbow_angle(stream[-1]) == pytest.approx(motion.path.elbow_goal, abs=1e-6)
    assert not stream_violations(stream, DT, LIMITS, quantised=True)


def test_lin_with_a_tool_and_an_override_change():
    """A 10 cm tool, override 100 -> 30 -> 100 % mid-path: still straight and within limits."""
    tool = np.eye(4)
    tool[:3, 3] = (0.02, 0.0, 0.1)
    motion = lin(Q0, lin_goal(tool=tool, dp=(0.1, 0.2, -0.05)), tool=tool)

    def hook(k, m):
        if k == 300:
            m.set_override(0.3)
        if k == 1200:
            m.set_override(1.0)
    stream = run(motion, 30000, hook, until_done=False)[:]
    assert motion.done
    assert_on_segment(motion, stream, tool)


def test_lin_stop_stays_on_the_line():
    """stop() mid-LIN brakes along the segment and comes to rest on it."""
    motion = lin(Q0, lin_goal())
    stream = run(motion, 5000, lambda k, m: m.stop() if k == 500 else None)
    assert motion.done and 0.1 < motion.path_parameter < 0.9
    p0, p1 = motion.path.start_pose[:3, 3], motion.path.goal_pose[:3, 3]
    x = forward_kinematics(stream[-1])[:3, 3]
    s = (x - p0) @ (p1 - p0) / np.linalg.norm(p1 - p0) ** 2
    assert np.linalg.norm(x - (p0 + s * (p1 - p0))) < 0.05e-3


def test_lin_slows_down_for_the_joints():
    """A fast LIN limits: its Cartesian speed is cut until the joints fit, reason given."""
    fast = MotionLimits(velocity=LIMITS.velocity, acceleration=LIMITS.acceleration,
                        jerk=LIMITS.jerk, linear_velocity=3.0, linear_acceleration=7.5,
                        linear_jerk=75.0)
    motion = lin(Q0, lin_goal(rot=(0.0, 0.0, 0.0)), limits=fast)
    assert motion.path.slowdown < 1.0 and motion.path.slowdown_reason.startswith('joint ')
    run(motion, 20000, limits=fast)


def test_cartesian_step_in_the_tool_frame():
    """A tool-frame step of 3 cm along the tool z and 10 deg about it."""
    motion = cartesian_step(LIMITS, DT, Q0, (0.0, 0.0, 0.03), (0.0, 0.0, math.radians(10)),
                            frame='tool', speed=0.05)
    stream = run(motion, 20000)
    start, end = forward_kinematics(Q0), forward_kinematics(stream[-1])
    np.testing.assert_allclose(end[:3, 3], start[:3, 3] + 0.03 * start[:3, 2], atol=1e-5)
    assert np.abs(velocity(stream)).max() < 1.0  # slow: 5 cm/s
    assert_on_segment(motion, stream)


def test_lin_refused_when_out_of_reach():
    """A goal far out: UnreachableError naming where the segment leaves the reach."""
    goal = forward_kinematics(Q0)
    goal[:3, 3] *= (3.0, 3.0, 1.0)
    with pytest.raises(UnreachableError, match='leaves the reach at') as info:
        LinearPath.plan(LIMITS, Q0, goal)
    assert info.value.distance_m > 0.0


@pytest.mark.parametrize('far_m', [1e200, 1e308])
def test_lin_and_step_to_a_goal_beyond_any_float_square_are_refused_as_out_of_reach(far_m):
    """Found by fuzzing ~/move_linear: a goal 1e200 m away raised OverflowError."""
    goal = forward_kinematics(Q0)
    goal[2, 3] = far_m
    with pytest.raises(UnreachableError, match='leaves the reach at'):
        plan_linear_path(LIMITS, Setpoint.at_rest(Q0), goal)
    with pytest.raises(UnreachableError, match='leaves the reach at'):
        cartesian_step_path(LIMITS, Setpoint.at_rest(Q0), (0.0, 0.0, far_m), (0.0, 0.0, 0.0))


def test_lin_refused_through_a_joint_limit():
    """Turning the tool past A6's range with the elbow held: JointLimitError with the joint."""
    q = list(Q0)
    q[6] = math.radians(160.0)
    with pytest.raises(JointLimitError, match='A6') as info:
        cartesian_step(LIMITS, DT, q, rotation_rad=(0.0, 0.0, 0.5), frame='tool')
    assert 'LIN refused: joint limit at' in str(info.value)


def test_lin_refused_on_bad_input_and_moving_start():
    """NaN, wrong shape, not rigid, a moving start: refused, nothing planned."""
    goal = lin_goal()
    bad = goal.copy()
    bad[0, 3] = math.nan
    with pytest.raises(ValueError, match='finite'):
        LinearPath.plan(LIMITS, Q0, bad)
    with pytest.raises(ValueError, match='4x4'):
        LinearPath.plan(LIMITS, Q0, goal[:3])
    sheared = goal.copy()
    sheared[0, 1] += 0.1
    with pytest.raises(ValueError, match='orthonormal'):
        LinearPath.plan(LIMITS, Q0, sheared)
    with pytest.raises(ValueError, match='7 values'):
        LinearPath.plan(LIMITS, Q0[:6], goal)
    moving = Setpoint(Q0, [0.1] + [0.0] * 6, [0.0] * N_JOINTS)
    with pytest.raises(MotionError, match='at rest'):
        LinearPath.plan(LIMITS, moving, goal)


def test_lin_to_where_it_is_is_done_at_once():
    """A LIN to the current pose finishes without moving."""
    motion = lin(Q0, forward_kinematics(Q0))
    assert motion.done and list(motion.step().q) == Q0


def test_lin_path_is_plain_data_and_plays_the_same_after_pickling():
    """The validated path pickles by itself; a player of the copy commands the same stream."""
    path = LinearPath.plan(LIMITS, Q0, lin_goal())
    copy = pickle.loads(pickle.dumps(path, pickle.HIGHEST_PROTOCOL))
    assert copy == path
    np.testing.assert_array_equal(copy.pose_at(0.4), path.pose_at(0.4))
    original, played = LinearMotion(path, DT), LinearMotion(copy, DT, override=1.0)
    for _ in range(3000):
        assert played.step() == original.step()
    played.start(Setpoint.at_rest(Q0))
    moved = [q + 1e-3 for q in Q0]
    with pytest.raises(MotionError, match='LIN was planned from a position the arm has left'):
        LinearMotion(copy, DT).start(Setpoint.at_rest(moved))


def test_trajectory_meets_given_waypoint_velocities_and_accelerations():
    """plan_trajectory with velocities and accelerations meets all three at a waypoint."""
    q0 = np.array([0.0, 0.5, 0.0, -1.0, 0.0, 0.6, 0.0])
    v1, a1 = (0.05,) * N_JOINTS, (0.1,) * N_JOINTS
    rest = (0.0,) * N_JOINTS
    plan = plan_trajectory(q0, [(tuple(q0 + 0.1), 2.0), (tuple(q0 + 0.2), 4.0)],
                           MotionLimits.default(), velocities=[v1, rest],
                           accelerations=[a1, rest])
    at = plan.sample(2.0)
    np.testing.assert_allclose(at.q, q0 + 0.1, atol=1e-12)
    np.testing.assert_allclose(at.v, v1, atol=1e-12)
    np.testing.assert_allclose(at.a, a1, atol=1e-12)
