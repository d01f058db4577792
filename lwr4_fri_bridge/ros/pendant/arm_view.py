# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
A small top and side view of the arm in characters, drawn from the joint frames.

The points are the origins of the kinematic chain's frames (``link_frames``): the base,
the shoulder, the elbow, the wrist centre and the flange, joined by lines. The top view
looks down on the base (x to the right, y up); the side view looks at the plane of A1
(the horizontal axis is the distance from the base along A1's direction, z up), so
elbow-up and elbow-down tell apart at a glance. Character cells are about twice as tall
as wide: a column is half as many metres as a row. No ROS, no UI.
"""

from __future__ import annotations

import math
from typing import Sequence

from lwr4_fri_bridge.kinematics.chain import link_frames

#: Index of the shoulder, elbow, wrist and flange among ``link_frames`` (frames 1, 3, 5, 7).
CHAIN_POINTS = (0, 2, 4, 6)
#: Marks of base, shoulder, elbow, wrist and flange (T: the flange, where a tool sits).
MARKS = '#SEWT'
#: Half the reach the views show, m (the arm reaches 1.18 m from the shoulder).
HALF_SPAN_M = 1.2


def chain_points(q: Sequence[float]) -> list[tuple[float, float, float]]:
    """Return base, shoulder, elbow, wrist centre and flange positions in the base, m."""
    frames = link_frames(tuple(float(v) for v in q))
    return [(0.0, 0.0, 0.0)] + [tuple(frames[i][9:12]) for i in CHAIN_POINTS]


def _draw(points: list[tuple[float, float]], width: int, height: int,
          x_range: tuple[float, float], y_range: tuple[float, float]) -> list[str]:
    """Draw 2D points (m) joined by lines into ``height`` rows of ``width`` characters."""
    grid = [[' '] * width for _ in range(height)]

    def cell(p: tuple[float, float]) -> tuple[int, int]:
        col = (p[0] - x_range[0]) / (x_range[1] - x_range[0]) * (width - 1)
        row = (y_range[1] - p[1]) / (y_range[1] - y_range[0]) * (height - 1)
        return round(col), round(row)

    cells = [cell(p) for p in points]
    for (c0, r0), (c1, r1) in zip(cells, cells[1:]):
        steps = max(abs(c1 - c0), abs(r1 - r0), 1)
        for k in range(steps + 1):
            c, r = round(c0 + (c1 - c0) * k / steps), round(r0 + (r1 - r0) * k / steps)
            if 0 <= c < width and 0 <= r < height:
                grid[r][c] = '.'
    for mark, (c, r) in zip(MARKS, cells):
        if 0 <= c < width and 0 <= r < height:
            grid[r][c] = mark
    return [''.join(row) for row in grid]


def top_view(q: Sequence[float], width: int, height: int) -> list[str]:
    """Return the view from above: x to the right, y up, the base in the middle."""
    pts = [(p[0], p[1]) for p in chain_points(q)]
    half_x = HALF_SPAN_M
    half_y = HALF_SPAN_M * height * 2.0 / width if width else HALF_SPAN_M
    return _draw(pts, width, height, (-half_x, half_x), (-half_y, half_y))


def side_view(q: Sequence[float], width: int, height: int) -> list[str]:
    """Return the view of A1's plane: distance along A1's direction to the right, z up."""
    c, s = math.cos(q[0]), math.sin(q[0])
    pts = [(p[0] * c + p[1] * s, p[2]) for p in chain_points(q)]
    span_z = 2.0 * HALF_SPAN_M * height * 2.0 / width if width else 2.0 * HALF_SPAN_M
    low = min(-0.1, 0.65 - span_z / 2.0)
    return _draw(pts, width, height, (-HALF_SPAN_M, HALF_SPAN_M), (low, low + span_z))


def arm_views(q: Sequence[float], width: int, height: int) -> str:
    """Return the top and the side view side by side, titled, in ``width`` x ``height``."""
    each = max(4, (width - 3) // 2)
    rows = max(2, height - 1)
    top, side = top_view(q, each, rows), side_view(q, each, rows)
    title = f'{"top":<{each}} | {"side (A1 plane)":<{each}}'[:width]
    return '\n'.join([title] + [f'{a} | {b}' for a, b in zip(top, side)])
