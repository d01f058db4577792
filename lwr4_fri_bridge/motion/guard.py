# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Last check of every joint command before it is sent.

:class:`CommandGuard` sees only positions, one per cycle, and judges them by finite
differences against what it let through before (the same numbers a test or the KRC computes):

* ``v_k = (q_k - q_{k-1}) / dt``, ``a_k = (v_k - v_{k-1}) / dt``, ``j_k = (a_k - a_{k-1}) / dt``
  must stay within the velocity, acceleration and jerk limits of :class:`MotionLimits`;
* the command must be finite;
* and the state must stay *viable*: a stop that respects the limits must still exist. For the
  velocity limit this is exact (the velocity a maximal acceleration ramp-down still adds must
  fit under the limit); for the position limits the guard asks whether a time-optimal stop
  from ``(v_k, a_k)`` ends inside the hard limits shrunk by ``guard_margin``. Without these two
  a command could be within every limit and still leave no way to stay within them.

When a command fails, the guard does not emit it. A failure of the velocity, acceleration or
jerk rule is *absorbed* (clamped): the failing joint continues its own history with its last
jerk, clamped into the interval of safe accelerations, the other joints go out as requested,
and the (tiny) difference is carried on to later commands, so a single bad sample in a
smooth stream costs nothing. If the stream does not come back within ``max_clamp_cycles``
cycles, if a command is not finite, or if no safe command is near the requested one, the
guard *holds*: it brakes every joint to a stop with a discrete time-optimal jerk-limited law
(within every limit, by construction, and checked in ``test_guard``) and then repeats the
stopped position until :meth:`CommandGuard.reset`. (Scaling or clamping a stream that runs
at its jerk limit cannot bring it back: any deviation costs jerk it does not have.) Every
cycle reports a :class:`GuardResult` naming the rule that fired (``NONE`` when the command
went out unchanged, ``HOLD`` while holding).

:mod:`lwr4_fri_bridge.motion.stream_check` checks a recorded stream offline by the same
finite differences, including the float32 rounding of the FRI wire format.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import enum
import math

from lwr4_fri_bridge.motion.common import check_dt, MotionLimits, stop_extent
from lwr4_fri_bridge.robot_types import FloatArray, JOINT_NAMES_FRI, N_JOINTS
import numpy as np

#: Relative tolerance on every limit check of the guard (float64 rounding of Ruckig output).
REL_TOL = 1e-6


class GuardRule(enum.IntEnum):
    """The rule that fired on a command (the worst one, in this order of precedence)."""

    NONE = 0
    NON_FINITE = 1
    POSITION = 2
    VELOCITY = 3
    ACCELERATION = 4
    JERK = 5
    HOLD = 6


@dataclass(frozen=True)
class GuardResult:
    """
    What the guard did with one command.

    :param rule: the rule that fired, ``NONE`` if the command went out unchanged
    :param joint: index (FRI order) of the offending joint, -1 if none
    :param value: the offending value (rad, rad/s, rad/s^2 or rad/s^3), NaN if none
    :param limit: the limit it broke, NaN if none
    :param trips: how many commands the guard has changed since it was created
    :param holding: True while the guard brakes or holds on its own
    """

    rule: GuardRule
    joint: int = -1
    value: float = math.nan
    limit: float = math.nan
    trips: int = 0
    holding: bool = False

    @property
    def ok(self) -> bool:
        """Return True if the command went out unchanged."""
        return self.rule is GuardRule.NONE

    @property
    def message(self) -> str:
        """Human-readable summary for the log."""
        if self.rule is GuardRule.NONE:
            return 'command within limits'
        if self.rule is GuardRule.HOLD:
            return 'guard holds: braking or holding the last safe position until reset'
        name = JOINT_NAMES_FRI[self.joint] if 0 <= self.joint < N_JOINTS else '?'
        action = '; braking to hold' if self.holding else '; absorbed'
        return (f'{self.rule.name.lower()} rule fired on joint {name}: {self.value:.6g} '
                f'against limit {self.limit:.6g}{action}')


def _ramp_sum(x: float, c: float) -> float:
    """
    Return sum_{i>=1} max(x - i c, 0).

    ``dt * _ramp_sum(a, J dt)`` is the velocity a discrete stream still gains while its
    acceleration ``a`` is ramped down to zero at the jerk limit ``J``.
    """
    if x <= c:
        return 0.0
    m = int(x // c)
    return c * (m * (m - 1) * 0.5 + m * (x / c - m))


def _ramp_inverse(s: float, c: float) -> float:
    """Return the largest ``x`` with ``_ramp_sum(x, c) <= s`` (``c`` for ``s <= 0``)."""
    if s <= 0.0:
        return c
    m = math.floor((1.0 + math.sqrt(1.0 + 8.0 * s / c)) * 0.5)
    return (s + c * m * (m + 1) * 0.5) / m


def _acc_interval(v_prev: float, a_prev: float, v_max: float, a_max: float,
                  c: float, dt: float) -> tuple[float, float]:
    """
    Return the accelerations a next command may have.

    Jerk: ``|a - a_prev| <= c = J dt``; acceleration: ``|a| <= a_max``; viable velocity: with
    the acceleration then ramped to zero at the jerk limit, ``|v|`` never exceeds ``v_max``.
    """
    lo = max(a_prev - c, -a_max, c - _ramp_inverse((v_max + v_prev) / dt, c))
    hi = min(a_prev + c, a_max, _ramp_inverse((v_max - v_prev) / dt, c) - c)
    return lo, hi


def brake_acceleration(v: float, a: float, a_max: float, c: float,
                       dt: float) -> tuple[float, float]:
    """
    Return the next ``(a, v)`` of the discrete time-optimal stop from ``(v, a)``.

    The finite-difference state (``v`` the last first difference / dt, ``a`` the last second
    difference / dt^2) is driven to exact rest: the acceleration ramps against the motion at
    the jerk limit (``c = J dt`` per cycle) to at most ``a_max``, then follows the discrete
    switching curve back to zero so that velocity and acceleration vanish together. Every
    step changes the acceleration by at most ``c``, never exceeds ``a_max`` and never
    raises ``|v|``. The distance covered never exceeds :func:`stop_extent` of the same state.

    :param v: velocity, rad/s
    :param a: acceleration, rad/s^2
    :param a_max: acceleration limit, rad/s^2
    :param c: jerk limit times dt, rad/s^2
    :param dt: cycle time, s
    """
    if abs(v) <= c * dt and abs(v / dt + a) <= c and abs(v) <= a_max * dt:
        return -v / dt, 0.0  # one step to exact rest fits within the limits
    f = v + dt * math.copysign(_ramp_sum(abs(a), c), a)  # speed once a is ramped to zero
    if f == 0.0:
        a_next = 0.0 if abs(a) <= c else a - math.copysign(c, a)
        return a_next, v + a_next * dt
    s = 1.0 if f > 0.0 else -1.0
    v1, a1 = s * v, s * a
    a_next = s * min(max(a1 - c, -a_max, c - _ramp_inverse(v1 / dt, c)), a1 + c)
    return a_next, v + a_next * dt


class CommandGuard:
    """
    Check, clamp or replace every outgoing joint command (see the module docstring).

    Not thread-safe: the control loop thread owns it. Call :meth:`reset` with the position
    the robot is commanded at (at rest) on entering command mode and on every state change;
    :meth:`check` raises RuntimeError before the first reset. Check the float64 command and
    round to float32 for the wire afterwards: the rounding alone moves third differences by
    hundreds of rad/s^3 at 1 ms (see
    :func:`~lwr4_fri_bridge.motion.stream_check.quantisation_tolerance`), far above the jerk
    limits, so a guard fed float32 values would trip on noise.

    :param limits: the limits to enforce (velocity, acceleration, jerk and the guard margin)
    :param dt: cycle time, s (1 ms .. 100 ms)
    :param max_clamp_cycles: consecutive clamped cycles tolerated before the guard holds
    """

    def __init__(self, limits: MotionLimits, dt: float, *, max_clamp_cycles: int = 3) -> None:
        """Precompute per-joint thresholds (nothing is allocated per cycle later)."""
        self.limits = limits
        self.dt = check_dt(dt)
        if max_clamp_cycles < 0:
            raise ValueError(f'max_clamp_cycles must be >= 0, got {max_clamp_cycles}')
        self.max_clamp_cycles = int(max_clamp_cycles)
        dt = self.dt
        rel = 1.0 + REL_TOL
        # float64 rounding of differences of values up to ~2 pi (a few ulp per order).
        ulp = 8.0 * np.spacing(2.0 * math.pi)
        self._v_max = limits.velocity
        self._a_max = limits.acceleration
        self._j_max = limits.jerk
        self._c = tuple(j * dt for j in limits.jerk)
        self._carry = tuple(4.0 * j * dt ** 3 for j in limits.jerk)
        self._v_tol = tuple(v * rel + 2.0 * ulp / dt for v in limits.velocity)
        self._a_tol = tuple(a * rel + 4.0 * ulp / dt ** 2 for a in limits.acceleration)
        self._j_tol = tuple(j * rel + 8.0 * ulp / dt ** 3 for j in limits.jerk)
        self._lower = limits.guard_lower
        self._upper = limits.guard_upper
        # Farthest any viable state can still travel (a stop from full speed, after the
        # longest acceleration ramp-down), with room to spare: joints farther than this from
        # both limits skip the stopping-distance test.
        self._reach = tuple(
            1.05 * (stop_extent(v, 0.0, a, j)[1] + v * a / j) + 2.0 * v * dt
            for v, a, j in zip(limits.velocity, limits.acceleration, limits.jerk))
        # The history: the last position let out and its backward differences (velocity,
        # acceleration, jerk), and scratch lists for a candidate's (see _differences).
        self._x: tuple[float, ...] | None = None
        self._v = [0.0] * N_JOINTS
        self._a = [0.0] * N_JOINTS
        self._j = [0.0] * N_JOINTS
        self._nv = [0.0] * N_JOINTS
        self._na = [0.0] * N_JOINTS
        self._nj = [0.0] * N_JOINTS
        self._offset: list[float] | None = None  # carried from an absorbed glitch
        self._holding = False
        self._clamped_in_row = 0
        self.trips = 0
        self.trip_counts = dict.fromkeys(GuardRule, 0)
        self.last_trip: GuardResult | None = None
        self._ok = GuardResult(GuardRule.NONE)
        self._hold = GuardResult(GuardRule.HOLD, holding=True)

    # -- state ---------------------------------------------------------------------------

    def reset(self, q: Sequence[float] | FloatArray) -> None:
        """
        Restart the history from ``q`` at rest and leave the hold state.

        :param q: the position the robot is commanded at, rad
        :raises ValueError: if ``q`` is not seven finite numbers
        """
        values = q.tolist() if isinstance(q, np.ndarray) else list(q)
        if len(values) != N_JOINTS or not all(math.isfinite(float(x)) for x in values):
            raise ValueError(f'guard reset needs {N_JOINTS} finite values, got {q!r}')
        self._x = tuple(float(x) for x in values)
        for d in (self._v, self._a, self._j):
            d[:] = [0.0] * N_JOINTS
        self._holding = False
        self._clamped_in_row = 0
        self._offset = None

    @property
    def position(self) -> tuple[float, ...]:
        """Return the last position the guard let out (start the next motion here after a hold)."""
        if self._x is None:
            raise RuntimeError('CommandGuard.position before reset()')
        return self._x

    @property
    def offset(self) -> tuple[float, ...]:
        """Return the offset carried from absorbed commands (zeros if none), rad."""
        return tuple(self._offset) if self._offset is not None else (0.0,) * N_JOINTS

    @property
    def holding(self) -> bool:
        """Return True while the guard brakes or holds on its own (until :meth:`reset`)."""
        return self._holding

    @property
    def at_rest(self) -> bool:
        """Return True if the last three positions let out are equal (at rest)."""
        return self._x is not None and not any(self._v) and not any(self._a)

    # -- the history ---------------------------------------------------------------------

    def _differences(self, q: Sequence[float]) -> tuple[list[float], list[float], list[float]]:
        """
        Return the velocity, acceleration and jerk each joint would have if ``q`` went out.

        The one place the guard differentiates: ``v = (q - x1) / dt``, ``a = (v - v1) / dt``,
        ``j = (a - a1) / dt`` against the history (the same numbers as differences of the
        positions let out). The lists are scratch space, valid until the next call;
        :meth:`_emit` makes them the history.
        """
        dt, x1, v1, a1 = self.dt, self._x, self._v, self._a
        nv, na, nj = self._nv, self._na, self._nj
        for i in range(N_JOINTS):
            nv[i] = v = (q[i] - x1[i]) / dt  # type: ignore[index]
            na[i] = a = (v - v1[i]) / dt
            nj[i] = (a - a1[i]) / dt
        return nv, na, nj

    def _emit(self, q: tuple[float, ...]) -> tuple[float, ...]:
        """Make ``q`` the last position let out; the last :meth:`_differences` must be of it."""
        self._x = q
        self._v, self._nv = self._nv, self._v
        self._a, self._na = self._na, self._a
        self._j, self._nj = self._nj, self._j
        return q

    # -- the per-cycle check -------------------------------------------------------------

    def check(self, q_cmd: Sequence[float] | FloatArray) -> tuple[Sequence[float], GuardResult]:
        """
        Return the command to send for the requested ``q_cmd`` and what the guard did.

        :param q_cmd: requested joint positions, rad (seven values)
        :raises RuntimeError: before the first :meth:`reset`
        """
        if self._x is None:
            raise RuntimeError('CommandGuard.check before reset(q)')
        if self._holding:
            return self._brake(), self._hold
        if isinstance(q_cmd, np.ndarray):
            q_cmd = q_cmd.tolist()
        if len(q_cmd) != N_JOINTS:
            return self._trip(GuardRule.NON_FINITE, -1, float(len(q_cmd)), float(N_JOINTS))
        off = self._offset
        if off is not None:
            q_cmd = [q_cmd[i] + off[i] for i in range(N_JOINTS)]
        dt = self.dt
        v_tol, a_tol, j_tol = self._v_tol, self._a_tol, self._j_tol
        nv, na, nj = self._differences(q_cmd)
        for i, (x, v, a, j) in enumerate(zip(q_cmd, nv, na, nj)):
            if not (abs(v) <= v_tol[i] and abs(a) <= a_tol[i] and abs(j) <= j_tol[i]):
                return self._fail(q_cmd, i, x, v, a, j)
            # Viable velocity: quick sufficient test, the exact one only near the limit.
            if a != 0.0:
                c = self._c[i]
                aa = abs(a)
                u = v if a > 0.0 else -v  # speed in the direction the acceleration pushes
                if u + aa * aa * dt / (2.0 * c) > self._v_max[i]:
                    if u + dt * _ramp_sum(aa, c) > v_tol[i]:
                        return self._fail(q_cmd, i, x, v, a, j)
            # Viable position: only joints within a full-speed stopping distance of a limit.
            lo, hi = self._lower[i], self._upper[i]
            if x - lo < self._reach[i] or hi - x < self._reach[i]:
                s_lo, s_hi = stop_extent(v, a, self._a_max[i], self._j_max[i])
                if not (lo <= x + s_lo and x + s_hi <= hi):
                    return self._fail(q_cmd, i, x, v, a, j)
        q_out = self._emit(tuple(q_cmd))  # a tuple: the caller may reuse its buffer
        self._clamped_in_row = 0
        return q_out, self._ok

    # -- interventions -------------------------------------------------------------------

    def _classify(self, i: int, x: float, v: float, a: float,
                  j: float) -> tuple[GuardRule, float, float]:
        """Return the rule a failing joint broke, its value and the limit."""
        if not math.isfinite(x):
            return GuardRule.NON_FINITE, x, math.nan
        if x < self._lower[i] or x > self._upper[i]:
            return GuardRule.POSITION, x, self._lower[i] if x < self._lower[i] else self._upper[i]
        if abs(v) > self._v_tol[i]:
            return GuardRule.VELOCITY, v, self._v_max[i]
        if abs(a) > self._a_tol[i]:
            return GuardRule.ACCELERATION, a, self._a_max[i]
        if abs(j) > self._j_tol[i]:
            return GuardRule.JERK, j, self._j_max[i]
        lo, hi = self._lower[i], self._upper[i]
        s_lo, s_hi = stop_extent(v, a, self._a_max[i], self._j_max[i])
        if not (lo <= x + s_lo and x + s_hi <= hi):
            return GuardRule.POSITION, x + (s_hi if x + s_hi > hi else s_lo), (
                hi if x + s_hi > hi else lo)
        # The velocity would still grow past the limit while the acceleration ramps down.
        return GuardRule.VELOCITY, v, self._v_max[i]

    def _fail(self, q_cmd: Sequence[float], i: int, x: float, v: float, a: float,
              j: float) -> tuple[Sequence[float], GuardResult]:
        """Handle a command that failed on joint ``i``: absorb it, or start holding."""
        rule, value, limit = self._classify(i, x, v, a, j)
        for k in range(N_JOINTS):  # a NaN on another joint must not reach the clamp
            if not math.isfinite(q_cmd[k]):
                rule, i, value, limit = GuardRule.NON_FINITE, k, q_cmd[k], math.nan
                break
        if rule in (GuardRule.NON_FINITE, GuardRule.POSITION):
            return self._trip(rule, i, value, limit)
        if self._clamped_in_row >= self.max_clamp_cycles:
            return self._trip(rule, i, value, limit)
        absorbed = self._absorb(q_cmd)
        if absorbed is None:
            return self._trip(rule, i, value, limit)
        self._clamped_in_row += 1
        result = self._record(GuardResult(rule, i, value, limit, self.trips + 1, False))
        return absorbed, result

    def _joint_ok(self, i: int, x: float, v: float, a: float, j: float) -> bool:
        """Return True if position ``x`` of joint ``i`` (its differences ``v, a, j``) passes."""
        dt = self.dt
        if not (abs(v) <= self._v_tol[i] and abs(a) <= self._a_tol[i]
                and abs(j) <= self._j_tol[i]):
            return False
        u = v if a > 0.0 else -v
        if a != 0.0 and u + dt * _ramp_sum(abs(a), self._c[i]) > self._v_tol[i]:
            return False
        s_lo, s_hi = stop_extent(v, a, self._a_max[i], self._j_max[i])
        return self._lower[i] <= x + s_lo and x + s_hi <= self._upper[i]

    def _absorb(self, q_cmd: Sequence[float]) -> tuple[float, ...] | None:
        """
        Return a safe command close to ``q_cmd``, or None if there is none but a stop.

        Joints whose command passes go out unchanged; a failing joint continues its own
        history with its last jerk (for a smooth stream with one bad sample that is almost
        exactly the sample that should have come), clamped into the interval of safe
        accelerations. A difference to the request of the order of ``J dt^3`` (a stream that
        stepped by a hair) is carried on to later commands, so that it passes again; a larger
        one is taken for a bad sample, after which the stream should resume its course.
        """
        x1, v1, a1, j1, dt = self._x, self._v, self._a, self._j, self.dt
        out = list(q_cmd)
        replaced = []
        nv, na, nj = self._differences(q_cmd)
        for i in range(N_JOINTS):
            if self._joint_ok(i, q_cmd[i], nv[i], na[i], nj[i]):
                continue
            c = self._c[i]
            lo, hi = _acc_interval(v1[i], a1[i], self._v_max[i], self._a_max[i], c, dt)
            a = min(max(a1[i] + j1[i] * dt, lo), hi)
            a = min(max(a, a1[i] - c), a1[i] + c)  # the jerk bound wins if the rest cannot
            out[i] = x1[i] + (v1[i] + a * dt) * dt  # type: ignore[index]
            replaced.append(i)
        q = tuple(out)
        nv, na, nj = self._differences(q)
        for i in replaced:
            if not self._joint_ok(i, q[i], nv[i], na[i], nj[i]):
                return None
        # Carry a small difference (the stream jumped by a rounding-sized step); a large
        # one is a bad sample, and the stream is expected back on its old course.
        off = self._offset if self._offset is not None else [0.0] * N_JOINTS
        for i in range(N_JOINTS):
            d = q[i] - q_cmd[i]
            if d != 0.0 and abs(d) <= self._carry[i]:
                off[i] += d
        self._offset = off if any(off) else None
        return self._emit(q)

    def _trip(self, rule: GuardRule, joint: int, value: float,
              limit: float) -> tuple[Sequence[float], GuardResult]:
        """Start holding: brake from the last safe state and report ``rule``."""
        self._holding = True
        result = self._record(GuardResult(rule, joint, value, limit, self.trips + 1, True))
        return self._brake(), result

    def _record(self, result: GuardResult) -> GuardResult:
        self.trips += 1
        self.trip_counts[result.rule] += 1
        self.last_trip = result
        self._ok = GuardResult(GuardRule.NONE, trips=self.trips)
        self._hold = GuardResult(GuardRule.HOLD, trips=self.trips, holding=True)
        return result

    def _brake(self) -> tuple[float, ...]:
        """Return the next position of the stop (or the held position once stopped)."""
        x1, v1, a1, dt = self._x, self._v, self._a, self.dt
        out = []
        for i in range(N_JOINTS):
            x = x1[i]  # type: ignore[index]
            if v1[i] == 0.0 and a1[i] == 0.0:
                out.append(x)
                continue
            _, v = brake_acceleration(v1[i], a1[i], self._a_max[i], self._c[i], dt)
            out.append(x + v * dt if v != 0.0 else x)
        q = tuple(out)
        self._differences(q)
        self._emit(q)
        return q
