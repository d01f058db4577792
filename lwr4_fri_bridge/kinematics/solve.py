# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Inverse kinematics of the LWR4+: pick the best closed-form branch for a pose and a seed.

The branches and the elbow angle psi are defined in :mod:`lwr4_fri_bridge.kinematics.srs`. The
redundancy is fixed in one of three ways:

- neither ``elbow_angle`` nor ``e1`` (the default): the solution nearest to the seed over
  every elbow angle and every family within the limits
  (:mod:`lwr4_fri_bridge.kinematics.nearest`, which documents the metric and the weights);
- ``elbow_angle=psi``: exactly that psi; if no family is within the limits there,
  :class:`JointLimitError` names the worst joint and lists the psi intervals that work;
- ``e1=value``: E1 held at ``value`` (the thesis's 6-axis mode is ``e1=0.0``); the psi that
  give it are solved in closed form (at most two, each with both elbow and wrist signs).

With ``elbow_angle`` or ``e1`` the result is, among the branches at those psi within the
joint limits, the one nearest to the seed in the same weighted distance
``sum(w_i (q_i - seed_i)^2)`` (default weights ``DEFAULT_WEIGHTS``: moving A1 costs most).
``family=`` restricts every mode to one family.

The single-call path runs on Python floats (no numpy until the result) because the control
loop calls it every 1 ms; when the compiled kernel is built, the default and the elbow-angle
modes run there (:mod:`lwr4_fri_bridge.kinematics.fast`), with :func:`solve_reference` (the
Python implementation) as the reference and the fallback.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from lwr4_fri_bridge.errors import JointLimitError
from lwr4_fri_bridge.kinematics.chain import joint_floats
from lwr4_fri_bridge.kinematics.checks import (a3_limit_message, check_redundancy_args,
                                               check_weights, describe_excess, limit_excess,
                                               no_e1_message, within)
from lwr4_fri_bridge.kinematics.elbow_intervals import all_feasible_intervals, format_intervals
from lwr4_fri_bridge.kinematics.fast import solve_fast
from lwr4_fri_bridge.kinematics.nearest import nearest_solution
from lwr4_fri_bridge.kinematics.srs import (branch_angles, e1_elbow_angles, FAMILIES, Family,
                                            Geometry, geometry, seed_elbow_angle, Solution,
                                            solve_branch, target_rows, wrap_angle)
from lwr4_fri_bridge.robot_types import FloatArray, JointLimits, LWR4_LIMITS
import numpy as np

_INF = math.inf
Pose = Sequence[Sequence[float]] | FloatArray
Best = tuple[float, tuple[float, ...], Family, float]  # cost, q, family, psi


def _best_at_psi(g: Geometry, psi: float, seed: tuple[float, ...], w: tuple[float, ...],
                 limits: JointLimits, family: Family | None, best_cost: float = _INF,
                 e1: float | None = None) -> Best | None:
    """
    Return the cheapest in-limit branch at one psi (cost below ``best_cost``), or None.

    With ``e1`` only the shoulder branch whose E1 is near ``e1`` counts (the other one has
    E1 + pi). Without ``e1`` it is mirrored in ``kinematics/csrc/srs.c`` (ik_best_at_psi):
    change both.
    """
    lo, hi = limits.lower, limits.upper
    cpsi, spsi = math.cos(psi), math.sin(psi)
    s0, s1, s2, s3, s4, s5, s6 = seed
    w0, w1, w2, w3, w4, w5, w6 = w
    if family is not None:
        elbows: tuple[int, ...] = (family.elbow,)
    else:
        elbows = (1, -1) if math.copysign(1.0, s3) > 0.0 else (-1, 1)
    best: Best | None = None
    for el in elbows:
        t4 = el * g.t4
        cost4 = w3 * (t4 - s3) ** 2
        # Prune: this elbow cannot beat the best found so far.
        if cost4 >= best_cost or not lo[3] <= t4 <= hi[3]:
            continue
        t1, t2, t3, _, t5, t6, t7 = solve_branch(g, cpsi, spsi, el, s0, s4, e1)
        # Shoulder branches: as solved (A2 >= 0) and flipped (A1 + pi, -A2, E1 + pi).
        f1 = t1 - math.pi if t1 > 0.0 else t1 + math.pi
        f3 = t3 - math.pi if t3 > 0.0 else t3 + math.pi
        sh_cost, sh = _INF, 0
        if (family is None or family.shoulder > 0) and (
                e1 is None or abs(wrap_angle(t3 - e1)) < 1.0):
            if lo[0] <= t1 <= hi[0] and lo[1] <= t2 <= hi[1] and lo[2] <= t3 <= hi[2]:
                sh_cost, sh = w0 * (t1 - s0) ** 2 + w1 * (t2 - s1) ** 2 + w2 * (t3 - s2) ** 2, 1
        if (family is None or family.shoulder < 0) and (
                e1 is None or abs(wrap_angle(f3 - e1)) < 1.0):
            if lo[0] <= f1 <= hi[0] and lo[1] <= -t2 <= hi[1] and lo[2] <= f3 <= hi[2]:
                c = w0 * (f1 - s0) ** 2 + w1 * (t2 + s1) ** 2 + w2 * (f3 - s2) ** 2
                if c < sh_cost:
                    sh_cost, sh = c, -1
        if sh == 0:
            continue
        f5 = t5 - math.pi if t5 > 0.0 else t5 + math.pi
        f7 = t7 - math.pi if t7 > 0.0 else t7 + math.pi
        wr_cost, wr = _INF, 0
        if family is None or family.wrist > 0:
            if lo[4] <= t5 <= hi[4] and lo[5] <= t6 <= hi[5] and lo[6] <= t7 <= hi[6]:
                wr_cost, wr = w4 * (t5 - s4) ** 2 + w5 * (t6 - s5) ** 2 + w6 * (t7 - s6) ** 2, 1
        if family is None or family.wrist < 0:
            if lo[4] <= f5 <= hi[4] and lo[5] <= -t6 <= hi[5] and lo[6] <= f7 <= hi[6]:
                c = w4 * (f5 - s4) ** 2 + w5 * (t6 + s5) ** 2 + w6 * (f7 - s6) ** 2
                if c < wr_cost:
                    wr_cost, wr = c, -1
        if wr == 0:
            continue
        cost = cost4 + sh_cost + wr_cost
        if cost < best_cost:
            q = ((t1, t2, t3) if sh > 0 else (f1, -t2, f3)) + (t4,) + (
                (t5, t6, t7) if wr > 0 else (f5, -t6, f7))
            best_cost, best = cost, (cost, q, Family(sh, el, wr), psi)
    return best


def _limit_error(g: Geometry, psis: Sequence[float], seed: tuple[float, ...],
                 limits: JointLimits, family: Family | None, what: str,
                 e1: float | None = None) -> JointLimitError:
    """Build the JointLimitError for a pose that has no in-limit branch."""
    a3 = a3_limit_message(g, limits)
    if a3 is not None:
        excess = g.t4 - min(limits.upper[3], -limits.lower[3])
        return JointLimitError(f'no solution within the joint limits: {a3}', 3, excess)
    fams = FAMILIES if family is None else (family,)
    # The branch that misses the limits by the least angle.
    least: tuple[float, int, str] | None = None
    for psi in psis:
        for fam in fams:
            q = branch_angles(g, psi, fam, seed[0], seed[4], e1)
            if e1 is not None and abs(wrap_angle(q[2] - e1)) > 0.5 * math.pi:
                continue  # the other shoulder branch, with E1 + pi
            joint, excess = limit_excess(q, limits)
            if least is None or excess < least[0]:
                least = (excess, joint, describe_excess(q, fam, limits))
    table = all_feasible_intervals(g, limits)
    intervals = [iv for fam in fams for iv in table[fam]]
    excess, joint, text = least if least else (0.0, -1, 'no branch')
    msg = (f'no solution within the joint limits {what}: closest is {text}; elbow angles '
           f'that work for this pose: {format_intervals(_merge(intervals))}')
    return JointLimitError(msg, joint, excess)


def _merge(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Return the union of psi intervals, sorted."""
    out: list[tuple[float, float]] = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1]:
            out[-1] = (out[-1][0], max(hi, out[-1][1]))
        else:
            out.append((lo, hi))
    return out


def solve(pose: Pose, q_seed: Sequence[float] | FloatArray, *,
          tool: Pose | None = None, elbow_angle: float | None = None, e1: float | None = None,
          family: Family | None = None, weights: Sequence[float] | None = None,
          limits: JointLimits = LWR4_LIMITS) -> Best:
    """
    Return (cost, q, family, psi) of the best branch; see :func:`best_solution`.

    The compiled kernel answers when it can, :func:`solve_reference` otherwise (same
    results, same errors; arguments and errors as there).
    """
    fast = solve_fast(pose, q_seed, tool, elbow_angle, e1, family, weights, limits)
    if fast is not None:
        return fast[0], fast[1], Family(fast[2], fast[3], fast[4]), fast[5]
    return solve_reference(pose, q_seed, tool=tool, elbow_angle=elbow_angle, e1=e1,
                           family=family, weights=weights, limits=limits)


def solve_reference(pose: Pose, q_seed: Sequence[float] | FloatArray, *,
                    tool: Pose | None = None, elbow_angle: float | None = None,
                    e1: float | None = None, family: Family | None = None,
                    weights: Sequence[float] | None = None,
                    limits: JointLimits = LWR4_LIMITS) -> Best:
    """
    Return (cost, q, family, psi) of the best branch, in Python (the reference).

    :param pose: 4x4 pose of the tool in the base frame
    :param q_seed: seed joint vector, rad
    :param tool: 4x4 transform flange -> tool, or None
    :param elbow_angle: psi to hold, rad
    :param e1: E1 to hold, rad
    :param family: only this family
    :param weights: joint distance weights
    :param limits: joint limits
    :raises UnreachableError: if the pose is out of reach
    :raises JointLimitError: if no branch is within the limits
    :raises KinematicsError: if no elbow angle gives ``e1``
    """
    rows = target_rows(pose, tool)
    seed = joint_floats(q_seed)
    if elbow_angle is not None or e1 is not None:
        check_redundancy_args(elbow_angle, e1)
    w = check_weights(weights)
    g = geometry(rows)
    if e1 is not None:
        psis = e1_elbow_angles(g, e1)
        if psis is None:  # every psi gives that E1: keep the seed's
            psis = [seed_elbow_angle(g, seed)]
        if not psis:
            raise no_e1_message(e1)
        best: Best | None = None
        for psi in psis:
            found = _best_at_psi(g, psi, seed, w, limits, family,
                                 best[0] if best else _INF, e1)
            if found is not None:
                best = found
        if best is None:
            raise _limit_error(g, psis, seed, limits, family,
                               f'with E1 = {math.degrees(e1):.1f} deg', e1)
        return best
    if elbow_angle is None:
        best = nearest_solution(g, seed, w, limits, family)
        if best is None:
            raise _limit_error(g, [seed_elbow_angle(g, seed)], seed, limits, family,
                               'at any elbow angle')
        return best
    psi = wrap_angle(elbow_angle)
    best = _best_at_psi(g, psi, seed, w, limits, family)
    if best is None:
        raise _limit_error(g, [psi], seed, limits, family,
                           f'at elbow angle {math.degrees(psi):.1f} deg')
    return best


def inverse_kinematics(pose: Pose, q_seed: Sequence[float] | FloatArray, *,
                       tool: Pose | None = None, elbow_angle: float | None = None,
                       e1: float | None = None, family: Family | None = None,
                       weights: Sequence[float] | None = None,
                       limits: JointLimits = LWR4_LIMITS) -> FloatArray:
    """
    Return the joint vector for ``pose`` nearest to ``q_seed`` within the joint limits.

    The redundancy is fixed by ``elbow_angle`` (psi, see :mod:`lwr4_fri_bridge.kinematics.srs`), by
    ``e1`` (E1 held, the thesis's mode is ``e1=0.0``), or, when neither is given, by nearness:
    the solution nearest to ``q_seed`` over every elbow angle and family
    (:mod:`lwr4_fri_bridge.kinematics.nearest`).

    :param pose: 4x4 pose of the tool (flange if ``tool`` is None) in the base frame, metres
    :param q_seed: seed joint vector, FRI order, rad (usually the current position)
    :param tool: 4x4 transform flange -> tool centre point, or None for the flange
    :param elbow_angle: elbow angle psi to hold, rad
    :param e1: value of E1 to hold, rad
    :param family: only this :class:`Family` (signs of A2, A3, A5), or None for any
    :param weights: seven weights of the distance to the seed (default ``DEFAULT_WEIGHTS``)
    :param limits: joint limits to respect (default the LWR4+ datasheet limits)
    :return: joint vector (7,), FRI order, rad, within ``limits``
    :raises UnreachableError: if the pose is out of reach (``distance_m`` says how far)
    :raises JointLimitError: if no branch is within the limits (``joint``, ``excess_rad``)
    :raises KinematicsError: if no elbow angle gives ``e1``
    :raises ValueError: on malformed arguments
    """
    return np.array(solve(pose, q_seed, tool=tool, elbow_angle=elbow_angle, e1=e1,
                          family=family, weights=weights, limits=limits)[1])


def best_solution(pose: Pose, q_seed: Sequence[float] | FloatArray, *,
                  tool: Pose | None = None, elbow_angle: float | None = None,
                  e1: float | None = None, family: Family | None = None,
                  weights: Sequence[float] | None = None,
                  limits: JointLimits = LWR4_LIMITS) -> Solution:
    """
    Return :func:`inverse_kinematics`'s answer as a :class:`Solution` with family and psi.

    :param pose: 4x4 pose of the tool in the base frame, metres
    :param q_seed: seed joint vector, rad
    :param tool: 4x4 transform flange -> tool, or None
    :param elbow_angle: elbow angle psi to hold, rad
    :param e1: value of E1 to hold, rad
    :param family: only this family, or None
    :param weights: joint distance weights
    :param limits: joint limits
    :raises UnreachableError: if the pose is out of reach
    :raises JointLimitError: if no branch is within the limits
    :raises KinematicsError: if no elbow angle gives ``e1``
    """
    _, q, fam, psi = solve(pose, q_seed, tool=tool, elbow_angle=elbow_angle, e1=e1,
                           family=family, weights=weights, limits=limits)
    return Solution(np.array(q), fam, psi, True)


def all_solutions(pose: Pose, *, tool: Pose | None = None, elbow_angle: float | None = None,
                  e1: float | None = None,
                  limits: JointLimits = LWR4_LIMITS) -> list[Solution]:
    """
    Return every branch for ``pose`` at one value of the redundancy, in and out of limits.

    With ``elbow_angle`` (default 0.0, the elbow up in the vertical plane, when neither is
    given) the eight families at that psi; with ``e1`` the branches at each psi that gives E1
    = ``e1``: for each psi both elbow signs, both wrist signs and the shoulder sign that has
    E1 = ``e1`` (not ``e1 + pi``), so up to eight. ``e1=0.0`` gives the thesis's solution set.
    If every psi gives ``e1`` (wrist centre on the A1 axis) psi = 0 is used. Branches are
    listed in :data:`FAMILIES` order per psi.

    :param pose: 4x4 pose of the tool (or flange) in the base frame, metres
    :param tool: 4x4 transform flange -> tool, or None
    :param elbow_angle: elbow angle psi, rad
    :param e1: value of E1, rad
    :param limits: joint limits for the ``within_limits`` flags
    :return: list of :class:`Solution` (empty if no psi gives ``e1``)
    :raises UnreachableError: if the pose is out of reach
    :raises ValueError: on malformed arguments
    """
    check_redundancy_args(elbow_angle, e1)
    g = geometry(target_rows(pose, tool))
    out: list[Solution] = []
    if e1 is None:
        psi = wrap_angle(0.0 if elbow_angle is None else elbow_angle)
        for fam in FAMILIES:
            q = branch_angles(g, psi, fam)
            out.append(Solution(np.array(q), fam, psi, within(q, limits)))
        return out
    psis = e1_elbow_angles(g, e1)
    for psi in [0.0] if psis is None else psis:
        for fam in FAMILIES:
            q = branch_angles(g, psi, fam, e1=e1)
            if abs(wrap_angle(q[2] - e1)) < 0.5 * math.pi:
                out.append(Solution(np.array(q), fam, psi, within(q, limits)))
    return out
