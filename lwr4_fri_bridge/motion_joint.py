# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Joint-space motions around one preallocated Ruckig per motion: moves, streams and stops.

Import these names from :mod:`lwr4_fri_bridge.motion` (documented there).

Each motion keeps one ``Ruckig``, one ``InputParameter`` and two ``Trajectory`` objects and
samples the active trajectory with ``at_time`` every cycle. A new goal (re-target, override
change, stop) is planned from the exact state the last cycle produced into the spare
trajectory, checked against the position limits and only then swapped in, so the commanded
stream is a continuous jerk-limited curve through every change: its finite differences can
never exceed the limits (each is an average of the derivative it estimates). A plan that
would leave the joint range (an overshoot: Ruckig's community edition has no position
limits, and its ``position_extrema`` is unreliable, pantor/ruckig#215) is not used; the
running trajectory continues and the plan is retried every cycle.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import enum
import math

from ruckig import ControlInterface, InputParameter, Result, Ruckig, RuckigError, Synchronization
from ruckig import Trajectory

from .errors import MotionError
from .motion_common import check_dt, check_override, check_within, joint_vector, MotionLimits
from .motion_common import MotionState, Setpoint, stop_distance
from .types import FloatArray, N_JOINTS

#: How far beyond a position limit a planned trajectory may reach, rad: Ruckig's
#: get_first_time_at_position reports positions up to ~1.2e-5 beyond the true extremum.
_LIMIT_EPS = 1e-4
#: Most stream waypoints queued ahead of the reference (bounds the delay).
_STREAM_QUEUE = 2
#: Cycles between tries of the new acceleration and jerk limits after an override decrease.
_TIGHTEN_EVERY = 10
#: Fastest stream reference, as a fraction of the velocity limit.
_STREAM_SPEED = 0.9
_ZEROS = [0.0] * N_JOINTS
_UNBOUNDED_HI = (math.inf,) * N_JOINTS
_UNBOUNDED_LO = (-math.inf,) * N_JOINTS


def _cubic_extent(p: float, v: float, a: float, j: float, t: float,
                  lo: float, hi: float) -> tuple[float, float]:
    """Widen ``[lo, hi]`` by the values of ``p + v x + a x^2/2 + j x^3/6`` on ``[0, t]``."""
    def at(x: float) -> float:
        return p + x * (v + x * (0.5 * a + x * j / 6.0))
    candidates = [0.0, t]
    if j != 0.0:
        disc = a * a - 2.0 * j * v  # roots of v + a x + j x^2 / 2
        if disc >= 0.0:
            r = math.sqrt(disc)
            candidates += [(-a + r) / j, (-a - r) / j]
    elif a != 0.0:
        candidates.append(-v / a)
    for x in candidates:
        if 0.0 <= x <= t:
            y = at(x)
            lo, hi = min(lo, y), max(hi, y)
    return lo, hi


def trajectory_extent(traj: Trajectory, dof: int) -> tuple[float, float]:
    """
    Return the exact lowest and highest position of one DoF over a Ruckig trajectory.

    Computed from the profile's jerk segments (the brake pre-profile included); Ruckig's own
    ``position_extrema`` is wrong for some profiles in the community edition
    (pantor/ruckig#215). About 10 us per DoF in Python: used for the 1-DoF path of a LIN.
    """
    prof = traj.profiles[0][dof]
    brake = prof.brake
    lo = hi = prof.p[-1]
    if brake.duration > 0.0:
        for k in range(2):
            if brake.t[k] > 0.0:
                lo, hi = _cubic_extent(brake.p[k], brake.v[k], brake.a[k], brake.j[k],
                                       brake.t[k], lo, hi)
    pp, vv, aa, jj, tt = prof.p, prof.v, prof.a, prof.j, prof.t
    for k in range(7):
        if tt[k] > 0.0:
            lo, hi = _cubic_extent(pp[k], vv[k], aa[k], jj[k], tt[k], lo, hi)
    return lo, hi


class PlanStatus(enum.Enum):
    """Outcome of one planning attempt."""

    OK = 'ok'
    LIMIT = 'would leave the joint range'
    ERROR = 'ruckig error'


class _Planner:
    """
    One Ruckig with its input and two trajectories, sampled every cycle.

    Holds the commanded state ``q, v, a`` (lists of floats) and the time on the active
    trajectory. Without an active trajectory the state is held (it is then at rest).
    """

    def __init__(self, n: int, dt: float, q: Sequence[float], v: Sequence[float],
                 a: Sequence[float], lower: Sequence[float], upper: Sequence[float],
                 allow_return: bool = True) -> None:
        self.n = n
        self.allow_return = allow_return
        self.dt = dt
        self._otg = Ruckig(n)
        self.inp = InputParameter(n)
        self._traj = Trajectory(n)
        self._spare = Trajectory(n)
        self._active = False
        self._k = 0
        self._duration = 0.0
        self._rests = self._spare_rests = True
        self.q, self.v, self.a = list(q), list(v), list(a)
        self.lower, self.upper = tuple(lower), tuple(upper)
        self.error = ''
        #: Called when a plan is adopted (the owner drops a stop it samples elsewhere).
        self.on_adopt: Callable[[], None] | None = None

    @property
    def elapsed_done(self) -> bool:
        """Return True once the active trajectory has been played to its end (or there is none)."""
        return not self._active or self._k * self.dt >= self._duration

    @property
    def at_rest(self) -> bool:
        """Return True if the commanded velocity and acceleration are zero."""
        return not any(self.v) and not any(self.a)

    def plan(self, interface: ControlInterface, sync: Synchronization,
             v_max: Sequence[float], a_max: Sequence[float], j_max: Sequence[float], *,
             target_q: Sequence[float] | None = None, target_v: Sequence[float] | None = None,
             target_a: Sequence[float] | None = None,
             per_dof: Sequence[ControlInterface] | None = None,
             v_min: Sequence[float] | None = None, adopt: bool = True) -> PlanStatus:
        """
        Plan from the current state; adopt the plan only if it stays within the limits.

        With ``adopt=False`` the plan is only computed (the candidate), to be inspected with
        :attr:`candidate_duration` and taken with :meth:`adopt_candidate`.
        """
        inp = self.inp
        inp.current_position = self.q
        inp.current_velocity = self.v
        inp.current_acceleration = self.a
        inp.control_interface = interface
        inp.synchronization = sync
        if per_dof is not None:
            inp.per_dof_control_interface = list(per_dof)
        zeros = [0.0] * self.n
        inp.target_position = target_q if target_q is not None else self.q
        inp.target_velocity = target_v if target_v is not None else zeros
        inp.target_acceleration = target_a if target_a is not None else zeros
        inp.max_velocity = v_max
        inp.min_velocity = v_min if v_min is not None else [-v for v in v_max]
        inp.max_acceleration = a_max
        inp.max_jerk = j_max
        try:
            result = self._otg.calculate(inp, self._spare)
        except RuckigError as err:
            self.error = str(err).strip()
            return PlanStatus.ERROR
        except ValueError as err:  # a result code the bindings do not know (e.g. -101)
            self.error = f'ruckig failed: {err}'
            return PlanStatus.ERROR
        finally:
            if per_dof is not None:
                inp.per_dof_control_interface = None
        if result not in (Result.Working, Result.Finished):
            self.error = f'ruckig returned {result!r}'
            return PlanStatus.ERROR
        self._spare_rests = not any(inp.target_velocity) and not any(inp.target_acceleration)
        return self.adopt_candidate() if adopt else PlanStatus.OK

    def drop(self) -> None:
        """Forget the active trajectory (the state must be replaced by a new plan)."""
        self._active = False

    @property
    def candidate_duration(self) -> float:
        """Duration of the last plan computed with ``adopt=False``, s."""
        return self._spare.duration

    def adopt_candidate(self, exact: bool = False) -> PlanStatus:
        """
        Make the last computed plan the active one if it stays within the joint range.

        :param exact: check with :func:`trajectory_extent` (exact, slow) instead of Ruckig's
            ``get_first_time_at_position`` (fast, blind to overshoots below ~1e-4)
        """
        spare, q, lower, upper = self._spare, self.q, self.lower, self.upper
        back = self.allow_return
        for i in range(self.n if exact else 0):
            lo, hi = trajectory_extent(spare, i)
            if hi > max(upper[i], q[i] if back else upper[i]) + 1e-12 * (1.0 + abs(hi)) or \
                    lo < min(lower[i], q[i] if back else lower[i]) - 1e-12 * (1.0 + abs(lo)):
                self.error = f'the plan would take DoF {i} out of its range'
                return PlanStatus.LIMIT
        first_time = spare.get_first_time_at_position
        for i in range(0 if exact else self.n):
            # A joint already outside the range may move back, never farther out.
            hi = (upper[i] if q[i] <= upper[i] or not back else q[i]) + _LIMIT_EPS
            lo = (lower[i] if q[i] >= lower[i] or not back else q[i]) - _LIMIT_EPS
            if ((hi != math.inf and first_time(i, hi) is not None)
                    or (lo != -math.inf and first_time(i, lo) is not None)):
                self.error = f'the plan would take joint {i} out of its range'
                return PlanStatus.LIMIT
        self._traj, self._spare = spare, self._traj
        self._active = True
        self._k = 0
        self._duration = spare.duration
        self._rests = self._spare_rests
        if self.on_adopt is not None:
            self.on_adopt()
        return PlanStatus.OK

    def sample(self) -> Setpoint:
        """Advance one cycle and return the new state."""
        if self._active:
            self._k += 1
            t = self._k * self.dt
            if t >= self._duration and self._rests:
                # The plan ends at rest: hold its final position with exact zeros (Ruckig's
                # final velocity may be 1e-17 instead of 0), and stop sampling.
                q, _, _ = self._traj.at_time(self._duration)
                self.q, self.v, self.a = q, [0.0] * self.n, [0.0] * self.n
                self._active = False
            else:
                self.q, self.v, self.a = self._traj.at_time(t)
        return Setpoint(self.q, self.v, self.a)


class JointMotionBase:
    """
    Common part of the joint-space motions: limits, override, stop and state.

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
        if not isinstance(limits, MotionLimits):
            raise ValueError(f'limits must be a MotionLimits, got {limits!r}')
        self.limits = limits
        self.dt = check_dt(dt)
        self._override = check_override(override)
        self._scaled = limits.scaled(self._override)
        # Acceleration and jerk limits in effect: after an override decrease the old ones
        # stay until a plan with the new ones fits (see set_override).
        self._acc = self._scaled.acceleration
        self._jerk = self._scaled.jerk
        self._tighten_in = 0  # cycles to the next try of the new limits (0: nothing to do)
        if isinstance(start, Setpoint):
            q = joint_vector(start.q, 'start position')
            v = joint_vector(start.v, 'start velocity')
            a = joint_vector(start.a, 'start acceleration')
        else:
            q, v, a = joint_vector(start, 'start position'), [0.0] * N_JOINTS, [0.0] * N_JOINTS
        self._planner = _Planner(N_JOINTS, self.dt, q, v, a, limits.lower, limits.upper)
        self._planner.on_adopt = self._end_line_stop
        self.state = MotionState.FINISHED if self._planner.at_rest else MotionState.MOVING
        self._stopping = False
        self._pending = False  # a goal waits for a plan that stays within the joint range
        # A stop along the joint-space line: (start, direction, 1-D planner) or None.
        self._line: tuple[list[float], list[float], _Planner] | None = None
        #: Why the motion stopped on its own (a planning error in the cycle), else ''.
        self.error = ''
        if not self._planner.at_rest:
            self.stop()

    # -- public state --------------------------------------------------------------------

    @property
    def setpoint(self) -> Setpoint:
        """Return the state commanded last (the start state before the first step)."""
        p = self._planner
        return Setpoint(p.q, p.v, p.a)

    @property
    def done(self) -> bool:
        """Return True once the motion has reached its goal (or stopped) and is at rest."""
        return self.state is MotionState.FINISHED

    @property
    def override(self) -> float:
        """Return the speed override in effect, 0.01 .. 1."""
        return self._override

    @property
    def pending(self) -> bool:
        """Return True while a goal waits for a plan that stays within the joint range."""
        return self._pending

    # -- commands ------------------------------------------------------------------------

    def set_override(self, override: float) -> None:
        """
        Change the speed override; the running motion is re-timed from its current state.

        :param override: 0.01 .. 1
        :raises ValueError: outside that range
        """
        x = check_override(override)
        if x == self._override:
            return
        lower = x < self._override
        self._override = x
        self._scaled = self.limits.scaled(x)
        if lower and not self._planner.at_rest:
            # The velocity limit drops at once; braking to it with the new (smaller)
            # acceleration and jerk limits could take seconds and overshoot far, so the
            # old ones stay until the state is within the new ones and a plan with them
            # fits (tried every 10 cycles).
            self._tighten_in = _TIGHTEN_EVERY
        else:
            self._acc, self._jerk = self._scaled.acceleration, self._scaled.jerk
            self._tighten_in = 0
        self._on_override()
        if not self._stopping and self.state is not MotionState.FINISHED:
            self._pending = True
            self._replan()

    def _on_override(self) -> None:
        """Let a subclass react to new limits before the re-plan. Overridden."""

    def _try_tighten(self) -> None:
        """Take the override's own acceleration and jerk limits once the state fits them."""
        s, p = self._scaled, self._planner
        self._tighten_in = _TIGHTEN_EVERY
        for i in range(N_JOINTS):
            # Still faster or accelerating harder than the new limits allow: braking with
            # the new, smaller jerk would take long and overshoot far; wait.
            if abs(p.v[i]) > s.velocity[i] or abs(p.a[i]) > s.acceleration[i]:
                return
        old = self._acc, self._jerk
        self._acc, self._jerk = s.acceleration, s.jerk
        self._tighten_in = 0
        if self._stopping or self.state is MotionState.FINISHED:
            return
        try:
            status = self._replan()
        except MotionError:
            status = PlanStatus.ERROR
        if status is not PlanStatus.OK:
            self._acc, self._jerk = old  # the running plan continues
            self._pending = False
            self._tighten_in = _TIGHTEN_EVERY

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
        line = _Planner(1, self.dt, [0.0], [speed], [acc], [-math.inf], [math.inf])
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
            self._tighten_in -= 1
            if not self._tighten_in:
                self._try_tighten()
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


class JointStream(JointMotionBase):
    """
    Follow a stream of joint targets (e.g. MoveIt Servo at 30-200 Hz) smoothly at 1 kHz.

    The targets are waypoints of a reference that runs one stream period behind them: the
    reference moves on straight joint-space segments from waypoint to waypoint, each taking
    the time between the two targets' arrivals (longer if that would exceed 90 % of the
    velocity limit), and rests at the newest waypoint when the stream pauses. The command is the
    reference plus an error ``e = q - r`` that one Ruckig drives to zero time-optimally:
    re-planned at every segment corner from the exact commanded state, with the full
    acceleration and jerk limits (the reference has no acceleration inside a segment) and
    the velocity limits shifted by the reference speed, so the command never breaks a limit
    and, because the error's target is fixed, never oscillates. On a smooth stream the error
    stays at the corner rounding (a few mrad at 100 Hz); chasing the newest target instead
    lags by a stopping distance (target at rest) or backs up for run-ups (target with
    velocity).

    If an error plan would leave the joint range, the motion goes to the newest target at
    rest instead (position interface, each joint on its own, within the range) and re-joins
    the reference at the next target. Targets outside the range minus the margin are clamped
    into it (``clamped`` counts them). When the stream falls silent the command comes to
    rest at the newest target (nothing is extrapolated, so nothing runs away); a target after
    more than ``timeout_s`` of silence starts a new reference there instead of a segment.

    :param limits: motion limits at 100 % override
    :param dt: cycle time, s (1 ms .. 100 ms)
    :param start: state to start from (a :class:`Setpoint`, or a joint vector at rest)
    :param override: speed override, 0.01 .. 1
    :param timeout_s: silence after which the next target starts a new reference, s
    """

    def __init__(self, limits: MotionLimits, dt: float,
                 start: Setpoint | Sequence[float] | FloatArray, *,
                 override: float = 1.0, timeout_s: float = 0.1) -> None:
        """Set up at ``start``; nothing moves before the first target."""
        super().__init__(limits, dt, start, override=override)
        if not (math.isfinite(timeout_s) and timeout_s >= self.dt):
            raise ValueError(f'timeout_s must be at least one cycle ({self.dt} s), '
                             f'got {timeout_s!r}')
        self.timeout_s = float(timeout_s)
        self._timeout_steps = max(1, int(round(self.timeout_s / self.dt)))
        self._cycle = 0                     # time index of the commanded state
        self._last_arrival = -1 - self._timeout_steps
        self._queue: list[tuple[list[float], int]] = []  # waypoints (q, cycles) not yet used
        # Reference segment: from r0 to r1 over n cycles starting at cycle k0 (n = 0: rest).
        self._r0: list[float] = list(self._planner.q)
        self._r1: list[float] = list(self._planner.q)
        self._k0 = 0
        self._n = 0
        self._slope = [0.0] * N_JOINTS
        # The error e = q - r: its own Ruckig, unbounded in position (checked on adoption).
        self._err = _Planner(N_JOINTS, self.dt, [0.0] * N_JOINTS, [0.0] * N_JOINTS,
                             [0.0] * N_JOINTS, [-math.inf] * N_JOINTS, [math.inf] * N_JOINTS,
                             allow_return=False)
        self._err.on_adopt = self._end_line_stop
        self._reach: tuple[float, ...] = ()
        self._update_reach()
        self._tracking = False              # True: command = reference + error
        self._viable = True                 # the reference segment may be tracked
        self.clamped = 0

    def _update_reach(self) -> None:
        # Within this distance of a limit a joint needs the exact checks: a stop from full
        # speed, plus the error a reference corner can add (generous).
        self._reach = tuple(
            2.0 * stop_distance(v, a, j) + 0.01
            for v, a, j in zip(self.limits.velocity, self._acc, self._jerk))

    def _on_override(self) -> None:
        self._update_reach()
        # A reference segment faster than the new speed cap is re-timed from here.
        if self._n and self._cycle < self._k0 + self._n:
            v_cap = self._scaled.velocity
            if any(abs(self._slope[i]) > _STREAM_SPEED * v_cap[i] for i in range(N_JOINTS)):
                left = self._k0 + self._n - self._cycle
                self._start_segment(list(self._r1), left)

    @property
    def target(self) -> tuple[float, ...] | None:
        """Return the newest target of the stream, clamped into the range, rad."""
        if self._queue:
            return tuple(self._queue[-1][0])
        return tuple(self._r1) if self._last_arrival >= 0 else None

    @property
    def tracking(self) -> bool:
        """Return True while the command follows the delayed stream (not catching up)."""
        return self._tracking

    def set_target(self, q: Sequence[float] | FloatArray) -> None:
        """
        Add the stream's next target ``q`` (clamped into the joint range minus the margin).

        :param q: target joint vector, rad
        :raises ValueError: if ``q`` is not seven finite numbers
        """
        self._push(joint_vector(q, 'stream target'))

    def _push(self, target: list[float]) -> None:
        """Add a checked target (seven finite floats; the list is kept)."""
        lower, upper = self.limits.lower, self.limits.upper
        clamped = False
        for i in range(N_JOINTS):
            if target[i] < lower[i]:
                target[i], clamped = lower[i], True
            elif target[i] > upper[i]:
                target[i], clamped = upper[i], True
        self.clamped += clamped
        gap = self._cycle - self._last_arrival
        self._last_arrival = self._cycle
        self._stopping = False
        self.state = MotionState.MOVING
        if gap > self._timeout_steps:
            # First target, or after a silence: the reference rests at it at once.
            self._queue.clear()
            self._start_segment(target, 0, jump=True)
            self._replan()
            return
        if gap == 0 and self._queue:
            self._queue[-1] = (target, self._queue[-1][1])  # two in one cycle: the later
        else:
            self._queue.append((target, max(1, gap)))
            if len(self._queue) > _STREAM_QUEUE:
                del self._queue[0]  # bound the delay: skip the oldest waypoint
        if not self._tracking or self._cycle >= self._k0 + self._n:
            self._advance()
            self._replan()

    def stop(self) -> None:
        """Stop from the current state (see :meth:`JointMotionBase.stop`)."""
        self._tracking = False
        self._queue.clear()
        super().stop()

    def step(self) -> Setpoint:
        """Advance one cycle and return the setpoint."""
        if self._tighten_in and not self._pending and self._line is None:
            self._tighten_in -= 1
            if not self._tighten_in:
                self._try_tighten()
        try:
            if self._tracking and self._cycle >= self._k0 + self._n and (
                    self._n or self._queue):
                self._advance()  # a corner of the reference: re-plan the error from here
                self._replan()
            elif not self._tracking and self._pending:
                self._replan()
        except MotionError as err:  # never raise in the cycle: record and stop
            self.error = str(err)
            self.stop()
        if self._tracking:
            sp = self._sample_tracking()
        elif self._line is not None:
            sp = self._sample_line()
        else:
            sp = self._planner.sample()
        self._cycle += 1
        self._update_state()
        return sp

    # -- the reference ------------------------------------------------------------------

    def _reference(self, k: int) -> tuple[list[float], list[float]]:
        """Return the reference position and velocity at cycle ``k`` (left limit at a corner)."""
        n, k0 = self._n, self._k0
        if n == 0 or k > k0 + n:
            return self._r1, [0.0] * N_JOINTS
        f = (k - k0) / n
        r0, r1 = self._r0, self._r1
        return [r0[i] + (r1[i] - r0[i]) * f for i in range(N_JOINTS)], self._slope

    def _start_segment(self, target: list[float], cycles: int, jump: bool = False) -> None:
        """Start a reference segment at the current cycle towards ``target``."""
        start = target if jump else self._reference(self._cycle)[0]
        dt, v_max = self.dt, self._scaled.velocity
        n = cycles
        if n > 0:
            for i in range(N_JOINTS):
                # At most 90 % of the velocity limit: the error needs the rest.
                d = abs(target[i] - start[i])
                if d > _STREAM_SPEED * v_max[i] * n * dt:
                    n = int(math.ceil(d / (_STREAM_SPEED * v_max[i] * dt)))
        self._r0, self._r1, self._k0, self._n = list(start), list(target), self._cycle, n
        self._slope = ([(target[i] - start[i]) / (n * dt) for i in range(N_JOINTS)]
                       if n else [0.0] * N_JOINTS)
        # Tracking is safe only if the reference stopping dead at the segment's end (the
        # stream may end there) leaves room to stop in the range; else catch up at rest now,
        # from a state the previous segment's check kept stoppable.
        acc, jerk, lim, reach = self._acc, self._jerk, self.limits, self._reach
        self._viable = True
        slope = self._slope
        for i in range(N_JOINTS):
            v = slope[i]
            if v != 0.0:
                room = (lim.upper[i] - target[i]) if v > 0.0 else (target[i] - lim.lower[i])
                if room < reach[i] and stop_distance(v, acc[i], jerk[i]) > room:
                    self._viable = False
                    break

    def _advance(self) -> None:
        """Start the next segment (next queued waypoint), or rest at the last one."""
        if self._queue:
            target, cycles = self._queue.pop(0)
            self._start_segment(target, cycles)
        else:
            self._start_segment(list(self._r1), 0, jump=True)

    # -- the error ----------------------------------------------------------------------

    def _replan(self) -> PlanStatus:
        if self._stopping:
            self._pending = False
            return PlanStatus.OK
        s, p, e = self._scaled, self._planner, self._err
        if not self._viable:
            return self._catch_up()
        r, rv = self._reference(self._cycle)
        pq, pv, v_max = p.q, p.v, s.velocity
        e.q = [pq[i] - r[i] for i in range(N_JOINTS)]
        e.v = [pv[i] - rv[i] for i in range(N_JOINTS)]
        e.a = p.a
        v_hi = [v_max[i] - rv[i] for i in range(N_JOINTS)]
        v_lo = [-v_max[i] - rv[i] for i in range(N_JOINTS)]
        # q = r + e stays in the range if e does with the reference's extremes ahead. Only
        # joints that could get near a limit are checked: a time-optimal plan to e = 0
        # stays within e's start plus its stopping distance.
        lim, reach = self.limits, self._reach
        e_hi, e_lo = list(_UNBOUNDED_HI), list(_UNBOUNDED_LO)
        ahead = [self._r1] + [wq for wq, _ in self._queue]
        eq, ev, ea = e.q, e.v, e.a
        for i in range(N_JOINTS):
            r_hi = r_lo = r[i]
            for w in ahead:
                x = w[i]
                r_hi = x if x > r_hi else r_hi
                r_lo = x if x < r_lo else r_lo
            room = min(lim.upper[i] - r_hi, r_lo - lim.lower[i])
            if room < reach[i]:
                # Cheap bound of the stopping distance from (ev, ea): ramp ea down at the
                # jerk limit (speed grows by at most ea^2 / 2J), then stop from that speed.
                a_i, j_i, aa = self._acc[i], self._jerk[i], abs(ea[i])
                vv = abs(ev[i]) + aa * aa / (2.0 * j_i)
                bound = abs(eq[i]) + vv * (vv / (2.0 * a_i) + a_i / (2.0 * j_i) + aa / j_i)
                if room < bound + 1e-9:
                    e_hi[i], e_lo[i] = lim.upper[i] - r_hi, lim.lower[i] - r_lo
        e.upper, e.lower = e_hi, e_lo
        status = e.plan(ControlInterface.Position, Synchronization.No, v_hi, self._acc,
                        self._jerk, target_q=_ZEROS, v_min=v_lo)
        if status is PlanStatus.OK:
            self._tracking = True
            self._pending = False
            return status
        if status is PlanStatus.ERROR:
            self.error = f'stream error plan failed: {e.error}'
        return self._catch_up()

    def _catch_up(self) -> PlanStatus:
        """Leave the reference: go to the newest target at rest, within the range."""
        s, p = self._scaled, self._planner
        if self._tracking:
            p.drop()  # its trajectory is stale: the state came from the error plan
            self._tracking = False
        newest = self._queue[-1][0] if self._queue else self._r1
        status = p.plan(ControlInterface.Position, Synchronization.No, s.velocity,
                        self._acc, self._jerk, target_q=newest)
        if status is PlanStatus.ERROR:
            raise MotionError(f'stream target cannot be planned: {p.error}')
        if status is PlanStatus.LIMIT and not p.elapsed_done:
            self._pending = True  # keep the running plan, retry next cycle
            return status
        if status is PlanStatus.LIMIT:
            self._plan_stop(Synchronization.No)  # nothing running: brake, then retry
            self._pending = True
            return status
        self._pending = False
        return status

    def _sample_tracking(self) -> Setpoint:
        e, p = self._err, self._planner
        e.sample()
        r, rv = self._reference(self._cycle + 1)
        eq, ev = e.q, e.v
        p.q = [r[i] + eq[i] for i in range(N_JOINTS)]
        p.v = [rv[i] + ev[i] for i in range(N_JOINTS)]
        p.a = e.a
        return Setpoint(p.q, p.v, p.a)

    def _update_state(self) -> None:
        p = self._planner
        if self._tracking:
            resting = (self._n == 0 and not self._queue and self._err.elapsed_done
                       and p.at_rest)
        else:
            resting = p.elapsed_done and p.at_rest and not self._pending
        if resting:
            self.state = MotionState.FINISHED
        elif self.state is MotionState.FINISHED and not p.at_rest:
            self.state = MotionState.MOVING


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


__all__ = ['JointMotion', 'JointMotionBase', 'JointStream', 'PlanStatus', 'StopMotion',
           'joint_step', 'stop_distance']
