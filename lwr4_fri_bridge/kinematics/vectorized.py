# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
numpy versions of the closed-form S-R-S branches in :mod:`lwr4_fri_bridge.kinematics.srs`.

The same formulas as the scalar functions there, on arrays: many poses at once (the batch
inverse kinematics) or one pose at many elbow angles (reference grids in the tests).
Arrays broadcast against each other; angles in radians, lengths in metres.
"""

from __future__ import annotations

from typing import NamedTuple

from lwr4_fri_bridge.kinematics.chain import D_BS, D_EW, D_SE, D_WF
from lwr4_fri_bridge.kinematics.srs import AXIS_EPS, Geometry, REACH_M, SINGULAR_EPS
from lwr4_fri_bridge.robot_types import FloatArray
import numpy as np

_PI = np.pi


class GeometryArrays(NamedTuple):
    """Arm triangles of many targets; fields as :class:`srs.Geometry`, one row per target."""

    u: FloatArray      # (..., 3)
    n: FloatArray      # (..., 3)
    b: FloatArray      # (..., 3)
    dist: FloatArray
    a: FloatArray
    r: FloatArray
    t4: FloatArray
    c4: FloatArray
    s4: FloatArray
    rho: FloatArray
    x7: FloatArray     # (..., 3) flange x axis
    y7: FloatArray
    z7: FloatArray
    reachable: np.ndarray  # bool


def flip(x: FloatArray) -> FloatArray:
    """Return ``x + pi`` wrapped into (-pi, pi] for ``x`` in (-pi, pi]."""
    return np.where(x > 0.0, x - _PI, x + _PI)


def wrap(x: FloatArray) -> FloatArray:
    """Return ``x`` wrapped into (-pi, pi]."""
    return _PI - np.mod(_PI - x, 2.0 * _PI)


def reference_directions(u: FloatArray) -> FloatArray:
    """Return the psi = 0 elbow direction for unit shoulder-to-wrist vectors ``u`` (..., 3)."""
    ux, uy, uz = u[..., 0], u[..., 1], u[..., 2]
    h = np.hypot(ux, uy)
    on_axis = h < AXIS_EPS
    with np.errstate(divide='ignore', invalid='ignore'):
        n = np.stack((-uz * ux / h, -uz * uy / h, h), axis=-1)
    if np.any(on_axis):
        v = np.stack((-uz, np.zeros_like(uz), np.zeros_like(uz)), axis=-1)
        v = v - np.sum(v * u, axis=-1, keepdims=True) * u
        v = v / np.linalg.norm(v, axis=-1, keepdims=True)
        n = np.where(on_axis[..., None], v, n)
    return n


def geometry_arrays(rows: FloatArray) -> GeometryArrays:
    """
    Return the arm triangles of flange poses given as (..., 3, 4) or (..., 4, 4) arrays.

    Unreachable targets get ``reachable`` False and harmless finite values.

    :param rows: flange poses in the base frame
    """
    rot, p = rows[..., :3, :3], rows[..., :3, 3]
    z7 = rot[..., :, 2]
    w = p - D_WF * z7
    w[..., 2] -= D_BS
    dist = np.linalg.norm(w, axis=-1)
    inner = abs(D_SE - D_EW)
    reachable = (dist <= REACH_M * (1.0 + 1e-12)) & (dist > inner)
    dist_c = np.clip(dist, inner * 1.5, REACH_M)
    u = w / dist_c[..., None]
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    n = reference_directions(u)
    b = np.cross(u, n)
    gap = D_SE + D_EW - dist_c
    d3_minus_a = gap * (D_EW - D_SE + dist_c) / (2.0 * dist_c)
    a = D_SE - d3_minus_a
    r = np.sqrt(np.maximum(0.0, d3_minus_a * (D_SE + a)))
    t4 = np.arctan2(r, a) + np.arctan2(r, dist_c - a)
    return GeometryArrays(u, n, b, dist, a, r, t4, np.cos(t4), np.sin(t4),
                          np.hypot(w[..., 0], w[..., 1]), rot[..., :, 0].copy(),
                          rot[..., :, 1].copy(), z7.copy(), reachable)


def geometry_of(g: Geometry) -> GeometryArrays:
    """Return one scalar :class:`srs.Geometry` as arrays of shape (1,)."""
    rows = g.target

    def vec(v: tuple[float, ...]) -> FloatArray:
        return np.array([v], dtype=np.float64)

    return GeometryArrays(vec(g.u), vec(g.n), vec(g.b), vec((g.dist,))[:, 0],
                          vec((g.a,))[:, 0], vec((g.r,))[:, 0], vec((g.t4,))[:, 0],
                          vec((g.c4,))[:, 0], vec((g.s4,))[:, 0], vec((g.rho,))[:, 0],
                          vec((rows[0], rows[4], rows[8])), vec((rows[1], rows[5], rows[9])),
                          vec((rows[2], rows[6], rows[10])), np.array([True]))


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def branch_arrays(g: GeometryArrays, cpsi: FloatArray, spsi: FloatArray, el: int,
                  seed_a1: FloatArray, seed_a4: FloatArray,
                  e1: float | None = None) -> FloatArray:
    """
    Return the joint vectors (..., 7) of the branch (shoulder +1, elbow ``el``, wrist +1).

    The array version of :func:`srs.solve_branch` (same residual formulas for E1, A6).

    :param g: arm triangles
    :param cpsi: cos psi, broadcasting against the triangles
    :param spsi: sin psi
    :param el: elbow sign, +1 or -1
    :param seed_a1: A1 used at a shoulder singularity
    :param seed_a4: A4 used at a wrist singularity
    :param e1: E1 wanted at a shoulder singularity
    """
    c, s = cpsi[..., None], spsi[..., None]
    m = c * g.n + s * g.b
    a, r = g.a[..., None], g.r[..., None]
    y3 = -(a * g.u + r * m) / D_SE
    z3 = el * np.cross(m, g.u)
    x3 = (el / D_SE) * (r * g.u - a * m)
    with np.errstate(divide='ignore', invalid='ignore'):
        s2 = np.hypot(y3[..., 0], y3[..., 1])
        c2 = -y3[..., 2]
        t2 = np.arctan2(s2, c2)
        regular = s2 > SINGULAR_EPS
        if e1 is not None:
            # Only A1 + E1 is defined: E1 as wanted, A1 the rest.
            seed_a1 = wrap(np.arctan2(x3[..., 1], c2 * x3[..., 0] + s2 * x3[..., 2]) - e1)
        t1 = np.where(regular, np.arctan2(y3[..., 1], y3[..., 0]), seed_a1)
        c1 = np.where(regular, y3[..., 0] / s2, np.cos(seed_a1))
        s1 = np.where(regular, y3[..., 1] / s2, np.sin(seed_a1))
        t3 = np.arctan2(c1 * x3[..., 1] - s1 * x3[..., 0],
                        c2 * (c1 * x3[..., 0] + s1 * x3[..., 1]) + s2 * x3[..., 2])
        c4, s4 = g.c4[..., None], el * g.s4[..., None]
        x4 = c4 * x3 + s4 * y3
        z4 = s4 * x3 - c4 * y3
        kx, ky, kz = _dot(x4, g.z7), _dot(z3, g.z7), _dot(z4, g.z7)
        s6 = np.hypot(kx, ky)
        t6 = np.arctan2(s6, kz)
        regular = s6 > SINGULAR_EPS
        t5 = np.where(regular, np.arctan2(-ky, -kx), seed_a4)
        c5 = np.where(regular, -kx / s6, np.cos(seed_a4))[..., None]
        s5 = np.where(regular, -ky / s6, np.sin(seed_a4))[..., None]
        x5 = c5 * x4 + s5 * z3
        y6 = c5 * z3 - s5 * x4
        x6 = kz[..., None] * x5 + s6[..., None] * z4
        t7 = np.arctan2(_dot(y6, g.x7), _dot(x6, g.x7))
    t4 = np.broadcast_to(el * g.t4, t1.shape)
    return np.stack((t1, t2, t3, t4, t5, t6, t7), axis=-1)


def flip_shoulder(q: FloatArray) -> FloatArray:
    """Return the other shoulder branches ``(A1 + pi, -A2, E1 + pi)`` of (..., 7) arrays."""
    out = q.copy()
    out[..., 0] = flip(q[..., 0])
    out[..., 1] = -q[..., 1]
    out[..., 2] = flip(q[..., 2])
    return out


def flip_wrist(q: FloatArray) -> FloatArray:
    """Return the other wrist branches ``(A4 + pi, -A5, A6 + pi)`` of (..., 7) arrays."""
    out = q.copy()
    out[..., 4] = flip(q[..., 4])
    out[..., 5] = -q[..., 5]
    out[..., 6] = flip(q[..., 6])
    return out


def seed_arms(q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """
    Return psi, the wrist centre's distance from the A1 axis and the elbow (relative to S).

    The array version of ``srs._seed_arm`` for joint vectors (..., 7).

    :param q: joint vectors, rad
    """
    c, s = np.cos(q[..., :4]), np.sin(q[..., :4])
    c1, c2, c3, c4 = c[..., 0], c[..., 1], c[..., 2], c[..., 3]
    s1, s2, s3, s4 = s[..., 0], s[..., 1], s[..., 2], s[..., 3]
    x2 = np.stack((c2 * c1, c2 * s1, s2), axis=-1)
    y2 = np.stack((-s1, c1, np.zeros_like(c1)), axis=-1)
    z2 = np.stack((-s2 * c1, -s2 * s1, c2), axis=-1)
    x3 = c3[..., None] * x2 + s3[..., None] * y2
    z3 = c3[..., None] * y2 - s3[..., None] * x2
    z4 = s4[..., None] * x3 + c4[..., None] * z2
    e = D_SE * z2
    w = e + D_EW * z4
    u = w / np.linalg.norm(w, axis=-1, keepdims=True)
    n = reference_directions(u)
    b = np.cross(u, n)
    el = np.where(np.copysign(1.0, q[..., 3]) > 0.0, 1.0, -1.0)
    m = el[..., None] * np.cross(u, z3)
    psi = np.arctan2(_dot(m, b), _dot(m, n))
    return psi, np.hypot(w[..., 0], w[..., 1]), e
