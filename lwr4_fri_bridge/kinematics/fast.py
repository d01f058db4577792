# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The compiled kernel of the inverse kinematics, when it is built, and the call into it.

``lwr4_fri_bridge.kinematics._ik_kernel`` (C sources in ``kinematics/csrc``, built by
``setup.py``: ``pip install .``, ``pip install -e .``, ``colcon build`` or
``python setup.py build_ext --inplace`` for a source tree) is a line-by-line port of the
Python implementation of the default (nearest over psi and families) and the elbow-angle
modes: :mod:`~lwr4_fri_bridge.kinematics.srs`, :mod:`~lwr4_fri_bridge.kinematics.elbow_forms`,
:mod:`~lwr4_fri_bridge.kinematics.psi_distance`, :mod:`~lwr4_fri_bridge.kinematics.nearest`
and ``solve._best_at_psi``. The same operations in the same order on doubles, with CPython's
rounding where C differs (``math.hypot``, ``x ** 2``), so it gives the Python path's answers
(test/test_ik_kernel.py: to 1e-12 on thousands of random poses, the same refusals). The
Python implementation is the reference and the fallback: the kernel answers only the common
case (float64 arrays or lists of floats, a rigid pose, a reachable target with a solution
within the limits) and returns None for everything else, which then takes the Python path
and raises there exactly as before. The E1-locked mode always runs in Python.

Why C and not numba: the control loop process imports this; a C extension costs no import
time, no JIT compile on a first call inside the 1 ms cycle and no extra memory.

Without the built extension (a source tree on ``PYTHONPATH``) :data:`KERNEL` is None and every
call takes the Python path: the same results, about twenty times slower.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import ModuleType

from lwr4_fri_bridge.kinematics.srs import DEFAULT_WEIGHTS, Family
from lwr4_fri_bridge.robot_types import JointLimits

Fast = tuple[float, tuple[float, ...], int, int, int, float]  # cost, q, sh, el, wr, psi

try:
    from lwr4_fri_bridge.kinematics import _ik_kernel as _built
except ImportError:  # not built: the Python path answers everything
    _built = None

#: The compiled kernel module, or None when it is not built.
KERNEL: ModuleType | None = _built


def solve_fast(pose: object, q_seed: object, tool: object, elbow_angle: object,
               e1: float | None, family: Family | None, weights: Sequence[float] | None,
               limits: JointLimits) -> Fast | None:
    """
    Return (cost, q, shoulder, elbow, wrist, psi) from the kernel, or None for the Python path.

    The arguments are those of :func:`lwr4_fri_bridge.kinematics.solve.inverse_kinematics`,
    unchecked: the kernel reads only what it can read exactly as the Python path would and
    answers None for the rest (and when the kernel is not built, for the e1 mode, and for a
    family that is not a :class:`Family`).
    """
    kernel = KERNEL
    if (kernel is None or e1 is not None or type(limits) is not JointLimits
            or (family is not None and type(family) is not Family)):
        return None
    # The kernel reads weights only as seven finite non-negative floats, else answers None.
    w = DEFAULT_WEIGHTS if weights is None else weights
    return kernel.solve(pose, tool, q_seed, w, limits.lower, limits.upper, family, elbow_angle)
