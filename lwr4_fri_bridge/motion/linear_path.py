# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The validated path of a LIN: a straight TCP segment, its orientation slerped (plain data).

Import these names from :mod:`lwr4_fri_bridge.motion` (documented there).
:class:`~lwr4_fri_bridge.motion.linear.LinearMotion` plays a :class:`LinearPath` at the
control rate; the path itself holds no planner and no cycle time, so it pickles as it is and a
LIN planned in one process runs in the control loop's.

Path: ``p(s) = p0 + s (p1 - p0)``, ``R(s) = R0 Rot(u, s theta)`` for ``s`` in [0, 1], where
``Rot(u, theta) = R0^T R1`` (the shortest rotation, which is what quaternion slerp gives). The
elbow angle is held at the start's, or turns to ``elbow_goal`` along a smoothstep in ``s``.

Validation before anything moves: the path is sampled (every 2 mm / 0.3 deg, at least 100
samples) and solved; a sample out of reach, outside the joint range minus the margin, or a
jump between neighbouring samples (a singularity on the path) refuses the LIN with the place
and the reason. From the samples, finite differences bound ``dq/ds``, ``d2q/ds2`` and
``d3q/ds3`` per joint; since ``qdot = q' sdot``, ``qddot = q'' sdot^2 + q' sddot`` and
``q''' = q''' sdot^3 + 3 q'' sdot sddot + q' sdddot``, the path-parameter limits are lowered
until every joint stays within ``LIN_JOINT_FRACTION`` of its velocity, acceleration and
jerk limits. The slow-down is uniform over the path (simple and safe; a path that is slow only
near one point is slow everywhere): :attr:`LinearPath.slowdown` and ``.slowdown_reason``
report it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
import math

from lwr4_fri_bridge.errors import JointLimitError, KinematicsError, MotionError, UnreachableError
from lwr4_fri_bridge.kinematics import (elbow_angle, forward_kinematics, inverse_kinematics,
                                        solution_family)
from lwr4_fri_bridge.kinematics.frames import (Frame12, frame_from_matrix, matrix_from_frame,
                                               normalised_frame, Transform)
from lwr4_fri_bridge.motion.common import check_within, joint_vector, MotionLimits, Setpoint
from lwr4_fri_bridge.motion.transforms import (axis_angle_matrix, make_frame, mat_mul, mat_vec,
                                               matrix_rotvec, rotation, rotvec_matrix,
                                               soft_joint_limits, translation, transpose)
from lwr4_fri_bridge.robot_types import FloatArray, JOINT_NAMES_FRI, JointLimits, N_JOINTS
import numpy as np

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
#: Goal elbow angles :func:`plan_linear_path` tries when holding the elbow is not feasible, rad.
ELBOW_GOAL_STEP = math.radians(10.0)

Start = Setpoint | Sequence[float] | FloatArray
#: Rows of a nested 4x4 transform (the cheapest tool input of the kinematics).
Matrix = tuple[tuple[float, ...], ...]
Table = tuple[tuple[float, ...], ...]


def _local_bound(d: FloatArray) -> FloatArray:
    """Return 1.1 x the largest magnitude of each sample and its two neighbours."""
    m = np.abs(d)
    out = m.copy()
    out[1:] = np.maximum(out[1:], m[:-1])
    out[:-1] = np.maximum(out[:-1], m[1:])
    return 1.1 * out


@dataclass(frozen=True)
class LinearPath:
    """
    A straight-line (LIN) path of the tool centre point, validated (see the module docstring).

    Build it with :meth:`plan` (or :func:`plan_linear_path`, :func:`cartesian_step_path`);
    the fields are the result. Path fraction ``s`` runs from 0 (start) to 1 (goal).

    :param limits: motion limits at 100 % override, with the LIN's speed caps applied
    :param q_start: joint position the path starts from (at rest), rad
    :param tool: 4x4 transform flange -> tool centre point as nested rows, or None (flange)
    :param start: TCP pose at the start in the base frame, metres
    :param goal: TCP pose at the goal in the base frame, metres
    :param elbow: elbow angle psi at the start, rad
    :param elbow_goal: elbow angle at the goal, rad (``elbow`` when the elbow is held)
    :param goal_joints: joint position at the goal, rad
    :param table_q: joint positions at ``s = i / n`` for ``i = 0 .. n`` (empty: trivial path)
    :param table_d1: ``dq/ds`` there, rad
    :param table_d2: ``d2q/ds2`` there, rad
    :param v_max: largest ``ds/dt`` at 100 % override, 1/s
    :param a_max: largest ``d2s/dt2`` at 100 % override, 1/s^2
    :param j_max: largest ``d3s/dt3`` at 100 % override, 1/s^3
    :param slowdown: ``v_max`` as a share of what the Cartesian limits allow (1: none)
    :param slowdown_reason: the joint limit behind the slow-down, ``''`` if none
    """

    limits: MotionLimits
    q_start: tuple[float, ...]
    tool: Matrix | None
    start: Frame12
    goal: Frame12
    elbow: float
    elbow_goal: float
    goal_joints: tuple[float, ...] = ()
    table_q: Table = ()
    table_d1: Table = ()
    table_d2: Table = ()
    v_max: float = 0.0
    a_max: float = 0.0
    j_max: float = 0.0
    slowdown: float = 1.0
    slowdown_reason: str = ''
    #: Length of the segment, m.
    length: float = field(init=False)
    #: Rotation angle from the start to the goal orientation, rad.
    angle: float = field(init=False)
    # Derived geometry: origin, displacement and rotation at the start, slerp axis, IK range.
    _p0: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _dp: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _r0: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _axis: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _ik_limits: JointLimits = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Derive the segment's geometry (origin, displacement, slerp axis) from the poses."""
        p0 = translation(self.start)
        p1 = translation(self.goal)
        dp = (p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2])
        r0 = rotation(self.start)
        rx, ry, rz = matrix_rotvec(mat_mul(transpose(r0), rotation(self.goal)))
        angle = math.sqrt(rx * rx + ry * ry + rz * rz)
        axis = (rx / angle, ry / angle, rz / angle) if angle > 0.0 else (1.0, 0.0, 0.0)
        for name, value in (('_p0', p0), ('_dp', dp), ('_r0', r0), ('_axis', axis),
                            ('angle', angle), ('length', math.hypot(*dp)),
                            ('_ik_limits', soft_joint_limits(self.limits))):
            object.__setattr__(self, name, value)

    # -- planning ----------------------------------------------------------------------

    @classmethod
    def plan(cls, limits: MotionLimits, start: Start, goal: Transform, *,
             tool: Transform | None = None, elbow: float | None = None,
             elbow_goal: float | None = None, linear_speed: float | None = None,
             angular_speed: float | None = None) -> LinearPath:
        """
        Plan and validate a LIN; raise before anything moves if it cannot be done.

        :param limits: motion limits at 100 % override (Cartesian and joint)
        :param start: the state to start from; it must be at rest (stop a running motion
            first and plan from :attr:`StopMotion.final_position`)
        :param goal: 4x4 goal pose of the tool centre point in the base frame, metres
        :param tool: 4x4 transform flange -> tool centre point (None: the flange)
        :param elbow: elbow angle psi to hold, rad (default: the start's)
        :param elbow_goal: elbow angle at the goal, rad: the elbow then turns from ``elbow``
            to it along the path (a smoothstep in the path fraction, so it starts and ends
            at rest) while the TCP stays on the line; None holds ``elbow`` (see
            :func:`plan_linear_path`, which picks one when holding the elbow is not feasible)
        :param linear_speed: cap on the TCP speed, m/s (at 100 % override)
        :param angular_speed: cap on the TCP rotation speed, rad/s (at 100 % override)
        :raises ValueError: on malformed arguments (NaN, wrong shape, not a rigid transform)
        :raises MotionError: if the start moves or the path crosses a singularity
        :raises UnreachableError: if a point of the segment is out of reach
        :raises JointLimitError: if a point of the segment needs a joint outside its range
        """
        if not isinstance(limits, MotionLimits):
            raise ValueError(f'limits must be a MotionLimits, got {limits!r}')
        if linear_speed is not None or angular_speed is not None:
            limits = limits.with_speed(linear_speed=linear_speed, angular_speed=angular_speed)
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
        tool_matrix = (None if tool is None else
                       tuple(tuple(r) for r in matrix_from_frame(normalised_frame(tool, 'tool'))))
        goal_frame = normalised_frame(goal, 'LIN goal')
        start_frame = frame_from_matrix(forward_kinematics(q0, tool_matrix))
        if elbow is not None and not math.isfinite(elbow):
            raise ValueError(f'elbow angle must be finite, got {elbow!r}')
        psi = elbow_angle(q0) if elbow is None else float(elbow)
        if elbow_goal is not None and not math.isfinite(elbow_goal):
            raise ValueError(f'goal elbow angle must be finite, got {elbow_goal!r}')
        path = cls(limits, tuple(q0), tool_matrix, start_frame, goal_frame, psi,
                   psi if elbow_goal is None else float(elbow_goal), goal_joints=tuple(q0))
        if path.trivial:
            return path
        return path._validated()

    @property
    def trivial(self) -> bool:
        """Return True for a LIN to where it starts (nothing to move, nothing validated)."""
        return self.length < 1e-9 and self.angle < 1e-9

    @property
    def samples(self) -> int:
        """Return the number of sample intervals of the tables (0 for a trivial path)."""
        return max(0, len(self.table_q) - 1)

    # -- geometry ----------------------------------------------------------------------

    @property
    def start_pose(self) -> FloatArray:
        """Return the 4x4 TCP pose at the start, metres."""
        return np.array(matrix_from_frame(self.start))

    @property
    def goal_pose(self) -> FloatArray:
        """Return the 4x4 TCP pose at the goal, metres."""
        return np.array(matrix_from_frame(self.goal))

    def frame_at(self, s: float) -> Frame12:
        """Return the TCP pose at path fraction ``s`` (0..1) as 12 floats."""
        p0, dp = self._p0, self._dp
        r = mat_mul(self._r0, axis_angle_matrix(*self._axis, s * self.angle))
        return make_frame(r, (p0[0] + s * dp[0], p0[1] + s * dp[1], p0[2] + s * dp[2]))

    def pose_at(self, s: float) -> FloatArray:
        """
        Return the 4x4 TCP pose the path prescribes at fraction ``s``.

        :param s: path fraction, 0 (start) .. 1 (goal)
        """
        return np.array(matrix_from_frame(self.frame_at(min(1.0, max(0.0, s)))))

    def elbow_at(self, s: float) -> float:
        """Return the elbow angle at path fraction ``s`` (smoothstep from start to goal), rad."""
        if self.elbow_goal == self.elbow:
            return self.elbow
        w = s * s * (3.0 - 2.0 * s)
        return self.elbow + w * (self.elbow_goal - self.elbow)

    def solve(self, s: float, seed: Sequence[float]) -> list[float]:
        """
        Return the joints at path fraction ``s``: the closed-form IK seeded with ``seed``.

        :param s: path fraction, 0 .. 1
        :param seed: joint vector to stay near, rad
        :raises KinematicsError: out of reach or outside the joint range minus the margin
        """
        return inverse_kinematics(matrix_from_frame(self.frame_at(s)), seed, tool=self.tool,
                                  elbow_angle=self.elbow_at(s),
                                  limits=self._ik_limits).tolist()

    # -- validation ---------------------------------------------------------------------

    def _elbow_text(self) -> str:
        if self.elbow_goal == self.elbow:
            return f'with the elbow angle held at {math.degrees(self.elbow):.1f} deg'
        return (f'with the elbow angle turning from {math.degrees(self.elbow):.1f} to '
                f'{math.degrees(self.elbow_goal):.1f} deg')

    def _where(self, s: float) -> str:
        x, y, z = (self._p0[i] + s * self._dp[i] for i in range(3))
        return (f'at {100.0 * s:.1f} % of the path (TCP at {1000.0 * x:.1f}, {1000.0 * y:.1f}, '
                f'{1000.0 * z:.1f} mm)')

    def _explain_jump(self, s: float, seed: Sequence[float]) -> None:
        """Raise JointLimitError if the seed's own branch breaks a limit at ``s``."""
        try:
            inverse_kinematics(matrix_from_frame(self.frame_at(s)), seed, tool=self.tool,
                               elbow_angle=self.elbow_at(s), limits=self._ik_limits,
                               family=solution_family(seed))
        except JointLimitError as err:
            raise JointLimitError(f'LIN refused: joint limit {self._where(s)} '
                                  f'{self._elbow_text()} (only another branch, a jump away, '
                                  f'stays within): {err}',
                                  err.joint, err.excess_rad) from err
        except KinematicsError:
            pass

    def _sample_joints(self) -> list[list[float]]:
        """Solve the path at its samples; raise where it leaves the reach, range or branch."""
        steps = max(self.length / SAMPLE_STEP_M, self.angle / SAMPLE_STEP_RAD)  # inf if far out
        n = min(MAX_SAMPLES, max(MIN_SAMPLES, math.ceil(min(steps, MAX_SAMPLES))))
        q_start = list(self.q_start)
        table = [q_start]
        seed = q_start
        for i in range(n + 1):
            s = i / n
            try:
                q = self.solve(s, seed)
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
        return table

    def _validated(self) -> LinearPath:
        """Return this path with its tables and path limits (raise if it cannot be done)."""
        table = self._sample_joints()
        n = len(table) - 1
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
        # Local bounds at each sample (the largest of it and its neighbours, plus 10 %, for
        # what lies between samples).
        caps = self._path_limits(_local_bound(d1).max(axis=0), _local_bound(d2).max(axis=0),
                                 _local_bound(d3).max(axis=0))
        return replace(self, goal_joints=tuple(table[-1]), table_q=_table(qs),
                       table_d1=_table(d1), table_d2=_table(d2), **caps)

    def _path_limits(self, c1s: FloatArray, c2s: FloatArray,
                     c3s: FloatArray) -> dict[str, float | str]:
        """
        Return the path-fraction limits that keep every joint within its share of its limits.

        :param c1s: per joint, the largest ``|dq/ds|`` along the path (with margin), rad
        :param c2s: the same for ``|d2q/ds2|``
        :param c3s: the same for ``|d3q/ds3|``
        """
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
            for cap in ((0.5 * f * lim.acceleration[i] / c1 if c1 > 0.0 else math.inf),
                        (0.25 * f * lim.jerk[i] / (3.0 * c2 * v_cap) if c2 > 0.0
                         else math.inf)):
                a_cap = min(a_cap, cap)
            if c1 > 0.0:
                j_cap = min(j_cap, 0.5 * f * lim.jerk[i] / c1)
        return {'v_max': v_cap, 'a_max': a_cap, 'j_max': j_cap,
                'slowdown': min(1.0, v_cap / v_s), 'slowdown_reason': reasons.get('v', '')}


def _table(values: FloatArray) -> Table:
    return tuple(tuple(row) for row in values.tolist())


def plan_linear_path(limits: MotionLimits, start: Start, goal: Transform, *,
                     tool: Transform | None = None) -> LinearPath:
    """
    Plan a LIN path, holding the elbow angle if that works, else letting the elbow turn.

    The TCP path is the same either way (the straight segment, slerped orientation); only
    the redundant elbow differs. When the start's elbow angle cannot be held to the goal
    (a joint limit on the way), goal elbow angles are tried in steps of
    :data:`ELBOW_GOAL_STEP`, nearest to the start's first, and the first whole path that
    validates is returned.

    :raises JointLimitError: no goal elbow angle gives a path within the joint limits (the
        message is the one for the held elbow)
    :raises UnreachableError: the segment leaves the reach (no elbow helps)
    :raises MotionError: see :meth:`LinearPath.plan`
    """
    try:
        return LinearPath.plan(limits, start, goal, tool=tool)
    except JointLimitError as held_error:
        q0 = start.q if isinstance(start, Setpoint) else start
        psi0 = elbow_angle(joint_vector(q0, 'start position'))
        steps = int(math.pi / ELBOW_GOAL_STEP)
        candidates = sorted((psi0 + k * ELBOW_GOAL_STEP for k in range(-2 * steps, 2 * steps + 1)
                             if k and abs(psi0 + k * ELBOW_GOAL_STEP) <= math.pi),
                            key=lambda psi: abs(psi - psi0))
        for psi1 in candidates:
            try:
                return LinearPath.plan(limits, start, goal, tool=tool, elbow_goal=psi1)
            except (JointLimitError, MotionError):
                continue
        raise held_error


def cartesian_step_path(limits: MotionLimits, start: Start,
                        translation_m: Sequence[float] = (0.0, 0.0, 0.0),
                        rotation_rad: Sequence[float] = (0.0, 0.0, 0.0), *,
                        frame: str = 'base', tool: Transform | None = None,
                        speed: float | None = None,
                        angular_speed: float | None = None) -> LinearPath:
    """
    Return the path of a Cartesian step jog: a LIN by a translation and a rotation of the TCP.

    In the ``'base'`` frame the translation is along the base axes and the rotation turns
    about the TCP with base axes; in the ``'tool'`` frame both use the TCP's own axes.

    :param limits: motion limits at 100 % override
    :param start: state to start from (at rest)
    :param translation_m: TCP displacement, m
    :param rotation_rad: rotation vector (axis times angle), rad
    :param frame: ``'base'`` or ``'tool'``
    :param tool: 4x4 transform flange -> TCP, or None
    :param speed: TCP speed cap, m/s (at 100 % override)
    :param angular_speed: TCP rotation speed cap, rad/s (at 100 % override)
    :raises ValueError: on malformed arguments
    :raises MotionError: see :meth:`LinearPath.plan`
    :raises KinematicsError: see :meth:`LinearPath.plan`
    """
    if frame not in ('base', 'tool'):
        raise ValueError(f"frame must be 'base' or 'tool', got {frame!r}")
    dp = [float(x) for x in translation_m]
    dr = [float(x) for x in rotation_rad]
    if len(dp) != 3 or len(dr) != 3 or not all(math.isfinite(x) for x in dp + dr):
        raise ValueError(f'step needs 3 finite translation and 3 finite rotation values, '
                         f'got {translation_m!r}, {rotation_rad!r}')
    q0 = start.q if isinstance(start, Setpoint) else start
    tool_m = (None if tool is None
              else np.array(matrix_from_frame(normalised_frame(tool, 'tool'))))
    rows = frame_from_matrix(forward_kinematics(joint_vector(q0, 'start position'), tool_m))
    r, p = rotation(rows), translation(rows)
    d = rotvec_matrix(*dr)
    if frame == 'tool':
        t = mat_vec(r, dp)
        goal = make_frame(mat_mul(r, d), (p[0] + t[0], p[1] + t[1], p[2] + t[2]))
    else:
        goal = make_frame(mat_mul(d, r), (p[0] + dp[0], p[1] + dp[1], p[2] + dp[2]))
    return LinearPath.plan(limits, start, matrix_from_frame(goal), tool=tool_m,
                           linear_speed=speed, angular_speed=angular_speed)


__all__ = ['LinearPath', 'cartesian_step_path', 'plan_linear_path']
