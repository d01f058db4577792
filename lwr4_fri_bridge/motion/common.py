# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Limits, setpoints and helpers shared by the motion generators and the command guard.

Import these names from :mod:`lwr4_fri_bridge.motion`; this module only exists to keep the
motion modules small. Units are SI: rad, rad/s, rad/s^2, rad/s^3 per joint (FRI order); m,
m/s, m/s^2, m/s^3 and rad, rad/s, rad/s^2, rad/s^3 for the tool centre point.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
import enum
import math
from typing import NamedTuple

from lwr4_fri_bridge.errors import JointLimitError, MotionError
from lwr4_fri_bridge.robot_types import (FloatArray, JOINT_NAMES_FRI, JointLimits, LWR4_LIMITS,
                                         N_JOINTS)
import numpy as np

#: Shortest and longest FRI cycle the motions accept, s.
DT_RANGE_S = (0.001, 0.1)
#: Smallest and largest speed override.
OVERRIDE_RANGE = (0.01, 1.0)

#: Default acceleration limit per unit of velocity limit, 1/s (full speed in 0.4 s + ramps).
ACCEL_PER_VELOCITY = 2.5
#: Default jerk limit per unit of acceleration limit, 1/s (acceleration ramps take 0.04 s, so
#: a stop from a slow jog, 10 % of the speed limit, takes 0.08 s).
JERK_PER_ACCEL = 25.0


def _positive_tuple(name: str, values: Sequence[float], n: int) -> None:
    """Raise ValueError unless ``values`` holds ``n`` finite positive numbers."""
    if len(values) != n:
        raise ValueError(f'MotionLimits.{name} needs {n} values, got {len(values)}')
    for i, value in enumerate(values):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f'MotionLimits.{name}[{JOINT_NAMES_FRI[i]}] must be a finite '
                             f'positive number, got {value!r}')


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'MotionLimits.{name} must be a finite positive number, got {value!r}')


@dataclass(frozen=True)
class MotionLimits:
    """
    Kinematic limits of every motion and of the command guard.

    Per joint (FRI order): ``velocity`` rad/s, ``acceleration`` rad/s^2, ``jerk`` rad/s^3.
    Tool centre point: ``linear_*`` in m/s, m/s^2, m/s^3 (speed along the LIN segment or of
    a Cartesian jog) and ``angular_*`` in rad/s, rad/s^2, rad/s^3 (rotation speed about the
    slerp axis or of a Cartesian jog).

    Positions: ``joint_limits`` are the hard limits (default the LWR4+ datasheet). Motions plan
    inside them shrunk by ``position_margin``; the command guard enforces them shrunk by
    ``guard_margin`` (smaller). The difference is the room the guard needs because it judges
    stopping distances from finite differences, about ``1.6 * velocity * dt`` (so 0.03 rad
    covers full-speed approaches to the limit for cycle times up to about 6 ms on A4 and
    9 ms on the other joints; beyond, such approaches may trip the guard, which then stops
    within the limits).

    :param velocity: per-joint speed limits, rad/s
    :param acceleration: per-joint acceleration limits, rad/s^2
    :param jerk: per-joint jerk limits, rad/s^3
    :param linear_velocity: TCP speed limit, m/s
    :param linear_acceleration: TCP acceleration limit, m/s^2
    :param linear_jerk: TCP jerk limit, m/s^3
    :param angular_velocity: TCP rotation speed limit, rad/s
    :param angular_acceleration: TCP rotation acceleration limit, rad/s^2
    :param angular_jerk: TCP rotation jerk limit, rad/s^3
    :param position_margin: distance motions keep from the hard joint limits, rad
    :param guard_margin: distance the guard keeps from the hard joint limits, rad
    :param joint_limits: hard joint limits (only ``lower`` and ``upper`` are used here)
    """

    velocity: tuple[float, ...]
    acceleration: tuple[float, ...]
    jerk: tuple[float, ...]
    linear_velocity: float = 0.5
    linear_acceleration: float = 0.5 * ACCEL_PER_VELOCITY
    linear_jerk: float = 0.5 * ACCEL_PER_VELOCITY * JERK_PER_ACCEL
    angular_velocity: float = math.pi / 2.0
    angular_acceleration: float = math.pi / 2.0 * ACCEL_PER_VELOCITY
    angular_jerk: float = math.pi / 2.0 * ACCEL_PER_VELOCITY * JERK_PER_ACCEL
    position_margin: float = math.radians(2.0)
    guard_margin: float = math.radians(0.3)
    joint_limits: JointLimits = field(default=LWR4_LIMITS)

    def __post_init__(self) -> None:
        """Check every value; raise ValueError naming the first bad one."""
        for name in ('velocity', 'acceleration', 'jerk'):
            values = tuple(float(v) for v in getattr(self, name))
            _positive_tuple(name, values, N_JOINTS)
            object.__setattr__(self, name, values)
        for name in ('linear_velocity', 'linear_acceleration', 'linear_jerk',
                     'angular_velocity', 'angular_acceleration', 'angular_jerk'):
            _positive(name, getattr(self, name))
        if not isinstance(self.joint_limits, JointLimits):
            raise ValueError(f'MotionLimits.joint_limits must be a JointLimits, '
                             f'got {self.joint_limits!r}')
        half_range = min(hi - lo for lo, hi in zip(self.joint_limits.lower,
                                                   self.joint_limits.upper)) / 2.0
        if not (math.isfinite(self.guard_margin) and self.guard_margin >= 0.0):
            raise ValueError(f'MotionLimits.guard_margin must be >= 0, got {self.guard_margin!r}')
        if not (math.isfinite(self.position_margin)
                and self.guard_margin < self.position_margin < half_range):
            raise ValueError(f'MotionLimits.position_margin must lie between guard_margin '
                             f'({self.guard_margin}) and half the smallest joint range '
                             f'({half_range:.3f}), got {self.position_margin!r}')
        # Derived ranges, computed once (the motions read them every cycle).
        hard = self.joint_limits
        object.__setattr__(self, '_lower', tuple(lo + self.position_margin for lo in hard.lower))
        object.__setattr__(self, '_upper', tuple(hi - self.position_margin for hi in hard.upper))
        object.__setattr__(self, '_guard_lower',
                           tuple(lo + self.guard_margin for lo in hard.lower))
        object.__setattr__(self, '_guard_upper',
                           tuple(hi - self.guard_margin for hi in hard.upper))

    @classmethod
    def default(cls) -> MotionLimits:
        """
        Return the limits derived from the LWR4+ datasheet speeds.

        Velocity: the datasheet joint speeds (112.5 deg/s, A4 180 deg/s). Acceleration:
        2.5 x velocity per second (full speed after 0.4 s plus the ramps). Jerk: 25 x
        acceleration per second (acceleration ramps of 0.04 s): smooth motion on a
        light-weight arm that still stops a slow jog quickly (from 10 % of A1's speed,
        11.25 deg/s, in 0.08 s: ``2 sqrt(v / jerk)``); change them in the configuration.
        The Cartesian limits follow the same ratios from 0.5 m/s and 90 deg/s.
        """
        velocity = LWR4_LIMITS.velocity
        acceleration = tuple(ACCEL_PER_VELOCITY * v for v in velocity)
        jerk = tuple(JERK_PER_ACCEL * a for a in acceleration)
        return cls(velocity=velocity, acceleration=acceleration, jerk=jerk)

    def scaled(self, override: float) -> MotionLimits:
        """
        Return the limits for a speed override.

        Velocities scale by ``override``, accelerations by ``override**2`` and jerks by
        ``override**3``: a motion planned with the scaled limits is the 100 % motion played
        ``1 / override`` times slower, so its path (joint-space shape, or the Cartesian
        path and its timing law) is kept. Position margins are unchanged.

        :param override: 0.01 .. 1.0
        :raises ValueError: if ``override`` is outside that range
        """
        x = check_override(override)
        x2, x3 = x * x, x * x * x
        return replace(
            self,
            velocity=tuple(v * x for v in self.velocity),
            acceleration=tuple(a * x2 for a in self.acceleration),
            jerk=tuple(j * x3 for j in self.jerk),
            linear_velocity=self.linear_velocity * x,
            linear_acceleration=self.linear_acceleration * x2,
            linear_jerk=self.linear_jerk * x3,
            angular_velocity=self.angular_velocity * x,
            angular_acceleration=self.angular_acceleration * x2,
            angular_jerk=self.angular_jerk * x3)

    def with_speed(self, joint_speed: float | None = None, linear_speed: float | None = None,
                   angular_speed: float | None = None) -> MotionLimits:
        """
        Return the limits with velocity caps (step jogs "at a given speed").

        :param joint_speed: cap on every joint speed, rad/s (None: no cap)
        :param linear_speed: cap on the TCP speed, m/s (None: no cap)
        :param angular_speed: cap on the TCP rotation speed, rad/s (None: no cap)
        :raises ValueError: if a cap is not a finite positive number
        """
        changes: dict[str, object] = {}
        if joint_speed is not None:
            _positive('joint speed cap', joint_speed)
            changes['velocity'] = tuple(min(v, joint_speed) for v in self.velocity)
        if linear_speed is not None:
            _positive('linear speed cap', linear_speed)
            changes['linear_velocity'] = min(self.linear_velocity, linear_speed)
        if angular_speed is not None:
            _positive('angular speed cap', angular_speed)
            changes['angular_velocity'] = min(self.angular_velocity, angular_speed)
        return replace(self, **changes)  # type: ignore[arg-type]

    @property
    def lower(self) -> tuple[float, ...]:
        """Lowest joint positions a motion may command (hard limit + position_margin), rad."""
        return self._lower  # type: ignore[attr-defined, no-any-return]

    @property
    def upper(self) -> tuple[float, ...]:
        """Highest joint positions a motion may command (hard limit - position_margin), rad."""
        return self._upper  # type: ignore[attr-defined, no-any-return]

    @property
    def guard_lower(self) -> tuple[float, ...]:
        """Lowest joint positions the guard lets through, rad."""
        return self._guard_lower  # type: ignore[attr-defined, no-any-return]

    @property
    def guard_upper(self) -> tuple[float, ...]:
        """Highest joint positions the guard lets through, rad."""
        return self._guard_upper  # type: ignore[attr-defined, no-any-return]

    def as_dict(self) -> dict[str, object]:
        """Return the fields as a plain dict (tuples stay tuples), e.g. for logging."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


class Setpoint(NamedTuple):
    """
    One commanded joint state: position rad, velocity rad/s, acceleration rad/s^2.

    ``v`` and ``a`` are the derivatives of the continuous trajectory the motion samples, so a
    new motion started from a setpoint continues it without a jump in position, velocity or
    acceleration.
    """

    q: Sequence[float]
    v: Sequence[float]
    a: Sequence[float]

    @classmethod
    def at_rest(cls, q: Sequence[float] | FloatArray) -> Setpoint:
        """Return a setpoint at ``q`` with zero velocity and acceleration."""
        return cls(joint_vector(q, 'q'), [0.0] * N_JOINTS, [0.0] * N_JOINTS)


class MotionState(enum.Enum):
    """Life cycle of a motion."""

    MOVING = 'moving'
    STOPPING = 'stopping'
    FINISHED = 'finished'


def check_dt(dt: float) -> float:
    """
    Return ``dt`` as a float after checking it is an FRI cycle time.

    :raises ValueError: outside 1 ms .. 100 ms
    """
    value = float(dt)
    lo, hi = DT_RANGE_S
    if not (lo * (1.0 - 1e-9) <= value <= hi * (1.0 + 1e-9)):
        raise ValueError(f'cycle time {dt!r} s outside [{lo}, {hi}] s')
    return value


def check_override(override: float) -> float:
    """
    Return ``override`` as a float after checking it lies in 0.01 .. 1.0.

    :raises ValueError: outside that range or not finite
    """
    value = float(override)
    lo, hi = OVERRIDE_RANGE
    if not (lo * (1.0 - 1e-12) <= value <= hi):
        raise ValueError(f'override {override!r} outside [{lo}, {hi}]')
    return value


def joint_vector(values: Sequence[float] | FloatArray, name: str = 'q') -> list[float]:
    """
    Return seven finite Python floats.

    :param values: a sequence or array of seven numbers
    :param name: what the vector is, for the error message
    :raises ValueError: on a wrong length or a NaN/infinite entry
    """
    raw = values.tolist() if isinstance(values, np.ndarray) else values
    try:
        out = [float(v) for v in raw]
    except (TypeError, ValueError) as err:
        raise ValueError(f'{name} must hold {N_JOINTS} numbers, got {values!r}') from err
    if len(out) != N_JOINTS:
        raise ValueError(f'{name} must hold {N_JOINTS} values, got {len(out)}')
    for i, v in enumerate(out):
        if not math.isfinite(v):
            raise ValueError(f'{name}[{JOINT_NAMES_FRI[i]}] is not finite: {v!r}')
    return out


def check_within(q: Sequence[float], lower: Sequence[float], upper: Sequence[float],
                 what: str) -> None:
    """
    Raise JointLimitError if a joint of ``q`` lies outside ``[lower, upper]``.

    :param q: joint vector, rad
    :param lower: lowest allowed values, rad
    :param upper: highest allowed values, rad
    :param what: what ``q`` is, for the message
    :raises JointLimitError: naming the joint and the excess
    """
    for i, (x, lo, hi) in enumerate(zip(q, lower, upper)):
        if x < lo or x > hi:
            excess = lo - x if x < lo else x - hi
            raise JointLimitError(
                f'{what}: joint {JOINT_NAMES_FRI[i]} at {math.degrees(x):.2f} deg is outside '
                f'[{math.degrees(lo):.2f}, {math.degrees(hi):.2f}] deg (limit minus margin) '
                f'by {math.degrees(excess):.3f} deg', joint=i, excess_rad=excess)


def check_planned_start(planned_q: Sequence[float], start: Setpoint, what: str, *,
                        position_tol: float, speed_tol: float) -> None:
    """
    Raise MotionError unless ``start`` is at ``planned_q`` and at rest (within tolerances).

    Motions planned outside the loop (a LIN, a trajectory) must begin where they were
    planned from; the loop checks that against its current setpoint.

    :param planned_q: the joint position the motion was planned from, rad
    :param start: the loop's current setpoint
    :param what: the motion's name, for the message
    :param position_tol: largest joint difference accepted, rad
    :param speed_tol: largest joint speed accepted, rad/s
    """
    gap = max(abs(a - b) for a, b in zip(planned_q, start.q))
    speed = max(abs(v) for v in start.v)
    if gap > position_tol or speed > speed_tol:
        raise MotionError(f'{what} was planned from a position the arm has left '
                          f'({math.degrees(gap):.3f} deg away, moving at {speed:.3f} rad/s); '
                          'plan it again')


def stop_extent(v: float, a: float, a_max: float, j_max: float) -> tuple[float, float]:
    """
    Return how far a time-optimal jerk-limited stop from ``(v, a)`` travels.

    The stop ramps the acceleration to at most ``a_max`` against the motion and back so that
    velocity and acceleration reach zero together (the profile Ruckig's velocity interface
    plans). Returned are the lowest and highest positions relative to the start (the first
    is <= 0 and the second >= 0; a state that is already reversing reaches both sides).

    :param v: velocity, units/s
    :param a: acceleration, units/s^2
    :param a_max: acceleration limit, > 0
    :param j_max: jerk limit, > 0
    """
    sign = 1.0
    if v + a * abs(a) / (2.0 * j_max) < 0.0:
        v, a, sign = -v, -a, -1.0
    peak_sq = j_max * v + 0.5 * a * a
    a_peak = -math.sqrt(peak_sq) if peak_sq > 0.0 else 0.0
    t2 = 0.0
    if a_peak < -a_max:
        a_peak = -a_max
        t2 = max(0.0, (v + a * a / (2.0 * j_max) - a_max * a_max / j_max) / a_max)
    t1 = max(0.0, (a - a_peak) / j_max)
    low = 0.0
    if v < 0.0:
        # Still moving the other way: the far point is where the velocity crosses zero.
        disc = a * a + 2.0 * j_max * v
        if disc >= 0.0:
            tr = (a - math.sqrt(disc)) / j_max
            low = v * tr + 0.5 * a * tr * tr - j_max * tr * tr * tr / 6.0
    x1 = v * t1 + 0.5 * a * t1 * t1 - j_max * t1 * t1 * t1 / 6.0
    v1 = v + a * t1 - 0.5 * j_max * t1 * t1
    x2 = v1 * t2 + 0.5 * a_peak * t2 * t2
    v2 = v1 + a_peak * t2
    t3 = -a_peak / j_max
    x3 = v2 * t3 + 0.5 * a_peak * t3 * t3 + j_max * t3 * t3 * t3 / 6.0
    end = x1 + x2 + x3
    lo, hi = min(low, 0.0, end), max(0.0, end)
    if sign > 0.0:
        return lo, hi
    return -hi, -lo


def stop_distance(v: float, a_max: float, j_max: float) -> float:
    """Return the distance a time-optimal stop from speed ``|v|`` (zero acceleration) needs."""
    v = abs(v)
    if v * j_max >= a_max * a_max:
        return v * v / (2.0 * a_max) + v * a_max / (2.0 * j_max)
    return v * math.sqrt(v / j_max)


def speed_for_distance(d: float, a_max: float, j_max: float) -> float:
    """Return the highest speed from which a stop (zero acceleration) fits in ``d`` (>= 0)."""
    if d <= 0.0:
        return 0.0
    v_knee = a_max * a_max / j_max
    if d >= stop_distance(v_knee, a_max, j_max):
        b = a_max * a_max / (2.0 * j_max)
        return -b + math.sqrt(b * b + 2.0 * a_max * d)
    return (d * d * j_max) ** (1.0 / 3.0)
