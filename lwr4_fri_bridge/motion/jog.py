# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Jogging: joint and Cartesian velocity commands with a dead-man timeout.

Import these names from :mod:`lwr4_fri_bridge.motion` (documented there).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
import math

from lwr4_fri_bridge.errors import KinematicsError, MotionError
from lwr4_fri_bridge.kinematics import forward_kinematics, inverse_kinematics
from lwr4_fri_bridge.kinematics.frames import matrix_from_frame, normalised_frame
from lwr4_fri_bridge.motion.base import MotionBase
from lwr4_fri_bridge.motion.common import (check_override, joint_vector, MotionLimits,
                                           MotionState, Setpoint)
from lwr4_fri_bridge.motion.guard import CommandGuard, GuardRule
from lwr4_fri_bridge.motion.jog_speed import ramp_factors, SpeedGovernor
from lwr4_fri_bridge.motion.joint import JointMotionBase
from lwr4_fri_bridge.motion.planner import Planner, PlanStatus
from lwr4_fri_bridge.motion.transforms import compose_rotvec, soft_joint_limits
from lwr4_fri_bridge.robot_types import FloatArray, JOINT_NAMES_FRI, N_JOINTS
import numpy as np
from ruckig import ControlInterface, Synchronization

_POSITION = ControlInterface.Position
_VELOCITY = ControlInterface.Velocity
_NO_MOTION = [0.0] * 6


def _check_timeout(timeout_s: float, dt: float) -> float:
    if not (math.isfinite(timeout_s) and timeout_s >= dt):
        raise ValueError(f'timeout_s must be at least one cycle ({dt} s), got {timeout_s!r}')
    return float(timeout_s)


class JointJog(JointMotionBase):
    """
    Joint velocity jog with a dead-man timeout.

    :meth:`command` sets the joint velocities (rad/s, clamped to the velocity limits, then
    multiplied by the override) and refreshes the dead-man. If no command arrives for
    ``timeout_s`` (default 100 ms) the jog stops, jerk-limited, with the 100 % limits, and
    finishes; a later command starts it again. A jogged joint heads for the end of its range
    (limit minus margin) at the commanded speed and so stops exactly there; a joint
    commanded 0 ramps to rest (velocity interface). Joints move independently (no
    synchronisation), each as fast as its limits allow.

    :param limits: motion limits at 100 % override
    :param dt: cycle time, s (1 ms .. 100 ms)
    :param start: state to start from (a :class:`Setpoint`, or a joint vector at rest)
    :param override: speed override, 0.01 .. 1
    :param timeout_s: dead-man time, s
    """

    def __init__(self, limits: MotionLimits, dt: float,
                 start: Setpoint | Sequence[float] | FloatArray, *,
                 override: float = 1.0, timeout_s: float = 0.1) -> None:
        """Set up at ``start``; nothing moves before the first command."""
        super().__init__(limits, dt, start, override=override)
        self.timeout_s = _check_timeout(timeout_s, self.dt)
        self._timeout_steps = max(1, int(round(self.timeout_s / self.dt)))
        self._since = self._timeout_steps + 1
        self._command = [0.0] * N_JOINTS
        self._interfaces = [_VELOCITY] * N_JOINTS

    @property
    def velocity_command(self) -> tuple[float, ...]:
        """Return the joint velocities in effect (after clamping and override), rad/s."""
        return tuple(self._command)

    def command(self, velocities: Sequence[float] | FloatArray) -> None:
        """
        Jog at ``velocities`` (rad/s, FRI order) and refresh the dead-man.

        :param velocities: seven joint speeds, rad/s (0 = that joint stays)
        :raises ValueError: if ``velocities`` is not seven finite numbers
        """
        wanted = joint_vector(velocities, 'jog velocities')
        v_max, x = self.limits.velocity, self._override
        cmd = [max(-v_max[i], min(v_max[i], wanted[i])) * x for i in range(N_JOINTS)]
        self._since = 0
        if cmd != self._command or self._stopping or self.state is MotionState.FINISHED:
            self._command = cmd
            self._stopping = False
            self._pending = True
            self.state = MotionState.MOVING
            self._replan()

    def set_override(self, override: float) -> None:
        """
        Change the speed override; the jog speeds are re-scaled from the current state.

        :param override: 0.01 .. 1
        :raises ValueError: outside that range
        """
        x = check_override(override)
        if x != self._override and self._override > 0.0:
            ratio = x / self._override
            self._command = [c * ratio for c in self._command]
        super().set_override(x)

    def step(self) -> Setpoint:
        """Advance one cycle (stop when the dead-man runs out) and return the setpoint."""
        self._since += 1
        if self._since == self._timeout_steps + 1 and not self._stopping:
            self.stop()
        return super().step()

    def _replan(self) -> PlanStatus:
        if self._stopping:
            self._pending = False
            return PlanStatus.OK
        p, s = self._planner, self._scaled
        lower, upper = self.limits.lower, self.limits.upper
        targets = list(p.q)
        v_max = list(s.velocity)
        interfaces = self._interfaces
        for i, c in enumerate(self._command):
            # Head for the end of the range at the jog speed; a joint already beyond it in
            # that direction (started in the margin) does not go farther.
            if c > 0.0 and p.q[i] < upper[i]:
                interfaces[i], targets[i], v_max[i] = _POSITION, upper[i], c
            elif c < 0.0 and p.q[i] > lower[i]:
                interfaces[i], targets[i], v_max[i] = _POSITION, lower[i], -c
            else:
                interfaces[i] = _VELOCITY
        status = p.plan(_POSITION, Synchronization.No, v_max, self._acc, self._jerk,
                        target_q=targets, per_dof=interfaces)
        if status is PlanStatus.ERROR:
            raise MotionError(f'joint jog cannot be planned: {p.error}')
        self._pending = status is not PlanStatus.OK
        return status

    @property
    def blocked(self) -> str:
        """
        Return why the jog does not move although commanded ('' while it may move).

        Set while every joint commanded to move rests at the end of its range in the
        commanded direction (the jog stopped there, limit minus margin).
        """
        p = self._planner
        if not p.at_rest:
            return ''
        lower, upper = self.limits.lower, self.limits.upper
        stuck = []
        for i, c in enumerate(self._command):
            if c > 0.0 and p.q[i] >= upper[i] - 1e-9:
                stuck.append(f'{JOINT_NAMES_FRI[i]} at its upper end '
                             f'{math.degrees(upper[i]):.1f} deg')
            elif c < 0.0 and p.q[i] <= lower[i] + 1e-9:
                stuck.append(f'{JOINT_NAMES_FRI[i]} at its lower end '
                             f'{math.degrees(lower[i]):.1f} deg')
            elif c != 0.0:
                return ''
        if not stuck:
            return ''
        return 'joint jog stopped: ' + ', '.join(stuck) + ' (joint range minus the margin)'

    def _update_state(self) -> None:
        p = self._planner
        if self._stopping and p.at_rest and p.elapsed_done:
            self.state = MotionState.FINISHED
        elif self.state is MotionState.FINISHED and not p.at_rest:
            self.state = MotionState.MOVING


class CartesianJog(MotionBase):
    """
    Cartesian velocity jog of the tool centre point, in the base or the tool frame.

    :meth:`command` sets the twist ``(vx, vy, vz, wx, wy, wz)`` (m/s, rad/s; in base axes
    about the TCP, or in the TCP's own axes) and refreshes the dead-man; after ``timeout_s``
    without a command the jog stops (the twist ramps to zero with the 100 % Cartesian
    limits). The twist is scaled to the linear and angular speed limits (times the override)
    and followed jerk-limited in Cartesian space by one Ruckig (velocity interface, phase
    synchronised so that the direction is kept). Each cycle the TCP pose is advanced by that
    twist and solved by the inverse kinematics nearest the last command over every elbow
    angle (the weighted least joint motion, so the elbow moves where holding it would need
    fast joints, e.g. near A5 = 0); with ``elbow`` given, that elbow angle is held instead.
    The joint vector goes out as it is.

    Joint limits, by construction (:mod:`lwr4_fri_bridge.motion.jog_speed`): every twist
    ramp is fitted to the joints (its acceleration and jerk lowered until the joint
    acceleration and jerk it causes stay within 90 % of the limits), and :attr:`speed_scale`
    drops whenever a joint needs more than 50 % of its speed (or more than it could still
    stop from before the end of its range), of its acceleration or jerk while the twist
    cruises, or when the pose the commanded twist reaches in two stopping times is out of
    reach or range; it recovers afterwards. A jog that still needs more at 1 % speed for
    0.5 s halts with the reason in :attr:`blocked`. Behind that, every joint command passes a
    :class:`~lwr4_fri_bridge.motion.guard.CommandGuard` on the motion's range: if the inverse
    kinematics ever asks for more than the limits allow, the jog brakes within the limits to
    a halt and :attr:`blocked` says why. If the pose leaves the reach or the joint range, the
    jog halts at the last solvable pose (the twist is ramped down from there). A new command
    moves on from wherever it halted (:attr:`last_halt` keeps the reason).

    The setpoint's velocity and acceleration are finite-difference estimates, so a new
    motion must not blend from a moving Cartesian jog: :meth:`stop` it first.

    :param limits: motion limits at 100 % override
    :param dt: cycle time, s (1 ms .. 100 ms)
    :param start: joint vector (or :class:`Setpoint` at rest) to start from
    :param frame: ``'base'`` or ``'tool'``
    :param tool: 4x4 transform flange -> TCP, or None for the flange
    :param override: speed override, 0.01 .. 1
    :param timeout_s: dead-man time, s
    :param elbow: elbow angle psi to hold, rad (default None: the elbow moves with the
        nearest solution)
    :raises MotionError: if ``start`` moves
    """

    #: The joint rates are estimates: stop before starting another motion.
    can_blend = False

    def __init__(self, limits: MotionLimits, dt: float,
                 start: Setpoint | Sequence[float] | FloatArray, *, frame: str = 'base',
                 tool: Sequence[Sequence[float]] | FloatArray | None = None,
                 override: float = 1.0, timeout_s: float = 0.1,
                 elbow: float | None = None) -> None:
        """Set up at ``start``; nothing moves before the first command."""
        super().__init__(limits, dt, override)
        if frame not in ('base', 'tool'):
            raise ValueError(f"frame must be 'base' or 'tool', got {frame!r}")
        self.frame = frame
        self._tool_frame = frame == 'tool'
        self.timeout_s = _check_timeout(timeout_s, self.dt)
        self._timeout_steps = max(1, int(round(self.timeout_s / self.dt)))
        self._since = self._timeout_steps + 1
        if isinstance(start, Setpoint):
            q0 = joint_vector(start.q, 'start position')
            if any(joint_vector(start.v, 'start velocity')) or any(
                    joint_vector(start.a, 'start acceleration')):
                raise MotionError('Cartesian jog must start at rest (stop the running motion '
                                  'first)')
        else:
            q0 = joint_vector(start, 'start position')
        self._tool_list = (None if tool is None
                           else matrix_from_frame(normalised_frame(tool, 'tool')))
        self._pose = normalised_frame(forward_kinematics(q0, self._tool_list), 'start pose')
        if elbow is not None and not math.isfinite(elbow):
            raise ValueError(f'elbow angle must be finite, got {elbow!r}')
        #: Elbow angle held, rad, or None: the elbow moves as the nearest solution goes.
        self.elbow = None if elbow is None else float(elbow)
        self._ik_limits = soft_joint_limits(limits)
        # The guard behind the IK works on the motion's range (not the guard margin).
        self._guard = CommandGuard(replace(limits, guard_margin=limits.position_margin
                                           * (1.0 - 1e-9)), self.dt, max_clamp_cycles=0)
        self._guard.reset(q0)
        self._q = q0
        self._q_prev = q0
        self._v = [0.0] * N_JOINTS
        self._a = [0.0] * N_JOINTS
        zeros6 = [0.0] * 6
        self._cart = Planner(6, self.dt, zeros6, zeros6, zeros6, [-math.inf] * 6,
                             [math.inf] * 6)
        self._cart_prev = zeros6
        self._twist = zeros6           # the command after clamping (before speed_scale)
        self._stopping = False
        self.speed_scale = 1.0
        self._x_aj = self._override  # override of the ramp's acceleration and jerk limits
        self._governor = SpeedGovernor(limits, self.dt)
        self._governor.set_override(self._override)
        #: Why the jog halted ('' while it may move).
        self.blocked = ''
        #: Why it halted last, kept when a new command moves it on ('' if it never did).
        self.last_halt = ''
        self.state = MotionState.FINISHED

    # -- public state (setpoint, done, override: MotionBase) -----------------------------

    @property
    def pose(self) -> FloatArray:
        """Return the TCP pose the jog commands (the last solved one), 4x4."""
        return np.array(matrix_from_frame(self._pose))

    # -- commands ------------------------------------------------------------------------

    def command(self, twist: Sequence[float] | FloatArray) -> None:
        """
        Jog with ``twist`` and refresh the dead-man.

        :param twist: ``(vx, vy, vz, wx, wy, wz)``, m/s and rad/s, in the jog's frame
        :raises ValueError: if ``twist`` is not six finite numbers
        """
        raw = twist.tolist() if isinstance(twist, np.ndarray) else list(twist)
        try:
            t = [float(x) for x in raw]
        except (TypeError, ValueError) as err:
            raise ValueError(f'twist must hold 6 numbers, got {twist!r}') from err
        if len(t) != 6 or not all(math.isfinite(x) for x in t):
            raise ValueError(f'twist must hold 6 finite numbers, got {twist!r}')
        lim = self.limits
        lin = math.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
        ang = math.sqrt(t[3] * t[3] + t[4] * t[4] + t[5] * t[5])
        k_lin = min(1.0, lim.linear_velocity / lin) if lin > 0.0 else 1.0
        k_ang = min(1.0, lim.angular_velocity / ang) if ang > 0.0 else 1.0
        t = [t[0] * k_lin, t[1] * k_lin, t[2] * k_lin, t[3] * k_ang, t[4] * k_ang, t[5] * k_ang]
        self._since = 0
        if self._guard.holding:
            if not self._guard.at_rest:
                return  # still braking after a halt
            self._restart()
        if t != self._twist or self._stopping or self.state is MotionState.FINISHED:
            self._twist = t
            self._stopping = False
            self.blocked = ''
            self.state = MotionState.MOVING
            self._plan_cart()

    def set_override(self, override: float) -> None:
        """
        Change the speed override (the twist and its ramps are re-scaled smoothly).

        :param override: 0.01 .. 1
        :raises ValueError: outside that range
        """
        x = check_override(override)
        if x == self._override:
            return
        # As for the joint motions: the twist drops at once, the ramp limits only once the
        # twist's acceleration fits them (a ramp with the new, small jerk would overshoot).
        if x > self._override:
            self._x_aj = x
        self._override = x
        self._governor.set_override(x)
        if not self._stopping and not self.blocked:
            self._plan_cart()

    def stop(self) -> None:
        """Stop: the twist ramps to zero (100 % Cartesian limits), the joints follow."""
        if self.state is MotionState.FINISHED:
            return
        self._stopping = True
        if not self._guard.holding:
            self._plan_cart()

    # -- the cycle -----------------------------------------------------------------------

    def step(self) -> Setpoint:
        """Advance one cycle and return the setpoint to command."""
        self._since += 1
        if self._since == self._timeout_steps + 1 and not self._stopping:
            self.stop()
        guard = self._guard
        q = self._q
        if not guard.holding:
            cart = self._cart
            if self._x_aj != self._override and cart.elapsed_done:
                self._x_aj = self._override  # the ramp is over: the new limits fit now
                if not self._stopping and not self.blocked:
                    self._plan_cart()
            prev = self._cart_prev
            cart.sample()
            now = cart.q
            self._cart_prev = now
            d = [now[0] - prev[0], now[1] - prev[1], now[2] - prev[2], now[3] - prev[3],
                 now[4] - prev[4], now[5] - prev[5]]
            if d != _NO_MOTION:
                pose = compose_rotvec(self._pose, d[0:3], d[3:6], self._tool_frame)
                try:
                    q = self._solve(pose)
                except KinematicsError as err:
                    self._halt(f'jog halted: {err}')
                else:
                    self._pose = pose
                    self._adapt_speed(q)
            if self.state is not MotionState.FINISHED and cart.elapsed_done and cart.at_rest \
                    and (self._stopping or self.blocked):
                self.state = MotionState.FINISHED
        out, result = guard.check(q)
        if not result.ok and result.rule is not GuardRule.HOLD:
            self.blocked = (f'jog halted: the path ahead needs more of a joint than its limits '
                            f'allow (a singularity, the edge of the workspace or a joint limit '
                            f'near): {result.message}')
            self.last_halt = self.blocked
            self._stopping = True
            self.state = MotionState.STOPPING
        if guard.holding and guard.at_rest:
            self.state = MotionState.FINISHED
        dt = self.dt
        q_prev = self._q
        v = [(out[i] - q_prev[i]) / dt for i in range(N_JOINTS)]
        v_prev = self._v
        self._a = [(v[i] - v_prev[i]) / dt for i in range(N_JOINTS)]
        self._v, self._q = v, list(out)
        return Setpoint(self._q, self._v, self._a)

    # -- internals -----------------------------------------------------------------------

    def _restart(self) -> None:
        """Resume after a guard halt: from the held position, at rest."""
        q = list(self._guard.position)
        self._guard.reset(q)
        self._q = q
        self._v = [0.0] * N_JOINTS
        self._a = [0.0] * N_JOINTS
        self._pose = normalised_frame(forward_kinematics(q, self._tool_list), 'pose')
        self._reset_cart()

    def _reset_cart(self) -> None:
        zeros6 = [0.0] * 6
        self._cart = Planner(6, self.dt, zeros6, zeros6, zeros6, [-math.inf] * 6,
                             [math.inf] * 6)
        self._cart_prev = zeros6

    def _plan_cart(self) -> None:
        """Plan the twist ramp (velocity interface) to the command, or to zero."""
        lim, x = self.limits, self._x_aj
        if self._stopping or self.blocked:
            target = [0.0] * 6
            x = 1.0
        else:
            k = self.speed_scale * self._override
            target = [c * k for c in self._twist]
        la, lj = lim.linear_acceleration * x * x, lim.linear_jerk * x * x * x
        aa, aj = lim.angular_acceleration * x * x, lim.angular_jerk * x * x * x
        # Per-axis limits in proportion to the change of twist, so that with phase
        # synchronisation (the acceleration then points along that change) the vector
        # acceleration and jerk stay within the linear and angular limits.
        now = self._cart.v
        change = [target[i] - now[i] for i in range(6)]
        lin = math.sqrt(sum(c * c for c in change[:3])) or 1.0
        ang = math.sqrt(sum(c * c for c in change[3:])) or 1.0
        k_a, k_j = ramp_factors(lambda pose: self._solve(pose), self._pose, self._tool_frame,
                                change, now, target, (la / lin, aa / ang, lj / lin, aj / ang),
                                self.limits)
        acc, jerk = [], []
        for i in range(6):
            share = max(abs(change[i]) / (lin if i < 3 else ang), 1e-3)
            acc.append((la if i < 3 else aa) * share * k_a)
            jerk.append((lj if i < 3 else aj) * share * k_j)
        v_max = [max(abs(target[i]), abs(now[i]), 1e-9) * 1.001 for i in range(6)]
        status = self._cart.plan(ControlInterface.Velocity, Synchronization.Phase, v_max, acc,
                                 jerk, target_v=target)
        if status is not PlanStatus.OK:
            raise MotionError(f'Cartesian jog cannot be planned: {self._cart.error}')

    def _solve(self, pose: tuple[float, ...]) -> list[float]:
        """Return the joints for a TCP pose (12 floats), nearest the last command."""
        return self._solve_from(pose, self._q)

    def _solve_from(self, pose: tuple[float, ...], seed: Sequence[float]) -> list[float]:
        """Return the joints for a TCP pose (12 floats), nearest ``seed``."""
        return inverse_kinematics(matrix_from_frame(pose), seed, tool=self._tool_list,
                                  elbow_angle=self.elbow, limits=self._ik_limits).tolist()

    def _adapt_speed(self, q: list[float]) -> None:
        """Let the speed governor judge the new joints; re-plan or halt as it says."""
        scale, reason = self._governor.judge(
            q, self._q, self._v, self._a, self.speed_scale, self._cart.elapsed_done,
            [0.0] * 6 if self._stopping else [c * self._override for c in self._twist],
            lambda pose, seed: self._solve_from(pose, seed), self._pose, self._tool_frame)
        if reason and not self._stopping:
            self._halt(reason)
        elif scale != self.speed_scale:
            self.speed_scale = scale
            if not self._stopping and not self.blocked:
                self._plan_cart()

    def _halt(self, reason: str) -> None:
        """Return the pose left the reach or the range: ramp the twist down from the last one."""
        self.blocked = self.last_halt = reason
        self.state = MotionState.STOPPING
        # The twist that led out is undone: it restarts at rest at the last solved pose,
        # and the joints, which just stop changing, are smoothed by the guard's braking.
        self._reset_cart()
