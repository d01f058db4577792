# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Joint trajectories through timed waypoints (``trajectory_msgs/JointTrajectory``).

:func:`plan_trajectory` joins the waypoints with quintic Hermite segments: positions as
given, velocities as given or, when the message has none, the mean of the neighbouring
slopes (zero where the slope changes sign, so the path does not overshoot a waypoint),
accelerations as given or zero, and zero velocity and acceleration at both ends. The
result is continuous in position, velocity and acceleration, with bounded jerk, and meets every
waypoint at its ``time_from_start`` stretched by ``1 / override``. The whole trajectory is
checked against the joint position, velocity, acceleration and jerk limits before
anything moves; a trajectory that breaks one is refused with the segment, the joint and
the time it would need.

A :class:`TrajectoryPlan` is plain data (picklable); :meth:`TrajectoryPlan.executor`
builds the per-cycle player the control loop runs. The override is applied when planning:
changing it during a trajectory affects the next one.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

from lwr4_fri_bridge.errors import MotionError
from lwr4_fri_bridge.motion.base import MotionBase
from lwr4_fri_bridge.motion.common import (check_override, check_planned_start, check_within,
                                           MotionLimits, MotionState, Setpoint)
from lwr4_fri_bridge.motion.joint import StopMotion
from lwr4_fri_bridge.robot_types import JOINT_NAMES_FRI, N_JOINTS
import numpy as np

#: How far the first waypoint at t = 0 may be from the current position, rad.
START_TOLERANCE_RAD = 1e-3
#: Sampling step of the limit check, s.
CHECK_STEP_S = 0.001


@dataclass(frozen=True)
class TrajectoryPlan:
    """
    A validated trajectory: quintic coefficients per segment and joint.

    :param q_start: joint position the trajectory starts from, rad
    :param times: segment end times from the start, s (increasing)
    :param coefficients: ``coefficients[k][i]`` are the six polynomial coefficients
        ``c0..c5`` of joint ``i`` on segment ``k`` in local time ``tau`` (s)
    """

    q_start: tuple[float, ...]
    times: tuple[float, ...]
    coefficients: tuple[tuple[tuple[float, ...], ...], ...]

    @property
    def duration(self) -> float:
        """Return the total duration, s."""
        return self.times[-1]

    def executor(self, dt: float, limits: MotionLimits) -> TrajectoryExecutor:
        """Return the per-cycle player of this plan at cycle time ``dt`` (s)."""
        return TrajectoryExecutor(self, dt, limits)

    def sample(self, t: float) -> Setpoint:
        """Return position, velocity and acceleration at time ``t`` (clamped to the ends)."""
        t = min(max(t, 0.0), self.times[-1])
        k = 0
        while k < len(self.times) - 1 and t > self.times[k]:
            k += 1
        t0 = self.times[k - 1] if k else 0.0
        return _evaluate(self.coefficients[k], t - t0)


def _evaluate(segment: tuple[tuple[float, ...], ...], tau: float) -> Setpoint:
    q, v, a = [], [], []
    for c0, c1, c2, c3, c4, c5 in segment:
        q.append(c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5)))))
        v.append(c1 + tau * (2 * c2 + tau * (3 * c3 + tau * (4 * c4 + tau * 5 * c5))))
        a.append(2 * c2 + tau * (6 * c3 + tau * (12 * c4 + tau * 20 * c5)))
    return Setpoint(q, v, a)


def _quintic(q0: float, v0: float, a0: float, q1: float, v1: float, a1: float,
             h: float) -> tuple[float, ...]:
    """Coefficients of the quintic with the given end positions, velocities, accelerations."""
    d = q1 - q0
    c3 = (20 * d - (12 * v0 + 8 * v1) * h - (3 * a0 - a1) * h * h) / (2 * h ** 3)
    c4 = (-30 * d + (16 * v0 + 14 * v1) * h + (3 * a0 - 2 * a1) * h * h) / (2 * h ** 4)
    c5 = (12 * d - 6 * (v0 + v1) * h - (a0 - a1) * h * h) / (2 * h ** 5)
    return (q0, v0, 0.5 * a0, c3, c4, c5)


def _knot_velocities(q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Mean of neighbouring slopes, zero at sign changes and at both ends."""
    slopes = np.diff(q, axis=0) / np.diff(t)[:, None]
    v = np.zeros_like(q)
    inner = 0.5 * (slopes[:-1] + slopes[1:])
    inner[slopes[:-1] * slopes[1:] <= 0.0] = 0.0
    v[1:-1] = inner
    return v


def plan_trajectory(q_start: Sequence[float],
                    points: Sequence[tuple[Sequence[float], float]],
                    limits: MotionLimits, *, override: float = 1.0,
                    velocities: Sequence[Sequence[float]] | None = None,
                    accelerations: Sequence[Sequence[float]] | None = None) -> TrajectoryPlan:
    """
    Plan and validate a trajectory from ``q_start`` through timed waypoints.

    :param q_start: current joint position (at rest), rad
    :param points: ``(positions, time_from_start_s)`` per waypoint, FRI order, rad
    :param limits: joint limits to respect
    :param override: speed override 0.01..1 (stretches the times by ``1 / override``)
    :param velocities: optional waypoint velocities, rad/s (as in the message)
    :param accelerations: optional waypoint accelerations, rad/s^2 (as in the message; used
        only with ``velocities``)
    :raises MotionError: empty, unordered times, a first point away from the arm, or a
        limit the timing would break (the message names segment, joint and needed time)
    :raises JointLimitError: a waypoint outside the joint limits
    """
    if not points:
        raise MotionError('the trajectory has no points')
    q0 = np.asarray(q_start, dtype=float)
    qs = np.array([p for p, _ in points], dtype=float)
    ts = np.array([t for _, t in points], dtype=float)
    if qs.shape[1:] != (N_JOINTS,) or not np.all(np.isfinite(qs)) or \
            not np.all(np.isfinite(ts)):
        raise MotionError('every trajectory point needs 7 finite positions and a finite time')
    if np.any(np.diff(ts) <= 0.0) or ts[0] < 0.0:
        raise MotionError(f'time_from_start must increase strictly from >= 0 s, got '
                          f'{[round(float(x), 4) for x in ts]}')
    for k, q in enumerate(qs):
        check_within(q, limits.lower, limits.upper, f'trajectory point {k}')
    vel = None if velocities is None else np.array(velocities, dtype=float)
    acc = None if accelerations is None or vel is None else np.array(accelerations, dtype=float)
    if ts[0] == 0.0:
        gap = np.abs(qs[0] - q0)
        if gap.max() > START_TOLERANCE_RAD:
            i = int(gap.argmax())
            raise MotionError(f'the first point is at t = 0 but {math.degrees(gap[i]):.2f} deg '
                              f'away from the current position on {JOINT_NAMES_FRI[i]}; give '
                              'it a time_from_start > 0 or start at the current position')
        qs, ts = qs[1:], ts[1:]
        vel = None if vel is None else vel[1:]
        acc = None if acc is None else acc[1:]
    if len(ts) == 0:
        raise MotionError('the trajectory only holds the current position')
    knots_q = np.vstack([q0, qs])
    knots_t = np.concatenate([[0.0], ts]) / override
    knots_v = _knot_velocities(knots_q, knots_t)
    knots_a = np.zeros_like(knots_q)
    if vel is not None and len(vel) == len(qs):
        knots_v[1:-1] = vel[:-1] * override
        if acc is not None and len(acc) == len(qs):
            knots_a[1:-1] = acc[:-1] * override ** 2
    if not (np.all(np.isfinite(knots_v)) and np.all(np.isfinite(knots_a))):
        raise MotionError('trajectory velocities and accelerations must be finite')
    segments = []
    for k in range(len(knots_t) - 1):
        h = knots_t[k + 1] - knots_t[k]
        segments.append(tuple(_quintic(knots_q[k, i], knots_v[k, i], knots_a[k, i],
                                       knots_q[k + 1, i], knots_v[k + 1, i], knots_a[k + 1, i],
                                       h) for i in range(N_JOINTS)))
    plan = TrajectoryPlan(tuple(float(x) for x in q0), tuple(float(x) for x in knots_t[1:]),
                          tuple(segments))
    _check_limits(plan, limits, override)
    return plan


def _check_limits(plan: TrajectoryPlan, limits: MotionLimits, override: float) -> None:
    """Refuse the plan if any sampled derivative breaks a limit (reason and needed time)."""
    start = 0.0
    for k, (end, segment) in enumerate(zip(plan.times, plan.coefficients)):
        h = end - start
        tau = np.linspace(0.0, h, max(2, int(math.ceil(h / CHECK_STEP_S)) + 1))
        c = np.array(segment)  # (7, 6)
        powers = np.vstack([tau ** n for n in range(6)])  # (6, m)
        q = c @ powers
        v = (c[:, 1:] * np.arange(1, 6)) @ powers[:5]
        a = (c[:, 2:] * np.array([2, 6, 12, 20])) @ powers[:4]
        j = (c[:, 3:] * np.array([6, 24, 60])) @ powers[:3]
        for name, values, lim, power in (('speed', v, limits.velocity, 1),
                                         ('acceleration', a, limits.acceleration, 2),
                                         ('jerk', j, limits.jerk, 3)):
            peak = np.abs(values).max(axis=1)
            ratio = peak / np.asarray(lim)
            i = int(ratio.argmax())
            if ratio[i] > 1.0 + 1e-9:
                stretch = ratio[i] ** (1.0 / power)
                raise MotionError(
                    f'segment {k} -> {k + 1} needs a {name} of {peak[i]:.3g} on '
                    f'{JOINT_NAMES_FRI[i]} (limit {lim[i]:.3g}); it needs about '
                    f'{h * stretch * override:.2f} s instead of {h * override:.2f} s at '
                    f'100% override')
        lo, hi = q.min(axis=1), q.max(axis=1)
        check_within(lo, limits.lower, limits.upper, f'segment {k} -> {k + 1}')
        check_within(hi, limits.lower, limits.upper, f'segment {k} -> {k + 1}')
        start = end


class TrajectoryExecutor(MotionBase):
    """
    Play a :class:`TrajectoryPlan` one FRI cycle at a time.

    It follows the motion protocol of :mod:`lwr4_fri_bridge.motion` (``step``, ``done``,
    ``setpoint``, ``stop``; the shared state of :class:`~lwr4_fri_bridge.motion.base.MotionBase`;
    a new motion may not blend from it). A stop hands over to a
    :class:`~lwr4_fri_bridge.motion.StopMotion` from the current state.
    """

    def __init__(self, plan: TrajectoryPlan, dt: float, limits: MotionLimits) -> None:
        """Prepare to play ``plan`` at cycle time ``dt`` (s)."""
        super().__init__(limits, dt)
        self._plan = plan
        self._t = 0.0
        self._segment = 0
        self._stop: StopMotion | None = None
        self._q, self._v, self._a = Setpoint.at_rest(plan.q_start)
        self.state = MotionState.MOVING

    def start(self, setpoint: Setpoint) -> None:
        """
        Check that the loop's current setpoint is the plan's start, at rest.

        :raises MotionError: the arm moved since the trajectory was planned
        """
        check_planned_start(self._plan.q_start, setpoint, 'the trajectory',
                            position_tol=START_TOLERANCE_RAD, speed_tol=1e-6)

    def set_override(self, override: float) -> None:
        """Accept and ignore: the override was applied when planning (see the module docstring)."""
        self._override = check_override(override)

    def stop(self) -> None:
        """Stop time-optimally and jerk-limited from the current state."""
        if self.state is MotionState.MOVING:
            self._stop = StopMotion(self.limits, self.dt, self.setpoint)
            self.state = MotionState.FINISHED if self._stop.done else MotionState.STOPPING

    def step(self) -> Setpoint:
        """Advance one cycle and return the setpoint."""
        if self._stop is not None:
            sp = self._stop.step()
            if self._stop.done:
                self.state = MotionState.FINISHED
        else:
            self._t += self.dt
            times = self._plan.times
            if self._t >= times[-1]:
                self._t = times[-1]
                self.state = MotionState.FINISHED
            while self._segment < len(times) - 1 and self._t > times[self._segment]:
                self._segment += 1
            t0 = times[self._segment - 1] if self._segment else 0.0
            sp = _evaluate(self._plan.coefficients[self._segment], self._t - t0)
        self._q, self._v, self._a = sp
        return sp
