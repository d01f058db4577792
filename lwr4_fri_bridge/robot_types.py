# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Shared constants, enums and limit types of the LWR4+ and FRI 1.0.

Joint order everywhere is the FRI order A1, A2, E1, A3, A4, A5, A6. Units are SI:
radians, metres, seconds, newton-metres (REP-103). Degrees and millimetres appear only
at user-facing edges (CLIs, the pendant), never in these types.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import math
from typing import TypeVar

import numpy as np
import numpy.typing as npt

N_JOINTS = 7
JOINT_NAMES_FRI = ('A1', 'A2', 'E1', 'A3', 'A4', 'A5', 'A6')

FloatArray = npt.NDArray[np.float64]
JointTuple = tuple[float, float, float, float, float, float, float]


class FriState(enum.IntEnum):
    """FRI interface state (``msr.intf.state``)."""

    OFF = 0
    MON = 1
    CMD = 2


class FriQuality(enum.IntEnum):
    """FRI link quality (``msr.intf.quality``). UNACCEPTABLE is worse than BAD."""

    UNACCEPTABLE = 0
    BAD = 1
    OK = 2
    PERFECT = 3


class FriControl(enum.IntEnum):
    """Active KRC control scheme (``msr.robot.control``)."""

    OTHER = 0
    POSITION = 1
    CART_IMP = 2
    JNT_IMP = 3


WireEnum = TypeVar('WireEnum', bound=enum.IntEnum)


def wire_enum(kind: type[WireEnum], value: int) -> WireEnum | int:
    """
    Return the member of ``kind`` that a number off the wire stands for.

    :return: the member, or ``value`` itself if ``kind`` has none with that value (a KRC
        or a corrupt datagram may send a number the protocol does not define)
    """
    try:
        return kind(value)
    except ValueError:
        return value


def enum_name(kind: type[enum.Enum], value: int) -> str:
    """Return the name of ``kind``'s member with ``value``, or the number if it has none."""
    try:
        return kind(value).name
    except ValueError:
        return str(value)


@dataclass(frozen=True)
class JointLimits:
    """
    Per-joint limits, FRI order.

    :param lower: lowest position, rad
    :param upper: highest position, rad
    :param velocity: largest speed, rad/s
    :param torque: largest torque, Nm
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    velocity: tuple[float, ...]
    torque: tuple[float, ...]

    def __post_init__(self) -> None:
        """Check that every vector has one finite value per joint and lower < upper."""
        for name in ('lower', 'upper', 'velocity', 'torque'):
            values = getattr(self, name)
            if len(values) != N_JOINTS or not all(math.isfinite(v) for v in values):
                raise ValueError(f'JointLimits.{name} needs {N_JOINTS} finite values, '
                                 f'got {values!r}')
        for i, (lo, hi) in enumerate(zip(self.lower, self.upper)):
            if not lo < hi:
                raise ValueError(f'joint {JOINT_NAMES_FRI[i]}: lower limit {lo} is not below '
                                 f'upper limit {hi}')


def _deg(values: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(math.radians(v) for v in values)


_RANGE_DEG = (170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0)

#: The LWR4+ datasheet limits (DEVELOPERS.md, thesis table).
LWR4_LIMITS = JointLimits(
    lower=_deg(tuple(-r for r in _RANGE_DEG)),
    upper=_deg(_RANGE_DEG),
    velocity=_deg((112.5, 112.5, 112.5, 112.5, 180.0, 112.5, 112.5)),
    torque=(200.0, 200.0, 100.0, 100.0, 100.0, 30.0, 30.0),
)
