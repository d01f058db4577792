# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
One Ruckig with its input and two trajectories, planned from the exact state and sampled.

The building block of every motion (internal: import motions from
:mod:`lwr4_fri_bridge.motion`). A plan is calculated into the spare trajectory, checked
against the position range and only then swapped in, so the commanded stream is a continuous
jerk-limited curve through every change: its finite differences can never exceed the limits
(each is an average of the derivative it estimates). A plan that would leave the range (an
overshoot: Ruckig's community edition has no position limits, and its ``position_extrema`` is
unreliable, pantor/ruckig#215) is not adopted and the running trajectory continues.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import enum
import math

from lwr4_fri_bridge.motion.common import Setpoint
from ruckig import (ControlInterface, InputParameter, Result, Ruckig, RuckigError, Synchronization,
                    Trajectory)

#: How far beyond a position limit a planned trajectory may reach, rad: Ruckig's
#: get_first_time_at_position reports positions up to ~1.2e-5 beyond the true extremum.
LIMIT_EPS = 1e-4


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


class Planner:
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
            hi = (upper[i] if q[i] <= upper[i] or not back else q[i]) + LIMIT_EPS
            lo = (lower[i] if q[i] >= lower[i] or not back else q[i]) - LIMIT_EPS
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
