# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The one home of 12-float frames: a rigid transform as the top three rows of its 4x4 matrix.

A :data:`Frame12` is ``(r00, r01, r02, px, r10, r11, r12, py, r20, r21, r22, pz)``: the
rotation ``R`` and the origin ``p`` (metres) of ``[R|p]``, row-major. It is the layout of the
FRI wire (``msrCartPos``, ``cmdCartPos``), of the snapshots and of the fast kinematics paths.
Python floats, because these run every control cycle and small numpy operations cost about a
microsecond each.

- :func:`frame_from_matrix` and :func:`matrix_from_frame` convert to and from a 4x4
  homogeneous matrix, without checks;
- :func:`rigid_frame` checks a 4x4 transform given from outside strictly (the kinematics
  check every pose and tool they are given with it); :func:`normalised_frame` accepts the
  rounding of typed-in values and re-orthonormalises (the goals and tools of Cartesian
  motions, whose products must stay rigid along a whole path);
- :func:`compose_frames`, :func:`inverse_frame` and :func:`relative_frame` are ``a @ b``,
  ``inv(a)`` and ``inv(a) @ b``.

numpy only; nothing here imports from the rest of the package.
"""

from __future__ import annotations

from collections.abc import Sequence

from lwr4_fri_bridge.robot_types import FloatArray
import numpy as np

#: Twelve floats ``[R|p]`` row-major (metres); see the module docstring.
Frame12 = tuple[float, ...]
#: A 4x4 homogeneous transform as nested sequences or an array, metres.
Transform = Sequence[Sequence[float]] | FloatArray

#: The identity frame.
IDENTITY_FRAME: Frame12 = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
#: Tolerance of :func:`normalised_frame` on the rigidity of its input.
RIGID_TOL = 1e-6
#: Largest summed orthonormality error :func:`rigid_frame` accepts.
STRICT_RIGID_TOL = 1e-9


def frame_from_matrix(matrix: Transform) -> Frame12:
    """
    Return the top three rows of a 4x4 (or 3x4) transform as 12 floats (no checks).

    :param matrix: homogeneous transform, metres
    """
    return tuple(np.asarray(matrix, dtype=np.float64)[:3, :4].ravel().tolist())


def matrix_from_frame(frame: Frame12) -> list[list[float]]:
    """
    Return 12 floats as a 4x4 homogeneous matrix in nested lists (no checks).

    Nested lists are the cheapest input of the inverse kinematics; ``np.array(...)`` of the
    result for an array.

    :param frame: ``[R|p]`` row-major, metres
    """
    return [list(frame[0:4]), list(frame[4:8]), list(frame[8:12]), [0.0, 0.0, 0.0, 1.0]]


def rigid_frame(transform: Transform, name: str = 'transform') -> Frame12:
    """
    Return a 4x4 rigid transform as 12 floats after a strict check (Python floats, fast).

    The last row must be exactly ``0 0 0 1`` and the rotation orthonormal with det +1 to
    :data:`STRICT_RIGID_TOL`; nothing is corrected.

    :param transform: 4x4 homogeneous transform, metres
    :param name: what the transform is, for the error message
    :raises ValueError: if it is not a finite 4x4 rigid transform
    """
    rows = transform.tolist() if isinstance(transform, np.ndarray) else transform
    try:
        flat = tuple(float(v) for row in rows for v in row)
    except (TypeError, ValueError) as err:
        raise ValueError(f'{name} must be a 4x4 transform, got {transform!r}') from err
    if len(flat) != 16 or flat[12:] != (0.0, 0.0, 0.0, 1.0):
        raise ValueError(f'{name} must be a 4x4 transform with last row 0 0 0 1, '
                         f'got {transform!r}')
    r00, r01, r02, _, r10, r11, r12, _, r20, r21, r22, _ = flat[:12]
    # Orthonormal columns and det = +1 (the third column is the cross product of the first two).
    err = (abs(r00 * r00 + r10 * r10 + r20 * r20 - 1.0)
           + abs(r01 * r01 + r11 * r11 + r21 * r21 - 1.0)
           + abs(r00 * r01 + r10 * r11 + r20 * r21)
           + abs(r10 * r21 - r20 * r11 - r02) + abs(r20 * r01 - r00 * r21 - r12)
           + abs(r00 * r11 - r10 * r01 - r22))
    if not err < STRICT_RIGID_TOL:
        raise ValueError(f'{name} must be a finite rigid transform (orthonormal rotation, '
                         f'det +1), got {transform!r}')
    return flat[:12]


def normalised_frame(transform: Transform, name: str = 'pose') -> Frame12:
    """
    Return a 4x4 rigid transform as 12 floats, re-orthonormalised, after checking it.

    The check allows :data:`RIGID_TOL` (the rounding of typed-in or float32 values); the
    rotation is then replaced by the nearest orthonormal one (SVD), so that products of the
    result stay rigid to float precision.

    :param transform: 4x4 homogeneous transform (nested sequence or array), metres
    :param name: what the transform is, for the error message
    :raises ValueError: if it is not a finite 4x4 rigid transform
    """
    try:
        m = np.asarray(transform, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f'{name} must be a 4x4 transform, got {transform!r}') from err
    if m.shape != (4, 4):
        raise ValueError(f'{name} must be a 4x4 transform, got shape {m.shape}')
    if not np.all(np.isfinite(m)):
        raise ValueError(f'{name} must be finite, got {m.tolist()!r}')
    if not np.allclose(m[3], (0.0, 0.0, 0.0, 1.0), atol=RIGID_TOL):
        raise ValueError(f'{name} must have last row 0 0 0 1, got {m[3].tolist()!r}')
    r = m[:3, :3]
    if (not np.allclose(r.T @ r, np.eye(3), atol=RIGID_TOL)
            or not np.linalg.det(r) > 0.0):
        raise ValueError(f'{name} rotation is not orthonormal with det +1: {r.tolist()!r}')
    u, _, vt = np.linalg.svd(r)
    return frame_from_matrix(np.hstack((u @ vt, m[:3, 3:4])))


def compose_frames(a: Frame12, b: Frame12) -> Frame12:
    """Return ``a @ b`` for two rigid transforms given as 12 floats."""
    a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23 = a
    b00, b01, b02, b03, b10, b11, b12, b13, b20, b21, b22, b23 = b
    return (a00 * b00 + a01 * b10 + a02 * b20, a00 * b01 + a01 * b11 + a02 * b21,
            a00 * b02 + a01 * b12 + a02 * b22, a00 * b03 + a01 * b13 + a02 * b23 + a03,
            a10 * b00 + a11 * b10 + a12 * b20, a10 * b01 + a11 * b11 + a12 * b21,
            a10 * b02 + a11 * b12 + a12 * b22, a10 * b03 + a11 * b13 + a12 * b23 + a13,
            a20 * b00 + a21 * b10 + a22 * b20, a20 * b01 + a21 * b11 + a22 * b21,
            a20 * b02 + a21 * b12 + a22 * b22, a20 * b03 + a21 * b13 + a22 * b23 + a23)


def inverse_frame(a: Frame12) -> Frame12:
    """Return ``inv(a)`` for a rigid transform given as 12 floats: ``[R^T | -R^T p]``."""
    a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23 = a
    return (a00, a10, a20, -(a00 * a03 + a10 * a13 + a20 * a23),
            a01, a11, a21, -(a01 * a03 + a11 * a13 + a21 * a23),
            a02, a12, a22, -(a02 * a03 + a12 * a13 + a22 * a23))


def relative_frame(a: Frame12, b: Frame12) -> Frame12:
    """Return ``inv(a) @ b`` for two rigid transforms given as 12 floats."""
    a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23 = a
    b00, b01, b02, b03, b10, b11, b12, b13, b20, b21, b22, b23 = b
    dx, dy, dz = b03 - a03, b13 - a13, b23 - a23
    # inv(a) = [R^T | -R^T p]: row i of R^T is column i of R.
    return (a00 * b00 + a10 * b10 + a20 * b20, a00 * b01 + a10 * b11 + a20 * b21,
            a00 * b02 + a10 * b12 + a20 * b22, a00 * dx + a10 * dy + a20 * dz,
            a01 * b00 + a11 * b10 + a21 * b20, a01 * b01 + a11 * b11 + a21 * b21,
            a01 * b02 + a11 * b12 + a21 * b22, a01 * dx + a11 * dy + a21 * dz,
            a02 * b00 + a12 * b10 + a22 * b20, a02 * b01 + a12 * b11 + a22 * b21,
            a02 * b02 + a12 * b12 + a22 * b22, a02 * dx + a12 * dy + a22 * dz)
