# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Following a stream of joint targets (MoveIt Servo and the like) at the control rate.

Import :class:`JointStream` from :mod:`lwr4_fri_bridge.motion` (documented there).
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from lwr4_fri_bridge.errors import MotionError
from lwr4_fri_bridge.motion.common import (joint_vector, MotionLimits, MotionState, Setpoint,
                                           stop_distance)
from lwr4_fri_bridge.motion.joint import JointMotionBase
from lwr4_fri_bridge.motion.planner import Planner, PlanStatus
from lwr4_fri_bridge.robot_types import FloatArray, N_JOINTS
from ruckig import ControlInterface, Synchronization

#: Most stream waypoints queued ahead of the reference (bounds the delay).
_STREAM_QUEUE = 2
#: Fastest stream reference, as a fraction of the velocity limit.
_STREAM_SPEED = 0.9
_ZEROS = [0.0] * N_JOINTS
_UNBOUNDED_HI = (math.inf,) * N_JOINTS
_UNBOUNDED_LO = (-math.inf,) * N_JOINTS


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
        # What stop() touches: the base class stops a start that is not at rest.
        self._tracking = False              # True: command = reference + error
        self._queue: list[tuple[list[float], int]] = []  # waypoints (q, cycles) not yet used
        super().__init__(limits, dt, start, override=override)
        if not (math.isfinite(timeout_s) and timeout_s >= self.dt):
            raise ValueError(f'timeout_s must be at least one cycle ({self.dt} s), '
                             f'got {timeout_s!r}')
        self.timeout_s = float(timeout_s)
        self._timeout_steps = max(1, int(round(self.timeout_s / self.dt)))
        self._cycle = 0                     # time index of the commanded state
        self._last_arrival = -1 - self._timeout_steps
        # Reference segment: from r0 to r1 over n cycles starting at cycle k0 (n = 0: rest).
        self._r0: list[float] = list(self._planner.q)
        self._r1: list[float] = list(self._planner.q)
        self._k0 = 0
        self._n = 0
        self._slope = [0.0] * N_JOINTS
        # The error e = q - r: its own Ruckig, unbounded in position (checked on adoption).
        self._err = Planner(N_JOINTS, self.dt, [0.0] * N_JOINTS, [0.0] * N_JOINTS,
                            [0.0] * N_JOINTS, [-math.inf] * N_JOINTS, [math.inf] * N_JOINTS,
                            allow_return=False)
        self._err.on_adopt = self._end_line_stop
        self._reach: tuple[float, ...] = ()
        self._update_reach()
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
            self._tighten_tick()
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
