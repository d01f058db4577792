# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The caller's view of one goal posted to the control loop: :class:`MotionHandle`.

A handle is created by :class:`~lwr4_fri_bridge.loop.client.LoopClient` for every goal and
updated by the transport's dispatcher thread as the loop's
:class:`~lwr4_fri_bridge.loop.messages.GoalUpdate` events arrive. The loop never waits on
a handle; callers may wait on it from any thread.
"""

from __future__ import annotations

import threading
from typing import Callable

from lwr4_fri_bridge.loop.messages import GoalStatus


class MotionHandle:
    """
    One goal: it completes, fails or is cancelled, once.

    :param goal_id: the goal's id in the loop (1, 2, ...)
    :param cancel: called by :meth:`cancel` while the goal runs (the client's stop), or None
    """

    def __init__(self, goal_id: int, cancel: Callable[[], object] | None = None) -> None:
        """Start as PENDING."""
        self.goal_id = goal_id
        self.status = GoalStatus.PENDING
        self.reason = ''
        self._cancel = cancel
        self._done = threading.Event()

    @property
    def done(self) -> bool:
        """Return True once the goal succeeded, failed or was cancelled."""
        return self.status.done

    @property
    def succeeded(self) -> bool:
        """Return True if the goal was reached."""
        return self.status is GoalStatus.SUCCEEDED

    def wait(self, timeout_s: float | None = None) -> GoalStatus:
        """
        Wait until the goal is done or the timeout passes.

        :param timeout_s: seconds, or None to wait for ever
        :return: the status at return
        """
        self._done.wait(timeout_s)
        return self.status

    def cancel(self) -> None:
        """Stop the arm (jerk-limited) if this goal is still running."""
        if self._cancel is not None and not self.done:
            self._cancel()

    def update(self, status: GoalStatus, reason: str) -> None:
        """Take a status from the loop (the dispatcher's call); a final status stays final."""
        if not self.status.done:
            self.reason = reason
            self.status = status
            if status.done:
                self._done.set()

    def __repr__(self) -> str:
        """Show id, status and reason."""
        return f'MotionHandle({self.goal_id}, {self.status.name}, {self.reason!r})'
