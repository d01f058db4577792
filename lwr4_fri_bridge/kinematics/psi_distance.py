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


def distance(f: Forms, x: float, sh: int, wr: int, seed: tuple[float, ...],
             w: tuple[float, ...], base: float) -> tuple[float, float, float, Joints6]:
    """Return the distance of family (sh, wr) at psi ``x``, its two derivatives, the joints."""
    c, s = math.cos(x), math.sin(x)
    s0, s1, s2, _, s4, s5, s6 = seed
    # Shoulder: A1 = atan2(n, d), A2 = atan2(|(n, d)|, k), E1 = atan2(m, e).
    n = f[0] * c + f[1] * s + f[2]
    n1 = f[1] * c - f[0] * s
    n2 = f[2] - n
    d = f[3] * c + f[4] * s + f[5]
    d1 = f[4] * c - f[3] * s
    d2 = f[5] - d
    qq = n * n + d * d
    if qq < 1e-60:
        qq = 1e-60
    p = n1 * d - n * d1
    q1 = 2.0 * (n * n1 + d * d1)
    g1 = p / qq
    h1 = ((n2 * d - n * d2) * qq - p * q1) / (qq * qq)
    t1 = math.atan2(n, d)
    root = math.sqrt(qq)
    k = f[6] * c + f[7] * s + f[8]
    k1 = f[7] * c - f[6] * s
    k2 = f[8] - k
    t2 = math.atan2(root, k)
    g2 = -k1 / root
    h2 = -(k2 * root - k1 * q1 / (2.0 * root)) / qq
    m = f[9] * c + f[10] * s + f[11]
    m1 = f[10] * c - f[9] * s
    m2 = f[11] - m
    e = f[12] * c + f[13] * s + f[14]
    e1 = f[13] * c - f[12] * s
    e2 = f[14] - e
    qe = m * m + e * e
    if qe < 1e-60:
        qe = 1e-60
    pe = m1 * e - m * e1
    g3 = pe / qe
    h3 = ((m2 * e - m * e2) * qe - pe * 2.0 * (m * m1 + e * e1)) / (qe * qe)
    t3 = math.atan2(m, e)
    if sh < 0:
        t1 = t1 - _PI if t1 > 0.0 else t1 + _PI
        t2, g2, h2 = -t2, -g2, -h2
        t3 = t3 - _PI if t3 > 0.0 else t3 + _PI
    # Wrist: the same with A4, A5, A6.
    n = f[15] * c + f[16] * s + f[17]
    n1 = f[16] * c - f[15] * s
    n2 = f[17] - n
    d = f[18] * c + f[19] * s + f[20]
    d1 = f[19] * c - f[18] * s
    d2 = f[20] - d
    qq = n * n + d * d
    if qq < 1e-60:
        qq = 1e-60
    p = n1 * d - n * d1
    q1 = 2.0 * (n * n1 + d * d1)
    g5 = p / qq
    h5 = ((n2 * d - n * d2) * qq - p * q1) / (qq * qq)
    t5 = math.atan2(n, d)
    root = math.sqrt(qq)
    k = f[21] * c + f[22] * s + f[23]
    k1 = f[22] * c - f[21] * s
    k2 = f[23] - k
    t6 = math.atan2(root, k)
    g6 = -k1 / root
    h6 = -(k2 * root - k1 * q1 / (2.0 * root)) / qq
    m = f[24] * c + f[25] * s + f[26]
    m1 = f[25] * c - f[24] * s
    m2 = f[26] - m
    e = f[27] * c + f[28] * s + f[29]
    e1 = f[28] * c - f[27] * s
    e2 = f[29] - e
    qe = m * m + e * e
    if qe < 1e-60:
        qe = 1e-60
    pe = m1 * e - m * e1
    g7 = pe / qe
    h7 = ((m2 * e - m * e2) * qe - pe * 2.0 * (m * m1 + e * e1)) / (qe * qe)
    t7 = math.atan2(m, e)
    if wr < 0:
        t5 = t5 - _PI if t5 > 0.0 else t5 + _PI
        t6, g6, h6 = -t6, -g6, -h6
        t7 = t7 - _PI if t7 > 0.0 else t7 + _PI
    w0, w1, w2, _, w4, w5, w6 = w
    r1, r2, r3 = t1 - s0, t2 - s1, t3 - s2
    r5, r6, r7 = t5 - s4, t6 - s5, t7 - s6
    a1, a2, a3 = w0 * r1, w1 * r2, w2 * r3
    a5, a6, a7 = w4 * r5, w5 * r6, w6 * r7
    cost = base + a1 * r1 + a2 * r2 + a3 * r3 + a5 * r5 + a6 * r6 + a7 * r7
    grad = 2.0 * (a1 * g1 + a2 * g2 + a3 * g3 + a5 * g5 + a6 * g6 + a7 * g7)
    hess = 2.0 * (w0 * g1 * g1 + w1 * g2 * g2 + w2 * g3 * g3 + w4 * g5 * g5 + w5 * g6 * g6
                  + w6 * g7 * g7 + a1 * h1 + a2 * h2 + a3 * h3 + a5 * h5 + a6 * h6 + a7 * h7)
    return cost, grad, hess, (t1, t2, t3, t5, t6, t7)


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
