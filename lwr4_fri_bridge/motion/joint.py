# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Joint-space motions around one preallocated Ruckig per motion: moves and stops.

Import these names from :mod:`lwr4_fri_bridge.motion` (documented there).

Each motion keeps one :class:`~lwr4_fri_bridge.motion.planner.Planner` (one ``Ruckig``, one
``InputParameter``, two ``Trajectory`` objects) and samples the active trajectory every
cycle. A new goal (re-target, override change, stop) is planned from the exact state the last
cycle produced and adopted only if it stays within the joint range; otherwise the running
trajectory continues and the plan is retried every cycle.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from lwr4_fri_bridge.errors import MotionError
from lwr4_fri_bridge.motion.base import MotionBase
from lwr4_fri_bridge.motion.common import (check_override, check_within, joint_vector,
                                           MotionLimits, MotionState, Setpoint)
from lwr4_fri_bridge.motion.planner import Planner, PlanStatus, trajectory_extent
from lwr4_fri_bridge.robot_types import FloatArray, N_JOINTS
from ruckig import ControlInterface, Synchronization


class JointMotionBase(MotionBase):
    """
    Common part of the joint-space motions: one planner in joint space, stop and override.

    :param limits: motion limits at 100 % override
    :param dt: cycle time, s (1 ms .. 100 ms)
    :param start: state to start from (a :class:`Setpoint`, or a joint vector at rest)
    :param override: speed override, 0.01 .. 1
    """

    #: A new motion may start from this one's setpoint while it moves.
    can_blend = True

    def __init__(self, limits: MotionLimits, dt: float,
                 start: Setpoint | Sequence[float] | FloatArray, *,
                 override: float = 1.0) -> None:
        """Check the arguments and set up the planner at ``start``."""
        super().__init__(limits, dt, override)
        self._scaled = limits.scaled(self._override)
        # Acceleration and jerk limits in effect: after an override decrease the old ones
        # stay until a plan with the new ones fits (see MotionBase).
        self._acc = self._scaled.acceleration
        self._jerk = self._scaled.jerk
        if isinstance(start, Setpoint):
            q = joint_vector(start.q, 'start position')
            v = joint_vector(start.v, 'start velocity')
            a = joint_vector(start.a, 'start acceleration')
        else:
            q, v, a = joint_vector(start, 'start position'), [0.0] * N_JOINTS, [0.0] * N_JOINTS
        self._planner = Planner(N_JOINTS, self.dt, q, v, a, limits.lower, limits.upper)
        self._planner.on_adopt = self._end_line_stop
        self.state = MotionState.FINISHED if self._planner.at_rest else MotionState.MOVING
        self._stopping = False
        self._pending = False  # a goal waits for a plan that stays within the joint range
        # A stop along the joint-space line: (start, direction, 1-D planner) or None.
        self._line: tuple[list[float], list[float], Planner] | None = None
        if not self._planner.at_rest:
            self.stop()

    # -- public state --------------------------------------------------------------------

    @property
    def setpoint(self) -> Setpoint:
        """Return the state commanded last (the start state before the first step)."""
        p = self._planner
        return Setpoint(p.q, p.v, p.a)

    @property
    def pending(self) -> bool:
        """Return True while a goal waits for a plan that stays within the joint range."""
        return self._pending

    # -- commands ------------------------------------------------------------------------

    def set_override(self, override: float) -> None:
        """
        Change the speed override; the running motion is re-timed from its current state.

        The speed limit changes at once; after a decrease the acceleration and jerk limits
        follow once the state fits them (the policy of :class:`MotionBase`).

        :param override: 0.01 .. 1
        :raises ValueError: outside that range
        """
        if not self._take_override(override, moving=not self._planner.at_rest):
            return
        self._on_override()
        if not self._stopping and self.state is not MotionState.FINISHED:
            self._pending = True
            self._replan()

    def _on_override(self) -> None:
        """Let a subclass react to new limits before the re-plan. Overridden."""

    def _rescale(self) -> None:
        self._scaled = self.limits.scaled(self._override)

    def _use_aj(self, x: float) -> None:
        super()._use_aj(x)
        s = self._scaled if x == self._override else self.limits.scaled(x)
        self._acc, self._jerk = s.acceleration, s.jerk

    def _fits_override(self) -> bool:
        s, p = self._scaled, self._planner
        return not any(abs(p.v[i]) > s.velocity[i] or abs(p.a[i]) > s.acceleration[i]
                       for i in range(N_JOINTS))

    def _replan_tightened(self) -> bool:
        if self._stopping or self.state is MotionState.FINISHED:
            return True
        try:
            status = self._replan()
        except MotionError:
            status = PlanStatus.ERROR
        if status is not PlanStatus.OK:
            self._pending = False
            return False
        return True

    def stop(self) -> None:
        """
        Stop time-optimally, jerk-limited, from the current state (velocity interface to 0).

        Stops use the 100 % acceleration and jerk limits whatever the override (a stop is
        a safety function; at 1 % override a scaled stop would take 100 times longer). A
        motion along a joint-space line (velocity and acceleration collinear, e.g. any
        point-to-point move) stops on that line; otherwise the joints are phase- (or time-)
        synchronised if that fits within the joint range, else each stops as fast as it can.
        """
        self._stopping = True
        self._pending = False
        if self._planner.at_rest:
            self._planner.drop()
            self.state = MotionState.FINISHED
            return
        self.state = MotionState.STOPPING
        if not self._plan_line_stop():
            self._plan_stop(Synchronization.Phase)

    def _plan_line_stop(self) -> bool:
        """
        Stop on the joint-space line the motion moves along, if it moves along one.

        Ruckig's phase synchronisation of a velocity-interface stop falls back to time
        synchronisation (off the path) when the state carries a large acceleration, so a
        state whose velocity and acceleration are collinear is stopped by one Ruckig on the
        line parameter instead, with the tightest of the joints' 100 % limits along it.
        """
        p, lim = self._planner, self.limits
        v, a = p.v, p.a
        k = max(range(N_JOINTS), key=lambda i: abs(v[i]) + abs(a[i]) * self.dt)
        ref = v[k] if v[k] != 0.0 else a[k]
        if ref == 0.0:
            return False
        u = [x / ref for x in v] if v[k] != 0.0 else [x / ref for x in a]
        speed, acc = v[k], a[k]  # along u (u[k] = 1): s' = v[k], s'' = a[k]
        for i in range(N_JOINTS):
            tol = 1e-9 * (abs(v[i]) + abs(a[i]) + 1e-12)
            if abs(v[i] - u[i] * speed) > tol or abs(a[i] - u[i] * acc) > tol * 10.0:
                return False  # not along one line
        a_line = min(lim.acceleration[i] / abs(u[i]) for i in range(N_JOINTS) if u[i] != 0.0)
        j_line = min(lim.jerk[i] / abs(u[i]) for i in range(N_JOINTS) if u[i] != 0.0)
        v_line = min(lim.velocity[i] / abs(u[i]) for i in range(N_JOINTS) if u[i] != 0.0)
        line = Planner(1, self.dt, [0.0], [speed], [acc], [-math.inf], [math.inf])
        if line.plan(ControlInterface.Velocity, Synchronization.No, [max(v_line, abs(speed))],
                     [a_line], [j_line]) is not PlanStatus.OK:
            return False
        s_lo, s_hi = trajectory_extent(line._traj, 0)  # noqa: SLF001 (same module)
        q0 = list(p.q)
        for i in range(N_JOINTS):
            for s in (s_lo, s_hi):
                x = q0[i] + s * u[i]
                if x > max(lim.upper[i], q0[i]) or x < min(lim.lower[i], q0[i]):
                    return False
        self._line = (q0, u, line)
        p.drop()  # its trajectory is superseded (a later plan starts from the line's state)
        return True

    def _end_line_stop(self) -> None:
        """Drop the line stop: a new plan took over from the state it reached."""
        self._line = None

    def _plan_stop(self, sync: Synchronization) -> None:
        """Plan a stop from the current state that stays in the range if any stop does."""
        p, lim = self._planner, self.limits
        for s in (sync, Synchronization.No):
            if p.plan(ControlInterface.Velocity, s, lim.velocity, lim.acceleration,
                      lim.jerk) is PlanStatus.OK:
                return
        # No stop stays inside the motion range (the state came from outside it); take the
        # fastest one anyway, the guard's range is wider.
        p.lower = tuple(-math.inf for _ in p.lower)
        p.upper = tuple(math.inf for _ in p.upper)
        p.plan(ControlInterface.Velocity, Synchronization.No, lim.velocity, lim.acceleration,
               lim.jerk)
        p.lower, p.upper = self.limits.lower, self.limits.upper

    def _sample_line(self) -> Setpoint:
        q0, u, line = self._line  # type: ignore[misc]
        line.sample()
        s, sd, sdd = line.q[0], line.v[0], line.a[0]
        p = self._planner
        p.q = [q0[i] + s * u[i] for i in range(N_JOINTS)]
        p.v = [sd * u[i] for i in range(N_JOINTS)]
        p.a = [sdd * u[i] for i in range(N_JOINTS)]
        if line.elapsed_done and line.at_rest:
            p.v, p.a = [0.0] * N_JOINTS, [0.0] * N_JOINTS
            p.drop()
            self._line = None
        return Setpoint(p.q, p.v, p.a)

    def step(self) -> Setpoint:
        """Advance one cycle and return the setpoint to command."""
        if self._tighten_in and not self._pending and self._line is None:
            self._tighten_tick()
        if self._pending:
            try:
                self._replan()  # an adopted plan ends a line stop (on_adopt)
            except MotionError as err:  # never raise in the cycle: record and stop
                self.error = str(err)
                self.stop()
        sp = self._sample_line() if self._line is not None else self._planner.sample()
        self._update_state()
        return sp

    # -- for subclasses ------------------------------------------------------------------

    def _replan(self) -> PlanStatus:
        """Plan the current goal; clear ``_pending`` on success. Overridden."""
        self._pending = False
        return PlanStatus.OK

    def _update_state(self) -> None:
        p = self._planner
        if not self._pending and p.elapsed_done and p.at_rest:
            self.state = MotionState.FINISHED
        elif self.state is MotionState.FINISHED:
            self.state = MotionState.MOVING


class JointMotion(JointMotionBase):
    """
    Point-to-point joint move (position interface), re-targetable at any cycle.

    All joints are phase-synchronised (they arrive together on a straight joint-space line
    when starting from rest; a re-target from a moving state falls back to time
    synchronisation). :meth:`set_target` may be called at any time; the new goal is planned
    from the current state, so the stream blends without a jump.

    :param limits: motion limits at 100 % override
    :param dt: cycle time, s (1 ms .. 100 ms)
    :param start: state to start from (a :class:`Setpoint`, or a joint vector at rest)
    :param target: goal joint vector, rad (None: stay, or stop if ``start`` moves)
    :param override: speed override, 0.01 .. 1
    :param speed: optional cap on every joint speed, rad/s (at 100 % override)
    :raises ValueError: on malformed arguments
    :raises JointLimitError: if ``target`` lies outside the joint range minus the margin
    """

    def __init__(self, limits: MotionLimits, dt: float,
                 start: Setpoint | Sequence[float] | FloatArray,
                 target: Sequence[float] | FloatArray | None = None, *,
                 override: float = 1.0, speed: float | None = None) -> None:
        """Set up at ``start`` and plan the move to ``target``."""
        if speed is not None:
            limits = limits.with_speed(joint_speed=speed)
        super().__init__(limits, dt, start, override=override)
        self._target: list[float] | None = None
        if target is not None:
            self.set_target(target)

    @property
    def target(self) -> tuple[float, ...] | None:
        """Return the goal, rad (None before the first :meth:`set_target`)."""
        return None if self._target is None else tuple(self._target)

    def set_target(self, q: Sequence[float] | FloatArray) -> None:
        """
        Move to ``q`` from wherever the motion is now.

        :param q: goal joint vector, rad
        :raises ValueError: if ``q`` is not seven finite numbers
        :raises JointLimitError: if ``q`` lies outside the joint range minus the margin
        """
        target = joint_vector(q, 'target')
        check_within(target, self.limits.lower, self.limits.upper, 'joint target')
        self._target = target
        self._stopping = False
        self._pending = True
        self.state = MotionState.MOVING
        self._replan()

    def _replan(self) -> PlanStatus:
        if self._target is None:
            self._pending = False
            return PlanStatus.OK
        status = self._planner.plan(ControlInterface.Position, Synchronization.Phase,
                                    self._scaled.velocity, self._acc, self._jerk,
                                    target_q=self._target)
        if status is PlanStatus.ERROR:
            raise MotionError(f'joint move cannot be planned: {self._planner.error}')
        self._pending = status is not PlanStatus.OK
        return status


class StopMotion(JointMotionBase):
    """
    A time-optimal jerk-limited stop from a given state (see :meth:`JointMotionBase.stop`).

    Use it when only a state is at hand (e.g. after a guard trip or on entering command
    mode with a moving command); :attr:`final_position` is where it will come to rest, so a
    LIN that must start at rest can be planned from there before the stop is over.

    :param limits: motion limits (the stop uses the 100 % values)
    :param dt: cycle time, s
    :param start: the state to stop from
    """

    def __init__(self, limits: MotionLimits, dt: float,
                 start: Setpoint | Sequence[float] | FloatArray) -> None:
        """Plan the stop from ``start``."""
        super().__init__(limits, dt, start)
        if self.state is MotionState.FINISHED:
            self.stop()

    @property
    def final_position(self) -> tuple[float, ...]:
        """Return where the stop ends, rad."""
        if self._line is not None:
            q0, u, line = self._line
            s = line._traj.at_time(line._duration)[0][0]  # noqa: SLF001 (same module)
            return tuple(q0[i] + s * u[i] for i in range(N_JOINTS))
        p = self._planner
        q, _, _ = p._traj.at_time(p._duration) if p._active else (p.q, None, None)
        return tuple(q)

    def set_override(self, override: float) -> None:
        """Accept and ignore the override (a stop always uses the 100 % limits)."""
        self._override = check_override(override)


def joint_step(limits: MotionLimits, dt: float, start: Setpoint | Sequence[float] | FloatArray,
               increment: Sequence[float] | FloatArray, *, speed: float,
               override: float = 1.0) -> JointMotion:
    """
    Return a step jog: move every joint by ``increment`` with joint speeds up to ``speed``.

    :param limits: motion limits at 100 % override
    :param dt: cycle time, s
    :param start: state to start from
    :param increment: joint increments, rad (zeros for joints that stay)
    :param speed: joint speed cap, rad/s (at 100 % override)
    :param override: speed override, 0.01 .. 1
    :raises ValueError: on malformed arguments
    :raises JointLimitError: if the goal lies outside the joint range minus the margin
    """
    q0 = start.q if isinstance(start, Setpoint) else start
    base = joint_vector(q0, 'start position')
    step = joint_vector(increment, 'increment')
    return JointMotion(limits, dt, start, [b + s for b, s in zip(base, step)],
                       override=override, speed=speed)


__all__ = ['JointMotion', 'JointMotionBase', 'StopMotion', 'joint_step']
