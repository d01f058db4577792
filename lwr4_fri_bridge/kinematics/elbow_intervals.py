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
that are feasible or not as a whole; one evaluation per interval decides.
"""

from __future__ import annotations

import math

from lwr4_fri_bridge.kinematics.chain import D_SE
from lwr4_fri_bridge.kinematics.srs import Family, Geometry, wrap_angle
from lwr4_fri_bridge.kinematics.vectorized import (branch_arrays, flip_shoulder, flip_wrist,
                                                   geometry_of, wrap)
from lwr4_fri_bridge.robot_types import FloatArray, JointLimits
import numpy as np

_PI = math.pi
#: How far inside a feasible interval the nearest feasible elbow angle is taken, rad.
INWARD_STEP = 1e-7

Coeffs = FloatArray  # (3, 3): rows are the cos psi, sin psi and constant parts of a vector


def _columns(g: Geometry, el: int) -> tuple[Coeffs, Coeffs, Coeffs, Coeffs, Coeffs]:
    """Return x3, y3, z3, x4, z4 as linear forms in (cos psi, sin psi, 1)."""
    u, n, b = np.array(g.u), np.array(g.n), np.array(g.b)
    zero = np.zeros(3)
    x3 = (el / D_SE) * np.array((-g.a * n, -g.a * b, g.r * u))
    y3 = -np.array((g.r * n, g.r * b, g.a * u)) / D_SE
    z3 = el * np.array((-b, n, zero))
    c4, s4 = g.c4, el * g.s4
    return x3, y3, z3, c4 * x3 + s4 * y3, s4 * x3 - c4 * y3


def _roots(triples: FloatArray) -> FloatArray:
    """Return every psi in (-pi, pi] with ``t0 cos psi + t1 sin psi + t2 = 0`` for rows t."""
    norm = np.hypot(triples[:, 0], triples[:, 1])
    with np.errstate(divide='ignore', invalid='ignore'):
        x = -triples[:, 2] / norm
    keep = (norm > 1e-14) & (np.abs(x) <= 1.0)
    centre = np.arctan2(triples[keep, 1], triples[keep, 0])
    half = np.arccos(x[keep])
    return np.concatenate((centre - half, centre + half))


def boundary_angles(g: Geometry, elbow: int, limits: JointLimits) -> FloatArray:
    """
    Return every psi at which a joint of a family with this elbow sign meets a limit.

    The roots do not depend on the shoulder and wrist signs (they only flip the sign of both
    sides of each equation), so one set serves four families. The points where A2 or A5 pass
    zero (singular, A1 or A4 jump by pi there) are included.

    :param g: arm triangle of the target
    :param elbow: elbow sign, +1 or -1
    :param limits: joint limits
    """
    x3, y3, z3, x4, z4 = _columns(g, elbow)
    rows = g.target
    x7 = np.array((rows[0], rows[4], rows[8]))
    y7 = np.array((rows[1], rows[5], rows[9]))
    z7 = np.array((rows[2], rows[6], rows[10]))
    tangent = {0: (y3[:, 1], y3[:, 0]), 2: (-z3[:, 2], x3[:, 2]),
               4: (z3 @ z7, x4 @ z7), 6: (-(z4 @ y7), z4 @ x7)}
    cosine = {1: -y3[:, 2], 5: z4 @ z7}
    triples = []
    for joint, (num, den) in tangent.items():
        for lim in (limits.lower[joint], limits.upper[joint]):
            triples.append(num * math.cos(lim) - den * math.sin(lim))
    for joint, f in cosine.items():
        for level in (math.cos(limits.lower[joint]), math.cos(limits.upper[joint]), 1.0, -1.0):
            triples.append(f - np.array((0.0, 0.0, level)))
    return wrap(_roots(np.array(triples)))


def all_feasible_intervals(g: Geometry, limits: JointLimits, seed_a1: float = 0.0,
                           seed_a4: float = 0.0) -> dict[Family, list[tuple[float, float]]]:
    """
    Return the feasible psi intervals of all eight families (see :func:`feasible_intervals`).

    :param g: arm triangle of the target
    :param limits: joint limits
    :param seed_a1: A1 used at a shoulder singularity
    :param seed_a4: A4 used at a wrist singularity
    """
    out: dict[Family, list[tuple[float, float]]] = {}
    lower, upper = np.array(limits.lower), np.array(limits.upper)
    for el in (1, -1):
        if not limits.lower[3] <= el * g.t4 <= limits.upper[3]:
            for sh in (1, -1):
                for wr in (1, -1):
                    out[Family(sh, el, wr)] = []
            continue
        cuts = np.unique(np.concatenate((boundary_angles(g, el, limits), [-_PI, _PI])))
        mids = 0.5 * (cuts[:-1] + cuts[1:])
        base = branch_arrays(geometry_of(g), np.cos(mids), np.sin(mids), el,
                             np.full(mids.shape, seed_a1), np.full(mids.shape, seed_a4))
        for sh in (1, -1):
            shoulder = base if sh > 0 else flip_shoulder(base)
            for wr in (1, -1):
                q = shoulder if wr > 0 else flip_wrist(shoulder)
                ok = np.all((q >= lower) & (q <= upper), axis=-1)
                out[Family(sh, el, wr)] = _intervals(cuts, ok)
    return out


def _intervals(cuts: FloatArray, ok: np.ndarray) -> list[tuple[float, float]]:
    """Merge the feasible pieces between consecutive cuts into intervals."""
    intervals: list[tuple[float, float]] = []
    for lo, hi, good in zip(cuts[:-1].tolist(), cuts[1:].tolist(), ok.tolist()):
        if not good:
            continue
        if intervals and intervals[-1][1] == lo:
            intervals[-1] = (intervals[-1][0], hi)
        else:
            intervals.append((lo, hi))
    return intervals


def feasible_intervals(g: Geometry, family: Family, limits: JointLimits,
                       seed_a1: float = 0.0, seed_a4: float = 0.0) -> list[tuple[float, float]]:
    """
    Return the closed psi intervals (within [-pi, pi]) where ``family`` is within limits.

    An interval that wraps around psi = pi comes back as two pieces, ``(x, pi)`` and
    ``(-pi, y)``.

    :param g: arm triangle of the target (:func:`srs.geometry`)
    :param family: the solution family
    :param limits: joint limits
    :param seed_a1: A1 used at a shoulder singularity
    :param seed_a4: A4 used at a wrist singularity
    """
    return all_feasible_intervals(g, limits, seed_a1, seed_a4)[family]


def nearest_in(intervals: list[tuple[float, float]], psi: float) -> tuple[float, float] | None:
    """
    Return the psi in ``intervals`` nearest to ``psi`` and its distance, or None if empty.

    A point on an interval's end is moved ``INWARD_STEP`` inside (or to the middle of a shorter
    interval), so that the joint that meets its limit there is strictly within it.

    :param intervals: feasible psi intervals from :func:`feasible_intervals`
    :param psi: the wanted elbow angle, rad
    """
    best: tuple[float, float] | None = None
    for lo, hi in intervals:
        if lo <= psi <= hi:
            return psi, 0.0
        step = min(INWARD_STEP, 0.5 * (hi - lo))
        for end, inside in ((lo, lo + step), (hi, hi - step)):
            dist = abs(wrap_angle(psi - end))
            if best is None or dist < best[1]:
                best = (inside, dist)
    return best


def format_intervals(intervals: list[tuple[float, float]]) -> str:
    """Return intervals as '[-30.0, 45.2] deg, [100.0, 180.0] deg' (or 'none')."""
    if not intervals:
        return 'none'
    return ', '.join(f'[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg'
                     for lo, hi in intervals)
