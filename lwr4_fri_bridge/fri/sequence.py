# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The KRC's uint16 measurement counter as the endpoint follows it: in order, lost, stale."""

from __future__ import annotations

import enum

from lwr4_fri_bridge.fri import protocol
from lwr4_fri_bridge.fri.protocol import seq_step

_HALF_RANGE = protocol.SEQ_MODULO // 2
_RESYNC_AFTER_STALE = 8


class SeqEvent(enum.Enum):
    """How a measurement's ``sendSeqCount`` relates to the previous accepted one."""

    FIRST = 'first'
    IN_ORDER = 'in order'
    GAP = 'gap'
    DUPLICATE = 'duplicate'
    STALE = 'out of order'
    RESYNC = 'resynchronised'


class SequenceTracker:
    """
    Classify the KRC's uint16 counter: in order, gaps (lost), duplicates, stale.

    A forward step of 1..32767 (modulo 65536) is new data, ``step - 1`` of it lost; a
    step of 0 is a duplicate; anything else is an older packet arriving late. After
    ``resync_after`` stale packets in a row, or at once after a silence, the tracker
    assumes the KRC restarted its counter and follows the new one.

    :meth:`classify` is :meth:`peek` followed by :meth:`commit`; the endpoint peeks, checks
    the measurement and commits only what it accepts.
    """

    def __init__(self, resync_after: int = _RESYNC_AFTER_STALE) -> None:
        """Start with no counter seen."""
        self._last: int | None = None
        self._stale_run = 0
        self._resync_after = resync_after

    def reset(self) -> None:
        """Forget the last counter (the next packet is FIRST)."""
        self._last = None
        self._stale_run = 0

    def classify(self, seq: int, *, after_silence: bool = False) -> tuple[SeqEvent, int]:
        """
        Classify one counter value and advance on new data.

        :param seq: the measurement's ``sendSeqCount``
        :param after_silence: the KRC was silent before this one (a restart is likely)
        :return: the event and the number of measurements lost before this one
        """
        event, lost = self.peek(seq, after_silence=after_silence)
        self.commit(seq, event)
        return event, lost

    def peek(self, seq: int, *, after_silence: bool = False) -> tuple[SeqEvent, int]:
        """Return what :meth:`classify` would, without changing the tracker."""
        last = self._last
        if last is None:
            return SeqEvent.FIRST, 0
        step = seq_step(seq, last)
        if 0 < step < _HALF_RANGE:
            return (SeqEvent.IN_ORDER, 0) if step == 1 else (SeqEvent.GAP, step - 1)
        if after_silence or (step and self._stale_run + 1 >= self._resync_after):
            return SeqEvent.RESYNC, 0
        return (SeqEvent.DUPLICATE if step == 0 else SeqEvent.STALE), 0

    def commit(self, seq: int, event: SeqEvent) -> None:
        """Take ``seq``, classified as ``event`` by :meth:`peek`, as received."""
        if event is SeqEvent.STALE:
            self._stale_run += 1
        elif event is not SeqEvent.DUPLICATE:
            self._last = seq
            self._stale_run = 0
