# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Elbow-angle intervals in which one solution family of a pose stays within the joint limits.

Every joint of the S-R-S solution is, as a function of the elbow angle psi, either of the
tangent type ``atan2(N(psi), D(psi))`` (A1, E1, A4, A6) or of the cosine type
``+-acos(F(psi))`` (A2, A5), where ``N``, ``D`` and ``F`` are ``fc cos psi + fs sin psi + f1``
(Shimizu et al. 2008, section IV); A3 does not depend on psi. A joint meets its limit ``l``
where ``N cos l - D sin l = 0`` or ``F = cos l``: each one sinusoid equation with at most two
roots. Those roots (and the points where A2 or A5 pass zero) cut the circle into intervals
that are feasible or not as a whole; one evaluation per interval decides. The forms and the
cut points are computed in :mod:`lwr4_fri_bridge.kinematics.elbow_forms` (floats, no numpy).
"""

from __future__ import annotations

import math

from lwr4_fri_bridge.kinematics.elbow_forms import elbow_forms, joint_values, limit_cuts
from lwr4_fri_bridge.kinematics.srs import Family, Geometry
from lwr4_fri_bridge.robot_types import JointLimits

_PI = math.pi


def _flip(x: float) -> float:
    return x - _PI if x > 0.0 else x + _PI


def all_feasible_intervals(g: Geometry,
                           limits: JointLimits) -> dict[Family, list[tuple[float, float]]]:
    """
    Return the feasible psi intervals of all eight families (see :func:`feasible_intervals`).

    :param g: arm triangle of the target
    :param limits: joint limits
    """
    out: dict[Family, list[tuple[float, float]]] = {}
    lo, hi = limits.lower, limits.upper
    for el in (1, -1):
        keys = [Family(sh, el, wr) for sh in (1, -1) for wr in (1, -1)]
        for key in keys:
            out[key] = []
        if not lo[3] <= el * g.t4 <= hi[3]:
            continue
        f = elbow_forms(g, el)
        cuts = sorted(set([-_PI] + limit_cuts(f, limits) + [_PI]))
        for a, b in zip(cuts[:-1], cuts[1:]):
            mid = 0.5 * (a + b)
            t1, t2, t3, t5, t6, t7 = joint_values(f, math.cos(mid), math.sin(mid))
            for sh in (1, -1):
                if sh > 0:
                    s1, s2, s3 = t1, t2, t3
                else:
                    s1, s2, s3 = _flip(t1), -t2, _flip(t3)
                if not (lo[0] <= s1 <= hi[0] and lo[1] <= s2 <= hi[1] and lo[2] <= s3 <= hi[2]):
                    continue
                for wr in (1, -1):
                    if wr > 0:
                        w5, w6, w7 = t5, t6, t7
                    else:
                        w5, w6, w7 = _flip(t5), -t6, _flip(t7)
                    if lo[4] <= w5 <= hi[4] and lo[5] <= w6 <= hi[5] and lo[6] <= w7 <= hi[6]:
                        _append(out[Family(sh, el, wr)], a, b)
    return out


def _append(intervals: list[tuple[float, float]], lo: float, hi: float) -> None:
    """Add [lo, hi] to sorted intervals, merging it with the last one if they touch."""
    if intervals and intervals[-1][1] == lo:
        intervals[-1] = (intervals[-1][0], hi)
    else:
        intervals.append((lo, hi))


def feasible_intervals(g: Geometry, family: Family,
                       limits: JointLimits) -> list[tuple[float, float]]:
    """
    Return the closed psi intervals (within [-pi, pi]) where ``family`` is within limits.

    An interval that wraps around psi = pi comes back as two pieces, ``(x, pi)`` and
    ``(-pi, y)``.

    :param g: arm triangle of the target (:func:`srs.geometry`)
    :param family: the solution family
    :param limits: joint limits
    """
    return all_feasible_intervals(g, limits)[family]


def format_intervals(intervals: list[tuple[float, float]]) -> str:
    """Return intervals as '[-30.0, 45.2] deg, [100.0, 180.0] deg' (or 'none')."""
    if not intervals:
        return 'none'
    return ', '.join(f'[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg'
                     for lo, hi in intervals)
