# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Continuous teach by demonstration: the capture and the replay trajectory (pure)."""

from __future__ import annotations

import math

from lwr4_fri_bridge.errors import JointLimitError, MotionError
from lwr4_fri_bridge.loop.demonstration import (Demonstration, demonstration_trajectory,
                                                KNOT_PERIOD_S, SAMPLE_PERIOD_S)
from lwr4_fri_bridge.loop.teach import timed_waypoints
from lwr4_fri_bridge.motion import MotionLimits
from lwr4_fri_bridge.motion.trajectory import plan_trajectory
import numpy as np
import pytest

LIMITS = MotionLimits.default()
HOME = np.array([0.0, 0.5, 0.0, -1.0, 0.0, 0.6, 0.0])
#: The planned trajectory passes every sample of the smooth demonstration within this, rad.
INTERPOLATION_TOLERANCE_RAD = 1e-3


def _guided(duration_s: float = 3.0, dt: float = 0.004) -> tuple[np.ndarray, np.ndarray]:
    """Return a hand-guided motion: A1 and A3 pushed from 0.5 s to 1.5 s, first order."""
    t = np.arange(0.0, duration_s, dt)
    q = np.tile(HOME, (len(t), 1))
    for joint, speed, tau in ((0, 0.1, 0.13), (3, -0.05, 0.05)):
        v = x = 0.0
        for k, tk in enumerate(t):
            v += ((speed if 0.5 <= tk < 1.5 else 0.0) - v) * dt / tau
            x += v * dt
            q[k, joint] += x
    return t, q


def test_capture_keeps_one_sample_per_period_within_its_bound():
    """4 ms cycles give samples 8-12 ms apart (100 Hz on average); full stops capturing."""
    demo = Demonstration(max_samples=50)
    demo.add(0.0, HOME)
    assert demo.count == 0  # not capturing yet
    demo.start()
    for k in range(1000):
        demo.add(k * 0.004, HOME + k * 1e-4)
    assert demo.count == 50 and demo.full and not demo.capturing
    t, q = demo.samples()
    gaps = np.diff(t)
    assert gaps.min() >= 0.5 * SAMPLE_PERIOD_S - 1e-12 and gaps.max() <= 0.012 + 1e-12
    assert np.mean(gaps) == pytest.approx(SAMPLE_PERIOD_S, rel=0.1)
    np.testing.assert_allclose(q[1], HOME + round(t[1] / 0.004) * 1e-4)
    demo.start()
    assert demo.count == 0 and demo.capturing and not demo.full
    assert demo.stop() == 0 and demo.duration_s() == 0.0


def test_replay_passes_the_samples_with_their_timing_after_an_approach():
    """Knots every 0.1 s with velocities and accelerations: the plan meets every sample."""
    t, q = _guided()
    start = HOME + 0.05
    plan = demonstration_trajectory(t + 100.0, q, start, LIMITS)
    approach = timed_waypoints(start, [q[0]], LIMITS.velocity)[0][1]
    assert plan.approach_s == pytest.approx(approach)
    assert len(plan.points) == round(t[-1] / KNOT_PERIOD_S) + 1
    assert plan.duration_s == pytest.approx(approach + t[-1])
    assert plan.velocities[0] == (0.0,) * 7 and plan.accelerations[-1] == (0.0,) * 7
    trajectory = plan_trajectory(start, plan.points, LIMITS, velocities=plan.velocities,
                                 accelerations=plan.accelerations)
    deviation = max(np.max(np.abs(np.array(trajectory.sample(approach + tk).q) - qk))
                    for tk, qk in zip(t, q))
    print(f'time-aligned deviation from the samples: {deviation * 1e3:.3f} mrad')
    assert deviation < INTERPOLATION_TOLERANCE_RAD
    np.testing.assert_allclose(trajectory.sample(trajectory.duration).q, q[-1], atol=1e-12)


def test_replay_from_the_first_sample_has_no_approach_and_speed_scale_stretches():
    """At the first sample the replay starts at t = 0; speed 0.5 takes twice as long."""
    t, q = _guided()
    plan = demonstration_trajectory(t, q, q[0], LIMITS, speed_scale=0.5)
    assert plan.approach_s == 0.0 and plan.points[0][1] == 0.0
    assert plan.duration_s == pytest.approx(2.0 * t[-1])
    full = demonstration_trajectory(t, q, q[0], LIMITS)
    k = len(full.points) // 3
    np.testing.assert_allclose(plan.velocities[k], np.array(full.velocities[k]) * 0.5)
    np.testing.assert_allclose(plan.accelerations[k], np.array(full.accelerations[k]) * 0.25)
    plan_trajectory(q[0], plan.points, LIMITS, velocities=plan.velocities,
                    accelerations=plan.accelerations)


def test_too_fast_a_demonstration_is_refused_by_the_planner_with_the_time_it_needs():
    """The same motion ten times faster breaks a limit: refused, naming segment and joint."""
    t, q = _guided()
    plan = demonstration_trajectory(t / 10.0, q, q[0], LIMITS)
    with pytest.raises(MotionError, match=r'segment \d+ -> \d+ needs a .* on A'):
        plan_trajectory(q[0], plan.points, LIMITS, velocities=plan.velocities,
                        accelerations=plan.accelerations)


@pytest.mark.parametrize('times, positions, scale, match', [
    ([0.0], [HOME], 1.0, 'at least 2 samples'),
    ([0.0, 0.1], [HOME, HOME[:6]], 1.0, 'at least 2 samples'),
    ([0.0, 0.1, 0.1], [HOME] * 3, 1.0, 'must increase: sample 2'),
    ([0.0, 0.1], [HOME, HOME + math.nan], 1.0, 'not finite'),
    ([0.0, 0.1], [HOME, HOME], 3.0, 'speed scale 3 is outside'),
])
def test_a_bad_demonstration_is_refused(times, positions, scale, match):
    """Too few samples, bad times, NaN, a bad speed scale: MotionError with the reason."""
    with pytest.raises(MotionError, match=match):
        demonstration_trajectory(times, positions, HOME, LIMITS, speed_scale=scale)


def test_a_sample_outside_the_joint_limits_is_refused_with_its_time():
    """A1 at 175 deg at 0.2 s: JointLimitError naming the demonstration's time."""
    far = HOME.copy()
    far[0] = math.radians(175.0)
    with pytest.raises(JointLimitError, match='demonstration at 0.20 s'):
        demonstration_trajectory([0.0, 0.1, 0.2], [HOME, HOME, far], HOME, LIMITS)
