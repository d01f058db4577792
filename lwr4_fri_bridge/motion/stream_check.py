# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Offline checks of a recorded joint stream (tests, logs): the guard's rules, after the fact.

:func:`stream_violations` lists every limit a stream of joint positions breaks, judged by the
same backward finite differences as :class:`~lwr4_fri_bridge.motion.guard.CommandGuard`
(:func:`finite_differences`), optionally after the float32 rounding of the FRI wire
(:func:`quantisation_tolerance`). Nothing here runs in the control loop.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from lwr4_fri_bridge.motion.common import MotionLimits
from lwr4_fri_bridge.motion.guard import REL_TOL
from lwr4_fri_bridge.robot_types import FloatArray, JOINT_NAMES_FRI, N_JOINTS
import numpy as np
import numpy.typing as npt


def finite_differences(q_stream: npt.ArrayLike, dt: float, order: int) -> FloatArray:
    """
    Return the ``order``-th backward differences of a sampled stream divided by ``dt**order``.

    :param q_stream: samples along axis 0 (shape (N,) or (N, joints))
    :param dt: sample period, s
    :param order: 1 (velocity), 2 (acceleration) or 3 (jerk)
    """
    q = np.asarray(q_stream, dtype=np.float64)
    return np.diff(q, n=order, axis=0) / dt ** order


def quantisation_tolerance(q_stream: npt.ArrayLike, dt: float, order: int) -> FloatArray:
    """
    Return how far float32 rounding alone can move each ``order``-th difference / dt^order.

    The FRI wire carries float32. Rounding a sample to float32 moves it by at most half the
    float32 spacing at its magnitude (6e-8 rad near 1 rad), and the ``n``-th difference
    combines ``n + 1`` samples with binomial weights, so its error is bounded by
    ``sum_i C(n, i) * spacing_i / 2 / dt**n``: about 480 rad/s^3 for the third difference at
    1 ms near 1 rad, 0.24 rad/s^2 for the second, 1.2e-4 rad/s for the first. Add the result
    to the limit when checking a float32 stream; it has the shape of
    ``finite_differences(q_stream, dt, order)`` (a bound per difference and joint).

    :param q_stream: samples along axis 0 (float32 or float64 values)
    :param dt: sample period, s
    :param order: difference order, >= 1
    """
    if order < 1:
        raise ValueError(f'order must be >= 1, got {order}')
    q32 = np.abs(np.asarray(q_stream, dtype=np.float64)).astype(np.float32)
    half = np.spacing(q32).astype(np.float64) * 0.5
    n = half.shape[0] - order
    if n <= 0:
        return np.zeros((0,) + half.shape[1:])
    total = np.zeros((n,) + half.shape[1:])
    for i in range(order + 1):
        total += math.comb(order, i) * half[i:i + n]
    # Plus the float64 rounding of the differences themselves.
    total += 2.0 ** order * np.spacing(np.abs(np.asarray(q_stream, dtype=np.float64)).max())
    return total / dt ** order


def stream_violations(q_stream: npt.ArrayLike, dt: float, limits: MotionLimits, *,
                      quantised: bool = False, lower: Sequence[float] | None = None,
                      upper: Sequence[float] | None = None,
                      rel_tol: float = REL_TOL) -> list[str]:
    """
    Return every limit a joint stream breaks (an empty list if none).

    Positions are checked against ``[lower, upper]`` (default the guard limits), and the first,
    second and third finite differences against the velocity, acceleration and jerk limits
    times ``1 + rel_tol``. With ``quantised`` the stream is rounded to float32 first, as on the
    wire, :func:`quantisation_tolerance` is added to each limit and half a float32 step to
    the position range.

    :param q_stream: shape (N, 7), rad
    :param dt: sample period, s
    :param limits: the limits to check against
    :param quantised: round to float32 and allow for the rounding
    :param lower: lowest allowed positions, rad (default ``limits.guard_lower``)
    :param upper: highest allowed positions, rad (default ``limits.guard_upper``)
    :param rel_tol: relative tolerance on the v/a/j limits
    """
    q = np.asarray(q_stream, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != N_JOINTS:
        raise ValueError(f'stream must have shape (N, {N_JOINTS}), got {q.shape}')
    if quantised:
        q = q.astype(np.float32).astype(np.float64)
    problems = []
    if not np.all(np.isfinite(q)):
        problems.append(f'non-finite sample at index {int(np.argwhere(~np.isfinite(q))[0][0])}')
        return problems
    lo = np.asarray(limits.guard_lower if lower is None else lower, dtype=np.float64)
    hi = np.asarray(limits.guard_upper if upper is None else upper, dtype=np.float64)
    if quantised:  # a command exactly at a limit may round past it by half a float32 step
        lo = lo - 0.5 * np.spacing(np.abs(lo).astype(np.float32)).astype(np.float64)
        hi = hi + 0.5 * np.spacing(np.abs(hi).astype(np.float32)).astype(np.float64)
    for name, bad in (('below lower limit', q < lo), ('above upper limit', q > hi)):
        if bad.any():
            k, i = np.argwhere(bad)[0]
            problems.append(f'{name}: joint {JOINT_NAMES_FRI[i]} sample {k} = {q[k, i]:.6f} rad')
    for order, name, lim in ((1, 'velocity', limits.velocity),
                             (2, 'acceleration', limits.acceleration),
                             (3, 'jerk', limits.jerk)):
        d = finite_differences(q, dt, order)
        allowed = np.asarray(lim) * (1.0 + rel_tol)
        if quantised:
            allowed = allowed + quantisation_tolerance(q, dt, order)
        else:
            allowed = allowed + 2.0 ** order * 8.0 * np.spacing(np.abs(q).max()) / dt ** order
        excess = np.abs(d) - np.broadcast_to(allowed, d.shape)
        if (excess > 0.0).any():
            k, i = np.unravel_index(int(np.argmax(excess)), excess.shape)
            problems.append(f'{name}: joint {JOINT_NAMES_FRI[i]} difference {k} is '
                            f'{d[k, i]:.6g} against limit {lim[i]:.6g} (worst excess '
                            f'{excess[k, i]:.3g}, {int((excess > 0.0).sum())} samples over)')
    return problems
