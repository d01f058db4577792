# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
LIN: the tool centre point on a straight segment, its orientation slerped.

Import these names from :mod:`lwr4_fri_bridge.motion` (documented there).

Path: ``p(s) = p0 + s (p1 - p0)``, ``R(s) = R0 Rot(u, s theta)`` for ``s`` in [0, 1], where
``Rot(u, theta) = R0^T R1`` (the shortest rotation, which is what quaternion slerp gives).
Timing: one Ruckig on the path parameter (scaled to [0, ``PATH_SCALE``]) under the Cartesian
limits, re-timed from its current state when the override changes or on a stop, so the TCP
never leaves the segment. Joints: the closed-form inverse kinematics every cycle, seeded with
the last command and with the elbow angle held at the start's.

Validation before anything moves: the path is sampled (every 2 mm / 0.3 deg, at least 100
samples) and solved; a sample out of reach, outside the joint range minus the margin, or a
jump between neighbouring samples (a singularity on the path) refuses the LIN with the place
and the reason. From the samples, finite differences bound ``dq/ds``, ``d2q/ds2`` and
``d3q/ds3`` per joint; since ``qdot = q' sdot``, ``qddot = q'' sdot^2 + q' sddot`` and
``q''' = q''' sdot^3 + 3 q'' sdot sddot + q' sdddot``, the path-parameter limits are scaled
(time-scaled: velocity by k, acceleration by k^2, jerk by k^3, so the timing law keeps its
shape) until every joint stays within ``LIN_JOINT_FRACTION`` of its velocity, acceleration and
jerk limits. The slow-down is uniform over the path (simple and safe; a path that is slow only
near one point is slow everywhere): :attr:`LinearMotion.slowdown` and ``.slowdown_reason``
report it.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from lwr4_fri_bridge.errors import JointLimitError, KinematicsError, MotionError, UnreachableError
from lwr4_fri_bridge.kinematics import (elbow_angle, forward_kinematics, inverse_kinematics,
                                        solution_family)
from lwr4_fri_bridge.kinematics.frames import (frame_from_matrix, matrix_from_frame,
                                               normalised_frame)
from lwr4_fri_bridge.motion.base import MotionBase
from lwr4_fri_bridge.motion.common import (check_within, joint_vector, MotionLimits, MotionState,
                                           Setpoint)
from lwr4_fri_bridge.motion.planner import Planner, PlanStatus
from lwr4_fri_bridge.motion.transforms import (axis_angle_matrix, make_frame, mat_mul, mat_vec,
                                               matrix_rotvec, rotation, rotvec_matrix,
                                               soft_joint_limits, translation, transpose)
from lwr4_fri_bridge.robot_types import FloatArray, JOINT_NAMES_FRI, N_JOINTS
import numpy as np
from ruckig import ControlInterface, Synchronization

#: The path parameter runs from 0 to this.
PATH_SCALE = 1.0
#: Share of each joint limit a LIN may use (room for the estimate of the path derivatives).
LIN_JOINT_FRACTION = 0.9
#: Validation sampling: largest TCP step and rotation step between samples.
SAMPLE_STEP_M = 0.002
SAMPLE_STEP_RAD = math.radians(0.3)
MIN_SAMPLES = 100
MAX_SAMPLES = 5000
#: Largest joint change between neighbouring samples before the path counts as singular.
MAX_SAMPLE_JUMP_RAD = math.radians(10.0)
#: A LIN must start at rest: largest start speed and acceleration accepted.
REST_TOL = 1e-9


def _local_bound(d: FloatArray) -> FloatArray:
    """Return 1.1 x the largest magnitude of each sample and its two neighbours."""
    m = np.abs(d)
    out = m.copy()
    out[1:] = np.maximum(out[1:], m[:-1])
    out[:-1] = np.maximum(out[:-1], m[1:])
    return 1.1 * out


class LinearMotion(MotionBase):
    """
    Straight-line (LIN) motion of the tool centre point, planned and validated up front.

    :param limits: motion limits at 100 % override (Cartesian and joint)
    :param dt: cycle time, s (1 ms .. 100 ms)
    :param start: the state to start from; it must be at rest (stop a running motion first
        and plan from :attr:`StopMotion.final_position`)
    :param goal: 4x4 goal pose of the tool centre point in the base frame, metres
    :param tool: 4x4 transform flange -> tool centre point (None: the flange)
    :param override: speed override, 0.01 .. 1
    :param elbow: elbow angle psi to hold, rad (default: the start's)
    :param elbow_goal: elbow angle at the goal, rad: the elbow then turns from ``elbow`` to
        it along the path (a smoothstep in the path fraction, so it starts and ends at
        rest) while the TCP stays on the line; None holds ``elbow`` (see
        :func:`plan_linear`, which picks one when holding the elbow is not feasible)
    :param linear_speed: cap on the TCP speed, m/s (at 100 % override)
    :param angular_speed: cap on the TCP rotation speed, rad/s (at 100 % override)
    :raises ValueError: on malformed arguments (NaN, wrong shape, not a rigid transform)
    :raises MotionError: if the start moves or the path crosses a singularity
    :raises UnreachableError: if a point of the segment is out of reach
    :raises JointLimitError: if a point of the segment needs a joint outside its range
    """

    def __init__(self, limits: MotionLimits, dt: float,
                 start: Setpoint | Sequence[float] | FloatArray,
                 goal: Sequence[Sequence[float]] | FloatArray, *,
                 tool: Sequence[Sequence[float]] | FloatArray | None = None,
                 override: float = 1.0, elbow: float | None = None,
                 elbow_goal: float | None = None, linear_speed: float | None = None,
                 angular_speed: float | None = None) -> None:
        """Plan and validate the LIN; raise before anything moves if it cannot be done."""
        if not isinstance(limits, MotionLimits):
            raise ValueError(f'limits must be a MotionLimits, got {limits!r}')
        if linear_speed is not None or angular_speed is not None:
            limits = limits.with_speed(linear_speed=linear_speed, angular_speed=angular_speed)
        super().__init__(limits, dt, override)
        if isinstance(start, Setpoint):
            q0 = joint_vector(start.q, 'start position')
            moving = max(abs(x) for x in joint_vector(start.v, 'start velocity')
                         + joint_vector(start.a, 'start acceleration'))
            if moving > REST_TOL:
                raise MotionError('LIN refused: it must start at rest (the command still moves;'
                                  " stop first and plan from the stop's final position)")
        else:
            q0 = joint_vector(start, 'start position')
        check_within(q0, limits.lower, limits.upper, 'LIN start')
        self._tool = (None if tool is None
                      else np.array(matrix_from_frame(normalised_frame(tool, 'tool'))))
        self._tool_list = None if self._tool is None else self._tool.tolist()
        goal_rows = normalised_frame(goal, 'LIN goal')
        start_rows = frame_from_matrix(forward_kinematics(q0, self._tool))
        if elbow is not None and not math.isfinite(elbow):
            raise ValueError(f'elbow angle must be finite, got {elbow!r}')
        self.elbow = elbow_angle(q0) if elbow is None else float(elbow)
        if elbow_goal is not None and not math.isfinite(elbow_goal):
            raise ValueError(f'goal elbow angle must be finite, got {elbow_goal!r}')
        #: Elbow angle at the goal, rad (equal to ``elbow`` when the elbow is held).
        self.elbow_goal = self.elbow if elbow_goal is None else float(elbow_goal)
        self._ik_limits = soft_joint_limits(limits)
        # The segment.
        self._p0 = translation(start_rows)
        p1 = translation(goal_rows)
        self._dp = (p1[0] - self._p0[0], p1[1] - self._p0[1], p1[2] - self._p0[2])
        self._r0 = rotation(start_rows)
        rx, ry, rz = matrix_rotvec(mat_mul(transpose(self._r0), rotation(goal_rows)))
        self.angle = math.sqrt(rx * rx + ry * ry + rz * rz)
        self._axis = (rx / self.angle, ry / self.angle, rz / self.angle) if self.angle > 0.0 \
            else (1.0, 0.0, 0.0)
        self.length = math.sqrt(sum(d * d for d in self._dp))
        self.start_pose = np.array(matrix_from_frame(start_rows))
        self.goal_pose = np.array(matrix_from_frame(goal_rows))
        self._q_start = q0
        self._q = list(q0)
        self._v = [0.0] * N_JOINTS
        self._a = [0.0] * N_JOINTS
        self._s = 0.0
        self.slowdown = 1.0
        self.slowdown_reason = ''
        self._path = Planner(1, self.dt, [0.0], [0.0], [0.0], [0.0], [PATH_SCALE])
        # A per-cycle IK result farther than this from the last command is a branch jump.
        self._max_step = 2.0 * max(limits.velocity) * self.dt + 1e-9
        self._stopping = False
        self._pending = False
        if self.length < 1e-9 and self.angle < 1e-9:
            self._trivial = True
            self.state = MotionState.FINISHED
            self.goal_joints = tuple(q0)
            return
        self._trivial = False
        self._validate()
        self.state = MotionState.MOVING
        self._plan()
        if self._pending:
            raise MotionError(f'LIN cannot be timed: {self._path.error}')

    # -- transfer to the loop process ------------------------------------------------

    def __getstate__(self) -> dict:
        """
        Pickle a planned, not yet started LIN without its Ruckig planner.

        The validation (the expensive part) is kept; the path planner is rebuilt on the
        other side, so a LIN planned in one process can run in the control loop's.

        :raises MotionError: the LIN has already started
        """
        if not self._trivial and (self._s != 0.0 or self._stopping
                                  or self.state is not MotionState.MOVING):
            raise MotionError('only a LIN that has not started can be handed over')
        state = dict(self.__dict__)
        state['_path'] = None
        return state

    def __setstate__(self, state: dict) -> None:
        """Restore a pickled LIN and plan its path timing again (cheap)."""
        self.__dict__.update(state)
        self._path = Planner(1, self.dt, [0.0], [0.0], [0.0], [0.0], [PATH_SCALE])
        if not self._trivial:
            self._plan()

    # -- geometry -----------------------------------------------------------------------

    def _frame_at(self, s: float) -> tuple[float, ...]:
        """Return the TCP pose at path fraction ``s`` (0..1) as 12 floats."""
        p0, dp = self._p0, self._dp
        r = mat_mul(self._r0, axis_angle_matrix(*self._axis, s * self.angle))
        return make_frame(r, (p0[0] + s * dp[0], p0[1] + s * dp[1], p0[2] + s * dp[2]))

    def pose_at(self, s: float) -> FloatArray:
        """
        Return the 4x4 TCP pose the path prescribes at fraction ``s``.

        :param s: path fraction, 0 (start) .. 1 (goal)
        """
        return np.array(matrix_from_frame(self._frame_at(min(1.0, max(0.0, s)))))

    def _elbow_at(self, s: float) -> float:
        """Return the elbow angle at path fraction ``s`` (smoothstep from start to goal)."""
        if self.elbow_goal == self.elbow:
            return self.elbow
        w = s * s * (3.0 - 2.0 * s)
        return self.elbow + w * (self.elbow_goal - self.elbow)

    def _elbow_text(self) -> str:
        if self.elbow_goal == self.elbow:
            return f'with the elbow angle held at {math.degrees(self.elbow):.1f} deg'
        return (f'with the elbow angle turning from {math.degrees(self.elbow):.1f} to '
                f'{math.degrees(self.elbow_goal):.1f} deg')

    def _solve(self, s: float, seed: Sequence[float]) -> list[float]:
        q = inverse_kinematics(matrix_from_frame(self._frame_at(s)), seed,
                               tool=self._tool_list, elbow_angle=self._elbow_at(s),
                               limits=self._ik_limits)
        return q.tolist()

    def _where(self, s: float) -> str:
        x, y, z = (self._p0[i] + s * self._dp[i] for i in range(3))
        return (f'at {100.0 * s:.1f} % of the path (TCP at {1000.0 * x:.1f}, {1000.0 * y:.1f}, '
                f'{1000.0 * z:.1f} mm)')

    # -- validation ---------------------------------------------------------------------

    def _explain_jump(self, s: float, seed: Sequence[float]) -> None:
        """Raise JointLimitError if the seed's own branch breaks a limit at ``s``."""
        try:
            inverse_kinematics(matrix_from_frame(self._frame_at(s)), seed,
                               tool=self._tool_list, elbow_angle=self._elbow_at(s),
                               limits=self._ik_limits, family=solution_family(seed))
        except JointLimitError as err:
            raise JointLimitError(f'LIN refused: joint limit {self._where(s)} '
                                  f'{self._elbow_text()} (only another branch, a jump away, '
                                  f'stays within): {err}',
                                  err.joint, err.excess_rad) from err
        except KinematicsError:
            pass

    def _validate(self) -> None:
        n = int(math.ceil(max(self.length / SAMPLE_STEP_M, self.angle / SAMPLE_STEP_RAD)))
        n = min(MAX_SAMPLES, max(MIN_SAMPLES, n))
        self._samples = n
        table = [self._q_start]
        seed = self._q_start
        for i in range(n + 1):
            s = i / n
            try:
                q = self._solve(s, seed)
            except UnreachableError as err:
                raise UnreachableError(f'LIN refused: the segment leaves the reach '
                                       f'{self._where(s)}: {err}', err.distance_m) from err
            except JointLimitError as err:
                raise JointLimitError(f'LIN refused: joint limit {self._where(s)} '
                                      f'{self._elbow_text()}: {err}', err.joint,
                                      err.excess_rad) from err
            except KinematicsError as err:
                raise KinematicsError(f'LIN refused {self._where(s)}: {err}') from err
            jump = max(abs(a - b) for a, b in zip(q, seed))
            limit = 1e-6 if i == 0 else MAX_SAMPLE_JUMP_RAD
            if jump > limit:
                self._explain_jump(s, seed)
                j = max(range(N_JOINTS), key=lambda k: abs(q[k] - seed[k]))
                what = ('the start pose solves to other joints than the current ones (a '
                        'singular start)' if i == 0 else 'the path passes a singularity')
                raise MotionError(f'LIN refused: {what} {self._where(s)}: joint '
                                  f'{JOINT_NAMES_FRI[j]} would turn '
                                  f'{math.degrees(abs(q[j] - seed[j])):.1f} deg within one '
                                  f'sample step')
            if i > 0:
                table.append(q)
            seed = q
        self.goal_joints = tuple(table[-1])
        qs = np.array(table)                       # (n + 1, 7) at s = i / n
        h = 1.0 / n
        # Central differences (second order); the ends take the nearest interior value
        # (one-sided differences of the third derivative are far too noisy there).
        d1 = np.empty_like(qs)
        d2 = np.empty_like(qs)
        d3 = np.empty_like(qs)
        d1[1:-1] = (qs[2:] - qs[:-2]) / (2.0 * h)
        d1[0], d1[-1] = (qs[1] - qs[0]) / h, (qs[-1] - qs[-2]) / h
        d2[1:-1] = (qs[2:] - 2.0 * qs[1:-1] + qs[:-2]) / (h * h)
        d2[0], d2[-1] = d2[1], d2[-2]
        d3[2:-2] = (qs[4:] - 2.0 * qs[3:-1] + 2.0 * qs[1:-3] - qs[:-4]) / (2.0 * h ** 3)
        d3[:2], d3[-2:] = d3[2], d3[-3]
        self._table_q = qs.tolist()
        self._table_d1 = d1.tolist()
        self._table_d2 = d2.tolist()
        # Local bounds at each sample (the largest of it and its neighbours, plus 10 %, for
        # what lies between samples).
        b1, b2, b3 = _local_bound(d1), _local_bound(d2), _local_bound(d3)
        lim = self.limits
        v_s, a_s, j_s = math.inf, math.inf, math.inf
        if self.length > 0.0:
            v_s = lim.linear_velocity / self.length
            a_s = lim.linear_acceleration / self.length
            j_s = lim.linear_jerk / self.length
        if self.angle > 0.0:
            v_s = min(v_s, lim.angular_velocity / self.angle)
            a_s = min(a_s, lim.angular_acceleration / self.angle)
            j_s = min(j_s, lim.angular_jerk / self.angle)
        # Fit the path limits to the joints. Each joint's budget is shared out, each term
        # bounded by its own largest value along the path:
        #   speed         |q'| v <= f V
        #   acceleration  |q''| v^2 <= f A / 2,  |q'| a <= f A / 2
        #   jerk          |q'''| v^3 <= f J / 4,  3 |q''| v a <= f J / 4,  |q'| j <= f J / 2
        # (the uniform alternative, scaling v, a, j by k, k^2, k^3 until the sums fit, lets a
        # tight jerk slow the whole path down; this keeps the speed when it can).
        f = LIN_JOINT_FRACTION
        v_cap, a_cap, j_cap = v_s, a_s, j_s
        reasons = {}
        c1s, c2s, c3s = b1.max(axis=0), b2.max(axis=0), b3.max(axis=0)
        for i in range(N_JOINTS):
            c1, c2, c3 = float(c1s[i]), float(c2s[i]), float(c3s[i])
            name = JOINT_NAMES_FRI[i]
            for cap, what in ((f * lim.velocity[i] / c1 if c1 > 0.0 else math.inf, 'speed'),
                              (math.sqrt(0.5 * f * lim.acceleration[i] / c2) if c2 > 0.0
                               else math.inf, 'acceleration'),
                              ((0.25 * f * lim.jerk[i] / c3) ** (1.0 / 3.0) if c3 > 0.0
                               else math.inf, 'jerk')):
                if cap < v_cap:
                    v_cap, reasons['v'] = cap, f'joint {name} {what}'
        for i in range(N_JOINTS):
            c1, c2 = float(c1s[i]), float(c2s[i])
            name = JOINT_NAMES_FRI[i]
            for cap in ((0.5 * f * lim.acceleration[i] / c1 if c1 > 0.0 else math.inf),
                        (0.25 * f * lim.jerk[i] / (3.0 * c2 * v_cap) if c2 > 0.0
                         else math.inf)):
                a_cap = min(a_cap, cap)
            if c1 > 0.0:
                j_cap = min(j_cap, 0.5 * f * lim.jerk[i] / c1)
        self.slowdown = min(1.0, v_cap / v_s)
        self.slowdown_reason = reasons.get('v', '')
        self._v_s = v_cap * PATH_SCALE
        self._a_s = a_cap * PATH_SCALE
        self._j_s = j_cap * PATH_SCALE

    # -- timing -------------------------------------------------------------------------

    def _plan(self) -> PlanStatus:
        x, y = self._override, self._x_aj
        p = self._path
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
        x, path = self._override, self._path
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
        status = self._path.plan(ControlInterface.Velocity, Synchronization.No, [self._v_s],
                                 [self._a_s], [self._j_s], adopt=False)
        if status is PlanStatus.OK:
            status = self._path.adopt_candidate(exact=True)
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
        path = self._path
        path.sample()
        s = path.q[0]
        s = PATH_SCALE if s > PATH_SCALE else (0.0 if s < 0.0 else s)
        frac = s / PATH_SCALE
        sd, sdd = path.v[0] / PATH_SCALE, path.a[0] / PATH_SCALE
        q_prev = self._q
        q: list[float] | None = q_prev
        if s != self._s:
            try:
                q = self._solve(frac, q_prev)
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


def cartesian_step(limits: MotionLimits, dt: float,
                   start: Setpoint | Sequence[float] | FloatArray,
                   translation_m: Sequence[float] = (0.0, 0.0, 0.0),
                   rotation_rad: Sequence[float] = (0.0, 0.0, 0.0), *, frame: str = 'base',
                   tool: Sequence[Sequence[float]] | FloatArray | None = None,
                   speed: float | None = None, angular_speed: float | None = None,
                   override: float = 1.0) -> LinearMotion:
    """
    Return a Cartesian step jog: a LIN by a translation and a rotation of the TCP.

    In the ``'base'`` frame the translation is along the base axes and the rotation turns
    about the TCP with base axes; in the ``'tool'`` frame both use the TCP's own axes.

    :param limits: motion limits at 100 % override
    :param dt: cycle time, s
    :param start: state to start from (at rest)
    :param translation_m: TCP displacement, m
    :param rotation_rad: rotation vector (axis times angle), rad
    :param frame: ``'base'`` or ``'tool'``
    :param tool: 4x4 transform flange -> TCP, or None
    :param speed: TCP speed cap, m/s (at 100 % override)
    :param angular_speed: TCP rotation speed cap, rad/s (at 100 % override)
    :param override: speed override, 0.01 .. 1
    :raises ValueError: on malformed arguments
    :raises MotionError: see :class:`LinearMotion`
    :raises KinematicsError: see :class:`LinearMotion`
    """
    if frame not in ('base', 'tool'):
        raise ValueError(f"frame must be 'base' or 'tool', got {frame!r}")
    dp = [float(x) for x in translation_m]
    dr = [float(x) for x in rotation_rad]
    if len(dp) != 3 or len(dr) != 3 or not all(math.isfinite(x) for x in dp + dr):
        raise ValueError(f'step needs 3 finite translation and 3 finite rotation values, '
                         f'got {translation_m!r}, {rotation_rad!r}')
    q0 = start.q if isinstance(start, Setpoint) else start
    tool_m = None if tool is None else np.array(matrix_from_frame(normalised_frame(tool, 'tool')))
    rows = frame_from_matrix(forward_kinematics(joint_vector(q0, 'start position'), tool_m))
    r, p = rotation(rows), translation(rows)
    d = rotvec_matrix(*dr)
    if frame == 'tool':
        t = mat_vec(r, dp)
        goal = make_frame(mat_mul(r, d), (p[0] + t[0], p[1] + t[1], p[2] + t[2]))
    else:
        goal = make_frame(mat_mul(d, r), (p[0] + dp[0], p[1] + dp[1], p[2] + dp[2]))
    return LinearMotion(limits, dt, start, matrix_from_frame(goal), tool=tool_m,
                        override=override, linear_speed=speed, angular_speed=angular_speed)


#: Goal elbow angles :func:`plan_linear` tries when holding the elbow is not feasible, rad.
ELBOW_GOAL_STEP = math.radians(10.0)


def plan_linear(limits: MotionLimits, dt: float,
                start: Setpoint | Sequence[float] | FloatArray,
                goal: Sequence[Sequence[float]] | FloatArray, *,
                tool: Sequence[Sequence[float]] | FloatArray | None = None,
                override: float = 1.0) -> LinearMotion:
    """
    Plan a LIN, holding the elbow angle if that works, else letting the elbow turn.

    The TCP path is the same either way (the straight segment, slerped orientation); only
    the redundant elbow differs. When the start's elbow angle cannot be held to the goal
    (a joint limit on the way), goal elbow angles are tried in steps of
    :data:`ELBOW_GOAL_STEP`, nearest to the start's first, and the first whole path that
    validates is returned.

    :raises JointLimitError: no goal elbow angle gives a path within the joint limits (the
        message is the one for the held elbow)
    :raises UnreachableError: the segment leaves the reach (no elbow helps)
    :raises MotionError: see :class:`LinearMotion`
    """
    try:
        return LinearMotion(limits, dt, start, goal, tool=tool, override=override)
    except JointLimitError as held_error:
        q0 = start.q if isinstance(start, Setpoint) else start
        psi0 = elbow_angle(joint_vector(q0, 'start position'))
        steps = int(math.pi / ELBOW_GOAL_STEP)
        candidates = sorted((psi0 + k * ELBOW_GOAL_STEP for k in range(-2 * steps, 2 * steps + 1)
                             if k and abs(psi0 + k * ELBOW_GOAL_STEP) <= math.pi),
                            key=lambda psi: abs(psi - psi0))
        for psi1 in candidates:
            try:
                return LinearMotion(limits, dt, start, goal, tool=tool, override=override,
                                    elbow_goal=psi1)
            except (JointLimitError, MotionError):
                continue
        raise held_error
