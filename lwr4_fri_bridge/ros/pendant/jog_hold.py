# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Continuous jog from key auto-repeat: how long a key counts as held after each key event.

Terminals report no key release. A held key sends one event, then, after the terminal's
repeat delay (typically 250-660 ms), one event per repeat interval (typically 25-40 ms).
:class:`JogHold` bridges the first gap (so the jog does not stutter before the first
repeat) and, once repeats come, holds the key only a little longer than the interval (so
the jog stops soon after the last event). The gap before the first repeat is learnt from
the terminal: after one held key, a tap moves no longer than that gap. No ROS, no UI;
times are monotonic seconds given by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
from typing import Hashable

#: Hold after the first event of a key before its first repeat is seen, s (covers a 500 ms
#: repeat delay, the common default); replaced by the measured delay once seen.
FIRST_HOLD_S = 0.55
#: Hold after a repeat, s: the node's jog starts braking this long after the last event.
REPEAT_HOLD_S = 0.08
#: The learnt first hold is the measured delay plus this, s.
FIRST_HOLD_MARGIN_S = 0.06
#: Bounds of the learnt first hold, s.
FIRST_HOLD_RANGE_S = (0.15, 1.0)


class Press(enum.Enum):
    """What a key event was to the jog."""

    NEW = 'new'          # a new key (or the same after the hold ran out): start or change
    REPEAT = 'repeat'    # an auto-repeat of the held key: keep going


@dataclass
class JogHold:
    """
    The key being held and until when (monotonic seconds).

    :param first_hold_s: hold after a key's first event until its first repeat, s
    :param repeat_hold_s: hold after each repeat, s
    :param learn: learn ``first_hold_s`` from the first repeat seen
    """

    first_hold_s: float = FIRST_HOLD_S
    repeat_hold_s: float = REPEAT_HOLD_S
    learn: bool = True
    _command: Hashable | None = None
    _pressed_at: float = 0.0
    _until: float = 0.0
    _repeated: bool = False

    def press(self, command: Hashable, now: float) -> Press:
        """Register a key event for ``command`` at ``now``; return whether it is new."""
        if command == self._command and now < self._until:
            if not self._repeated and self.learn:
                low, high = FIRST_HOLD_RANGE_S
                self.first_hold_s = min(high, max(low, now - self._pressed_at
                                                  + FIRST_HOLD_MARGIN_S))
            self._repeated = True
            self._until = now + self.repeat_hold_s
            return Press.REPEAT
        self._command, self._pressed_at, self._repeated = command, now, False
        self._until = now + self.first_hold_s
        return Press.NEW

    def current(self, now: float) -> Hashable | None:
        """Return the command held at ``now``, None once its hold ran out."""
        if self._command is not None and now < self._until:
            return self._command
        return None

    def deadline(self) -> float:
        """Return when the current hold runs out (monotonic s; in the past if none)."""
        return self._until if self._command is not None else 0.0

    def release(self) -> Hashable | None:
        """End the hold at once (a stop); return the command that was held, if any."""
        command, self._command, self._until = self._command, None, 0.0
        return command
