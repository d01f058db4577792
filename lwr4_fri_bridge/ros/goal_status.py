# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
What became of a goal, in one vocabulary for the node and its clients (``lwr4_move``, demo).

:class:`GoalState` is the loop's :class:`GoalStatus` plus ``REFUSED``: the node turned the
input down before it reached the loop (malformed, unknown frame, unreachable, over a limit).
:class:`GoalReport` is one goal as ``~/motion_status`` tells it, and knows its own keys
there, so the node writes and ``lwr4_move`` reads the same names.
:class:`GoalTracker` is the node's bookkeeping of the goals in flight. No rclpy here.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import threading
from typing import Mapping, Protocol

from lwr4_fri_bridge.loop.messages import GoalStatus


class GoalState(enum.IntEnum):
    """State of a goal as the node reports it: the loop's GoalStatus, same values, + REFUSED."""

    PENDING = GoalStatus.PENDING.value
    ACTIVE = GoalStatus.ACTIVE.value
    SUCCEEDED = GoalStatus.SUCCEEDED.value
    FAILED = GoalStatus.FAILED.value
    CANCELLED = GoalStatus.CANCELLED.value
    #: Turned down by the node; it never reached the loop and moved nothing.
    REFUSED = max(GoalStatus) + 1

    @classmethod
    def of(cls, status: GoalStatus) -> GoalState:
        """Return the state of a loop status."""
        return cls(int(status))

    @classmethod
    def parse(cls, name: str) -> GoalState | None:
        """Return the state named ``name`` (as on ``~/motion_status``), None if there is none."""
        return cls.__members__.get(name)

    @property
    def done(self) -> bool:
        """Return True once the goal has ended: succeeded, failed, cancelled or refused."""
        return self >= GoalState.SUCCEEDED

    @property
    def failed(self) -> bool:
        """Return True if the goal failed or was refused (``~/motion_status`` level WARN)."""
        return self in (GoalState.FAILED, GoalState.REFUSED)


@dataclass(frozen=True)
class GoalReport:
    """
    One goal as ``~/motion_status`` reports it.

    :param what: the input that carried the goal (``joint_command``, ``move_to_pose``, ...)
    :param state: where the goal stands
    :param reason: why, in words (the loop's reason or the refusal), may be empty
    :param stamp_ns: the goal's header stamp, ns since the epoch (0: the input has none);
        clients find their own goal by it
    """

    what: str
    state: GoalState
    reason: str = ''
    stamp_ns: int = 0

    #: Keys of the last ended goal on ``~/motion_status``: what, state, reason, stamp.
    LAST_KEYS = ('last_goal', 'last_outcome', 'last_reason', 'last_goal_stamp_ns')

    def summary(self) -> str:
        """Return e.g. ``joint_command failed (the guard stopped the arm)``."""
        text = f'{self.what} {self.state.name.lower()}'
        return f'{text} ({self.reason})' if self.reason else text

    @staticmethod
    def last_values(report: GoalReport | None) -> dict[str, str]:
        """Return the ``last_*`` keys of ``~/motion_status`` for ``report`` (None: no goal yet)."""
        values = (('', '', '', '0') if report is None else
                  (report.what, report.state.name, report.reason, str(report.stamp_ns)))
        return dict(zip(GoalReport.LAST_KEYS, values))

    @classmethod
    def from_last_values(cls, values: Mapping[str, str]) -> GoalReport | None:
        """Return the last ended goal of ``~/motion_status`` key values, None if there is none."""
        what, state, reason, stamp = (values.get(key, '') for key in cls.LAST_KEYS)
        parsed = GoalState.parse(state)
        if not what or parsed is None:
            return None
        return cls(what, parsed, reason, int(stamp) if stamp.isdigit() else 0)


class Handle(Protocol):
    """What the tracker needs of a loop goal handle (``loop`` ``MotionHandle``)."""

    @property
    def status(self) -> GoalStatus:
        """Return the goal's status now."""

    @property
    def reason(self) -> str:
        """Return why it has that status."""


class GoalTracker:
    """
    The node's goals in flight and the last one that ended (thread-safe).

    Callbacks add goals from any executor thread; the status timer polls. The newest goal
    in flight is the active one; of the goals that ended since the last poll, the newest is
    the last one. At most ``keep`` goals are followed: older ones still running are let go.
    """

    def __init__(self, keep: int = 8) -> None:
        """Start with no goal."""
        self._keep = keep
        self._lock = threading.Lock()
        self._flying: list[tuple[Handle, str, int]] = []  # newest first
        self._last: GoalReport | None = None
        self._failed: list[GoalReport] = []  # since the last take_failed, oldest first

    def track(self, handle: Handle, what: str, stamp_ns: int) -> None:
        """
        Follow the goal of ``handle``, carried by input ``what`` stamped ``stamp_ns``.

        A jog or stream returns the same handle for each of its commands: it is one goal.
        """
        with self._lock:
            self._harvest()
            if any(tracked is handle for tracked, _, _ in self._flying):
                return
            self._flying = [(handle, what, stamp_ns)] + self._flying[:self._keep - 1]

    def refuse(self, what: str, reason: str, stamp_ns: int = 0) -> GoalReport:
        """Record that the node refused input ``what``; return that report."""
        report = GoalReport(what, GoalState.REFUSED, reason, stamp_ns)
        with self._lock:
            self._last = report
        return report

    def poll(self) -> tuple[GoalReport | None, GoalReport | None]:
        """Return the active goal (None if none runs) and the last ended one (None if none)."""
        with self._lock:
            self._harvest()
            if not self._flying:
                return None, self._last
            handle, what, stamp_ns = self._flying[0]
            active = GoalReport(what, GoalState.of(handle.status), handle.reason, stamp_ns)
            return active, self._last

    def take_failed(self) -> list[GoalReport]:
        """Return the goals that failed since the last call, oldest first (at most ``keep``)."""
        with self._lock:
            self._harvest()
            failed, self._failed = self._failed, []
            return failed

    def _harvest(self) -> None:
        """Move the goals that ended into ``_last``, oldest first so the newest wins."""
        flying = []
        for handle, what, stamp_ns in reversed(self._flying):
            status = handle.status
            if status.done:
                self._last = GoalReport(what, GoalState.of(status), handle.reason, stamp_ns)
                if status is GoalStatus.FAILED:
                    self._failed = (self._failed + [self._last])[-self._keep:]
            else:
                flying.insert(0, (handle, what, stamp_ns))
        self._flying = flying
