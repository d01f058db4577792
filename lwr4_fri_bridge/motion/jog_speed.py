# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
How fast a Cartesian jog may go: the joint limits behind its twist.

The jog (:class:`lwr4_fri_bridge.motion.jog.CartesianJog`) follows a jerk-limited twist and
solves the inverse kinematics every cycle; this module keeps the joints that come out within
their limits by construction (the jog's command guard stays behind as the last line):

- :func:`ramp_factors` fits each twist ramp to the joints: from the IK a step either side
  along the change of twist it takes each joint's first and second derivative along the path
  (``d1``, ``d2``) and lowers the ramp's acceleration ``a`` and jerk ``j`` until
  ``d1 a + d2 v^2`` and ``d1 j + 3 d2 v a`` stay within :data:`RAMP_JOINT_SHARE` of every
  joint's acceleration and jerk limit (``d1`` taken at its largest over the ramp's length);
- :class:`SpeedGovernor` lowers (and raises again) the jog's speed scale from its own joint
  stream (speed, the stopping distance to the range ends and, while the twist cruises, the
  acceleration and jerk the path's curvature causes) and from a look ahead: the pose the
  commanded twist reaches in two stopping times is solved now and then, and out of reach or
  range there means slowing down before it. A jog that needs more than the limits allow even
  at :data:`MIN_SCALE` for :data:`STALL_S` stops with the reason.

Units: m, rad, s; twists ``(vx, vy, vz, wx, wy, wz)`` in m/s and rad/s, as the jog's.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import math

from lwr4_fri_bridge.errors import KinematicsError
from lwr4_fri_bridge.kinematics.frames import Frame12
from lwr4_fri_bridge.motion.common import MotionLimits, speed_for_distance, stop_distance
from lwr4_fri_bridge.motion.transforms import compose_rotvec
from lwr4_fri_bridge.robot_types import JOINT_NAMES_FRI, N_JOINTS

#: A jog slows down when a joint needs more than this share of its limits.
JOINT_SHARE = 0.5
#: Lowest speed scale, and how long a jog may stay there needing more before it stops, s.
MIN_SCALE = 0.01
STALL_S = 0.5
#: Look ahead every this many cycles, at least this far ahead (or two stopping times), s.
LOOK_EVERY = 10
LOOK_AHEAD_S = 0.1
#: Share of each joint's acceleration and jerk limit the twist ramps may use.
RAMP_JOINT_SHARE = 0.9
#: The twist ramps keep at least this share of the Cartesian limits (near a singularity).
RAMP_MIN_SHARE = 0.01

#: Joints for a TCP pose (12 floats) nearest a seed; raises KinematicsError.
SolveFrom = Callable[[Frame12, Sequence[float]], list[float]]


def ramp_factors(solve: Callable[[Frame12], list[float]], pose: Frame12, tool_frame: bool,
                 change: list[float], now: Sequence[float], target: list[float],
                 rates: tuple[float, float, float, float],
                 limits: MotionLimits) -> tuple[float, float]:
    """
    Return factors on a twist ramp's acceleration and jerk limits that fit the joints.

    :param solve: the jog's IK for a pose, nearest its last command
    :param pose: the TCP pose now, 12 floats
    :param tool_frame: True if the twist is in the tool frame
    :param change: target twist minus the twist now
    :param now: the twist now
    :param target: the twist the ramp goes to
    :param rates: the ramp's largest rate of its path parameter (0..1 over the change) by the
        linear acceleration, angular acceleration, linear jerk and angular jerk limits
    :param limits: the jog's limits (joints at 100 %)
    """
    norm = math.sqrt(sum(c * c for c in change))
    if norm == 0.0:
        return 1.0, 1.0
    lin = math.sqrt(sum(c * c for c in change[:3]))
    ang = math.sqrt(sum(c * c for c in change[3:]))
    sa_lin, sa_ang, sj_lin, sj_ang = rates
    sdd = min(sa_lin if lin > 0.0 else math.inf, sa_ang if ang > 0.0 else math.inf)
    sddd = min(sj_lin if lin > 0.0 else math.inf, sj_ang if ang > 0.0 else math.inf)
    h = 1e-4
    step = [c / norm * h for c in change]
    try:
        # The joints at the pose itself (mid-cycle the last command may lag it by one step).
        q = solve(pose)
        q_plus = solve(compose_rotvec(pose, step[0:3], step[3:6], tool_frame))
        q_minus = solve(compose_rotvec(pose, [-x for x in step[0:3]], [-x for x in step[3:6]],
                                       tool_frame))
    except KinematicsError:
        return 1.0, 1.0
    speed = max(math.sqrt(sum(c * c for c in now)), math.sqrt(sum(c * c for c in target)))
    # Along the change, with the IK's first and second derivatives d1, d2 (per metre or
    # radian of the twist's path): joint acceleration d1 a + d2 v^2, joint jerk
    # d1 j + 3 d2 v a (the d3 v^3 term is small at jog speeds).
    joint_rates = [(abs(q_plus[i] - q_minus[i]) / (2.0 * h),
                    abs(q_plus[i] - 2.0 * q[i] + q_minus[i]) / (h * h)) for i in range(N_JOINTS)]
    acc, jerk = sdd * norm, sddd * norm  # the ramp's largest acceleration and jerk
    # The ramp covers about v t / 2, and the joint rates change on the way (d1 grows by at
    # most d2 per unit of path).
    k_a, k_j = _fit(joint_rates, speed, acc, jerk, 0.0, limits)
    if norm * k_j * jerk > (k_a * acc) ** 2:
        t_ramp = norm / (k_a * acc) + k_a * acc / (k_j * jerk)
    else:
        t_ramp = 2.0 * math.sqrt(norm / (k_j * jerk))
    return _fit(joint_rates, speed, acc, jerk, 0.5 * speed * t_ramp, limits)


def _fit(rates: list[tuple[float, float]], speed: float, acc: float, jerk: float,
         length: float, limits: MotionLimits) -> tuple[float, float]:
    """
    Return the factors on the ramp's acceleration and jerk limits that fit the joints.

    Every joint stays within :data:`RAMP_JOINT_SHARE` of its limits, for joint rates
    ``(d1, d2)`` per unit of path (d1 taken at its largest over ``length`` of path ahead).
    """
    f = RAMP_JOINT_SHARE
    k_a = k_j = 1.0
    for i, (d1, d2) in enumerate(rates):
        d1 += d2 * length
        if d1 > 0.0:
            room = max(f * limits.acceleration[i] - d2 * speed * speed,
                       0.05 * limits.acceleration[i])
            k_a = min(k_a, room / (d1 * acc))
    for i, (d1, d2) in enumerate(rates):
        d1 += d2 * length
        if d1 > 0.0:
            room = max(f * limits.jerk[i] - 3.0 * d2 * speed * k_a * acc, 0.05 * limits.jerk[i])
            k_j = min(k_j, room / (d1 * jerk))
    return max(k_a, RAMP_MIN_SHARE), max(k_j, RAMP_MIN_SHARE)


class SpeedGovernor:
    """
    The speed scale of one Cartesian jog (see the module docstring).

    :param limits: the jog's limits at 100 % override
    :param dt: cycle time, s
    """

    def __init__(self, limits: MotionLimits, dt: float) -> None:
        """Start at full speed with nothing judged yet."""
        self.limits = limits
        self.dt = dt
        self._override = 1.0
        self._reach: tuple[float, ...] = ()
        self.set_override(1.0)
        self._wait = 0      # cycles to let a new ramp act before judging again
        self._stalled = 0   # cycles at the lowest scale with a joint still over
        self._cruise = 0    # cycles since the twist ramp ended
        self._look_in = 0   # cycles to the next look ahead
        self._ahead = 1.0   # its last verdict

    def set_override(self, override: float) -> None:
        """Take a new speed override (the distances from a limit that matter change)."""
        self._override = x = override
        # Beyond this distance from a limit a joint's stopping distance cannot matter.
        self._reach = tuple(stop_distance(v * x, a * x * x, j * x * x * x) * 1.5 + 0.01
                            for v, a, j in zip(self.limits.velocity, self.limits.acceleration,
                                               self.limits.jerk))

    def judge(self, q: list[float], q_last: Sequence[float], v_last: Sequence[float],
              a_last: Sequence[float], scale: float, ramp_done: bool,
              commanded: list[float], solve_from: SolveFrom, pose: Frame12,
              tool_frame: bool) -> tuple[float, str]:
        """
        Return the speed scale for the next cycles, and a reason to stop ('' to go on).

        :param q: the joints the IK gave for this cycle, rad
        :param q_last: the joints commanded last cycle, rad
        :param v_last: their velocity estimate, rad/s
        :param a_last: their acceleration estimate, rad/s^2
        :param scale: the speed scale in effect
        :param ramp_done: True while the twist does not change (its ramp has ended)
        :param commanded: the commanded twist (override applied, not the scale), zeros when
            stopping
        :param solve_from: the jog's IK (pose, seed) -> joints
        :param pose: the TCP pose of ``q``
        :param tool_frame: True if the twist is in the tool frame
        """
        if self._wait > 0:
            self._wait -= 1
            return scale, ''
        lim, x, dt = self.limits, self._override, self.dt
        lower, upper, reach = lim.lower, lim.upper, self._reach
        ratio, worst = 0.0, (-1, '')
        # Cruising: the twist has been constant for the three cycles a jerk spans.
        self._cruise = self._cruise + 1 if ramp_done else 0
        cruising = self._cruise > 3
        share = JOINT_SHARE
        for i in range(N_JOINTS):
            v = (q[i] - q_last[i]) / dt
            if cruising:
                a = (v - v_last[i]) / dt
                j = (a - a_last[i]) / dt
                r = math.sqrt(abs(a) / (share * lim.acceleration[i] * x * x))
                if r > ratio:
                    ratio, worst = r, (i, 'acceleration')
                r = (abs(j) / (share * lim.jerk[i] * x * x * x)) ** (1.0 / 3.0)
                if r > ratio:
                    ratio, worst = r, (i, 'jerk')
            if v == 0.0:
                continue
            allowed = share * lim.velocity[i] * x
            room = (upper[i] - q[i]) if v > 0.0 else (q[i] - lower[i])
            what = 'speed'
            if room < reach[i]:
                near = share * speed_for_distance(room, lim.acceleration[i] * x * x,
                                                  lim.jerk[i] * x * x * x)
                if near < allowed:
                    allowed, what = near, 'stopping distance to its limit'
            r = abs(v) / allowed if allowed > 0.0 else math.inf
            if r > ratio:
                ratio, worst = r, (i, what)
        ahead = self._look_ahead(q, commanded, solve_from, pose, tool_frame)
        new = scale
        if ratio > 1.0:
            new = max(MIN_SCALE, new / min(ratio, 100.0))
        elif ratio < 0.6 and new < 1.0:
            new = min(1.0, new * 1.2)
        # What lies ahead caps the scale: out of reach or range halves it at each look,
        # joints that would be too fast there hold it below 1 / ratio.
        if ahead == 0.0:
            new = min(new, scale)  # no speeding up towards it
            if self._look_in == LOOK_EVERY:
                new = max(MIN_SCALE, min(new, 0.5 * scale))
            ratio, worst = max(ratio, 2.0), (worst[0], 'reach')
        elif ahead > 1.0 and new > 1.0 / ahead:
            new = max(MIN_SCALE, 1.0 / ahead)
        if new == MIN_SCALE and ratio > 1.0:
            self._stalled += 1
            if self._stalled * dt >= STALL_S:
                if worst[1] == 'reach':
                    why = 'the pose ahead is out of reach or outside the joint range'
                else:
                    why = (f'joint {JOINT_NAMES_FRI[worst[0]]} needs more than its '
                           f'{worst[1]} allows')
                return new, (f'jog halted: {why} even at {100 * MIN_SCALE:.0f} % speed '
                             f'(a singularity, the edge of the workspace or a joint limit '
                             f'ahead)')
        else:
            self._stalled = 0
        if abs(new - scale) > 0.02 * scale:
            self._wait = 10  # let the ramp act before judging again
            return new, ''
        return scale, ''

    def _look_ahead(self, q: list[float], commanded: list[float], solve_from: SolveFrom,
                    pose: Frame12, tool_frame: bool) -> float:
        """
        Return how much slower the jog should go for what lies ahead (1: no need), or 0.

        Every :data:`LOOK_EVERY` cycles the pose the commanded twist (not the slowed one, so
        that the jog does not speed up again into what it slowed down for) reaches after
        :data:`LOOK_AHEAD_S`, or two of its stopping times, is solved from ``q``: out of
        reach or range gives 0; else the joints' mean speed to it against their share of the
        limits. The verdict holds until the next look.
        """
        self._look_in -= 1
        if self._look_in > 0:
            return self._ahead
        self._look_in = LOOK_EVERY
        lim, x, v = self.limits, self._override, commanded
        speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        turn = math.sqrt(v[3] * v[3] + v[4] * v[4] + v[5] * v[5])
        self._ahead = 1.0
        if speed == 0.0 and turn == 0.0:
            return self._ahead
        horizon = max(LOOK_AHEAD_S, 2.0 * (speed / (lim.linear_acceleration * x * x)
                                           + turn / (lim.angular_acceleration * x * x)))
        ahead = compose_rotvec(pose, [c * horizon for c in v[0:3]],
                               [c * horizon for c in v[3:6]], tool_frame)
        try:
            q_ahead = solve_from(ahead, q)
        except KinematicsError:
            self._ahead = 0.0
            return self._ahead
        for i in range(N_JOINTS):
            r = abs(q_ahead[i] - q[i]) / horizon / (JOINT_SHARE * lim.velocity[i] * x)
            self._ahead = r if r > self._ahead else self._ahead
        return self._ahead
