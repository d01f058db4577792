# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The text of the pendant's live view, as pure functions of what the node reported.

Joints in degrees with their limits as bars, the TCP as KUKA X Y Z (mm) A B C (deg) in
base and world, the FRI link, the motion and how the last goal ended. No ROS, no UI.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Mapping, Sequence

from lwr4_fri_bridge.robot_types import enum_name, FriQuality, JOINT_NAMES_FRI
from lwr4_fri_bridge.ros.goal_status import GoalReport, GoalState

#: A joint this close to a limit (fraction of its range) is marked ``!``.
NEAR_LIMIT = 0.05


@dataclass
class Live:
    """
    What the pendant shows, as last reported by the node.

    :param joints: measured joint positions, FRI order, rad (None before the first)
    :param tcp_base: active tool's TCP in the base, KUKA X Y Z (mm) A B C (deg)
    :param tcp_world: the same in the world frame (``world_offset``)
    :param link: the ``<node>: FRI link`` values of ``/diagnostics`` (key -> text)
    :param link_message: that status's message
    :param status: the ``~/motion_status`` values (key -> text)
    :param override: the node's ``speed_override``, 0.01..1
    :param tool: the node's ``active_tool``
    """

    joints: tuple[float, ...] | None = None
    tcp_base: tuple[float, ...] | None = None
    tcp_world: tuple[float, ...] | None = None
    link: Mapping[str, str] = field(default_factory=dict)
    link_message: str = ''
    status: Mapping[str, str] = field(default_factory=dict)
    override: float | None = None
    tool: str = ''


def limit_bar(value: float, lower: float, upper: float, width: int) -> str:
    """Return a bar of ``width`` characters with ``|`` where ``value`` lies in the range."""
    width = max(3, width)
    frac = (value - lower) / (upper - lower) if upper > lower else 0.5
    pos = min(width - 1, max(0, round(frac * (width - 1))))
    return '-' * pos + '|' + '-' * (width - 1 - pos)


def joint_lines(joints: Sequence[float] | None, lower: Sequence[float],
                upper: Sequence[float], bar_width: int = 20) -> list[str]:
    """
    Return one line per joint: name, degrees, the limit bar with the limits in degrees.

    :param joints: rad, FRI order (None: ``---`` for each)
    :param lower: lower limits, rad
    :param upper: upper limits, rad
    """
    lines = []
    for i, name in enumerate(JOINT_NAMES_FRI):
        lo, hi = math.degrees(lower[i]), math.degrees(upper[i])
        if joints is None:
            lines.append(f'{name} {"---":>8}    {lo:+4.0f} {"." * bar_width} {hi:+4.0f}')
            continue
        deg = math.degrees(joints[i])
        near = min(deg - lo, hi - deg) < NEAR_LIMIT * (hi - lo)
        lines.append(f'{name} {deg:+8.2f}{"!" if near else " "}   {lo:+4.0f} '
                     f'{limit_bar(deg, lo, hi, bar_width)} {hi:+4.0f}')
    return lines


def pose_lines(label: str, pose: Sequence[float] | None) -> list[str]:
    """Return two lines: ``label X Y Z`` (mm) and ``A B C`` (deg)."""
    if pose is None:
        return [f'{label:<6}X     --- Y     --- Z     --- mm',
                f'{"":<6}A     --- B     --- C     --- deg']
    x, y, z, a, b, c = pose
    return [f'{label:<6}X{x:+8.1f} Y{y:+8.1f} Z{z:+8.1f} mm',
            f'{"":<6}A{a:+8.2f} B{b:+8.2f} C{c:+8.2f} deg']


def link_line(live: Live) -> str:
    """Return the FRI link in one line: state, quality, answer rate, missed answers."""
    link = live.link
    if not link:
        return 'FRI: no /diagnostics from the node yet'
    try:
        rate = f'{100.0 * float(link.get("KRC answer rate", "nan")):.1f} %'
    except ValueError:
        rate = '?'
    quality = link.get('quality', '?')
    if quality.isdigit():
        quality = enum_name(FriQuality, int(quality))
    return (f'FRI {link.get("FRI state", "?")} {quality}  '
            f'answers {rate}  missed {link.get("KRC miss counter", "?")}  '
            f'loop {link.get("loop state", "?")}')


def settings_line(live: Live) -> str:
    """Return the speed override and the active tool."""
    override = '?' if live.override is None else f'{100.0 * live.override:.0f} %'
    return f'override {override}  tool {live.tool or "?"}'


def motion_line(status: Mapping[str, str]) -> str:
    """Return what the arm is doing: the motion and the active goal."""
    if not status:
        return 'motion: no ~/motion_status yet'
    active = status.get('active_goal', '')
    return (f'{status.get("state", "?")} {status.get("motion", "?")}'
            + (f' ({active})' if active else ''))


def outcome_line(status: Mapping[str, str]) -> tuple[str, bool]:
    """Return how the last goal ended with its reason, and whether that was bad."""
    last = GoalReport.from_last_values(status)
    if last is None:
        return 'last goal: none', False
    word = {GoalState.REFUSED: 'REFUSED', GoalState.FAILED: 'FAILED',
            GoalState.CANCELLED: 'cancelled', GoalState.SUCCEEDED: 'reached'}.get(
                last.state, last.state.name.lower())
    text = f'last goal: {last.what} {word}' + (f': {last.reason}' if last.reason else '')
    return text, last.state.failed
