# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The KRL program the simulated KRC runs, as a pure state machine (no I/O, no clock).

It is the same program as ``krl/lwr4_fri_bridge.src`` (phases in
:mod:`lwr4_fri_bridge.fri.handshake`, documented in ``msg_docs/krl_handshake.md``)::

    friOpen -> OPENED_MONITOR --request 1--> STARTING --quality >= OK and drives on
                   ^    ^                       |        for the hold time: friStart--> COMMAND
                   |    +------request not 1----+                                          |
                   |    +------request not 1 (friStop, reason STOP_REQUESTED)--------------+
                   +--request not 1-- FAULT <--fallback (reason)---------------------------+

In COMMAND the KRC falls back to monitor mode by itself, first cause wins: a command
that breaks a limit (POSITION_LIMIT, SPEED_LIMIT), drives off for longer than the KRL
reaction time (DRIVES_OFF; until then the state stays CMD and commands are ignored), the
``--monitor-at`` fault (FORCED_MONITOR), more than ``max_missed_in_row`` answers missed in a
row (MISSED_ANSWERS), quality UNACCEPTABLE (QUALITY). A request of -1 in any phase closes
the interface (CLOSING, reason PROGRAM_END if it was in command mode).

The control strategy (``$FRI_FRM_INT[2]``: 10, 20 or 30; 0 keeps it) is committed to
``$STIFFNESS.STRATEGY`` only in monitor mode, in any phase, before friStart; the program
echoes the committed one in ``$FRI_TO_INT[4]``. A request for another strategy in command
mode is not committed (``$STIFFNESS.STRATEGY`` cannot change there): it is counted in
:attr:`KrlProgram.refused` and waits for monitor mode.
"""

from __future__ import annotations

from typing import NamedTuple

from lwr4_fri_bridge.fri.handshake import FallbackReason, KrlPhase, REQUEST_CLOSE, REQUEST_COMMAND
from lwr4_fri_bridge.fri.strategy import Strategy
from lwr4_fri_bridge.robot_types import FriQuality, FriState

#: How long KRL takes to notice that the drives went off (one interpreter cycle), s.
DRIVES_OFF_REACTION_S = 0.012


class ProgramInputs(NamedTuple):
    """
    What the program sees in one cycle (immutable; a NamedTuple, cheap to build each cycle).

    :param time_s: time since the simulator started, s
    :param request: ``$FRI_FRM_INT[1]`` from the newest command
    :param quality: ``$FriQuality``
    :param drives_on: drive power on
    :param missed_in_row: answers missed in a row (the link statistics)
    :param violation: POSITION_LIMIT or SPEED_LIMIT if this cycle's command broke a limit
    :param force_monitor: the ``--monitor-at`` fault fires now
    :param strategy: ``$FRI_FRM_INT[2]``, the strategy wanted (0: keep the committed one)
    """

    time_s: float
    request: int
    quality: FriQuality
    drives_on: bool = True
    missed_in_row: int = 0
    violation: FallbackReason = FallbackReason.NONE
    force_monitor: bool = False
    strategy: int = 0


class Transition(NamedTuple):
    """A change of the interface state, the program phase or the fallback reason."""

    time_s: float
    state: FriState
    phase: KrlPhase
    reason: FallbackReason


class KrlProgram:
    """
    The handshake program; call :meth:`fri_open`, then :meth:`step` once per cycle.

    :param quality_hold_s: how long quality must stay >= OK (drives on) before friStart
    :param max_missed_in_row: missed answers in a row that command mode tolerates (bridged)
    :param drives_off_reaction_s: delay between drives off and the program's fallback
    """

    def __init__(self, *, quality_hold_s: float = 0.2, max_missed_in_row: int = 1,
                 drives_off_reaction_s: float = DRIVES_OFF_REACTION_S) -> None:
        """Start before friOpen (state OFF)."""
        if not quality_hold_s >= 0.0:
            raise ValueError(f'quality hold {quality_hold_s} s must not be negative')
        self._hold_s = quality_hold_s
        self._max_missed = max_missed_in_row
        self._reaction_s = drives_off_reaction_s
        self.state = FriState.OFF
        self.phase = KrlPhase.OFF
        self.reason = FallbackReason.NONE
        #: Number of friStart calls so far.
        self.sessions = 0
        #: ``$STIFFNESS.STRATEGY``, committed in monitor mode only.
        self.strategy = Strategy.POSITION
        #: Strategy requests seen in command mode (not committed), one per new value.
        self.refused = 0
        self._refused_value = 0
        #: (time s, strategy) of every commit.
        self.commits: list[tuple[float, Strategy]] = []
        self._good_since: float | None = None
        self._drives_off_since: float | None = None

    @property
    def closed(self) -> bool:
        """Return True once the program has closed the interface (or never opened it)."""
        return self.phase in (KrlPhase.OFF, KrlPhase.CLOSING)

    def fri_open(self, time_s: float) -> Transition:
        """
        Call friOpen: OFF -> monitor mode, phase OPENED_MONITOR.

        :param time_s: time since the simulator started, s
        :return: the transition
        """
        self.state = FriState.MON
        self.phase = KrlPhase.OPENED_MONITOR
        self.reason = FallbackReason.NONE
        return self._transition(time_s)

    def fri_close(self, time_s: float) -> Transition:
        """
        End the program: friStop if needed, phase CLOSING (friClose follows).

        :param time_s: time since the simulator started, s
        :return: the transition
        """
        if self.state == FriState.CMD:
            self.reason = FallbackReason.PROGRAM_END
        self.state = FriState.MON
        self.phase = KrlPhase.CLOSING
        return self._transition(time_s)

    def step(self, inputs: ProgramInputs) -> Transition | None:
        """
        Run one cycle of the program.

        :param inputs: what the program sees in this cycle
        :return: the transition if state, phase or reason changed, else None
        """
        if self.closed:
            return None
        before = (self.state, self.phase, self.reason)
        if inputs.request == REQUEST_CLOSE:
            return self.fri_close(inputs.time_s)
        self._commit(inputs.strategy, inputs.time_s)
        wants_command = inputs.request == REQUEST_COMMAND
        phase = self.phase
        if phase == KrlPhase.OPENED_MONITOR:
            if wants_command:
                self.phase = KrlPhase.STARTING
                self.reason = FallbackReason.NONE
                self._good_since = None
        elif phase == KrlPhase.STARTING:
            self._starting(inputs, wants_command)
        elif phase == KrlPhase.COMMAND:
            self._command(inputs, wants_command)
        elif phase == KrlPhase.FAULT:
            if not wants_command:
                self.phase = KrlPhase.OPENED_MONITOR
        if (self.state, self.phase, self.reason) == before:
            return None
        return self._transition(inputs.time_s)

    def _commit(self, wanted: int, time_s: float) -> None:
        """Commit ``wanted`` (a :class:`Strategy` value) in monitor mode; refuse it in CMD."""
        if wanted == self.strategy or wanted not in Strategy._value2member_map_:
            self._refused_value = 0
            return
        if self.state == FriState.CMD:
            if wanted != self._refused_value:
                self.refused += 1
                self._refused_value = wanted
            return
        self.strategy = Strategy(wanted)
        self.commits.append((time_s, self.strategy))
        self._refused_value = 0

    def _starting(self, inputs: ProgramInputs, wants_command: bool) -> None:
        if not wants_command:
            self.phase = KrlPhase.OPENED_MONITOR
            return
        if inputs.quality < FriQuality.OK or not inputs.drives_on:
            self._good_since = None
            return
        if self._good_since is None:
            self._good_since = inputs.time_s
        if inputs.time_s - self._good_since >= self._hold_s - 1e-9:
            self.state = FriState.CMD
            self.phase = KrlPhase.COMMAND
            self.sessions += 1
            self._drives_off_since = None

    def _command(self, inputs: ProgramInputs, wants_command: bool) -> None:
        reason = self._fallback_reason(inputs)
        if reason is not FallbackReason.NONE:
            self.state = FriState.MON
            self.phase = KrlPhase.FAULT
            self.reason = reason
        elif not wants_command:
            self.state = FriState.MON
            self.phase = KrlPhase.OPENED_MONITOR
            self.reason = FallbackReason.STOP_REQUESTED

    def _fallback_reason(self, inputs: ProgramInputs) -> FallbackReason:
        if inputs.violation is not FallbackReason.NONE:
            return inputs.violation
        if inputs.drives_on:
            self._drives_off_since = None
        else:
            if self._drives_off_since is None:
                self._drives_off_since = inputs.time_s
            if inputs.time_s - self._drives_off_since >= self._reaction_s - 1e-9:
                return FallbackReason.DRIVES_OFF
        if inputs.force_monitor:
            return FallbackReason.FORCED_MONITOR
        if inputs.missed_in_row > self._max_missed:
            return FallbackReason.MISSED_ANSWERS
        if inputs.quality == FriQuality.UNACCEPTABLE:
            return FallbackReason.QUALITY
        return FallbackReason.NONE

    def _transition(self, time_s: float) -> Transition:
        return Transition(time_s, self.state, self.phase, self.reason)
