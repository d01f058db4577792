# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The motion executor: what moves the arm while the KRC is in command mode.

:class:`MotionExecutor` owns the running motion and its kind, the
:class:`~lwr4_fri_bridge.motion.CommandGuard` every command passes, the setpoint, the
motion limits (new ones take effect once no motion runs), the speed override and the active
tool. The session (:class:`~lwr4_fri_bridge.loop.control.ControlLoop`) calls :meth:`enter`
when command mode begins, :meth:`step` once per cycle, :meth:`start` with each motion
request and :meth:`abort` when the session ends under a motion. It never calls back into
the session: :meth:`step` and :meth:`release` *return* when the session should hand the arm
back to the KRC. Goal updates go to the shared :class:`~lwr4_fri_bridge.loop.goals.GoalBook`.

A request becomes a motion through one table, :data:`RECIPES`, a row per request kind: the
:class:`MotionKind` reported while it runs, how to build the motion from the payload and a
start setpoint, how to re-target a running motion of that kind (a blend), and whether it
must start at rest. The executor knows every motion only as a
:class:`~lwr4_fri_bridge.motion.base.Motion`; a row's functions know the concrete type,
because only that row builds it.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple, Sequence

from lwr4_fri_bridge.errors import BridgeError
from lwr4_fri_bridge.kinematics.frames import matrix_from_frame
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.goals import GoalBook
from lwr4_fri_bridge.loop.messages import GoalStatus, MotionKind, Request, RequestKind
from lwr4_fri_bridge.motion import (CartesianJog, CommandGuard, JointJog, JointMotion, JointStream,
                                    LinearMotion, LinearPath, Motion, MotionLimits, Setpoint)
from lwr4_fri_bridge.motion.trajectory import TrajectoryPlan
from lwr4_fri_bridge.robot_types import N_JOINTS

Joints = tuple[float, ...]
#: How a motion that ended by itself is reported (default: 'reached').
_DONE = {MotionKind.JOG_JOINT: 'stopped: no jog command within the dead-man time',
         MotionKind.JOG_CARTESIAN: 'stopped: no jog command within the dead-man time',
         MotionKind.STREAM: 'reached the last streamed target'}


class MotionExecutor:
    """
    Run the control loop's motions, one FRI cycle at a time, from the loop thread only.

    :param config: loop settings (limits, tools, jog and stream dead-man times)
    :param goals: where goal updates go
    """

    def __init__(self, config: LoopConfig, goals: GoalBook) -> None:
        """Start idle, outside command mode, with the configured limits and tool."""
        self.config = config
        self._goals = goals
        self._dt = 0.0
        self._limits = config.limits
        self._pending_limits: MotionLimits | None = None
        self._guard: CommandGuard | None = None
        self._motion: Motion | None = None
        self._deferred: Request | None = None
        self._leave_after_stop = False
        #: What the running motion is (IDLE for none, STOPPING while one is being stopped).
        self.kind = MotionKind.IDLE
        self._blocked = ''  # why the running jog cannot move, as last reported
        #: The speed override every motion runs at, 0.01 .. 1.
        self.override = 1.0
        #: The active tool's name and flange -> TCP transform (12 floats, or None).
        self.tool_name = config.active_tool
        self.tool = config.tools[config.active_tool]
        #: The joint setpoint commanded last in command mode (None outside it).
        self.setpoint: Setpoint | None = None
        #: How often the guard changed a command, and the rule that did it last.
        self.guard_trips = 0
        self.guard_rule = 'none'

    # -- the session's calls --------------------------------------------------------------
    def set_cycle_time(self, dt: float) -> None:
        """Use the FRI cycle ``dt`` (s) from now on: a new guard and no motion."""
        self._dt = dt
        self._guard = CommandGuard(self._limits, dt)
        self._drop_motion()
        if self.setpoint is not None:
            self._guard.reset(self.setpoint.q)

    def enter(self, q0: Joints) -> None:
        """Begin command mode at rest at ``q0``, the KRC's current command (rad)."""
        self.setpoint = Setpoint.at_rest(q0)
        self._guard.reset(q0)
        self._drop_motion()
        self._leave_after_stop = False
        self._end_deferred(GoalStatus.FAILED, 'a new command-mode session began')
        if self._pending_limits is not None:
            self._apply_limits(q0)

    def leave(self) -> None:
        """Command mode is over (the session mirrors the KRC): forget the setpoint."""
        self.setpoint = None

    def hold_at(self, q: Joints) -> None:
        """Keep the set-point at ``q`` (rad) at rest: hand guiding follows the measurement."""
        self.setpoint = Setpoint.at_rest(q)
        self._guard.reset(q)

    def brake(self, reason: str) -> bool:
        """
        Stop jerk-limited, then leave command mode: the link went silent in command mode.

        The KRC may not have lost the link (a controller that stalled goes on in command
        mode, executing the last command it got): the stop continues the setpoint, with its
        velocity and acceleration, from the next cycle on, like any other stop. The active
        goal is the session's to fail; a request waiting for the running motion's stop
        fails with ``reason``.

        :return: True if nothing moves: the session may leave command mode now
        """
        self._end_deferred(GoalStatus.FAILED, reason)
        return self.release()

    def abort(self, reason: str, *, keep_setpoint: bool = False) -> None:
        """
        Drop the running motion without a stop: the session ended under it.

        The active goal is the session's to fail (with the pending one); a request waiting
        here for the running motion's stop fails with ``reason``.

        :param keep_setpoint: stay at the setpoint (command mode goes on after an error in
            the loop); otherwise the setpoint goes as well
        """
        self._drop_motion()
        self._leave_after_stop = False
        self._end_deferred(GoalStatus.FAILED, reason)
        if not keep_setpoint:
            self.setpoint = None

    def step(self, steps: int) -> tuple[Sequence[float], bool]:
        """
        Step the active motion and the guard; return the command to send and whether to leave.

        ``steps`` is 1 plus the number of measurements lost since the last answer: the
        motion (and the guard's history) advances one step per KRC cycle, so the stream
        stays smooth in the KRC's time, which bridged the lost cycles by extrapolation.
        ``steps`` 0 (entering command mode) sends the start setpoint itself.

        :return: the joint command (rad), and True once the stop a :meth:`release` waited
            for has ended: the session should now leave command mode
        """
        motion = self._motion
        guard = self._guard
        if guard.holding:
            return self._hold_step(), False
        for _ in range(max(1, steps)):
            if motion is not None and steps:
                self.setpoint = motion.step()
            q, result = guard.check(self.setpoint.q)
            if not result.ok:
                self.guard_trips += 1
                self.guard_rule = result.rule.name.lower()
                if result.holding:
                    self._on_guard_hold(result.message)
                    return q, False
        if motion is not None and motion is self._motion:
            if motion.done:
                return q, self._finish(motion)
            if motion.blocked is not self._blocked:
                self._report_blocked(motion.blocked)
        return q, False

    def _report_blocked(self, blocked: str) -> None:
        """Say on the active goal why the jog cannot move, or that it may move again."""
        if blocked != self._blocked:
            self._goals.report(self._goals.active, GoalStatus.ACTIVE,
                               blocked or self.kind.name.lower())
        self._blocked = blocked

    def start(self, request: Request) -> None:
        """Start (or re-target) the motion of a request in command mode, blending if allowed."""
        if request.kind is RequestKind.STOP:
            self._stop(request.goal_id)
            return
        recipe = RECIPES.get(request.kind)
        if recipe is None:
            self._goals.report(request.goal_id, GoalStatus.FAILED,
                               f'unknown request {request.kind!r}')
            return
        motion = self._motion
        moving = motion is not None and not motion.done
        if moving:
            if recipe.feed is not None and self.kind is recipe.kind:
                try:
                    fed = recipe.feed(motion, request.payload)
                except (BridgeError, ValueError) as err:
                    self._goals.report(request.goal_id, GoalStatus.FAILED, str(err))
                    return
                if fed:
                    if request.goal_id and request.goal_id != self._goals.active:
                        self._goals.supersede(request.goal_id)
                        self._goals.activate(request.goal_id, self.kind.name.lower())
                    return
            if not motion.can_blend or recipe.needs_rest:
                self._stop_then(motion, request)
                return
        start = motion.setpoint if moving else self.setpoint
        try:
            new = recipe.build(self, request.payload, start)
        except (BridgeError, ValueError) as err:
            self._goals.report(request.goal_id, GoalStatus.FAILED, str(err))
            return
        self._goals.supersede(request.goal_id)
        self._adopt(request.goal_id, new, recipe.kind)

    def release(self) -> bool:
        """
        Prepare to hand the arm back to the KRC.

        :return: True if nothing moves and the session may leave command mode now;
            otherwise the motion is stopped and :meth:`step` returns True once it is at rest
        """
        if self._motion is None:
            return True
        self._leave_after_stop = True
        self.start(Request(RequestKind.STOP, 0))
        return False

    def cancel_release(self) -> None:
        """Forget a :meth:`release` still waiting for its stop."""
        self._leave_after_stop = False

    def set_override(self, override: float) -> None:
        """Run every motion at ``override`` (0.01 .. 1), the running one from now on."""
        self.override = override
        if self._motion is not None:
            self._motion.set_override(override)

    def set_limits(self, limits: MotionLimits, q_sent: Sequence[float]) -> None:
        """
        Use ``limits`` from the next motion on (now, if none runs).

        :param q_sent: the command sent last, rad: where a new guard starts outside
            command mode
        """
        self._pending_limits = limits
        if self._motion is None and self._guard is not None:
            self._apply_limits(self.setpoint.q if self.setpoint else q_sent)

    def set_tool(self, name: str) -> None:
        """Make the configured tool ``name`` the active one (reported TCP, Cartesian jog)."""
        self.tool_name = name
        self.tool = self.config.tools[name]

    def warm_up(self) -> None:
        """
        Exercise every motion type once before the first measurement.

        The first construction of a Ruckig planner and the first IK, guard and stop cost
        milliseconds (lazy initialisation); paid here, they cannot delay an answer later.
        """
        limits = self._limits
        start = Setpoint.at_rest((0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0))
        guard = CommandGuard(limits, 0.001)
        guard.reset(start.q)
        target = (0.1, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0)
        stream = JointStream(limits, 0.001, start)
        stream.set_target(target)
        jog = JointJog(limits, 0.001, start)
        jog.command((0.1,) * N_JOINTS)
        cartesian = CartesianJog(limits, 0.001, start)
        cartesian.command((0.01, 0.0, 0.0, 0.0, 0.0, 0.0))
        motions: list[Motion] = [JointMotion(limits, 0.001, start, target), stream, jog,
                                 cartesian]
        for motion in motions:
            for _ in range(3):
                guard.check(motion.step().q)
            motion.stop()
            motion.step()
            guard.reset(start.q)

    # -- running motions -----------------------------------------------------------------
    def _drop_motion(self) -> None:
        self._motion = None
        self.kind = MotionKind.IDLE

    def _adopt(self, goal_id: int, motion: Motion, kind: MotionKind) -> None:
        self._motion = motion
        self.kind = kind
        self._blocked = ''
        self._goals.activate(goal_id, kind.name.lower())

    def _stop(self, goal_id: int) -> None:
        self._end_deferred(GoalStatus.CANCELLED, 'stopped')
        motion = self._motion
        if motion is None or motion.done:
            self._goals.report(goal_id, GoalStatus.SUCCEEDED, 'not moving')
            return
        motion.stop()
        self._goals.end(GoalStatus.CANCELLED, 'stopped')
        self._adopt(goal_id, motion, MotionKind.STOPPING)

    def _stop_then(self, motion: Motion, request: Request) -> None:
        """Stop the running motion first; ``request`` starts from rest once it is done."""
        motion.stop()
        self._goals.end(GoalStatus.CANCELLED, f'superseded by goal {request.goal_id}')
        self.kind = MotionKind.STOPPING
        self._end_deferred(GoalStatus.CANCELLED, f'superseded by goal {request.goal_id}')
        self._deferred = request

    def _end_deferred(self, status: GoalStatus, reason: str) -> None:
        """End the goal of the request waiting for a stop (if any) with ``status``."""
        deferred, self._deferred = self._deferred, None
        if deferred is not None:
            self._goals.report(deferred.goal_id, status, reason)

    def _hold_step(self) -> Sequence[float]:
        """Let the guard brake on its own; once it is at rest, hold there."""
        q, _ = self._guard.check(self._guard.position)
        if self._guard.at_rest:
            self._guard.reset(q)
            self.setpoint = Setpoint.at_rest(q)
        return q

    def _on_guard_hold(self, message: str) -> None:
        self._drop_motion()
        reason = f'the command guard stopped the arm: {message}'
        self._end_deferred(GoalStatus.FAILED, reason)
        self._goals.end(GoalStatus.FAILED, reason)

    def _finish(self, motion: Motion) -> bool:
        """End the goal of a motion that is done; return True if the session should leave."""
        self._motion = None
        # Done means at rest; drop velocity estimates (a Cartesian jog's) below float noise.
        self.setpoint = Setpoint.at_rest(self.setpoint.q)
        kind, self.kind = self.kind, MotionKind.IDLE
        if kind is MotionKind.STOPPING:
            self._goals.end(GoalStatus.SUCCEEDED, 'stopped')
        elif motion.error or motion.blocked:
            # A jog that ended held at a limit, the reach or a singularity did not do what it
            # was commanded: its goal fails with the reason, like a refused goal.
            self._goals.end(GoalStatus.FAILED, motion.error or motion.blocked)
        else:
            self._goals.end(GoalStatus.SUCCEEDED, _DONE.get(kind, 'reached'))
        leave, self._leave_after_stop = self._leave_after_stop, False
        deferred, self._deferred = self._deferred, None
        if deferred is not None:
            self.start(deferred)
        elif self._pending_limits is not None:
            self._apply_limits(self.setpoint.q)
        return leave

    def _apply_limits(self, q: Sequence[float]) -> None:
        limits, self._pending_limits = self._pending_limits, None
        self._limits = limits
        self._guard = CommandGuard(limits, self._dt)
        self._guard.reset(q)

    # -- building motions (the rows of RECIPES) ------------------------------------------
    def _build_joint(self, payload: tuple[Joints, float | None], start: Setpoint) -> Motion:
        goal, speed = payload
        return JointMotion(self._limits, self._dt, start, goal, override=self.override,
                           speed=speed)

    def _build_stream(self, target: Joints, start: Setpoint) -> Motion:
        motion = JointStream(self._limits, self._dt, start, override=self.override,
                             timeout_s=self.config.stream_timeout_s)
        motion.set_target(target)
        return motion

    def _build_joint_jog(self, velocities: Joints, start: Setpoint) -> Motion:
        motion = JointJog(self._limits, self._dt, start, override=self.override,
                          timeout_s=self.config.jog_timeout_s)
        motion.command(velocities)
        return motion

    def _build_cartesian_jog(self, payload: tuple[tuple[float, ...], str],
                             start: Setpoint) -> Motion:
        twist, frame = payload
        motion = CartesianJog(self._limits, self._dt, start, frame=frame,
                              tool=None if self.tool is None else matrix_from_frame(self.tool),
                              override=self.override,
                              timeout_s=self.config.jog_timeout_s)
        motion.command(twist)
        return motion

    def _build_linear(self, path: LinearPath, start: Setpoint) -> Motion:
        motion = LinearMotion(path, self._dt, override=self.override)
        motion.start(start)
        return motion

    def _build_trajectory(self, plan: TrajectoryPlan, start: Setpoint) -> Motion:
        executor = plan.executor(self._dt, self._limits)
        executor.start(start)
        return executor


# -- re-targeting a running motion (False: the request does not continue it) ---------------
def _feed_joint_goal(motion: JointMotion, payload: tuple[Joints, float | None]) -> bool:
    goal, speed = payload
    if speed is not None:
        return False  # a step with a speed cap of its own is a new motion (it may blend)
    motion.set_target(goal)
    return True


def _feed_stream(motion: JointStream, target: Joints) -> bool:
    motion.set_target(target)
    return True


def _feed_joint_jog(motion: JointJog, velocities: Joints) -> bool:
    motion.command(velocities)
    return True


def _feed_cartesian_jog(motion: CartesianJog, payload: tuple[tuple[float, ...], str]) -> bool:
    twist, frame = payload
    if frame != motion.frame:
        return False  # another frame: stop, then jog anew from rest
    motion.command(twist)
    return True


class Recipe(NamedTuple):
    """How one kind of request becomes a motion (a row of :data:`RECIPES`)."""

    #: What the snapshot reports while the motion runs.
    kind: MotionKind
    #: ``build(executor, payload, start) -> Motion``; raises on a bad or impossible request.
    build: Callable[[MotionExecutor, Any, Setpoint], Motion]
    #: ``feed(motion, payload) -> bool`` re-targets a running motion of ``kind`` (False:
    #: the request does not continue it); None if this kind is never re-targeted.
    feed: Callable[[Any, Any], bool] | None
    #: The motion must start at rest: a running one is stopped first.
    needs_rest: bool


#: Every motion request the executor runs, by kind (STOP is handled on its own).
RECIPES: dict[RequestKind, Recipe] = {
    RequestKind.MOVE_JOINTS: Recipe(MotionKind.JOINT, MotionExecutor._build_joint,
                                    _feed_joint_goal, False),
    RequestKind.STREAM_JOINTS: Recipe(MotionKind.STREAM, MotionExecutor._build_stream,
                                      _feed_stream, False),
    RequestKind.JOG_JOINTS: Recipe(MotionKind.JOG_JOINT, MotionExecutor._build_joint_jog,
                                   _feed_joint_jog, False),
    RequestKind.JOG_CARTESIAN: Recipe(MotionKind.JOG_CARTESIAN,
                                      MotionExecutor._build_cartesian_jog,
                                      _feed_cartesian_jog, True),
    RequestKind.MOVE_LINEAR: Recipe(MotionKind.LINEAR, MotionExecutor._build_linear, None,
                                    True),
    RequestKind.MOVE_TRAJECTORY: Recipe(MotionKind.TRAJECTORY,
                                        MotionExecutor._build_trajectory, None, True),
}
