# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Command guard: every rule fires, the emitted stream never breaks a limit; stream checks."""

import math
import random

from lwr4_fri_bridge.motion.common import MotionLimits, stop_extent
from lwr4_fri_bridge.motion.guard import brake_acceleration, CommandGuard, GuardRule
from lwr4_fri_bridge.motion.stream_check import (finite_differences, quantisation_tolerance,
                                                 stream_violations)
from lwr4_fri_bridge.robot_types import N_JOINTS
import numpy as np
import pytest
from ruckig import InputParameter, Ruckig, Synchronization, Trajectory

LIMITS = MotionLimits.default()
DT = 0.001
Q0 = [0.1, 0.6, 0.2, -1.3, 0.3, 0.9, 0.1]


def ruckig_stream(q0, target, dt=DT, limits=LIMITS, extra=50):
    """Sample a time-optimal phase-synchronised move from rest to rest (plus ``extra`` holds)."""
    otg, inp, traj = Ruckig(N_JOINTS), InputParameter(N_JOINTS), Trajectory(N_JOINTS)
    inp.current_position = list(q0)
    inp.current_velocity = [0.0] * N_JOINTS
    inp.current_acceleration = [0.0] * N_JOINTS
    inp.target_position = list(target)
    inp.max_velocity = list(limits.velocity)
    inp.max_acceleration = list(limits.acceleration)
    inp.max_jerk = list(limits.jerk)
    inp.synchronization = Synchronization.Phase
    otg.calculate(inp, traj)
    n = int(math.ceil(traj.duration / dt)) + extra
    return [traj.at_time(min(k * dt, traj.duration))[0] for k in range(n)]


def feed(guard, commands):
    """Run the guard over ``commands``; return the emitted stream and the results."""
    out, results = [], []
    for q in commands:
        q_safe, result = guard.check(q)
        out.append(list(q_safe))
        results.append(result)
    return np.array(out), results


def assert_stream_ok(stream, dt=DT, limits=LIMITS):
    """Float64 and float32 (wire) stream within the guard's limits."""
    assert stream_violations(stream, dt, limits) == []
    assert stream_violations(stream, dt, limits, quantised=True) == []


def test_a_valid_stream_passes_unchanged():
    """A time-optimal move at the limits goes out bit for bit, every result NONE."""
    target = [1.2, -0.4, 1.5, 0.6, -1.8, -0.3, 2.5]
    commands = ruckig_stream(Q0, target)
    guard = CommandGuard(LIMITS, DT)
    guard.reset(Q0)
    out, results = feed(guard, commands)
    assert all(r.rule is GuardRule.NONE for r in results)
    np.testing.assert_array_equal(out, np.array(commands))
    assert guard.trips == 0
    assert_stream_ok(np.vstack([Q0, out]))


def test_a_move_to_the_motion_range_end_passes():
    """Stopping exactly at the motion range (limit minus position_margin) does not trip."""
    commands = ruckig_stream(Q0, [u - 1e-9 for u in LIMITS.upper])
    guard = CommandGuard(LIMITS, DT)
    guard.reset(Q0)
    _, results = feed(guard, commands)
    assert [r.rule for r in results if not r.ok] == []


def test_nan_is_caught_and_the_guard_brakes_to_a_hold():
    """A NaN mid-motion: NON_FINITE once, then HOLD; the emitted stream stops within limits."""
    commands = ruckig_stream(Q0, [1.2, -0.4, 1.5, 0.6, -1.8, -0.3, 2.5], extra=0)[:600]
    commands[300] = list(commands[300])
    commands[300][3] = math.nan
    commands += [commands[-1]] * 800
    guard = CommandGuard(LIMITS, DT)
    guard.reset(Q0)
    out, results = feed(guard, commands)
    assert results[299].rule is GuardRule.NONE
    assert results[300].rule is GuardRule.NON_FINITE and results[300].joint == 3
    assert all(r.rule is GuardRule.HOLD for r in results[301:])
    assert np.all(np.isfinite(out))
    assert guard.holding and guard.at_rest
    assert guard.trips == 1 and guard.trip_counts[GuardRule.NON_FINITE] == 1
    assert_stream_ok(np.vstack([Q0, out]))
    # Held still at the end (exactly), and reset() releases the hold.
    np.testing.assert_array_equal(out[-1], out[-2])
    guard.reset(guard.position)
    assert not guard.holding
    q, result = guard.check(guard.position)
    assert result.ok and list(q) == list(guard.position)


def test_wrong_length_and_infinity_are_non_finite():
    """A command of the wrong length or with an infinity never goes out."""
    for bad in ([0.0] * 6, [0.0] * 6 + [math.inf]):
        guard = CommandGuard(LIMITS, DT)
        guard.reset(Q0)
        q, result = guard.check(bad)
        assert result.rule is GuardRule.NON_FINITE
        assert list(q) == Q0  # at rest: the hold is the last position


def test_position_beyond_the_limit_is_refused_in_time():
    """A move that would end beyond the range brakes early enough to stay inside."""
    beyond = list(Q0)
    beyond[0] = LIMITS.joint_limits.upper[0] + 0.3  # 0.3 rad past the hard limit
    commands = ruckig_stream(Q0, beyond, extra=1000)
    guard = CommandGuard(LIMITS, DT)
    guard.reset(Q0)
    out, results = feed(guard, commands)
    fired = [r for r in results if not r.ok]
    assert fired[0].rule is GuardRule.POSITION and fired[0].joint == 0
    assert guard.holding and guard.at_rest
    assert out[:, 0].max() <= LIMITS.guard_upper[0]
    assert out[-1, 0] > LIMITS.upper[0] - 0.2  # it got near the limit, it did not stop early
    assert_stream_ok(np.vstack([Q0, out]))


def test_a_command_outside_the_range_is_never_sent():
    """A jump to a position beyond the hard limit: POSITION, and the stream stays in range."""
    guard = CommandGuard(LIMITS, DT)
    guard.reset(Q0)
    bad = list(Q0)
    bad[5] = 3.0  # A5 range is +-120 deg = +-2.09 rad
    out, results = feed(guard, [bad] * 50)
    assert results[0].rule is GuardRule.POSITION and results[0].joint == 5
    assert 'position rule fired on joint A5' in results[0].message
    np.testing.assert_array_equal(out, np.array([Q0] * 50))  # it was at rest: it holds


def test_a_velocity_spike_is_clamped_and_the_stream_recovers():
    """A one-sample spike: VELOCITY, clamped within the limits, back to NONE right after."""
    commands = ruckig_stream(Q0, [0.5] * N_JOINTS)
    commands[200] = list(commands[200])
    commands[200][2] += 0.01  # 10 rad/s for one cycle
    guard = CommandGuard(LIMITS, DT)
    guard.reset(Q0)
    out, results = feed(guard, commands)
    assert results[200].rule is GuardRule.VELOCITY and results[200].joint == 2
    assert not results[200].holding
    assert all(r.ok for r in results[202:])
    assert guard.trips == 1 and not guard.holding
    assert_stream_ok(np.vstack([Q0, out]))


def test_acceleration_and_jerk_jumps_are_caught():
    """A speed step (infinite acceleration) and an acceleration step (infinite jerk)."""
    v = 0.5  # within the velocity limit
    speed_step = [[Q0[i] + (v * k * DT if i == 1 else 0.0) for i in range(N_JOINTS)]
                  for k in range(1, 400)]
    a = 2.0  # within the acceleration limit
    acc_step = [[Q0[i] + (0.5 * a * (k * DT) ** 2 if i == 1 else 0.0) for i in range(N_JOINTS)]
                for k in range(1, 400)]
    for commands, rule in ((speed_step, GuardRule.ACCELERATION), (acc_step, GuardRule.JERK)):
        guard = CommandGuard(LIMITS, DT)
        guard.reset(Q0)
        out, results = feed(guard, commands)
        assert results[0].rule is rule and results[0].joint == 1
        assert guard.trips >= 1
        assert_stream_ok(np.vstack([Q0, out]))


def test_a_persistent_jump_ends_in_a_hold():
    """A target that jumped and stays there: clamped for max_clamp_cycles, then held."""
    jumped = list(Q0)
    jumped[4] += 0.2
    guard = CommandGuard(LIMITS, DT, max_clamp_cycles=3)
    guard.reset(Q0)
    out, results = feed(guard, [jumped] * 300)
    assert [r.holding for r in results[:4]] == [False, False, False, True]
    assert all(r.rule is GuardRule.HOLD for r in results[4:])
    assert guard.at_rest
    assert_stream_ok(np.vstack([Q0, out]))


def test_predictive_velocity_rule():
    """Speed below the limit but still accelerating hard: stopped before it overshoots."""
    guard = CommandGuard(LIMITS, DT)
    guard.reset(Q0)
    a_max, v_max = LIMITS.acceleration[0], LIMITS.velocity[0]
    # Accelerate at the limit right up to the speed limit: the ramp-down must start early.
    commands, q, v = [], list(Q0), 0.0
    a, j = 0.0, LIMITS.jerk[0]
    for _ in range(2000):
        a = min(a_max, a + j * DT)
        v = v + a * DT
        q = list(q)
        q[0] += v * DT
        commands.append(q)
    out, results = feed(guard, commands)
    assert any(r.rule is GuardRule.VELOCITY for r in results)
    assert np.abs(np.diff(out[:, 0])).max() / DT <= v_max * (1 + 1e-6)
    assert_stream_ok(np.vstack([Q0, out]))


@pytest.mark.parametrize('dt', [0.001, 0.004, 0.02, 0.1])
def test_random_commands_never_break_a_limit(dt):
    """Fuzz: random, jumping, NaN-laced commands; the emitted stream is always within limits."""
    rng = random.Random(7)
    guard = CommandGuard(LIMITS, dt, max_clamp_cycles=5)
    guard.reset(Q0)
    out = [Q0]
    for k in range(3000):
        if k % 400 == 0 and guard.holding and guard.at_rest:
            guard.reset(guard.position)
        q = [x + rng.gauss(0.0, 0.02) for x in out[-1]]
        if rng.random() < 0.01:
            q[rng.randrange(N_JOINTS)] = rng.choice([math.nan, 10.0, -10.0])
        q_safe, _ = guard.check(q)
        out.append(list(q_safe))
    assert guard.trips > 0
    assert_stream_ok(np.array(out), dt)


@pytest.mark.parametrize('dt', [0.001, 0.004, 0.02, 0.1])
def test_braking_law_is_within_limits_and_its_distance(dt):
    """From random viable states the discrete stop keeps every limit and ends within reach."""
    rng = random.Random(3)
    v_max, a_max, j_max = LIMITS.velocity[0], LIMITS.acceleration[0], LIMITS.jerk[0]
    c = j_max * dt
    worst = -math.inf
    for _ in range(300):
        v = rng.uniform(-v_max, v_max) * 0.95
        a = rng.uniform(-a_max, a_max)
        # Only states the guard accepts: the speed still fits after ramping a down.
        if abs(v) + a * a / (2.0 * j_max) > v_max:
            continue
        lo, hi = stop_extent(v, a, a_max, j_max)
        x = x_min = x_max = 0.0
        for _ in range(100000):
            a_next, v_next = brake_acceleration(v, a, a_max, c, dt)
            assert abs(a_next - a) <= c * (1 + 1e-9)
            assert abs(a_next) <= a_max * (1 + 1e-9)
            assert abs(v_next) <= v_max * (1 + 1e-9)
            x += v_next * dt
            x_min, x_max = min(x_min, x), max(x_max, x)
            v, a = v_next, a_next
            if v == 0.0 and a == 0.0:
                break
        else:
            pytest.fail('the discrete stop did not come to rest')
        worst = max(worst, x_max - hi, lo - x_min)
    assert worst <= 1e-12


def test_check_before_reset_raises():
    """The guard refuses to judge a command before it knows where the robot is."""
    guard = CommandGuard(LIMITS, DT)
    with pytest.raises(RuntimeError, match='reset'):
        guard.check(Q0)
    with pytest.raises(ValueError, match='finite'):
        guard.reset([math.nan] * N_JOINTS)
    with pytest.raises(ValueError, match='cycle time'):
        CommandGuard(LIMITS, 0.5)


def test_quantisation_tolerance_bounds_float32_rounding():
    """The tolerance covers the float32 error of every difference order, and not by much."""
    t = np.arange(0, 2.0, DT)
    q = np.stack([0.9 + 0.3 * np.sin(2.0 * t + i) for i in range(N_JOINTS)], axis=1)
    q32 = q.astype(np.float32).astype(np.float64)
    for order in (1, 2, 3):
        err = np.abs(finite_differences(q32, DT, order) - finite_differences(q, DT, order))
        tol = quantisation_tolerance(q32, DT, order)
        assert tol.shape == err.shape
        assert np.all(err <= tol)
        assert err.max() > 0.2 * tol.max()  # a bound that is also tight
    # The magnitudes quoted in the docstring: near 1 rad at 1 ms.
    ones = np.full((10, 1), 1.0)
    assert quantisation_tolerance(ones, DT, 3)[0, 0] == pytest.approx(4 * 2 ** -23 / DT ** 3,
                                                                      rel=1e-3)


def test_stream_violations_names_what_broke():
    """A clean stream has no violations; each broken limit is reported by name."""
    t = np.arange(0, 1.0, DT)[:, None]
    ok = np.tile(Q0, (len(t), 1)) + 0.01 * np.sin(t)
    assert stream_violations(ok, DT, LIMITS) == []
    fast = ok.copy()
    fast[500:, 0] += 0.01
    problems = stream_violations(fast, DT, LIMITS)
    assert any(p.startswith('velocity: joint A1') for p in problems)
    assert any(p.startswith('jerk') for p in problems)
    out = ok.copy()
    out[10, 3] = -3.0
    assert any('below lower limit: joint A3' in p for p in stream_violations(out, DT, LIMITS))
    nan = ok.copy()
    nan[5, 2] = math.nan
    assert stream_violations(nan, DT, LIMITS) == ['non-finite sample at index 5']
