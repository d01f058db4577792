# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The solution nearest to a seed over the elbow angle psi and all eight families.

**Metric.** The distance of a solution ``q`` to the seed ``s`` is the weighted squared joint
distance ``sum_i w_i (q_i - s_i)^2`` (rad^2; joint values as the solution gives them, in
(-pi, pi], and the seed as given: no wrapping, since every joint's range lies inside
(-pi, pi)). The default weights :data:`srs.DEFAULT_WEIGHTS` are ``(3, 2, 1.5, 1.5, 1, 1, 1)``
for (A1, A2, E1, A3, A4, A5, A6): the joints near the base move the most mass and sweep the
largest volume, so moving them costs most. Only solutions within the joint limits count.

**Search.** Per family, A3 is fixed (``+-t4``) and the other six joints are closed-form
functions of psi (:mod:`lwr4_fri_bridge.kinematics.elbow_forms`), so the distance is a smooth
function of psi between the points where a joint meets a limit or A2/A5 pass zero. It is
minimised by a safeguarded Newton iteration on the exact first and second derivatives
(backtracking on any increase), starting at the psi whose elbow is nearest to the seed's
elbow. The circle is searched in pieces of at most :data:`PIECE_RAD` around that psi, nearest
first, so that each piece is searched from its own start. Pieces and families are skipped
only on proof that they cannot beat the best solution found so far:

- the A3 term is exact per elbow sign;
- a solution at weighted distance ``< C`` has ``|A1 - s1| < sqrt(C / w1)`` and
  ``|A2 - s2| < sqrt(C / w2)``, so its upper arm points within ``sqrt(C / w1) + sqrt(C / w2)``
  of the seed's (the elbow direction is the same for all families at one psi): that is one
  arc of psi in closed form, and nothing outside it can win;
- inside a piece, each joint's range is closed-form (:func:`elbow_forms.tangent_range`,
  :func:`elbow_forms.sinusoid_range`), and the sum of each joint's own least distance is a
  lower bound of the family's distance on the piece.

Where the unconstrained minimum of a piece breaks a limit, the piece is cut at the limit
crossings (roots of one sinusoid each) and every feasible part is searched the same way,
its ends moved :data:`INWARD_RAD` inside. What this does not prove is that the distance has
a single minimum inside one piece and family; pieces are narrow enough that no
counter-example turned up in the tests (``test_kinematics``: 2000 poses against the known
solution, and a dense-grid reference for far seeds).

The distance of one family, its derivatives, the descent and the lower bound are in
:mod:`lwr4_fri_bridge.kinematics.psi_distance`. Pure Python floats: the control loop calls
this every cycle while a Cartesian jog runs.

**Compiled mirror.** ``kinematics/csrc/nearest.c`` and ``pieces.c`` are a line-by-line C
port of this module (the kernel of :mod:`lwr4_fri_bridge.kinematics.fast`): a change here
must be made there too; test/test_ik_kernel.py compares the two.
"""

from __future__ import annotations

import math

from lwr4_fri_bridge.kinematics.chain import D_SE
from lwr4_fri_bridge.kinematics.elbow_forms import C2, C6, elbow_forms, Forms, limit_cuts
from lwr4_fri_bridge.kinematics.psi_distance import (Bound, descend, distance,
                                                     family_joints, feasible, flip)
from lwr4_fri_bridge.kinematics.srs import (Family, Geometry, seed_elbow_angle, SINGULAR_EPS,
                                            solve_branch, wrap_angle)
from lwr4_fri_bridge.robot_types import JointLimits

_PI = math.pi
_INF = math.inf
#: Width of the pieces of psi searched one at a time, rad.
PIECE_RAD = 0.8
#: Pieces are cut where A2 or A5 come nearer than this to 0 or pi, rad.
SWING_RAD = 0.5
_COS_SWING = math.cos(SWING_RAD)
#: Below this radius of the elbow circle (times the cosine towards the seed's elbow), m,
#: the search starts from the seed's elbow angle instead of its elbow position.
_SMALL_CIRCLE_M = 0.05
#: Pieces narrower than this are not split further, rad.
MIN_SPLIT_RAD = 0.05
#: How far inside a feasible part of psi its ends are moved, rad.
INWARD_RAD = 1e-9
#: Below this sine of A2 or A5 at a swing point, its solutions are offered as they are.
_EXACTLY_SINGULAR = 1e-12
#: Below this sine of A2 or A5 the result is taken from srs.solve_branch (singular rules).
_NEAR_SINGULAR = 1e-4

Best = tuple[float, tuple[float, ...], Family, float]  # cost, q, family, psi


def _parts(cuts: list[float], lo: float, hi: float) -> list[tuple[float, float]]:
    """Return [lo, hi] (unwrapped psi) cut at every cut point (any turn)."""
    inner = []
    for cut in cuts:
        x = lo + (cut - lo) % (2.0 * _PI)
        if x < hi:
            inner.append(x)
    inner.sort()
    points = [lo] + inner + [hi]
    return [(points[i], points[i + 1]) for i in range(len(points) - 1)
            if points[i + 1] > points[i]]


class _Search:
    """The state of one nearest-solution search (see the module docstring)."""

    def __init__(self, g: Geometry, seed: tuple[float, ...], w: tuple[float, ...],
                 limits: JointLimits) -> None:
        self.g, self.seed, self.w, self.limits = g, seed, w, limits
        self.best_cost = _INF
        self.best: tuple[float, Forms, int, int, int, float] | None = None
        self.cuts: list[float] | None = None  # limit cuts of the elbow sign searched
        self._half = (math.nan, _PI)  # (best cost, half-width) last computed
        # The seed's upper-arm direction (S towards E), and psi with the elbow nearest it.
        s0, s1 = seed[0], seed[1]
        sin1 = math.sin(s1)
        dx, dy, dz = -sin1 * math.cos(s0), -sin1 * math.sin(s0), math.cos(s1)
        nx, ny, nz = g.n
        bx, by, bz = g.b
        ux, uy, uz = g.u
        self.arc_a = g.r * (nx * dx + ny * dy + nz * dz)
        self.arc_b = g.r * (bx * dx + by * dy + bz * dz)
        self.arc_k = g.a * (ux * dx + uy * dy + uz * dz)
        self.centre = math.atan2(self.arc_b, self.arc_a)
        self.radius = math.hypot(self.arc_a, self.arc_b)
        if self.radius < _SMALL_CIRCLE_M:
            # The elbow hardly moves with psi (a stretched or folded arm): the arm plane
            # still shows psi, so the search starts at the seed's own elbow angle.
            self.centre = seed_elbow_angle(g, seed)

    def half_width(self) -> float:
        """Return the half-width about ``centre`` of the psi arc that can beat the best."""
        if self._half[0] != self.best_cost:
            self._half = (self.best_cost, self._half_width())
        return self._half[1]

    def _half_width(self) -> float:
        cost, w = self.best_cost, self.w
        if cost == _INF or w[0] <= 0.0 or w[1] <= 0.0:
            return _PI
        # The upper arm turns by at most sqrt(dA2^2 + sin(A2)^2 dA1^2) (the sphere's metric
        # along the straight path in (A1, A2)), with w1 dA1^2 + w2 dA2^2 < cost.
        s1, d1 = self.seed[1], math.sqrt(cost / w[1])
        if d1 >= 0.5 * _PI or math.floor((s1 - d1) / _PI - 0.5) != math.floor(
                (s1 + d1) / _PI - 0.5):
            sine = 1.0  # the A2 range holds a multiple of pi/2 where |sin| is 1
        else:
            sine = max(abs(math.sin(s1 - d1)), abs(math.sin(s1 + d1)))
        cone = math.sqrt(cost * max(1.0 / w[1], sine * sine / w[0]))
        if cone >= _PI:
            return _PI
        # a (u . d) + r cos(psi - centre) |(n . d, b . d)| >= D_SE cos(cone).
        k = self.arc_k - D_SE * math.cos(cone)
        if self.radius < 1e-15:
            return _PI if k >= 0.0 else -1.0
        x = -k / self.radius
        if x <= -1.0:
            return _PI
        if x > 1.0:
            return -1.0
        return math.acos(x)

    def offer(self, cost: float, f: Forms, el: int, sh: int, wr: int, x: float) -> None:
        """Keep a feasible candidate (cost, forms, el, sh, wr, psi) if it is the best so far."""
        if cost < self.best_cost:
            self.best_cost = cost
            self.best = (cost, f, el, sh, wr, x)

    def offer_singular(self, f: Forms, el: int, branches: tuple[tuple[int, int], ...],
                       base: float, x: float) -> None:
        """
        Offer the solutions at psi ``x`` if A2 or A5 is (numerically) 0 there.

        Exactly at a singularity the distance has its minimum at one point of psi (A4 and
        A6, or A1 and E1, turn by pi across it), which no descent finds.
        """
        c, s = math.cos(x), math.sin(x)
        n1, d1 = f[0] * c + f[1] * s + f[2], f[3] * c + f[4] * s + f[5]
        n5, d5 = f[15] * c + f[16] * s + f[17], f[18] * c + f[19] * s + f[20]
        if min(n1 * n1 + d1 * d1, n5 * n5 + d5 * d5) > _EXACTLY_SINGULAR ** 2:
            return
        seed, w, limits = self.seed, self.w, self.limits
        for sh, wr in branches:
            q = _solution(self.g, f, el, sh, wr, x, seed, w, limits)
            if all(limits.lower[i] <= q[i] <= limits.upper[i] for i in range(7)):
                cost = sum(w[i] * (q[i] - seed[i]) ** 2 for i in range(7))
                self.offer(cost, f, el, sh, wr, x)

    def search_piece(self, f: Forms, el: int, sh: int, wr: int, base: float, lo: float,
                     hi: float, start: float, work: list[tuple[float, float, float, tuple]],
                     split: bool = True) -> None:
        """
        Search family (el, sh, wr) from ``start`` in the piece [lo, hi] of the arc.

        The descent may leave the piece (not the arc) while every point it meets is within
        the limits; if it meets one that is not, each feasible part of the piece is searched
        from its middle instead. The side of the start the descent did not go to may hold
        another minimum: it goes back on the ``work`` list as a piece of its own (unless
        ``split`` is False: the first search, from the elbow nearest the seed's).
        """
        seed, w, limits = self.seed, self.w, self.limits
        half = self.half_width()
        if half >= _PI:  # the whole circle: the descent may go round it
            a, b = -_INF, _INF
        else:
            a, b = self.centre - half, self.centre + half
        cost, x, clean = descend(f, sh, wr, seed, w, base, start, a, b, limits)
        if clean:
            self.offer(cost, f, el, sh, wr, x)
            if split:
                _far_side(work, lo, hi, start, x, sh, wr)
            return
        # A limit in the way: search each feasible part of the piece.
        lower, upper = limits.lower, limits.upper
        if self.cuts is None:
            self.cuts = limit_cuts(f, limits)
        if hi - lo >= 2.0 * _PI and self.cuts:
            lo = self.cuts[0]  # the whole circle: let it start at a cut, not inside a part
            hi = lo + 2.0 * _PI
        for a, b in _parts(self.cuts, lo, hi):
            mid = 0.5 * (a + b)
            if not feasible(family_joints(f, mid, sh, wr), lower, upper):
                continue
            inward = min(INWARD_RAD, 0.25 * (b - a))
            a, b = a + inward, b - inward
            if Bound(f, a, b, seed, w, base).cheap(sh, wr) >= self.best_cost:
                continue
            cost, y, _ = descend(f, sh, wr, seed, w, base, mid, a, b)
            if cost < self.best_cost:
                if feasible(family_joints(f, y, sh, wr), lower, upper):
                    self.offer(cost, f, el, sh, wr, y)
                else:  # rounding at a tangential limit: the middle is feasible
                    cost = distance(f, mid, sh, wr, seed, w, base)[0]
                    self.offer(cost, f, el, sh, wr, mid)
            _far_side(work, a, b, mid, y, sh, wr)


def _far_side(work: list[tuple[float, float, float, tuple]], lo: float, hi: float, start: float,
              end: float, sh: int, wr: int) -> None:
    """Queue the part of [lo, hi] on the other side of ``start`` than the descent's ``end``."""
    if end > start:
        lo, hi = lo, start
    elif end < start:
        lo, hi = start, hi
    else:
        return
    if hi - lo > MIN_SPLIT_RAD:
        work.append((lo, hi, 0.5 * (lo + hi), ((sh, wr),)))


def swing_points(f: Forms) -> list[float]:
    """
    Return the psi where A2 or A5 come nearest to 0 or pi, if nearer than :data:`SWING_RAD`.

    There A1 and E1 (or A4 and A6) turn fastest, by up to pi over a short stretch of psi:
    the distance has a basin on either side, so the search cuts its pieces there.
    """
    out = []
    for k in (C2, C6):
        fc, fs, fk = f[k], f[k + 1], f[k + 2]
        norm = math.hypot(fc, fs)
        peak = math.atan2(fs, fc)
        if fk + norm > _COS_SWING:
            out.append(peak)
        if fk - norm < -_COS_SWING:
            out.append(wrap_angle(peak + _PI))
    return out


def _pieces(half: float, cuts: list[float]) -> list[tuple[float, float, float]]:
    """
    Return the search pieces ``(lo, hi, start)`` of [-half, half], nearest first.

    Offsets from the centre. A piece is searched from the centre if it holds it and from
    each cut it ends at (the fast turn of a wrist or shoulder joint lies there, with a
    narrow basin on either side), else from its middle; a piece with several starts comes
    once per start.

    :param half: half-width of the arc to search, rad
    :param cuts: offsets (any turn) at which pieces must end
    """
    count = max(1, int(math.ceil(2.0 * half / PIECE_RAD)))
    if count % 2 == 0:
        count += 1
    width = 2.0 * half / count
    inner = [x for x in (wrap_angle(cut) for cut in cuts) if -half < x < half]
    pieces = []
    for k in range(count):
        j = (k + 1) // 2 if k % 2 else -(k // 2)  # 0, 1, -1, 2, -2, ...
        lo, hi = (j - 0.5) * width, (j + 0.5) * width
        points = sorted(x for x in inner if lo < x < hi)
        if not points:
            pieces.append((lo, hi, 0.0 if lo <= 0.0 <= hi else 0.5 * (lo + hi)))
            continue
        parts = []
        for a, b in zip([lo] + points, points + [hi]):
            ends = [x for x in (a, b) if x in points]
            if a <= 0.0 <= b:
                parts.append((a, b, 0.0))
            parts.extend((a, b, x) for x in ends)
            if not ends and not a <= 0.0 <= b:
                parts.append((a, b, 0.5 * (a + b)))
        parts.sort(key=_distance_from_centre)
        pieces.extend(parts)
    return pieces


def _distance_from_centre(piece: tuple[float, float, float]) -> float:
    lo, hi = piece[0], piece[1]
    return 0.0 if lo <= 0.0 <= hi else min(abs(lo), abs(hi))


def nearest_solution(g: Geometry, seed: tuple[float, ...], w: tuple[float, ...],
                     limits: JointLimits, family: Family | None) -> Best | None:
    """
    Return (cost, q, family, psi) of the solution nearest to ``seed``, or None if none fits.

    :param g: arm triangle of the target
    :param seed: seed joint vector as floats, rad
    :param w: the seven distance weights
    :param limits: joint limits
    :param family: only this family, or None for all eight
    """
    s3 = seed[3]
    if family is not None:
        elbows: tuple[int, ...] = (family.elbow,)
        branches: tuple[tuple[int, int], ...] = ((family.shoulder, family.wrist),)
    else:
        sh = 1 if math.copysign(1.0, seed[1]) > 0.0 else -1
        wr = 1 if math.copysign(1.0, seed[5]) > 0.0 else -1
        el = 1 if math.copysign(1.0, s3) > 0.0 else -1
        elbows = (el, -el)
        branches = ((sh, wr), (sh, -wr), (-sh, wr), (-sh, -wr))
    search = _Search(g, seed, w, limits)
    centre = search.centre
    lower3, upper3 = limits.lower[3], limits.upper[3]
    forms: dict[int, Forms] = {}
    # First the seed's own family from the psi whose elbow is nearest the seed's elbow.
    first = (elbows[0],) + branches[0]
    el, sh, wr = first
    x_first = None
    if lower3 <= el * g.t4 <= upper3:
        f = forms[el] = elbow_forms(g, el)
        search.search_piece(f, el, sh, wr, w[3] * (el * g.t4 - s3) ** 2, centre - _PI,
                            centre + _PI, centre, [], False)
        if search.best is not None:
            x_first = search.best[5]
    # Then every family and piece of the arc that could still hold a nearer solution.
    for el in elbows:
        t4 = el * g.t4
        base = w[3] * (t4 - s3) ** 2
        half = search.half_width()
        if not lower3 <= t4 <= upper3 or base >= search.best_cost or half < 0.0:
            continue
        f = forms.get(el) or elbow_forms(g, el)
        search.cuts = None
        whole = Bound(f, centre - half, centre + half, seed, w, base)
        alive = tuple(b for b in branches if (el,) + b == first
                      or whole.cheap(b[0], b[1]) < search.best_cost)
        if not alive:
            continue
        points = swing_points(f)
        for x in points:
            search.offer_singular(f, el, alive, base, x)
        swings = [x - centre for x in points]
        work = [(centre + lo, centre + hi, centre + start, alive)
                for lo, hi, start in _pieces(half, swings)]
        while work:
            lo, hi, start, fams = work.pop(0)
            half = search.half_width()
            lo, hi = max(lo, centre - half), min(hi, centre + half)
            if lo > hi:
                continue
            start = min(hi, max(lo, start))
            bound = None
            for sh, wr in fams:
                if (el, sh, wr) == first and x_first is not None and (
                        lo <= x_first <= hi and start == centre):
                    continue  # the first search went from the centre to a minimum here
                bound = bound or Bound(f, lo, hi, seed, w, base)
                if bound.full(sh, wr, search.best_cost) >= search.best_cost:
                    continue
                search.search_piece(f, el, sh, wr, base, lo, hi, start, work)
    if search.best is None:
        return None
    cost, f, el, sh, wr, x = search.best
    psi = wrap_angle(x)
    return cost, _solution(g, f, el, sh, wr, psi, seed, w, limits), Family(sh, el, wr), psi


def _solution(g: Geometry, f: Forms, el: int, sh: int, wr: int, psi: float,
              seed: tuple[float, ...], w: tuple[float, ...],
              limits: JointLimits) -> tuple[float, ...]:
    """
    Return the joint vector of one family at psi (exact rules near a singularity).

    At a singularity only A1 + E1 (or A4 + A6) is defined: the split nearest to the seed
    within the limits is taken (:func:`_nearest_split`).
    """
    c, s = math.cos(psi), math.sin(psi)
    n1, d1 = f[0] * c + f[1] * s + f[2], f[3] * c + f[4] * s + f[5]
    n5, d5 = f[15] * c + f[16] * s + f[17], f[18] * c + f[19] * s + f[20]
    shoulder, wrist = n1 * n1 + d1 * d1, n5 * n5 + d5 * d5
    if min(shoulder, wrist) >= _NEAR_SINGULAR ** 2:
        t1, t2, t3, t5, t6, t7 = family_joints(f, psi, sh, wr)
        return (t1, t2, t3, el * g.t4, t5, t6, t7)
    q = list(solve_branch(g, c, s, el, seed[0], seed[4]))
    if sh < 0:
        q[0], q[1], q[2] = flip(q[0]), -q[1], flip(q[2])
    if wr < 0:
        q[4], q[5], q[6] = flip(q[4]), -q[5], flip(q[6])
    if abs(math.sin(q[1])) <= SINGULAR_EPS:
        q[0], q[2] = _nearest_split(q[0] + q[2], 0, 2, seed, w, limits)
    if abs(math.sin(q[5])) <= SINGULAR_EPS:
        q[4], q[6] = _nearest_split(q[4] + q[6], 4, 6, seed, w, limits)
    return tuple(q)


def _nearest_split(total: float, i: int, k: int, seed: tuple[float, ...],
                   w: tuple[float, ...], limits: JointLimits) -> tuple[float, float]:
    """
    Return ``(q_i, q_k)`` with ``q_i + q_k = total`` (any turn), within limits, nearest seed.

    The weighted distance ``w_i (q_i - s_i)^2 + w_k (q_k - s_k)^2`` along the line is a
    parabola; its minimum is clamped into the part of the line within both joints' limits.
    """
    lo_i, hi_i, lo_k, hi_k = limits.lower[i], limits.upper[i], limits.lower[k], limits.upper[k]
    wi, wk = w[i], w[k]
    best: tuple[float, float, float] | None = None
    for turn in (-2.0 * _PI, 0.0, 2.0 * _PI):
        t = wrap_angle(total) + turn
        lo, hi = max(lo_i, t - hi_k), min(hi_i, t - lo_k)
        if lo > hi:
            continue
        x = (wi * seed[i] + wk * (t - seed[k])) / (wi + wk) if wi + wk > 0.0 else seed[i]
        x = min(hi, max(lo, x))
        cost = wi * (x - seed[i]) ** 2 + wk * (t - x - seed[k]) ** 2
        if best is None or cost < best[0]:
            best = (cost, x, t - x)
    if best is None:  # no split within the limits: keep the seed's value of q_i
        return seed[i], wrap_angle(total - seed[i])
    return best[1], best[2]
