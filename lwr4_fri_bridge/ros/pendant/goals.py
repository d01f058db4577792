# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Goal entry and jog steps as pure functions: text to a goal, a key to a step target.

A joint goal is seven numbers in degrees (A1 A2 E1 A3 A4 A5 A6). A Cartesian goal is six
numbers, X Y Z (mm) A B C (deg), and may carry words that set its options: ``world``,
``base`` or ``tool`` (the frame), ``ptp`` or ``lin``, and a speed like ``30%``. No ROS.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Sequence

from lwr4_fri_bridge.kinematics.pose import kuka_from_matrix, matrix_from_kuka
import numpy as np

#: Cartesian goal frames, in the order ``f`` cycles through them.
GOAL_FRAMES = ('world', 'base', 'tool')
#: Step sizes ``[`` and ``]`` choose from: deg for joints and A B C, mm for X Y Z.
STEP_SIZES = (0.1, 0.5, 1.0, 5.0, 10.0)


class GoalEntryError(ValueError):
    """The goal entry could not be read; the text says what is wrong."""


@dataclass(frozen=True)
class CartesianGoal:
    """
    A Cartesian goal as entered.

    :param values: X Y Z (mm) A B C (deg) of the active tool
    :param frame: ``world``, ``base`` or ``tool`` (relative to the current TCP)
    :param linear: LIN instead of PTP
    :param speed_percent: speed override for it, 1..100 (None: leave the node's)
    """

    values: tuple[float, ...]
    frame: str = 'base'
    linear: bool = False
    speed_percent: float | None = None


def _numbers(words: Sequence[str], count: int, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(w) for w in words)
    except ValueError as err:
        raise GoalEntryError(f'{what}: {err}') from None
    if len(values) != count:
        raise GoalEntryError(f'{what} needs {count} numbers, got {len(values)}')
    if not all(math.isfinite(v) for v in values):
        raise GoalEntryError(f'{what}: numbers must be finite')
    return values


def _speed(word: str) -> float:
    value = _numbers([word.rstrip('%')], 1, 'speed')[0]
    if not 1.0 <= value <= 100.0:
        raise GoalEntryError(f'speed {value:g} % is outside 1..100 %')
    return value


def parse_joint_goal(text: str) -> tuple[tuple[float, ...], float | None]:
    """Return seven joint angles (rad) and a speed % (None if not given) from the entry."""
    words = text.replace(',', ' ').split()
    speed = None
    numbers = []
    for word in words:
        if word.endswith('%'):
            speed = _speed(word)
        else:
            numbers.append(word)
    degrees = _numbers(numbers, 7, 'a joint goal (A1 A2 E1 A3 A4 A5 A6, deg)')
    return tuple(math.radians(v) for v in degrees), speed


def parse_cartesian_goal(text: str, default: CartesianGoal) -> CartesianGoal:
    """Return the goal in the entry; options not in the text are those of ``default``."""
    options = {}
    numbers = []
    for word in text.replace(',', ' ').split():
        low = word.lower()
        if low in GOAL_FRAMES:
            options['frame'] = low
        elif low in ('ptp', 'lin'):
            options['linear'] = low == 'lin'
        elif low.endswith('%'):
            options['speed_percent'] = _speed(low)
        else:
            numbers.append(word)
    values = _numbers(numbers, 6, 'a Cartesian goal (X Y Z mm, A B C deg)')
    return replace(default, values=values, **options)


def joint_entry_text(joints: Sequence[float]) -> str:
    """Return the goal entry's text for joint positions (rad): degrees, 2 decimals."""
    return ' '.join(f'{math.degrees(v):.2f}' for v in joints)


def pose_entry_text(pose: Sequence[float]) -> str:
    """Return the goal entry's text for a KUKA pose: mm and deg, 2 decimals."""
    return ' '.join(f'{v:.2f}' for v in pose)


def joint_step_target(joints: Sequence[float], index: int, step_deg: float) -> list[float]:
    """Return ``joints`` (rad) with joint ``index`` moved by ``step_deg`` degrees."""
    out = [float(v) for v in joints]
    out[index] += math.radians(step_deg)
    return out


def _axis_rotation(axis: int, angle: float) -> np.ndarray:
    """Return the rotation about z (A, axis 3), y (B, 4) or x (C, 5) by ``angle`` rad."""
    c, s = math.cos(angle), math.sin(angle)
    if axis == 3:
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    if axis == 4:
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def cartesian_step_target(tcp_base: np.ndarray, axis: int, step: float,
                          tool_frame: bool) -> tuple[float, ...]:
    """
    Return the KUKA pose (mm, deg, base) one step along or about an axis from ``tcp_base``.

    :param tcp_base: the TCP's 4x4 pose in the base, metres
    :param axis: 0..5 for X Y Z (a move of ``step`` mm) and A B C (a turn of ``step`` deg
        about z, y, x)
    :param tool_frame: the axis is the tool's (else the base's); a turn keeps the TCP where
        it is either way
    """
    delta = np.eye(4)
    if axis < 3:
        delta[axis, 3] = step / 1000.0
    else:
        delta[:3, :3] = _axis_rotation(axis, math.radians(step))
    if tool_frame:
        target = tcp_base @ delta
    else:
        target = np.array(tcp_base, dtype=float)
        target[:3, 3] += delta[:3, 3]
        target[:3, :3] = delta[:3, :3] @ target[:3, :3]
    return kuka_from_matrix(target)


def kuka_distance(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    """Return the distance (mm) and the rotation angle (deg) between two KUKA poses."""
    ma, mb = matrix_from_kuka(list(a)), matrix_from_kuka(list(b))
    dist = float(np.linalg.norm(ma[:3, 3] - mb[:3, 3])) * 1000.0
    cos = (np.trace(ma[:3, :3].T @ mb[:3, :3]) - 1.0) / 2.0
    return dist, math.degrees(math.acos(min(1.0, max(-1.0, cos))))
