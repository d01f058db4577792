# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The KRL handshake program as a pure state machine (no sockets, no clock)."""

from lwr4_fri_bridge.fri.handshake import FallbackReason, KrlPhase, REQUEST_CLOSE
from lwr4_fri_bridge.robot_types import FriQuality, FriState
from lwr4_fri_bridge.sim.krl_program import DRIVES_OFF_REACTION_S, KrlProgram, ProgramInputs
import pytest

DT = 0.001
GOOD = FriQuality.PERFECT


class Clock:
    """Feeds a program one cycle at a time and keeps every transition."""

    def __init__(self, program: KrlProgram) -> None:
        """Open the program at time zero."""
        self.program = program
        self.t = 0.0
        self.transitions = [program.fri_open(0.0)]

    def run(self, cycles: int = 1, **inputs) -> KrlProgram:
        """Step ``cycles`` times with the given inputs (request 1, PERFECT by default)."""
        inputs.setdefault('request', 1)
        inputs.setdefault('quality', GOOD)
        for _ in range(cycles):
            self.t += DT
            transition = self.program.step(ProgramInputs(self.t, **inputs))
            if transition is not None:
                self.transitions.append(transition)
        return self.program


def _in_command(hold_s: float = 0.01) -> Clock:
    clock = Clock(KrlProgram(quality_hold_s=hold_s))
    clock.run(1)
    clock.run(int(hold_s / DT) + 1)
    assert clock.program.phase == KrlPhase.COMMAND
    return clock


def test_open_is_monitor_mode_waiting_for_a_request():
    """After friOpen: MON, phase OPENED_MONITOR; no request keeps it there."""
    clock = Clock(KrlProgram())
    assert clock.transitions[0][1:] == (FriState.MON, KrlPhase.OPENED_MONITOR,
                                        FallbackReason.NONE)
    program = clock.run(100, request=0)
    assert (program.state, program.phase) == (FriState.MON, KrlPhase.OPENED_MONITOR)


def test_request_waits_for_quality_held_for_the_hold_time():
    """STARTING lasts until quality >= OK has held for quality_hold_s."""
    clock = Clock(KrlProgram(quality_hold_s=0.05))
    assert clock.run(1).phase == KrlPhase.STARTING
    assert clock.run(30, quality=FriQuality.BAD).phase == KrlPhase.STARTING
    assert clock.run(49, quality=FriQuality.OK).phase == KrlPhase.STARTING
    # A dip restarts the hold time.
    clock.run(1, quality=FriQuality.BAD)
    assert clock.run(50).phase == KrlPhase.STARTING
    program = clock.run(1)
    assert (program.state, program.phase, program.sessions) == (FriState.CMD,
                                                                KrlPhase.COMMAND, 1)
    assert clock.transitions[-1].time_s == pytest.approx(clock.t)


def test_bad_quality_or_drives_off_never_start():
    """BAD quality, or drives off, keep the program in STARTING."""
    clock = Clock(KrlProgram(quality_hold_s=0.0))
    assert clock.run(50, quality=FriQuality.BAD).phase == KrlPhase.STARTING
    assert clock.run(50, drives_on=False).phase == KrlPhase.STARTING
    assert clock.run(1).phase == KrlPhase.COMMAND


def test_request_withdrawn_while_starting_returns_to_monitor():
    """Request 0 during STARTING goes back to OPENED_MONITOR without a reason."""
    clock = Clock(KrlProgram(quality_hold_s=1.0))
    clock.run(5)
    program = clock.run(1, request=0)
    assert (program.phase, program.reason) == (KrlPhase.OPENED_MONITOR, FallbackReason.NONE)


def test_stop_request_leaves_command_mode():
    """Request 0 in COMMAND calls friStop: OPENED_MONITOR, reason STOP_REQUESTED."""
    clock = _in_command()
    program = clock.run(1, request=0)
    assert (program.state, program.phase, program.reason) == (
        FriState.MON, KrlPhase.OPENED_MONITOR, FallbackReason.STOP_REQUESTED)


def test_any_value_other_than_one_means_monitor():
    """Request 2 is not a command-mode request."""
    clock = Clock(KrlProgram(quality_hold_s=0.0))
    assert clock.run(10, request=2).phase == KrlPhase.OPENED_MONITOR


@pytest.mark.parametrize('inputs, reason', [
    ({'violation': FallbackReason.POSITION_LIMIT}, FallbackReason.POSITION_LIMIT),
    ({'violation': FallbackReason.SPEED_LIMIT}, FallbackReason.SPEED_LIMIT),
    ({'force_monitor': True}, FallbackReason.FORCED_MONITOR),
    ({'missed_in_row': 2}, FallbackReason.MISSED_ANSWERS),
    ({'quality': FriQuality.UNACCEPTABLE}, FallbackReason.QUALITY),
])
def test_fallbacks_give_fault_with_reason(inputs, reason):
    """Each KRC fallback ends command mode in FAULT with its reason."""
    clock = _in_command()
    program = clock.run(1, **inputs)
    assert (program.state, program.phase, program.reason) == (FriState.MON, KrlPhase.FAULT,
                                                              reason)


def test_single_miss_and_bad_quality_are_tolerated():
    """One missed answer and BAD quality keep command mode."""
    clock = _in_command()
    program = clock.run(1, missed_in_row=1, quality=FriQuality.BAD)
    assert program.phase == KrlPhase.COMMAND


def test_limit_violation_wins_over_other_causes():
    """The first cause wins: a violation is reported before missed answers."""
    clock = _in_command()
    program = clock.run(1, violation=FallbackReason.SPEED_LIMIT, missed_in_row=5,
                        quality=FriQuality.UNACCEPTABLE)
    assert program.reason == FallbackReason.SPEED_LIMIT


def test_drives_off_keeps_cmd_until_the_program_reacts():
    """With the drives off the state stays CMD for the reaction time, then DRIVES_OFF."""
    clock = _in_command()
    cycles = round(DRIVES_OFF_REACTION_S / DT)
    program = clock.run(cycles, drives_on=False)
    assert (program.state, program.phase) == (FriState.CMD, KrlPhase.COMMAND)
    program = clock.run(1, drives_on=False)
    assert (program.state, program.phase, program.reason) == (FriState.MON, KrlPhase.FAULT,
                                                              FallbackReason.DRIVES_OFF)


def test_short_power_dip_does_not_fall_back():
    """Drives back on within the reaction time keep command mode."""
    clock = _in_command()
    clock.run(3, drives_on=False)
    assert clock.run(50).phase == KrlPhase.COMMAND


def test_fault_waits_for_request_zero_then_a_new_session_starts():
    """After a fallback, request 0 then 1 gives a second session without a restart."""
    clock = _in_command()
    clock.run(1, force_monitor=True)
    assert clock.run(100).phase == KrlPhase.FAULT
    program = clock.run(1, request=0)
    assert (program.phase, program.reason) == (KrlPhase.OPENED_MONITOR,
                                               FallbackReason.FORCED_MONITOR)
    clock.run(1)
    assert (program.phase, program.reason) == (KrlPhase.STARTING, FallbackReason.NONE)
    clock.run(20)
    assert (program.phase, program.sessions) == (KrlPhase.COMMAND, 2)


def test_close_request_ends_the_program():
    """Request -1 closes: CLOSING, reason PROGRAM_END from command mode; then inert."""
    clock = _in_command()
    program = clock.run(1, request=REQUEST_CLOSE)
    assert (program.state, program.phase, program.reason) == (
        FriState.MON, KrlPhase.CLOSING, FallbackReason.PROGRAM_END)
    assert program.closed
    assert program.step(ProgramInputs(1.0, 1, GOOD)) is None


def test_transitions_list_every_change_once():
    """A full session produces exactly the expected transitions."""
    clock = _in_command()
    clock.run(5)
    clock.run(5, request=0)
    phases = [t.phase for t in clock.transitions]
    assert phases == [KrlPhase.OPENED_MONITOR, KrlPhase.STARTING, KrlPhase.COMMAND,
                      KrlPhase.OPENED_MONITOR]


def test_negative_hold_is_rejected():
    """A negative quality hold time raises ValueError."""
    with pytest.raises(ValueError, match='hold'):
        KrlProgram(quality_hold_s=-1.0)
