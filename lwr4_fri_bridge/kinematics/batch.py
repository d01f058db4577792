# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Batch inverse kinematics: many poses at once, vectorised with numpy.

Same rules and results as :func:`lwr4_fri_bridge.kinematics.solve.inverse_kinematics`, for planners
that solve whole paths or grids. With the compiled kernel built
(:mod:`lwr4_fri_bridge.kinematics.fast`) the default and the ``elbow_angle`` modes solve every
row in one call into it, with the single call's results. Otherwise, and for ``e1``: with
``elbow_angle`` or ``e1`` the closed-form branches of all poses are computed together with
numpy; without either (the nearest solution over every elbow angle and family,
:mod:`lwr4_fri_bridge.kinematics.nearest`) each pose goes through the scalar search, which does
not vectorise. Failures do not raise: their rows are NaN and ``ok`` is False.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

from lwr4_fri_bridge.errors import KinematicsError
from lwr4_fri_bridge.kinematics import fast
from lwr4_fri_bridge.kinematics.chain import D_SE
from lwr4_fri_bridge.kinematics.checks import check_redundancy_args, check_weights
from lwr4_fri_bridge.kinematics.solve import solve
from lwr4_fri_bridge.kinematics.srs import BLEND_FAR_M, BLEND_NEAR_M, Family
from lwr4_fri_bridge.kinematics.vectorized import (branch_arrays, flip_shoulder, flip_wrist,
                                                   geometry_arrays, GeometryArrays, seed_arms,
                                                   wrap)
from lwr4_fri_bridge.robot_types import FloatArray, JointLimits, LWR4_LIMITS, N_JOINTS
import numpy as np

_PI = np.pi


class BatchSolution(NamedTuple):
    """Result of :func:`inverse_kinematics_batch`."""

    q: FloatArray       # (N, 7) joint vectors, rad; NaN where ``ok`` is False
    ok: np.ndarray      # (N,) bool


def _seed_psi(g: GeometryArrays, seeds: FloatArray) -> FloatArray:
    """Return the seed's blended elbow angle per pose (array version of seed_elbow_angle)."""
    psi_hold, rho_seed, elbow = seed_arms(seeds)
    rho = np.minimum(g.rho, rho_seed)
    p = elbow - g.a[:, None] * g.u
    p = p - np.sum(p * g.u, axis=-1, keepdims=True) * g.u
    psi_near = np.arctan2(np.sum(p * g.b, axis=-1), np.sum(p * g.n, axis=-1))
    t = np.clip((rho - BLEND_NEAR_M) / (BLEND_FAR_M - BLEND_NEAR_M), 0.0, 1.0)
    weight = t * t * (3.0 - 2.0 * t)
    blended = wrap(psi_near + weight * wrap(psi_hold - psi_near))
    use_hold = (rho >= BLEND_FAR_M) | (np.sum(p * p, axis=-1) < 1e-18)
    return np.where(use_hold, psi_hold, blended)


def _e1_psis(g: GeometryArrays, e1: float, fallback: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Return (N, 2) elbow angles giving E1 = ``e1`` and their validity (as e1_elbow_angles)."""
    se, ce = np.sin(e1), np.cos(e1)
    nz, bz, uz = g.n[:, 2], g.b[:, 2], g.u[:, 2]
    p = D_SE * ce * nz - g.a * se * bz
    q = -(g.a * se * nz + D_SE * ce * bz)
    r = g.r * uz * se
    norm = np.hypot(p, q)
    with np.errstate(divide='ignore', invalid='ignore'):
        x = -r / norm
    degenerate = norm < 1e-12
    free = degenerate & (np.abs(r) < 1e-12)
    valid = ~degenerate & (np.abs(x) <= 1.0)
    centre = np.arctan2(p, q)
    half = np.arccos(np.clip(x, -1.0, 1.0))
    psis = np.stack((wrap(centre - half), wrap(centre + half)), axis=-1)
    psis[free] = fallback[free, None]
    ok = np.stack((valid | free, valid), axis=-1)
    return psis, ok


def inverse_kinematics_batch(poses: FloatArray, q_seeds: FloatArray, *,
                             tool: FloatArray | None = None,
                             elbow_angle: float | FloatArray | None = None,
                             e1: float | None = None,
                             family: Family | FloatArray | None = None,
                             weights: Sequence[float] | None = None,
                             limits: JointLimits = LWR4_LIMITS) -> BatchSolution:
    """
    Solve the inverse kinematics of N poses at once (the rules of ``inverse_kinematics``).

    :param poses: (N, 4, 4) poses of the tool (flange if ``tool`` is None) in the base frame
    :param q_seeds: (N, 7) seeds, or one (7,) seed for all, rad
    :param tool: 4x4 transform flange -> tool centre point, or None
    :param elbow_angle: elbow angle psi to hold, scalar or (N,), rad
    :param e1: value of E1 to hold, rad
    :param family: only this family, or one per pose as an (N, 3) array of signs, or None
    :param weights: seven weights of the distance to the seed
    :param limits: joint limits
    :return: :class:`BatchSolution` with q (N, 7) and ok (N,)
    :raises ValueError: on malformed arguments
    """
    poses_arr = np.asarray(poses, dtype=np.float64)
    if poses_arr.ndim != 3 or poses_arr.shape[1:] != (4, 4):
        raise ValueError(f'poses must have shape (N, 4, 4), got {poses_arr.shape}')
    count = poses_arr.shape[0]
    seeds = np.broadcast_to(np.asarray(q_seeds, dtype=np.float64), (count, N_JOINTS))
    if not (np.all(np.isfinite(poses_arr)) and np.all(np.isfinite(seeds))):
        raise ValueError('poses and seeds must be finite')
    check_redundancy_args(None if elbow_angle is None else 0.0, e1)
    families = None
    if family is not None:
        families = np.broadcast_to(np.asarray(family), (count, 3))
        if not np.all(np.abs(families) == 1):
            raise ValueError('family signs must be +1 or -1')
    w = np.array(check_weights(weights))
    flange = poses_arr
    if tool is not None:
        flange = poses_arr @ np.linalg.inv(np.asarray(tool, dtype=np.float64))
    if e1 is None:
        psi_rows = None if elbow_angle is None else np.broadcast_to(
            np.asarray(elbow_angle, dtype=np.float64), (count,))
        solved = _kernel_rows(flange, seeds, families, w, limits, psi_rows)
        if solved is not None:
            return solved
    if elbow_angle is None and e1 is None:
        return _nearest_rows(flange, seeds, families, w, limits)
    g = geometry_arrays(flange)
    a1, a4 = seeds[:, 0], seeds[:, 4]
    if e1 is not None:
        psis, psi_ok = _e1_psis(g, e1, _seed_psi(g, seeds))
    else:
        psi = wrap(np.broadcast_to(np.asarray(elbow_angle, dtype=np.float64), (count,)))
        psis, psi_ok = psi[:, None], np.ones((count, 1), dtype=bool)
    candidates, valid = [], []
    lower, upper = np.array(limits.lower), np.array(limits.upper)
    for k in range(psis.shape[1]):
        c, s = np.cos(psis[:, k]), np.sin(psis[:, k])
        for el in (1, -1):
            base = branch_arrays(g, c, s, el, a1, a4, e1)
            for q in (base, flip_wrist(base), flip_shoulder(base),
                      flip_wrist(flip_shoulder(base))):
                good = psi_ok[:, k] & np.all((q >= lower) & (q <= upper), axis=-1)
                if e1 is not None:
                    good &= np.abs(wrap(q[:, 2] - e1)) < 0.5 * _PI
                if families is not None:
                    sign = np.where(np.copysign(1.0, q[:, [1, 3, 5]]) > 0.0, 1, -1)
                    good &= np.all(sign == families, axis=-1)
                candidates.append(q)
                valid.append(good)
    cand = np.stack(candidates, axis=1)                   # (N, K, 7)
    good = np.stack(valid, axis=1) & g.reachable[:, None]  # (N, K)
    cost = np.where(good, np.sum(w * (cand - seeds[:, None, :]) ** 2, axis=-1), np.inf)
    pick = np.argmin(cost, axis=1)
    ok = good[np.arange(count), pick]
    q_out = cand[np.arange(count), pick].copy()
    q_out[~ok] = np.nan
    return BatchSolution(q_out, ok)


def _kernel_rows(flange: FloatArray, seeds: FloatArray, families: np.ndarray | None,
                 w: FloatArray, limits: JointLimits,
                 psis: FloatArray | None) -> BatchSolution | None:
    """Solve every row in the compiled kernel, or return None for the Python paths."""
    kernel = fast.KERNEL
    if kernel is None or type(limits) is not JointLimits:
        return None
    count = flange.shape[0]
    q_out = np.full((count, N_JOINTS), np.nan)
    status = np.zeros(count, dtype=np.int8)
    signs = None if families is None else np.asarray(families, dtype=np.int64)
    if kernel.solve_batch(flange, seeds, tuple(w.tolist()), limits.lower, limits.upper, signs,
                          psis, q_out, status) is None:
        return None  # a row the kernel does not read exactly as the Python path
    for i in np.flatnonzero(status == 2):  # a search too large for the kernel's lists
        row = _nearest_rows(flange[i:i + 1], seeds[i:i + 1],
                            None if families is None else families[i:i + 1], w, limits)
        q_out[i], status[i] = row.q[0], row.ok[0]
    ok = status == 1
    q_out[~ok] = np.nan
    return BatchSolution(q_out, ok)


def _nearest_rows(flange: FloatArray, seeds: FloatArray, families: np.ndarray | None,
                  w: FloatArray, limits: JointLimits) -> BatchSolution:
    """Solve each row with the scalar nearest-solution search (it does not vectorise)."""
    count = flange.shape[0]
    q_out = np.full((count, N_JOINTS), np.nan)
    ok = np.zeros(count, dtype=bool)
    weights = w.tolist()
    for i in range(count):
        row_family = None if families is None else Family(*families[i].tolist())
        try:
            q_out[i] = solve(flange[i], seeds[i], family=row_family, weights=weights,
                             limits=limits)[1]
        except KinematicsError:
            continue
        ok[i] = True
    return BatchSolution(q_out, ok)
