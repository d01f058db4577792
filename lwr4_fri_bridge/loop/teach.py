# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Teach by demonstration: waypoints recorded (typically while hand guiding) and their replay.

:class:`TeachBook` keeps the joint positions recorded with :meth:`TeachBook.record` and
turns them into the timed points of a joint trajectory (:func:`timed_waypoints`) that
:meth:`~lwr4_fri_bridge.loop.client.LoopClient.move_trajectory` replays from wherever the
arm is, in position or either impedance mode (hand guiding refuses motion goals). Each
segment takes the time its largest joint step needs at :data:`REPLAY_SPEED_FRACTION` of
that joint's speed limit, and at least :data:`MIN_SEGMENT_S`; the trajectory planner then
checks every limit and refuses with the segment and joint if one would be broken.
Pure and thread-safe (one lock around the list).
"""

from __future__ import annotations

import math
import threading
from typing import Sequence

from lwr4_fri_bridge.robot_types import N_JOINTS

#: A replayed segment moves its slowest joint at most this fraction of its speed limit.
REPLAY_SPEED_FRACTION = 0.3
#: The shortest replayed segment, s.
MIN_SEGMENT_S = 1.0
#: At most this many waypoints are kept.
MAX_WAYPOINTS = 1000


def timed_waypoints(start: Sequence[float], waypoints: Sequence[Sequence[float]],
                    velocity: Sequence[float], *, fraction: float = REPLAY_SPEED_FRACTION,
                    min_segment_s: float = MIN_SEGMENT_S
                    ) -> list[tuple[tuple[float, ...], float]]:
    """
    Return ``(positions rad, time_from_start s)`` for each waypoint, from ``start``.

    :param start: where the arm is, rad
    :param waypoints: the recorded positions, rad, FRI order
    :param velocity: the joint speed limits, rad/s
    """
    out = []
    t, previous = 0.0, tuple(start)
    for q in waypoints:
        q = tuple(float(v) for v in q)
        need = max(abs(a - b) / (fraction * v) for a, b, v in zip(q, previous, velocity))
        t += max(min_segment_s, need)
        out.append((q, t))
        previous = q
    return out


class TeachBook:
    """The recorded waypoints of one node."""

    def __init__(self) -> None:
        """Start with none."""
        self._lock = threading.Lock()
        self._points: list[tuple[float, ...]] = []

    def record(self, q: Sequence[float]) -> int:
        """
        Record the joint positions ``q`` (rad) as the next waypoint; return how many there are.

        :raises ValueError: not seven finite values, or the book is full
        """
        point = tuple(float(v) for v in q)
        if len(point) != N_JOINTS or not all(math.isfinite(v) for v in point):
            raise ValueError(f'a waypoint needs {N_JOINTS} finite joint positions, got {q!r}')
        with self._lock:
            if len(self._points) >= MAX_WAYPOINTS:
                raise ValueError(f'{MAX_WAYPOINTS} waypoints recorded already; clear them first')
            self._points.append(point)
            return len(self._points)

    def clear(self) -> int:
        """Forget every waypoint; return how many there were."""
        with self._lock:
            n = len(self._points)
            self._points = []
            return n

    @property
    def waypoints(self) -> list[tuple[float, ...]]:
        """Return a copy of the waypoints, oldest first."""
        with self._lock:
            return list(self._points)
