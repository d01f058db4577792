# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The thread that keeps a continuous jog going while its key is held.

A new key sends its command at once (no wait for the next tick); while the key counts as
held (:class:`~lwr4_fri_bridge.ros.pendant.jog_hold.JogHold`) the command is sent again
every ``period_s``, a steady rate whatever the terminal's repeat rate; when the hold runs
out, one zero command makes the node brake at once instead of after its dead-man time.
No ROS here: ``send`` publishes.
"""

from __future__ import annotations

import threading
import time
from typing import Callable, Hashable

from lwr4_fri_bridge.ros.pendant.jog_hold import JogHold, key_time, Press

#: How often a held jog is sent again, s (the node's dead-man is 0.1 s by default).
SEND_PERIOD_S = 0.02


class Jogger:
    """
    Sends the held jog command at a steady rate, then one zero.

    :param send: ``send(command, moving)``: publish ``command``'s velocity, or zero
        velocity in its frame if ``moving`` is False
    :param hold: the key-hold rule
    :param period_s: resend period while held, s
    """

    def __init__(self, send: Callable[[Hashable, bool], None], hold: JogHold | None = None,
                 period_s: float = SEND_PERIOD_S) -> None:
        """Start the sending thread (idle until a key)."""
        self._send = send
        self.hold = hold or JogHold()
        self._period = period_s
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._last: Hashable | None = None
        self._running = True
        self._thread = threading.Thread(target=self._run, name='pendant-jog', daemon=True)
        self._thread.start()

    def key(self, command: Hashable, now: float | None = None) -> Press:
        """
        Register a key event for ``command`` that came at ``now`` (monotonic s; None: now).

        ``now`` may be the event's own stamp (taken as
        :func:`~lwr4_fri_bridge.ros.pendant.jog_hold.key_time` says).

        A new command is sent at once (after a zero for another one running), and so is a
        repeat the thread has already sent the zero for (it came in time but was handled
        after its hold ran out), as long as its hold lasts.
        """
        now = key_time(now, time.monotonic())
        with self._lock:
            press = self.hold.press(command, now)
            if self._last is not None and self._last != command:
                self._send(self._last, False)
                self._last = None
            if self._last is None and self.hold.current(time.monotonic()) == command:
                self._send(command, True)
                self._last = command
                self._wake.notify()
        return press

    def release(self) -> None:
        """End the jog now: one zero command if one was running."""
        with self._lock:
            self.hold.release()
            if self._last is not None:
                self._send(self._last, False)
                self._last = None

    def close(self) -> None:
        """Release and end the thread."""
        self.release()
        with self._lock:
            self._running = False
            self._wake.notify()
        self._thread.join(timeout=1.0)

    def _run(self) -> None:
        with self._lock:
            while self._running:
                now = time.monotonic()
                held = self.hold.current(now)
                if held is not None:
                    self._send(held, True)
                    self._last = held
                    self._wake.wait(min(self._period, max(0.0, self.hold.deadline() - now)))
                elif self._last is not None:
                    self._send(self._last, False)
                    self._last = None
                else:
                    self._wake.wait(1.0)
