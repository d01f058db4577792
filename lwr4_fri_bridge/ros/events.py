# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
What the node logs on its own: failed goals, KRC fallbacks, command mode, the link.

The node's status timer hands :meth:`EventLog.observe` the latest snapshot and the goals
that failed since its last call; it returns the lines to log, each with its level. One
line per event: a goal that failed, a fallback of the KRC to monitor mode (with its
reason), an entry into command mode (WARN from the second on: a re-entry), the loss of
the FRI link and its return. Events of one kind and level that repeat within
:data:`THROTTLE_S` are counted, and the count goes with the next line of that kind. No rclpy here.
"""

from __future__ import annotations

import enum
from typing import Iterable

from lwr4_fri_bridge.loop.messages import LoopState, Snapshot
from lwr4_fri_bridge.ros.goal_status import GoalReport

#: At most one line of a kind this often, s.
THROTTLE_S = 1.0


class Level(enum.IntEnum):
    """Severity of a logged line (the values of rclpy's ``LoggingSeverity``)."""

    INFO = 20
    WARN = 30
    ERROR = 40


class EventLog:
    """Turns state changes seen by the status timer into log lines (one thread at a time)."""

    def __init__(self, throttle_s: float = THROTTLE_S) -> None:
        """Start before the first measurement, never in command mode yet."""
        self._throttle_ns = int(throttle_s * 1e9)
        self._state = LoopState.WAITING
        self._linked = False
        self._commanded = False
        self._fault_logged = False  # the snapshot's fault since the last command mode
        self._last_ns: dict[str, int] = {}
        self._held: dict[str, int] = {}

    def observe(self, snap: Snapshot | None, state: LoopState, failed: Iterable[GoalReport],
                now_ns: int) -> list[tuple[Level, str]]:
        """
        Return the lines to log for what changed since the last call.

        :param snap: the latest snapshot (None before the first)
        :param state: the loop's state as the node sees it (WAITING while the KRC is silent)
        :param failed: the goals that failed since the last call, oldest first
        :param now_ns: time now, ns (any monotonic clock; for the throttle only)
        """
        lines: list[tuple[Level, str]] = []

        def add(kind: str, level: Level, text: str) -> None:
            kind = f'{kind} {level.name}'  # so that a first WARN is not held by an INFO
            last = self._last_ns.get(kind)
            if last is not None and now_ns - last < self._throttle_ns:
                self._held[kind] = self._held.get(kind, 0) + 1
                return
            held = self._held.pop(kind, 0)
            self._last_ns[kind] = now_ns
            lines.append((level, text + (f' ({held} more before this, not logged)'
                                         if held else '')))
        for report in failed:
            add('goal', Level.ERROR, f'goal {report.summary()}')
        before, self._state = self._state, state
        # FAULTED may last less than a timer period; the fault's text stays in the snapshots
        # until the next command mode, so that is what tells of a fallback.
        fault = snap.fault if snap is not None else ''
        if state is LoopState.COMMAND:
            self._fault_logged = False
        elif (fault or state is LoopState.FAULTED) and not self._fault_logged:
            self._fault_logged = True
            self._commanded = True  # a command mode too short for the timer to see
            add('fallback', Level.ERROR, 'command mode ended: '
                + (fault or 'the KRC fell back to monitor mode (no reason given)'))
        if state is LoopState.COMMAND and before is not LoopState.COMMAND:
            if self._commanded:
                add('command', Level.WARN, f'command mode again (was {before.name.lower()})')
            else:
                add('command', Level.INFO, 'command mode: the arm follows the node')
            self._commanded = True
        if state is LoopState.WAITING and self._linked:
            self._linked = False
            add('link', Level.ERROR, 'FRI link lost: no measurement from the KRC'
                + (f' since {before.name.lower()}' if before is not LoopState.WAITING else ''))
        elif state is not LoopState.WAITING and not self._linked:
            self._linked = True
            add('link', Level.INFO, f'FRI link up ({state.name.lower()})')
        return lines
