# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Continuous jog from key auto-repeat: how long a key counts as held after each key event.

Terminals report no key release. A held key sends one event, then, after the terminal's
repeat delay (typically 250-660 ms), one event per repeat interval (typically 25-40 ms).
:class:`JogHold` bridges the first gap (so the jog does not stutter before the first
repeat) and, once repeats come, holds the key only a little longer than the interval (so
the jog stops soon after the last event). Both are learnt from the terminal: the gap
before the first repeat from each held key pressed after a silence (the longest of the
last :data:`DELAY_WINDOW` plus 60 ms: after one held key, a tap moves no longer than that
gap), the interval from the repeats (:func:`repeat_hold_for`: 1.25 times the longest of
the last :data:`INTERVAL_WINDOW` intervals plus 5 ms, within 45..120 ms). The longest, so
that one event the pendant took late (a busy machine handles queued key events back to
back) does not shorten a hold and make the jog stutter. A repeat that comes after its
hold ran out (a busy machine, a network pause over SSH) restarts the jog at once and
lengthens the hold; it is not taken for a new press, whose first repeat would teach a far
too short first gap. No ROS, no UI; times are monotonic seconds given by the caller.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import enum
from typing import Hashable

#: Hold after the first event of a key before its first repeat is seen, s (covers a 500 ms
#: repeat delay, the common default); replaced by the measured delay once seen.
FIRST_HOLD_S = 0.55
#: Hold after a repeat until the terminal's repeat interval is measured, s (covers
#: intervals up to 80 ms); replaced by :func:`repeat_hold_for` of the measured interval.
REPEAT_HOLD_S = 0.08
#: The learnt first hold is the measured delay plus this, s.
FIRST_HOLD_MARGIN_S = 0.06
#: Bounds of the learnt first hold, s.
FIRST_HOLD_RANGE_S = (0.15, 1.0)
#: The first hold follows the longest of this many last measured repeat delays.
DELAY_WINDOW = 3
#: The learnt repeat hold is this many repeat intervals plus :data:`REPEAT_HOLD_MARGIN_S`:
#: a repeat may come a quarter of an interval (plus the margin) later than the latest of
#: the recent ones without the jog stuttering. Not more: after the hold the node still
#: needs about 90 ms to stand (10 ms to take the zero command, 80 ms of jerk-limited
#: braking from a 10 % jog), and the arm must stand 150 ms after the last key.
REPEAT_HOLD_FACTOR = 1.25
#: Added to the learnt repeat hold, s (the pendant's own wake-up jitter).
REPEAT_HOLD_MARGIN_S = 0.005
#: Bounds of the learnt repeat hold, s.
REPEAT_HOLD_RANGE_S = (0.045, 0.12)
#: The repeat hold follows the longest of this many last intervals (one early repeat does
#: not shorten it; one late one lengthens it until it leaves the window).
INTERVAL_WINDOW = 8
#: A key event's own stamp is used if it is at most this old, s (:func:`key_time`).
MAX_EVENT_AGE_S = 1.0
#: The same key again this soon after a repeat, though the hold ran out, is a late repeat
#: (the terminal still repeats; no terminal's repeat delay is this short), s.
LATE_REPEAT_S = 0.15


def repeat_hold_for(interval_s: float) -> float:
    """
    Return the hold after a repeat for a terminal repeating every ``interval_s`` s.

    ``REPEAT_HOLD_FACTOR * interval_s + REPEAT_HOLD_MARGIN_S`` within
    :data:`REPEAT_HOLD_RANGE_S`: 46.25 ms for the common 33 ms (30 Hz), 45 ms from 32 ms
    down, 120 ms from 92 ms up.
    """
    low, high = REPEAT_HOLD_RANGE_S
    return min(high, max(low, REPEAT_HOLD_FACTOR * interval_s + REPEAT_HOLD_MARGIN_S))


def key_time(stamp: float | None, now: float) -> float:
    """
    Return when a key event came (monotonic s): its own ``stamp`` if it is one, else ``now``.

    Textual stamps each event with ``time.monotonic()`` when its driver reads it from the
    terminal, before the App's event loop takes it (a redraw may hold the loop for tens of
    ms); the stamp keeps that wait out of the learnt intervals and the holds. A stamp in
    the future or more than :data:`MAX_EVENT_AGE_S` old is of another clock: ``now``.
    """
    if stamp is not None and 0.0 <= now - stamp <= MAX_EVENT_AGE_S:
        return stamp
    return now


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
    :param learn: learn ``first_hold_s`` from the keys' first repeats and ``repeat_hold_s``
        from the intervals between repeats (:func:`repeat_hold_for`)
    """

    first_hold_s: float = FIRST_HOLD_S
    repeat_hold_s: float = REPEAT_HOLD_S
    learn: bool = True
    _command: Hashable | None = None
    _pressed_at: float = 0.0
    _last_event: float = 0.0
    _until: float = 0.0
    _repeated: bool = False
    _fresh: bool = False
    _intervals: deque[float] = field(default_factory=lambda: deque(maxlen=INTERVAL_WINDOW))
    _delays: deque[float] = field(default_factory=lambda: deque(maxlen=DELAY_WINDOW))

    @property
    def repeat_interval_s(self) -> float | None:
        """Return the repeat interval the hold follows (the longest recent one), s; or None."""
        return max(self._intervals) if self._intervals else None

    def press(self, command: Hashable, now: float) -> Press:
        """
        Register a key event for ``command`` at ``now``; return whether it is new.

        A repeat within the hold is a ``REPEAT``. The same key after the hold ran out is
        ``NEW`` (the jog restarts at once); if it comes within :data:`LATE_REPEAT_S` of a
        repeat it is a late repeat: its gap is learnt as an interval and the short repeat
        hold follows it. The first delay is learnt only from a key pressed after at least
        ``first_hold_s`` of silence, so a stall between repeats is not taken for it.
        """
        same, gap = command == self._command, now - self._last_event
        if same and now < self._until:
            if self.learn and not self._repeated and self._fresh:
                self._delays.append(now - self._pressed_at)
                low, high = FIRST_HOLD_RANGE_S
                self.first_hold_s = min(high, max(low, max(self._delays) + FIRST_HOLD_MARGIN_S))
            elif self.learn and self._repeated:
                self._learn_interval(gap)
            self._repeated = True
            self._last_event, self._until = now, now + self.repeat_hold_s
            return Press.REPEAT
        if same and self._repeated and gap <= LATE_REPEAT_S:
            if self.learn:
                self._learn_interval(gap)
            self._last_event, self._until = now, now + self.repeat_hold_s
            return Press.NEW
        self._fresh = not same or gap >= self.first_hold_s
        self._command, self._pressed_at, self._last_event = command, now, now
        self._repeated = False
        self._until = now + self.first_hold_s
        return Press.NEW

    def _learn_interval(self, interval_s: float) -> None:
        self._intervals.append(interval_s)
        self.repeat_hold_s = repeat_hold_for(self.repeat_interval_s)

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
