# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Goal bookkeeping of the control loop: which goal runs, which one waits, what is reported.

A goal is a request with a non-zero ``goal_id`` (requests with 0 are never reported). A
jog or a stream is one goal for all its commands: they carry the same id until it ends.
:class:`GoalBook` knows the *active* goal (the motion running in command mode), the
*pending* request (posted outside command mode, started once it is granted), the goals
that failed or were cancelled lately (a late command of a jog that a fallback cut must not
start it again) and sends every
:class:`~lwr4_fri_bridge.loop.messages.GoalUpdate` through the loop's outlet, or holds the
updates back while the loop prepares a command that has not been sent yet.
"""

from __future__ import annotations

from collections import deque
from typing import Callable

from lwr4_fri_bridge.loop.messages import GoalStatus, GoalUpdate, Request

Outlet = Callable[[object], None]
#: How many cut goals :meth:`GoalBook.was_cut` remembers.
_CUT_KEPT = 16


class GoalBook:
    """
    The active goal, the pending request and the goal updates of one control loop.

    Used from the loop thread only (no locks).

    :param outlet: called with every :class:`GoalUpdate`; must not block
    """

    def __init__(self, outlet: Outlet) -> None:
        """Start with no goal."""
        self._outlet = outlet
        #: Goal id of the running motion, 0 for none.
        self.active = 0
        #: The request waiting for command mode, if any.
        self.pending: Request | None = None
        #: When it was queued, and when its newest target came (``time.monotonic()``, s).
        self.pending_since = 0.0
        self.pending_renewed = 0.0
        self._held: list[GoalUpdate] | None = None
        self._cut: deque[int] = deque(maxlen=_CUT_KEPT)

    def report(self, goal_id: int, status: GoalStatus, reason: str) -> None:
        """Send (or hold) an update of goal ``goal_id``; goal 0 is not reported."""
        if goal_id:
            if status is GoalStatus.FAILED or status is GoalStatus.CANCELLED:
                self._cut.append(goal_id)
            update = GoalUpdate(goal_id, status, reason)
            if self._held is not None:
                self._held.append(update)
            else:
                self._outlet(update)

    def was_cut(self, goal_id: int) -> bool:
        """Return True if goal ``goal_id`` (not 0) failed or was cancelled lately."""
        return goal_id in self._cut

    def activate(self, goal_id: int, what: str) -> None:
        """Make ``goal_id`` the active goal (unless 0) and report it ACTIVE with ``what``."""
        if goal_id:
            self.active = goal_id
            self.report(goal_id, GoalStatus.ACTIVE, what)

    def supersede(self, goal_id: int) -> None:
        """Cancel the active goal, if it is another one than ``goal_id``."""
        if self.active and goal_id != self.active:
            self.end(GoalStatus.CANCELLED, f'superseded by goal {goal_id}')

    def end(self, status: GoalStatus, reason: str) -> None:
        """End the active goal (if any) with ``status``."""
        goal_id, self.active = self.active, 0
        self.report(goal_id, status, reason)

    def queue(self, request: Request, now: float) -> None:
        """
        Keep ``request`` until command mode (a pending one before it is cancelled).

        :param now: ``time.monotonic()``, s
        """
        if self.pending is not None:
            self.report(self.pending.goal_id, GoalStatus.CANCELLED,
                        f'superseded by goal {request.goal_id}')
        self.pending = request
        self.pending_since = self.pending_renewed = now
        self.report(request.goal_id, GoalStatus.PENDING, 'waiting for command mode')

    def renew(self, request: Request, now: float) -> None:
        """
        Replace the pending request by a newer command of the same jog or stream.

        :param now: ``time.monotonic()``, s
        """
        self.pending = request
        self.pending_renewed = now

    def take_pending(self) -> Request | None:
        """Return the pending request (or None) and forget it."""
        pending, self.pending = self.pending, None
        return pending

    def fail_pending(self, reason: str) -> None:
        """Fail the pending request, if any."""
        pending = self.take_pending()
        if pending is not None:
            self.report(pending.goal_id, GoalStatus.FAILED, reason)

    def fail_all(self, reason: str) -> None:
        """Fail the active goal and the pending request."""
        self.end(GoalStatus.FAILED, reason)
        self.fail_pending(reason)

    def hold(self) -> None:
        """Hold updates back from now on, until :meth:`flush`."""
        self._held = []

    def flush(self) -> None:
        """Send the updates held back and stop holding."""
        held, self._held = self._held, None
        for update in held or ():
            self._outlet(update)
