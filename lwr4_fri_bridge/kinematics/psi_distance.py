# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The weighted distance of one solution family to a seed as a function of the elbow angle psi.

For one elbow sign the six psi-dependent joints are closed-form in psi
(:mod:`lwr4_fri_bridge.kinematics.elbow_forms`); the shoulder and wrist signs ``sh``, ``wr``
flip A1, E1 (A4, A6) by pi and negate A2 (A5). Here: the distance
``base + sum_i w_i (q_i(psi) - s_i)^2`` (``base`` the A3 term) with its exact first and
second derivatives, a safeguarded Newton descent on it, and a lower bound of it over an
interval of psi from the joints' closed-form ranges. The search that uses these is
:mod:`lwr4_fri_bridge.kinematics.nearest`. Floats only (the jog calls it every cycle).

**Compiled mirror.** ``kinematics/csrc/distance.c`` is a line-by-line C port of this module
(the kernel of :mod:`lwr4_fri_bridge.kinematics.fast`): a change here must be made there
too; test/test_ik_kernel.py compares the two.
"""

from __future__ import annotations

import math

from lwr4_fri_bridge.kinematics.elbow_forms import (angle_gap, C2, C6, D1, D3, D5, D7, Forms,
                                                    joint_values, N1, N3, N5, N7,
                                                    sinusoid_range, tangent_range)
from lwr4_fri_bridge.robot_types import JointLimits

_PI = math.pi

Joints6 = tuple[float, float, float, float, float, float]  # A1, A2, E1, A4, A5, A6


def flip(x: float) -> float:
    """Return ``x + pi`` wrapped into (-pi, pi] for ``x`` in (-pi, pi]."""
    return x - _PI if x > 0.0 else x + _PI


def _spherical(f: Forms, o: int, c: float, s: float, sign: int, seed: tuple[float, ...],
               w: tuple[float, ...], j: int) -> tuple[float, float, float, float, float, float]:
    """
    Return one spherical joint's share: (distance, first and second derivative, its joints).

    The shoulder (``o`` = 0: A1, A2, E1, seed joints ``j`` = 0, 1, 2) or the wrist (``o`` =
    15: A4, A5, A6, ``j`` = 4, 5, 6): ``atan2(n, d)``, ``atan2(|(n, d)|, k)``,
    ``atan2(m, e)`` of the forms at offset ``o``, flipped by ``sign`` -1.
    """
    n = f[o] * c + f[o + 1] * s + f[o + 2]
    n1 = f[o + 1] * c - f[o] * s
    d = f[o + 3] * c + f[o + 4] * s + f[o + 5]
    d1 = f[o + 4] * c - f[o + 3] * s
    qq = n * n + d * d
    if qq < 1e-60:
        qq = 1e-60
    p = n1 * d - n * d1
    q1 = 2.0 * (n * n1 + d * d1)
    g1 = p / qq
    h1 = (((f[o + 2] - n) * d - n * (f[o + 5] - d)) * qq - p * q1) / (qq * qq)
    t1 = math.atan2(n, d)
    root = math.sqrt(qq)
    k = f[o + 6] * c + f[o + 7] * s + f[o + 8]
    k1 = f[o + 7] * c - f[o + 6] * s
    t2 = math.atan2(root, k)
    g2 = -k1 / root
    h2 = -((f[o + 8] - k) * root - k1 * q1 / (2.0 * root)) / qq
    m = f[o + 9] * c + f[o + 10] * s + f[o + 11]
    m1 = f[o + 10] * c - f[o + 9] * s
    e = f[o + 12] * c + f[o + 13] * s + f[o + 14]
    e1 = f[o + 13] * c - f[o + 12] * s
    qe = m * m + e * e
    if qe < 1e-60:
        qe = 1e-60
    pe = m1 * e - m * e1
    g3 = pe / qe
    h3 = (((f[o + 11] - m) * e - m * (f[o + 14] - e)) * qe
          - pe * 2.0 * (m * m1 + e * e1)) / (qe * qe)
    t3 = math.atan2(m, e)
    if sign < 0:
        t1 = t1 - _PI if t1 > 0.0 else t1 + _PI
        t2, g2, h2 = -t2, -g2, -h2
        t3 = t3 - _PI if t3 > 0.0 else t3 + _PI
    wa, wb, wc = w[j], w[j + 1], w[j + 2]
    r1, r2, r3 = t1 - seed[j], t2 - seed[j + 1], t3 - seed[j + 2]
    a1, a2, a3 = wa * r1, wb * r2, wc * r3
    return (a1 * r1 + a2 * r2 + a3 * r3, 2.0 * (a1 * g1 + a2 * g2 + a3 * g3),
            2.0 * (wa * g1 * g1 + wb * g2 * g2 + wc * g3 * g3 + a1 * h1 + a2 * h2 + a3 * h3),
            t1, t2, t3)


def distance(f: Forms, x: float, sh: int, wr: int, seed: tuple[float, ...],
             w: tuple[float, ...], base: float) -> tuple[float, float, float, Joints6]:
    """Return the distance of family (sh, wr) at psi ``x``, its two derivatives, the joints."""
    c, s = math.cos(x), math.sin(x)
    c1, g1, h1, t1, t2, t3 = _spherical(f, 0, c, s, sh, seed, w, 0)
    c2, g2, h2, t5, t6, t7 = _spherical(f, 15, c, s, wr, seed, w, 4)
    return base + c1 + c2, g1 + g2, h1 + h2, (t1, t2, t3, t5, t6, t7)


def descend(f: Forms, sh: int, wr: int, seed: tuple[float, ...], w: tuple[float, ...],
            base: float, x: float, lo: float, hi: float,
            limits: JointLimits | None = None) -> tuple[float, float, bool]:
    """
    Return (distance, psi, clean) of a local minimum of family (sh, wr) on [lo, hi] from ``x``.

    With ``limits``, the search gives up (``clean`` False) at the first point that breaks a
    limit; without, the whole interval is taken to be within the limits.
    """
    cost, grad, hess, t = distance(f, x, sh, wr, seed, w, base)
    if limits is not None:
        lower, upper = limits.lower, limits.upper
        if not feasible(t, lower, upper):
            return cost, x, False
    for _ in range(60):
        if hess > 0.0:
            step = -grad / hess
        else:
            step = -0.2 if grad > 0.0 else 0.2
        step = max(-0.4, min(0.4, step))
        new = min(hi, max(lo, x + step))
        step = new - x
        if step == 0.0:
            break
        c2, g2, h2, t = distance(f, new, sh, wr, seed, w, base)
        halvings = 0
        while c2 > cost and halvings < 40:
            step *= 0.5
            new = x + step
            c2, g2, h2, t = distance(f, new, sh, wr, seed, w, base)
            halvings += 1
        if c2 > cost:
            break
        if limits is not None and not feasible(t, lower, upper):
            return cost, x, False
        x, cost, grad, hess = new, c2, g2, h2
        if abs(step) < 1e-7 and hess > 0.0:
            # Quadratic convergence: one more Newton step lands well within 1e-12 rad.
            last = min(hi, max(lo, x - grad / hess))
            if limits is None or feasible(family_joints(f, last, sh, wr), lower, upper):
                x = last
            break
    return cost, x, True


def family_joints(f: Forms, x: float, sh: int, wr: int) -> tuple[float, ...]:
    """Return A1, A2, E1, A4, A5, A6 of family (sh, wr) at psi ``x`` (A3 left out)."""
    t1, t2, t3, t5, t6, t7 = joint_values(f, math.cos(x), math.sin(x))
    if sh < 0:
        t1, t2, t3 = flip(t1), -t2, flip(t3)
    if wr < 0:
        t5, t6, t7 = flip(t5), -t6, flip(t7)
    return t1, t2, t3, t5, t6, t7


def feasible(t: tuple[float, ...], lo: tuple[float, ...], hi: tuple[float, ...]) -> bool:
    """Return True if the six psi-dependent joints ``t`` are within the limits."""
    return (lo[0] <= t[0] <= hi[0] and lo[1] <= t[1] <= hi[1] and lo[2] <= t[2] <= hi[2]
            and lo[4] <= t[3] <= hi[4] and lo[5] <= t[4] <= hi[5] and lo[6] <= t[5] <= hi[6])


class Bound:
    """
    Lower bounds of the four shoulder and wrist branches' distance on psi in [lo, hi].

    A branch's distance there is at least ``base`` plus each joint's own least weighted
    distance to the seed over the interval, from the joint's closed-form range. The cheap
    bound takes A2 and A5 only (one sinusoid each); the full one adds A1, E1, A4 and A6
    (each range computed once, when first needed). Both serve all four branches of the
    elbow sign.
    """

    def __init__(self, f: Forms, lo: float, hi: float, seed: tuple[float, ...],
                 w: tuple[float, ...], base: float) -> None:
        """Take the A2 and A5 ranges over [lo, hi]."""
        self._f, self._lo, self._hi, self._seed, self._w, self._base = f, lo, hi, seed, w, base
        self._cos: dict[tuple[int, int], float] = {}
        for k, joint in ((C2, 1), (C6, 5)):
            low, high = sinusoid_range(f[k], f[k + 1], f[k + 2], lo, hi)
            a = math.acos(min(1.0, max(-1.0, high)))
            b = math.acos(min(1.0, max(-1.0, low)))
            value, weight = seed[joint], w[joint]
            for sign, (x, y) in ((1, (a, b)), (-1, (-b, -a))):
                gap = x - value if value < x else (value - y if value > y else 0.0)
                self._cos[(joint, sign)] = weight * gap * gap
        self._tan: dict[tuple[int, int], float] = {}

    def cheap(self, sh: int, wr: int) -> float:
        """Return the bound from A3 (``base``), A2 and A5 of branch (sh, wr)."""
        return self._base + self._cos[(1, sh)] + self._cos[(5, wr)]

    def full(self, sh: int, wr: int, enough: float = math.inf) -> float:
        """
        Return the bound from every joint of branch (sh, wr).

        The atan2 joints are added heaviest first (A1, E1, A4, A6), each range computed once
        for all branches; the sum stops as soon as it reaches ``enough``.
        """
        total = self.cheap(sh, wr)
        tan = self._tan
        f, seed, w = self._f, self._seed, self._w
        for n, d, joint, sign in ((N1, D1, 0, sh), (N3, D3, 2, sh), (N5, D5, 4, wr),
                                  (N7, D7, 6, wr)):
            if total >= enough:
                return total
            key = (joint, sign)
            if key not in tan:
                low, high = tangent_range(f, n, d, self._lo, self._hi)
                for flip_sign, shift in ((1, 0.0), (-1, _PI)):
                    gap = angle_gap(seed[joint], low + shift, high + shift)
                    tan[(joint, flip_sign)] = w[joint] * gap * gap
            total += tan[key]
        return total
