# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The joints of one elbow sign as closed-form functions of the elbow angle psi, on floats.

For one target and one elbow sign (A3 = ``el * t4``) every frame vector of the S-R-S solution
is linear in ``(cos psi, sin psi, 1)`` (Shimizu et al. 2008, section IV), and so is every
quantity the joints are read from (:func:`lwr4_fri_bridge.kinematics.srs.solve_branch`):

- A1 = ``atan2(N1, D1)``, A2 = ``atan2(sqrt(N1^2 + D1^2), C2)``, E1 = ``atan2(N3, D3)``;
- A4 = ``atan2(N5, D5)``, A5 = ``atan2(sqrt(N5^2 + D5^2), C6)``, A6 = ``atan2(N7, D7)``,

each ``N``, ``D``, ``C`` being ``fc cos psi + fs sin psi + fk`` (the shoulder +1, wrist +1
branch; the other branches flip A1, E1 (A4, A6) by pi and negate A2 (A5)). A
:data:`Forms` tuple holds the 30 coefficients. From them the joint values and their first
and second derivatives in psi are exact and cheap, which is what the nearest-solution
search (:mod:`lwr4_fri_bridge.kinematics.nearest`) and the feasible-interval computation
(:mod:`lwr4_fri_bridge.kinematics.elbow_intervals`) need.

The extrema of an ``atan2(N, D)`` joint over psi lie where ``N' D - N D'`` vanishes, which is
again one sinusoid, so the range a joint covers over an interval of psi is closed-form too
(:func:`tangent_range`, :func:`sinusoid_range`).

**Compiled mirror.** ``kinematics/csrc/forms.c`` is a line-by-line C port of this module (the
kernel of :mod:`lwr4_fri_bridge.kinematics.fast`): a change here must be made there too;
test/test_ik_kernel.py compares the two.
"""

from __future__ import annotations

import math

from lwr4_fri_bridge.kinematics.chain import D_SE
from lwr4_fri_bridge.kinematics.srs import Geometry, wrap_angle
from lwr4_fri_bridge.robot_types import JointLimits

_PI = math.pi
_TWO_PI = 2.0 * math.pi

#: 30 floats: (fc, fs, fk) of N1, D1, C2, N3, D3, N5, D5, C6, N7, D7 (see the module docstring).
Forms = tuple[float, ...]

#: Offsets of the forms in a :data:`Forms` tuple.
N1, D1, C2, N3, D3, N5, D5, C6, N7, D7 = range(0, 30, 3)


def elbow_forms(g: Geometry, el: int) -> Forms:
    """
    Return the coefficients of the joint forms of elbow sign ``el`` for one target.

    :param g: arm triangle of the target (:func:`srs.geometry`)
    :param el: elbow sign, +1 or -1
    """
    ux, uy, uz = g.u
    nx, ny, nz = g.n
    bx, by, bz = g.b
    k = el / D_SE
    ka, kr = k * g.a, k * g.r
    ha, hr = g.a / D_SE, g.r / D_SE
    c4, s4 = g.c4, el * g.s4
    t = g.target
    # Frame vectors as (cos psi, sin psi, 1) parts, m = cos psi n + sin psi b:
    # x3 = el (r u - a m) / D_SE, y3 = -(a u + r m) / D_SE, z3 = el (sin psi n - cos psi b).
    # x4 = c4 x3 + s4 y3 and z4 = s4 x3 - c4 y3 (s4 with the elbow sign).
    # x4 (c4 x3 + s4 y3), per base axis and part.
    x4 = [c4 * (-ka) * nx + s4 * (-hr) * nx, c4 * (-ka) * bx + s4 * (-hr) * bx,
          c4 * kr * ux + s4 * (-ha) * ux,
          c4 * (-ka) * ny + s4 * (-hr) * ny, c4 * (-ka) * by + s4 * (-hr) * by,
          c4 * kr * uy + s4 * (-ha) * uy,
          c4 * (-ka) * nz + s4 * (-hr) * nz, c4 * (-ka) * bz + s4 * (-hr) * bz,
          c4 * kr * uz + s4 * (-ha) * uz]
    # z4 (s4 x3 - c4 y3).
    z4 = [s4 * (-ka) * nx + c4 * hr * nx, s4 * (-ka) * bx + c4 * hr * bx,
          s4 * kr * ux + c4 * ha * ux,
          s4 * (-ka) * ny + c4 * hr * ny, s4 * (-ka) * by + c4 * hr * by,
          s4 * kr * uy + c4 * ha * uy,
          s4 * (-ka) * nz + c4 * hr * nz, s4 * (-ka) * bz + c4 * hr * bz,
          s4 * kr * uz + c4 * ha * uz]
    x7x, x7y, x7z = t[0], t[4], t[8]
    y7x, y7y, y7z = t[1], t[5], t[9]
    z7x, z7y, z7z = t[2], t[6], t[10]
    # z3 . z7 (z3 has no constant part).
    kyc = -el * (bx * z7x + by * z7y + bz * z7z)
    kys = el * (nx * z7x + ny * z7y + nz * z7z)
    out = [
        -hr * ny, -hr * by, -ha * uy,            # N1 = y3 . y
        -hr * nx, -hr * bx, -ha * ux,            # D1 = y3 . x
        hr * nz, hr * bz, ha * uz,               # C2 = -y3 . z
        el * bz, -el * nz, 0.0,                  # N3 = -z3 . z
        -ka * nz, -ka * bz, kr * uz,             # D3 = x3 . z
        -kyc, -kys, 0.0,                         # N5 = -z3 . z7
    ]
    for v, (wx, wy, wz), sign in ((x4, (z7x, z7y, z7z), -1.0), (z4, (z7x, z7y, z7z), 1.0),
                                  (z4, (y7x, y7y, y7z), -1.0), (z4, (x7x, x7y, x7z), 1.0)):
        out.append(sign * (v[0] * wx + v[3] * wy + v[6] * wz))
        out.append(sign * (v[1] * wx + v[4] * wy + v[7] * wz))
        out.append(sign * (v[2] * wx + v[5] * wy + v[8] * wz))
    return tuple(out)


def form_roots(fc: float, fs: float, fk: float) -> tuple[float, ...]:
    """Return the psi in (-pi, pi] with ``fc cos psi + fs sin psi + fk = 0`` (0, 1 or 2)."""
    norm = math.hypot(fc, fs)
    if norm < 1e-14:
        return ()
    x = -fk / norm
    if x > 1.0 or x < -1.0:
        return ()
    centre, half = math.atan2(fs, fc), math.acos(x)
    return (wrap_angle(centre - half), wrap_angle(centre + half))


def limit_cuts(f: Forms, limits: JointLimits) -> list[float]:
    """
    Return every psi in (-pi, pi] where a joint of this elbow sign meets a limit, sorted.

    Also the points where A2 or A5 pass 0 or pi (A1 and E1, or A4 and A6, jump by pi there).
    The same points serve all four shoulder and wrist branches (a flip changes the sign of
    both sides of each equation).

    :param f: the forms of one elbow sign
    :param limits: joint limits
    """
    cuts: list[float] = []
    for joint, n, d in ((0, N1, D1), (2, N3, D3), (4, N5, D5), (6, N7, D7)):
        for lim in (limits.lower[joint], limits.upper[joint]):
            cl, sl = math.cos(lim), math.sin(lim)
            cuts.extend(form_roots(f[n] * cl - f[d] * sl, f[n + 1] * cl - f[d + 1] * sl,
                                   f[n + 2] * cl - f[d + 2] * sl))
    for joint, k in ((1, C2), (5, C6)):
        for level in (math.cos(limits.lower[joint]), math.cos(limits.upper[joint]), 1.0, -1.0):
            cuts.extend(form_roots(f[k], f[k + 1], f[k + 2] - level))
    cuts.sort()
    return cuts


def joint_values(f: Forms, c: float, s: float) -> tuple[float, float, float, float, float, float]:
    """
    Return A1, A2, E1, A4, A5, A6 of the shoulder +1, wrist +1 branch at ``(cos, sin)`` psi.

    :param f: the forms of one elbow sign
    :param c: cos psi
    :param s: sin psi
    """
    n1 = f[0] * c + f[1] * s + f[2]
    d1 = f[3] * c + f[4] * s + f[5]
    n5 = f[15] * c + f[16] * s + f[17]
    d5 = f[18] * c + f[19] * s + f[20]
    return (math.atan2(n1, d1),
            math.atan2(math.sqrt(n1 * n1 + d1 * d1), f[6] * c + f[7] * s + f[8]),
            math.atan2(f[9] * c + f[10] * s + f[11], f[12] * c + f[13] * s + f[14]),
            math.atan2(n5, d5), math.atan2(math.sqrt(n5 * n5 + d5 * d5),
                                           f[21] * c + f[22] * s + f[23]),
            math.atan2(f[24] * c + f[25] * s + f[26], f[27] * c + f[28] * s + f[29]))


def sinusoid_range(fc: float, fs: float, fk: float, lo: float, hi: float) -> tuple[float, float]:
    """
    Return the lowest and highest value of ``fc cos psi + fs sin psi + fk`` on [lo, hi].

    :param lo: start of the interval, rad
    :param hi: end of the interval, rad (``lo <= hi <= lo + 2 pi``)
    """
    a = fc * math.cos(lo) + fs * math.sin(lo) + fk
    b = fc * math.cos(hi) + fs * math.sin(hi) + fk
    low, high = min(a, b), max(a, b)
    norm = math.hypot(fc, fs)
    peak = math.atan2(fs, fc)
    if _inside(peak, lo, hi):
        high = fk + norm
    if _inside(peak + _PI, lo, hi):
        low = fk - norm
    return low, high


def _inside(x: float, lo: float, hi: float) -> bool:
    """Return True if the angle ``x`` (any turn) lies in [lo, hi]."""
    return lo + (x - lo) % _TWO_PI <= hi


def tangent_range(f: Forms, n: int, d: int, lo: float, hi: float) -> tuple[float, float]:
    """
    Return the unwrapped range ``(low, high)`` of ``atan2(N, D)`` over psi in [lo, hi].

    The angle is followed continuously from ``lo`` (no jump at +-pi), so ``high - low`` may
    exceed 2 pi; the joint's wrapped values all lie in that range modulo 2 pi.

    :param f: the forms of one elbow sign
    :param n: offset of the numerator form in ``f``
    :param d: offset of the denominator form in ``f``
    :param lo: start of the interval, rad
    :param hi: end of the interval, rad (``lo <= hi``)
    """
    nc, ns, nk, dc, ds, dk = f[n], f[n + 1], f[n + 2], f[d], f[d + 1], f[d + 2]
    # d/dpsi atan2(N, D) has the sign of N' D - N D' = p0 + ps sin psi + pc cos psi.
    p0, ps, pc = ns * dc - nc * ds, nk * dc - nc * dk, ns * dk - nk * ds
    points = [lo]
    for root in form_roots(pc, ps, p0):
        x = lo + (root - lo) % _TWO_PI
        if x < hi:
            points.append(x)
    points.sort()
    points.append(hi)
    c, s = math.cos(lo), math.sin(lo)
    prev = math.atan2(nc * c + ns * s + nk, dc * c + ds * s + dk)
    value = low = high = prev
    for k in range(1, len(points)):
        x0, x1 = points[k - 1], points[k]
        c, s = math.cos(x1), math.sin(x1)
        angle = math.atan2(nc * c + ns * s + nk, dc * c + ds * s + dk)
        step = wrap_angle(angle - prev)
        mid = 0.5 * (x0 + x1)
        slope = p0 + ps * math.sin(mid) + pc * math.cos(mid)
        if slope > 0.0 and step < 0.0:
            step += _TWO_PI
        elif slope < 0.0 and step > 0.0:
            step -= _TWO_PI
        value += step
        prev = angle
        low, high = min(low, value), max(high, value)
    return low, high


def angle_gap(x: float, low: float, high: float) -> float:
    """Return the distance of the angle ``x`` from the arc [low, high] (any turn), >= 0."""
    half = 0.5 * (high - low)
    if half >= _PI:
        return 0.0
    return max(0.0, abs(wrap_angle(x - (low + half))) - half)
