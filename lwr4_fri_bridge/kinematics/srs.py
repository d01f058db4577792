# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Closed-form inverse kinematics of the LWR4+ as an S-R-S arm with the elbow (arm) angle.

The LWR4+ has a spherical shoulder (A1, A2, E1 intersect at the shoulder centre S), an elbow
(A3) and a spherical wrist (A4, A5, A6 intersect at the wrist centre W). The wrist centre
fixes the shoulder-elbow-wrist triangle, so A3 follows from the distance ``|SW|``; the elbow
E is free on a circle about the line SW (the redundancy), and the shoulder and wrist angles
follow from where E is on that circle (Shimizu et al. 2008, *Analytical inverse kinematic
computation for 7-DOF redundant manipulators with joint limits and its application to
redundancy resolution*, IEEE T-RO 24(5)). Everything is exact: no iteration.

**Elbow angle psi.** Let ``u`` be the unit vector from S to W and ``n`` the unit vector
perpendicular to ``u`` in the vertical plane that holds the A1 axis and W, pointing up (to
+z of the base): ``n = (z0 - (z0 . u) u) / |...|``. In that plane E1 is 0 (or +-pi, on a
flipped shoulder), so it is the reference plane of Shimizu et al. The elbow angle psi is the
right-handed angle about ``u`` from ``n`` to the elbow's direction ``m`` (the unit vector from
the axis SW to E): ``psi = 0`` is the elbow straight up in the vertical plane, ``psi = pi``
straight down, ``psi = +pi/2`` to the left seen from S towards W. ``m`` is taken from the
elbow axis (``m = sign(A3) * u x z3``), so psi stays defined when the arm is stretched.
psi does not depend on the solution family: the eight branches at one psi share the elbow
position. When W lies on the A1 axis (horizontal part of ``u`` below ``AXIS_EPS``) the
vertical plane is undefined and ``n`` uses the base x axis as the plane's direction.

**Families.** The branches at one psi are told apart by the signs of A2 (shoulder), A3
(elbow) and A5 (wrist), each +1 or -1 (``math.copysign``: -0.0 counts as -1):
:class:`Family`. The shoulder flip is ``(A1 + pi, -A2, E1 + pi)``, the wrist flip
``(A4 + pi, -A5, A6 + pi)``; the elbow flip mirrors the arm about its plane.

**Singularities** (all handled with a continuous, finite choice, never a NaN):

- wrist, ``|sin A5| < SINGULAR_EPS``: only A4 + A6 is defined; A4 keeps the seed's value and A6
  takes the rest. Near (not at) it the exact solution is unique per family and continuous, and
  the seed-nearest choice switches the wrist family instead of flipping A4 by pi;
- shoulder, ``|sin A2| < SINGULAR_EPS`` (elbow on the A1 axis): A1 keeps the seed's value and
  E1 takes the rest;
- elbow stretched (A3 = 0): the elbow position no longer shows psi, but the arm's plane does,
  so psi (and the seed's psi) stays meaningful and the solution is continuous in psi;
- W on or near the A1 axis: the reference plane turns quickly about the axis there, so holding
  the seed's psi would swing A1. :func:`seed_elbow_angle` therefore blends from the seed's psi
  (farther than ``BLEND_FAR_M`` from the axis) to the psi that keeps the elbow nearest to the
  seed's elbow (closer than ``BLEND_NEAR_M``), which keeps A1 at the seed's value in the limit.
  It is the start of the nearest-solution search when the elbow circle is small, and the psi
  of the ``e1`` mode when every psi gives that E1.

The limit and argument checks of the solvers are in :mod:`lwr4_fri_bridge.kinematics.checks`.

Units: radians and metres; joint vectors in FRI order (A1, A2, E1, A3, A4, A5, A6).

**Compiled mirror.** ``kinematics/csrc/srs.c`` is a line-by-line C port of :func:`geometry`,
:func:`solve_branch` and :func:`seed_elbow_angle` (the kernel of
:mod:`lwr4_fri_bridge.kinematics.fast`): a change here must be made there too;
test/test_ik_kernel.py compares the two.
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import NamedTuple

from lwr4_fri_bridge.errors import UnreachableError
from lwr4_fri_bridge.kinematics.chain import D_BS, D_EW, D_SE, D_WF, joint_floats
from lwr4_fri_bridge.kinematics.frames import compose_frames, Frame12, inverse_frame, rigid_frame
from lwr4_fri_bridge.robot_types import FloatArray

#: Below this ``|sin|`` of A2 or A5 the shoulder or wrist counts as singular (seed rule).
SINGULAR_EPS = 1e-10
#: Below this horizontal part of the unit vector ``u`` W counts as on the A1 axis.
AXIS_EPS = 1e-12
#: Default inverse kinematics: below this distance of W from the A1 axis, keep the elbow.
BLEND_NEAR_M = 0.01
#: Default inverse kinematics: beyond this distance of W from the A1 axis, keep psi.
BLEND_FAR_M = 0.05
#: Default weights of the joint distance to the seed (A1, A2, E1, A3, A4, A5, A6), see
#: :mod:`lwr4_fri_bridge.kinematics.nearest`: moving the joints near the base costs most.
DEFAULT_WEIGHTS = (3.0, 2.0, 1.5, 1.5, 1.0, 1.0, 1.0)
#: Largest distance between shoulder and wrist centre, metres.
REACH_M = D_SE + D_EW

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_D3_INV = 1.0 / D_SE


class Family(NamedTuple):
    """Solution family: signs (+1 or -1) of A2 (shoulder), A3 (elbow) and A5 (wrist)."""

    shoulder: int
    elbow: int
    wrist: int


class Solution(NamedTuple):
    """One inverse kinematics branch."""

    q: FloatArray
    family: Family
    elbow_angle: float
    within_limits: bool


#: The eight families in a fixed order.
FAMILIES = tuple(Family(s, e, w) for s in (1, -1) for e in (1, -1) for w in (1, -1))


def wrap_angle(x: float) -> float:
    """Return ``x`` wrapped into (-pi, pi]."""
    if -_PI < x <= _PI:
        return x
    x = math.fmod(x + _PI, _TWO_PI)
    if x <= 0.0:
        x += _TWO_PI
    return x - _PI


def _flip(x: float) -> float:
    """Return ``x + pi`` wrapped into (-pi, pi] for ``x`` in (-pi, pi]."""
    return x - _PI if x > 0.0 else x + _PI


def _sign(x: float) -> int:
    return 1 if math.copysign(1.0, x) > 0.0 else -1


class Geometry(NamedTuple):
    """The shoulder-elbow-wrist triangle of one target (all in base coordinates)."""

    u: tuple[float, float, float]   # unit S -> W
    n: tuple[float, float, float]   # reference elbow direction (psi = 0)
    b: tuple[float, float, float]   # u x n (psi = +pi/2)
    dist: float                     # |SW|, m
    a: float                        # distance from S along u to the elbow circle's centre, m
    r: float                        # radius of the elbow circle, m
    t4: float                       # |A3|, rad
    c4: float                       # cos |A3|
    s4: float                       # sin |A3|
    rho: float                      # distance of W from the A1 axis, m
    target: Frame12                 # flange pose, 3x4 row-major


def reference_direction(ux: float, uy: float, uz: float) -> tuple[float, float, float]:
    """
    Return the psi = 0 elbow direction ``n`` for the unit shoulder-to-wrist vector ``u``.

    :param ux: x of ``u``
    :param uy: y of ``u``
    :param uz: z of ``u``
    """
    h = math.sqrt(ux * ux + uy * uy)
    if h < AXIS_EPS:
        # W on the A1 axis: the plane through the base x axis, with the limit direction
        # (-uz, 0, 0) made exactly perpendicular to u.
        vx = -uz - (-uz * ux) * ux
        vy = -(-uz * ux) * uy
        vz = -(-uz * ux) * uz
        norm = math.sqrt(vx * vx + vy * vy + vz * vz)
        return (vx / norm, vy / norm, vz / norm)
    return (-uz * ux / h, -uz * uy / h, h)


def target_rows(pose: Sequence[Sequence[float]] | FloatArray,
                tool: Sequence[Sequence[float]] | FloatArray | None) -> Frame12:
    """
    Return the flange pose for a tool pose, as 12 floats (3x4 row-major).

    :param pose: 4x4 pose of the tool (or flange) in the base frame, metres
    :param tool: 4x4 transform flange -> tool, or None for the flange
    :raises ValueError: if a transform is not a finite rigid 4x4 matrix
    """
    rows = rigid_frame(pose, 'pose')
    if tool is None:
        return rows
    return compose_frames(rows, inverse_frame(rigid_frame(tool, 'tool')))


def geometry(rows: Frame12) -> Geometry:
    """
    Return the arm triangle for a flange pose.

    :param rows: flange pose in the base frame, 3x4 row-major floats
    :raises UnreachableError: if the wrist centre is out of the arm's reach
    """
    wx = rows[3] - D_WF * rows[2]
    wy = rows[7] - D_WF * rows[6]
    wz = rows[11] - D_WF * rows[10] - D_BS
    dist = math.sqrt(wx * wx + wy * wy + wz * wz)
    if dist > REACH_M:
        if dist > REACH_M * (1.0 + 1e-12):
            msg = (f'pose is out of reach: its wrist centre is {dist:.3f} m from the shoulder; '
                   f'reach is {REACH_M:.3f} m ({dist - REACH_M:.3f} m too far)')
            raise UnreachableError(msg, dist - REACH_M)
        dist = REACH_M  # rounding of a stretched arm
    inner = abs(D_SE - D_EW)
    if dist <= inner:
        msg = (f'pose is out of reach: its wrist centre is {dist:.3f} m from the shoulder; '
               f'the folded arm needs at least {inner:.3f} m ({inner - dist:.3f} m too near)')
        raise UnreachableError(msg, inner - dist)
    ux, uy, uz = wx / dist, wy / dist, wz / dist
    nx, ny, nz = reference_direction(ux, uy, uz)
    # d3 - a, written so that it is exact for a stretched arm (no cancellation).
    gap = D_SE + D_EW - dist
    d3_minus_a = gap * (D_EW - D_SE + dist) / (2.0 * dist)
    a = D_SE - d3_minus_a
    r = math.sqrt(max(0.0, d3_minus_a * (D_SE + a)))
    # |A3| is the sum of the triangle's angles at S and at W (exterior angle at E).
    t4 = math.atan2(r, a) + math.atan2(r, dist - a)
    return Geometry((ux, uy, uz), (nx, ny, nz),
                    (uy * nz - uz * ny, uz * nx - ux * nz, ux * ny - uy * nx),
                    dist, a, r, t4, math.cos(t4), math.sin(t4),
                    math.sqrt(wx * wx + wy * wy), rows)


def solve_branch(g: Geometry, cpsi: float, spsi: float, el: int, seed_a1: float,
                 seed_a4: float, e1: float | None = None
                 ) -> tuple[float, float, float, float, float, float, float]:
    """
    Return the joint angles of the branch (shoulder +1, elbow ``el``, wrist +1) at one psi.

    The other shoulder and wrist branches follow by :func:`flip_shoulder` and
    :func:`flip_wrist`. E1 and A6 are computed from the residual rotation of the frames that
    A1, A2 (and A4, A5) actually produce, so the result reproduces the pose to rounding even
    at a singularity.

    :param g: arm triangle of the target
    :param cpsi: cos psi
    :param spsi: sin psi
    :param el: elbow sign, +1 or -1
    :param seed_a1: A1 used when the shoulder is singular, rad
    :param seed_a4: A4 used when the wrist is singular, rad
    :param e1: E1 wanted when the shoulder is singular (A1 then takes the rest), rad
    """
    ux, uy, uz = g.u
    nx, ny, nz = g.n
    bx, by, bz = g.b
    a, r = g.a, g.r
    mx, my, mz = cpsi * nx + spsi * bx, cpsi * ny + spsi * by, cpsi * nz + spsi * bz
    # Frame 3: y3 = -upper arm, z3 = elbow axis = el (m x u), x3 = y3 x z3.
    y3x, y3y, y3z = (-(a * ux + r * mx) * _D3_INV, -(a * uy + r * my) * _D3_INV,
                     -(a * uz + r * mz) * _D3_INV)
    z3x, z3y, z3z = el * (my * uz - mz * uy), el * (mz * ux - mx * uz), el * (mx * uy - my * ux)
    k = el * _D3_INV
    x3x, x3y, x3z = k * (r * ux - a * mx), k * (r * uy - a * my), k * (r * uz - a * mz)
    # Shoulder: y3 = (c1 s2, s1 s2, -c2).
    s2 = math.sqrt(y3x * y3x + y3y * y3y)
    c2 = -y3z
    t2 = math.atan2(s2, c2)
    if s2 > SINGULAR_EPS:
        t1 = math.atan2(y3y, y3x)
        c1, s1 = y3x / s2, y3y / s2
    elif e1 is None:
        t1 = seed_a1
        c1, s1 = math.cos(t1), math.sin(t1)
    else:
        # Only A1 + E1 is defined: E1 as wanted, A1 the rest.
        t1 = wrap_angle(math.atan2(x3y, c2 * x3x + s2 * x3z) - e1)
        c1, s1 = math.cos(t1), math.sin(t1)
    # E1 from x3 in frame 2 (X2 = (c2 c1, c2 s1, s2), Y2 = (-s1, c1, 0)).
    t3 = math.atan2(c1 * x3y - s1 * x3x, c2 * (c1 * x3x + s1 * x3y) + s2 * x3z)
    # Frame 4.
    c4, s4 = g.c4, el * g.s4
    x4x, x4y, x4z = c4 * x3x + s4 * y3x, c4 * x3y + s4 * y3y, c4 * x3z + s4 * y3z
    z4x, z4y, z4z = s4 * x3x - c4 * y3x, s4 * x3y - c4 * y3y, s4 * x3z - c4 * y3z
    rows = g.target
    x7x, x7y, x7z = rows[0], rows[4], rows[8]
    z7x, z7y, z7z = rows[2], rows[6], rows[10]
    # Wrist: the flange z axis in frame 4 is (-c5 s6, -s5 s6, c6).
    kx = x4x * z7x + x4y * z7y + x4z * z7z
    ky = z3x * z7x + z3y * z7y + z3z * z7z
    kz = z4x * z7x + z4y * z7y + z4z * z7z
    s6 = math.sqrt(kx * kx + ky * ky)
    t6 = math.atan2(s6, kz)
    if s6 > SINGULAR_EPS:
        t5 = math.atan2(-ky, -kx)
        c5, s5 = -kx / s6, -ky / s6
    else:
        t5 = seed_a4
        c5, s5 = math.cos(t5), math.sin(t5)
    c6 = kz
    # A6 from x7 in frame 6: X6 = c6 (c5 X4 + s5 Y4) + s6 Z4, Y6 = c5 Y4 - s5 X4 (Y4 = z3).
    x5x, x5y, x5z = c5 * x4x + s5 * z3x, c5 * x4y + s5 * z3y, c5 * x4z + s5 * z3z
    y6x, y6y, y6z = c5 * z3x - s5 * x4x, c5 * z3y - s5 * x4y, c5 * z3z - s5 * x4z
    x6x, x6y, x6z = c6 * x5x + s6 * z4x, c6 * x5y + s6 * z4y, c6 * x5z + s6 * z4z
    t7 = math.atan2(y6x * x7x + y6y * x7y + y6z * x7z, x6x * x7x + x6y * x7y + x6z * x7z)
    return (t1, t2, t3, el * g.t4, t5, t6, t7)


def flip_shoulder(q: Sequence[float]) -> tuple[float, ...]:
    """Return the other shoulder branch ``(A1 + pi, -A2, E1 + pi)`` of the same pose."""
    return (_flip(q[0]), -q[1], _flip(q[2])) + tuple(q[3:])


def flip_wrist(q: Sequence[float]) -> tuple[float, ...]:
    """Return the other wrist branch ``(A4 + pi, -A5, A6 + pi)`` of the same pose."""
    return tuple(q[:4]) + (_flip(q[4]), -q[5], _flip(q[6]))


def branch_angles(g: Geometry, psi: float, family: Family, seed_a1: float = 0.0,
                  seed_a4: float = 0.0, e1: float | None = None) -> tuple[float, ...]:
    """
    Return the joint vector of one family at one elbow angle (no limit check).

    :param g: arm triangle of the target
    :param psi: elbow angle, rad
    :param family: which branch
    :param seed_a1: A1 used at a shoulder singularity, rad
    :param seed_a4: A4 used at a wrist singularity, rad
    :param e1: E1 wanted at a shoulder singularity, rad
    """
    q = solve_branch(g, math.cos(psi), math.sin(psi), family.elbow, seed_a1, seed_a4, e1)
    if family.shoulder < 0:
        q = flip_shoulder(q)
    if family.wrist < 0:
        q = flip_wrist(q)
    return q


def elbow_angle(q: Sequence[float] | FloatArray) -> float:
    """
    Return the elbow angle psi of a joint vector (see the module docstring), rad.

    Holding this value constant while the pose changes keeps the elbow where it is relative
    to the vertical plane through the A1 axis and the wrist centre.

    :param q: joint vector, FRI order, rad
    :raises ValueError: if ``q`` is malformed
    """
    return _seed_arm(joint_floats(q))[0]


def solution_family(q: Sequence[float] | FloatArray) -> Family:
    """
    Return the family of a joint vector: signs of A2, A3 and A5.

    :param q: joint vector, FRI order, rad
    :raises ValueError: if ``q`` is malformed
    """
    v = joint_floats(q)
    return Family(_sign(v[1]), _sign(v[3]), _sign(v[5]))


def _seed_arm(q: tuple[float, ...]) -> tuple[float, float, tuple[float, float, float]]:
    """
    Return psi of ``q``, the distance of its wrist centre from the A1 axis, and its elbow E.

    Only the chain up to the wrist centre is evaluated (the frames as in ``chain._frames``).
    """
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c3, s3 = math.cos(q[2]), math.sin(q[2])
    c4, s4 = math.cos(q[3]), math.sin(q[3])
    x2x, x2y, x2z = c2 * c1, c2 * s1, s2
    y2x, y2y = -s1, c1
    z2x, z2y, z2z = -s2 * c1, -s2 * s1, c2
    x3x, x3y, x3z = c3 * x2x + s3 * y2x, c3 * x2y + s3 * y2y, c3 * x2z
    z3x, z3y, z3z = c3 * y2x - s3 * x2x, c3 * y2y - s3 * x2y, -s3 * x2z
    # Frame 4's z (forearm) = s4 x3 - c4 y3, with y3 = -z2.
    z4x, z4y, z4z = s4 * x3x + c4 * z2x, s4 * x3y + c4 * z2y, s4 * x3z + c4 * z2z
    ex, ey, ez = D_SE * z2x, D_SE * z2y, D_SE * z2z  # elbow relative to S
    wx, wy, wz = ex + D_EW * z4x, ey + D_EW * z4y, ez + D_EW * z4z
    dist = math.sqrt(wx * wx + wy * wy + wz * wz)
    ux, uy, uz = wx / dist, wy / dist, wz / dist
    nx, ny, nz = reference_direction(ux, uy, uz)
    bx, by, bz = uy * nz - uz * ny, uz * nx - ux * nz, ux * ny - uy * nx
    el = 1.0 if math.copysign(1.0, q[3]) > 0.0 else -1.0
    # m = el (u x z3): the elbow direction, defined from the elbow axis even when stretched.
    mx = el * (uy * z3z - uz * z3y)
    my = el * (uz * z3x - ux * z3z)
    mz = el * (ux * z3y - uy * z3x)
    psi = math.atan2(mx * bx + my * by + mz * bz, mx * nx + my * ny + mz * nz)
    return psi, math.sqrt(wx * wx + wy * wy), (ex, ey, ez)


def seed_elbow_angle(g: Geometry, seed: tuple[float, ...]) -> float:
    """
    Return the seed's elbow angle, blended near the A1 axis (see the module docstring).

    Far from the A1 axis it is the seed's own psi; near it, a blend towards the psi that puts
    the elbow nearest to the seed's elbow (see the module docstring).

    :param g: arm triangle of the target
    :param seed: seed joint vector as floats, rad
    """
    psi_hold, rho_seed, (ex, ey, ez) = _seed_arm(seed)
    rho = min(g.rho, rho_seed)
    if rho >= BLEND_FAR_M:
        return psi_hold
    ux, uy, uz = g.u
    # Seed elbow relative to the target's circle centre, projected off the axis SW.
    px, py, pz = ex - g.a * ux, ey - g.a * uy, ez - g.a * uz
    along = px * ux + py * uy + pz * uz
    px, py, pz = px - along * ux, py - along * uy, pz - along * uz
    if px * px + py * py + pz * pz < 1e-18:
        return psi_hold
    nx, ny, nz = g.n
    bx, by, bz = g.b
    psi_near = math.atan2(px * bx + py * by + pz * bz, px * nx + py * ny + pz * nz)
    t = max(0.0, min(1.0, (rho - BLEND_NEAR_M) / (BLEND_FAR_M - BLEND_NEAR_M)))
    weight = t * t * (3.0 - 2.0 * t)
    return wrap_angle(psi_near + weight * wrap_angle(psi_hold - psi_near))


def e1_elbow_angles(g: Geometry, e1: float) -> list[float] | None:
    """
    Return every elbow angle at which E1 can equal ``e1`` (0, 1 or 2 values).

    E1 = ``e1`` (or ``e1 + pi`` on the other shoulder branch) is one sinusoid equation in psi,
    ``P sin psi + Q cos psi + R = 0``, from the third row of the shoulder rotation. None means
    every psi works (the wrist centre on the A1 axis with ``e1`` 0 or pi).

    :param g: arm triangle of the target
    :param e1: the wanted E1, rad
    """
    se, ce = math.sin(e1), math.cos(e1)
    nz, bz, uz = g.n[2], g.b[2], g.u[2]
    p = D_SE * ce * nz - g.a * se * bz
    qq = -(g.a * se * nz + D_SE * ce * bz)
    rr = g.r * uz * se
    norm = math.hypot(p, qq)
    if norm < 1e-12:
        return None if abs(rr) < 1e-12 else []
    x = -rr / norm
    if x > 1.0 or x < -1.0:
        return []
    centre, half = math.atan2(p, qq), math.acos(x)
    if half < 1e-15:
        return [wrap_angle(centre)]
    return [wrap_angle(centre - half), wrap_angle(centre + half)]
