# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
LIN: a validated straight TCP path, played at the control rate.

Import these names from :mod:`lwr4_fri_bridge.motion` (documented there).

The path is a :class:`~lwr4_fri_bridge.motion.linear_path.LinearPath`; :class:`LinearMotion`
is its per-cycle player, as
:class:`~lwr4_fri_bridge.motion.trajectory.TrajectoryExecutor` is of a
:class:`~lwr4_fri_bridge.motion.trajectory.TrajectoryPlan`: the path (plain data, planned
and validated anywhere) goes to the control loop, which builds the player at its own cycle
time. Timing: one Ruckig on the path parameter (scaled to [0, ``PATH_SCALE``]) under the
path's limits (time-scaled by the override: velocity by x, acceleration by x^2, jerk by x^3,
so the timing law keeps its shape), re-timed from its current state when the override changes
or on a stop, so the TCP never leaves the segment. Joints: the closed-form inverse kinematics
every cycle, seeded with the last command and with the path's elbow angle; their rates come
from the path's derivative tables.
"""

from __future__ import annotations

from collections.abc import Sequence

from lwr4_fri_bridge.errors import KinematicsError, MotionError
from lwr4_fri_bridge.kinematics.frames import Transform
from lwr4_fri_bridge.motion.base import MotionBase
from lwr4_fri_bridge.motion.common import (check_planned_start, MotionLimits, MotionState,
                                           Setpoint)
from lwr4_fri_bridge.motion.linear_path import (cartesian_step_path, LinearPath,
                                                plan_linear_path, Start)
from lwr4_fri_bridge.motion.planner import Planner, PlanStatus
from lwr4_fri_bridge.robot_types import N_JOINTS
from ruckig import ControlInterface, Synchronization

#: The path parameter runs from 0 to this.
PATH_SCALE = 1.0
#: How far the loop's setpoint may be from the path's start, rad.
START_TOLERANCE_RAD = 1e-6
#: Fastest start the loop's setpoint may have, rad/s.
START_SPEED_TOL = 1e-9


class LinearMotion(MotionBase):
    """
    Play a straight-line (LIN) path of the tool centre point, one FRI cycle at a time.

    The motion protocol of :mod:`lwr4_fri_bridge.motion`; a new motion may not blend from a
    moving LIN (stop it, then start from rest). :attr:`path` is what it plays.

    :param path: the validated path
    :param dt: cycle time, s (1 ms .. 100 ms)
    :param override: speed override, 0.01 .. 1
    :raises ValueError: on a bad cycle time or override
    :raises MotionError: if the path cannot be timed
    """

    def __init__(self, path: LinearPath, dt: float, *, override: float = 1.0) -> None:
        """Prepare to play ``path`` from its start (at rest) and time it."""
        super().__init__(path.limits, dt, override)
        self.path = path
        self._q = list(path.q_start)
        self._v = [0.0] * N_JOINTS
        self._a = [0.0] * N_JOINTS
        self._s = 0.0
        self._samples = path.samples
        self._table_q, self._table_d1, self._table_d2 = path.table_q, path.table_d1, path.table_d2
        self._v_s = path.v_max * PATH_SCALE
        self._a_s = path.a_max * PATH_SCALE
        self._j_s = path.j_max * PATH_SCALE
        self._timing = Planner(1, self.dt, [0.0], [0.0], [0.0], [0.0], [PATH_SCALE])
        # A per-cycle IK result farther than this from the last command is a branch jump.
        self._max_step = 2.0 * max(self.limits.velocity) * self.dt + 1e-9
        self._stopping = False
        self._pending = False
        self._trivial = path.trivial
        if self._trivial:
            return
        self.state = MotionState.MOVING
        self._plan()
        if self._pending:
            raise MotionError(f'LIN cannot be timed: {self._timing.error}')

    def start(self, setpoint: Setpoint) -> None:
        """
        Check that the loop's current setpoint is the path's start, at rest.

        :raises MotionError: the arm moved since the LIN was planned
        """
        check_planned_start(self.path.q_start, setpoint, 'LIN',
                            position_tol=START_TOLERANCE_RAD, speed_tol=START_SPEED_TOL)

    # -- timing -------------------------------------------------------------------------

    def _plan(self) -> PlanStatus:
        x, y = self._override, self._x_aj
        p = self._timing
        status = p.plan(ControlInterface.Position, Synchronization.No, [self._v_s * x],
                        [self._a_s * y * y], [self._j_s * y * y * y], target_q=[PATH_SCALE],
                        adopt=False)
        if status is PlanStatus.OK:
            status = p.adopt_candidate(exact=True)  # no overshoot past either end at all
        if status is PlanStatus.ERROR:
            self.error = p.error
        self._pending = status is not PlanStatus.OK
        return status

    @property
    def duration(self) -> float:
        """Time the path takes at the current override from rest, s (0 for a trivial LIN)."""
        if self._trivial:
            return 0.0
        x = self._override
        probe = Planner(1, self.dt, [0.0], [0.0], [0.0], [0.0], [PATH_SCALE])
        probe.plan(ControlInterface.Position, Synchronization.No, [self._v_s * x],
                   [self._a_s * x * x], [self._j_s * x * x * x], target_q=[PATH_SCALE],
                   adopt=False)
        return probe.candidate_duration

    # -- public state (setpoint, done, override: MotionBase) ----------------------------

    @property
    def path_parameter(self) -> float:
        """Path fraction of the last command, 0 (start) .. 1 (goal)."""
        return self._s / PATH_SCALE

    def set_override(self, override: float) -> None:
        """
        Change the speed override: the rest of the path is re-timed from the current state.

        If the new timing would overshoot the goal (a lower override with less braking
        power near the end), the current timing continues and the change is retried every
        cycle until it fits.

        The speed limit changes at once; after a decrease the acceleration and jerk limits
        follow once the path state fits them and a plan with them does not overshoot the
        goal (the policy of :class:`~lwr4_fri_bridge.motion.base.MotionBase`).

        :param override: 0.01 .. 1
        :raises ValueError: outside that range
        """
        if not self._take_override(override, moving=self.state is MotionState.MOVING):
            return
        if not self._stopping and self.state is MotionState.MOVING:
            self._plan()

    def _fits_override(self) -> bool:
        x, path = self._override, self._timing
        return not (abs(path.v[0]) > self._v_s * x or abs(path.a[0]) > self._a_s * x * x)

    def _replan_tightened(self) -> bool:
        if self._plan() is not PlanStatus.OK:
            self._pending = False
            return False
        return True

    def stop(self) -> None:
        """Stop on the path, time-optimally with the LIN's 100 % path limits."""
        if self.state is MotionState.FINISHED or self._trivial:
            return
        self._stopping = True
        self._pending = False
        self.state = MotionState.STOPPING
        status = self._timing.plan(ControlInterface.Velocity, Synchronization.No,
                                   [self._v_s], [self._a_s], [self._j_s], adopt=False)
        if status is PlanStatus.OK:
            status = self._timing.adopt_candidate(exact=True)
        if status is not PlanStatus.OK:
            # The stop would run past the goal: the planned arrival stops sooner.
            self._stopping = False
            self.state = MotionState.MOVING
            self._plan()

    # -- the cycle ----------------------------------------------------------------------

    def step(self) -> Setpoint:
        """Advance one cycle and return the setpoint to command."""
        if self._trivial:
            return self.setpoint
        if self._tighten_in and not self._pending and not self._stopping:
            self._tighten_tick()
        if self._pending and not self._stopping:
            self._plan()
        path = self._timing
        path.sample()
        s = path.q[0]
        s = PATH_SCALE if s > PATH_SCALE else (0.0 if s < 0.0 else s)
        frac = s / PATH_SCALE
        sd, sdd = path.v[0] / PATH_SCALE, path.a[0] / PATH_SCALE
        q_prev = self._q
        q: list[float] | None = q_prev
        if s != self._s:
            try:
                q = self.path.solve(frac, q_prev)
            except KinematicsError as err:
                q = None
                self.error = f'inverse kinematics failed on the validated path: {err}'
        # Table interpolation: the joint rates (and the position if the IK let us down).
        x = frac * self._samples
        i = min(self._samples - 1, int(x))
        w = x - i
        q_lo, q_hi = self._table_q[i], self._table_q[i + 1]
        d1_lo, d1_hi = self._table_d1[i], self._table_d1[i + 1]
        d2_lo, d2_hi = self._table_d2[i], self._table_d2[i + 1]
        v, a = [0.0] * N_JOINTS, [0.0] * N_JOINTS
        max_step = self._max_step
        for j in range(N_JOINTS):
            if q is not None and abs(q[j] - q_prev[j]) > max_step:
                self.error = 'inverse kinematics jumped on the validated path'
                q = None
            d1 = d1_lo[j] + w * (d1_hi[j] - d1_lo[j])
            v[j] = d1 * sd
            a[j] = (d2_lo[j] + w * (d2_hi[j] - d2_lo[j])) * sd * sd + d1 * sdd
        if q is None:
            q = [q_lo[j] + w * (q_hi[j] - q_lo[j]) for j in range(N_JOINTS)]
        if path.elapsed_done and path.at_rest:
            v, a = [0.0] * N_JOINTS, [0.0] * N_JOINTS
            self.state = MotionState.FINISHED
        self._q, self._v, self._a, self._s = q, v, a, s
        return Setpoint(q, v, a)


def plan_linear(limits: MotionLimits, dt: float, start: Start, goal: Transform, *,
                tool: Transform | None = None, override: float = 1.0) -> LinearMotion:
    """
    Plan a LIN with :func:`~lwr4_fri_bridge.motion.linear_path.plan_linear_path` and play it.

    :param dt: cycle time, s
    :param override: speed override, 0.01 .. 1
    :raises JointLimitError: see :func:`~lwr4_fri_bridge.motion.linear_path.plan_linear_path`
    :raises UnreachableError: see there
    :raises MotionError: see there
    """
    return LinearMotion(plan_linear_path(limits, start, goal, tool=tool), dt, override=override)


def cartesian_step(limits: MotionLimits, dt: float, start: Start,
                   translation_m: Sequence[float] = (0.0, 0.0, 0.0),
                   rotation_rad: Sequence[float] = (0.0, 0.0, 0.0), *, frame: str = 'base',
                   tool: Transform | None = None, speed: float | None = None,
                   angular_speed: float | None = None, override: float = 1.0) -> LinearMotion:
    """
    Return a Cartesian step jog, played: a LIN by a translation and a rotation of the TCP.

    The path is :func:`~lwr4_fri_bridge.motion.linear_path.cartesian_step_path` (the
    arguments and frames are explained there).

    :param dt: cycle time, s
    :param override: speed override, 0.01 .. 1
    :raises ValueError: on malformed arguments
    :raises MotionError: see :meth:`~lwr4_fri_bridge.motion.linear_path.LinearPath.plan`
    :raises KinematicsError: see there
    """
    path = cartesian_step_path(limits, start, translation_m, rotation_rad, frame=frame,
                               tool=tool, speed=speed, angular_speed=angular_speed)
    return LinearMotion(path, dt, override=override)
