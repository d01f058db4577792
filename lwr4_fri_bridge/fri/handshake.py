# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The KRL handshake between the remote and the KRL program (simulator and ``krl/``).

FRI itself gives the KRL user variables no meaning; this module fixes ours. KRL indices are
1-based (``$FRI_FRM_INT[1]`` travels in ``cmd.krl.intData[0]``). The phases and reasons are
documented in ``msg_docs/krl_handshake.md``; ``krl/lwr4_fri_bridge.src`` uses the same
numbers.

* ``$FRI_FRM_INT[REQUEST_INDEX]`` (remote -> KRL): 1 asks for command mode, anything else
  for monitor mode (0 by convention); -1 asks the program to close FRI and end.
* ``$FRI_TO_INT[PHASE_INDEX]`` (KRL -> remote): the program's :class:`KrlPhase`.
* ``$FRI_TO_INT[REASON_INDEX]``: the :class:`FallbackReason` of the last fallback to
  monitor mode (reset to NONE when a new request is accepted).
* ``$FRI_TO_INT[SESSIONS_INDEX]``: how many times the program called ``friStart``.
* ``$FRI_TO_INT/REA/BOOL[ECHO_INDEX]`` echo ``$FRI_FRM_INT/REA/BOOL[ECHO_INDEX]``.
* ``$FRI_FRM_INT[STRATEGY_INDEX]`` (remote -> KRL): the control strategy wanted, 10/20/30
  (0: keep the one committed). The program commits it only in monitor mode.
* ``$FRI_TO_INT[STRATEGY_ECHO_INDEX]``: the strategy committed (``$STIFFNESS.STRATEGY``).
"""

from __future__ import annotations

import enum

#: ``$FRI_FRM_INT[1]``: the remote's request (``REQUEST_COMMAND`` or ``REQUEST_MONITOR``).
REQUEST_INDEX = 1
#: ``$FRI_TO_INT[1]``: the program's phase (:class:`KrlPhase`).
PHASE_INDEX = 1
#: ``$FRI_TO_INT[2]``: why the last fallback happened (:class:`FallbackReason`).
REASON_INDEX = 2
#: ``$FRI_TO_INT[3]``: number of ``friStart`` calls so far (command-mode sessions).
SESSIONS_INDEX = 3
#: ``$FRI_FRM_INT[2]``: the strategy the remote wants (10, 20, 30; 0 keeps the current one).
STRATEGY_INDEX = 2
#: ``$FRI_TO_INT[4]``: the strategy the program committed last (``$STIFFNESS.STRATEGY``).
STRATEGY_ECHO_INDEX = 4
#: Index 16 of each user-data type is echoed back (``$FRI_TO_x[16] = $FRI_FRM_x[16]``).
ECHO_INDEX = 16

#: Request value asking for command mode.
REQUEST_COMMAND = 1
#: Request value asking for monitor mode (any value other than 1 and -1 means the same).
REQUEST_MONITOR = 0
#: Request value asking the program to leave command mode, call ``friClose`` and end.
REQUEST_CLOSE = -1


class KrlPhase(enum.IntEnum):
    """Phase of the KRL program, reported in ``$FRI_TO_INT[1]``."""

    #: Before ``friOpen`` (a zeroed buffer reads as this).
    OFF = 0
    #: Monitor mode, waiting for ``$FRI_FRM_INT[1] == 1``.
    OPENED_MONITOR = 10
    #: Request seen; waiting for quality >= OK (and drives on) for the hold time.
    STARTING = 20
    #: ``friStart`` succeeded: command mode.
    COMMAND = 30
    #: Fell back to monitor mode by itself; waits for the request to leave 1.
    FAULT = 40
    #: Leaving: ``friStop``/``friClose`` follow; the remote should stop.
    CLOSING = 50


class FallbackReason(enum.IntEnum):
    """Why the program left command mode, reported in ``$FRI_TO_INT[2]``."""

    NONE = 0
    #: Link quality fell to UNACCEPTABLE.
    QUALITY = 1
    #: More than one answer in a row was missed (late or lost).
    MISSED_ANSWERS = 2
    #: A command was outside the joint position limits (or not finite).
    POSITION_LIMIT = 3
    #: A command moved a joint further in one cycle than its speed limit allows.
    SPEED_LIMIT = 4
    #: The drives were switched off.
    DRIVES_OFF = 5
    #: The simulator's ``--monitor-at`` fault.
    FORCED_MONITOR = 6
    #: The remote asked for monitor mode (a normal ``friStop``, not a fault).
    STOP_REQUESTED = 7
    #: The program ended while in command mode (close request, shutdown).
    PROGRAM_END = 8
    #: The real KRC fell back for a reason KRL cannot see (limits, missed answers).
    KRC_FALLBACK = 9
    #: ``cmdFlags`` changed during command mode ("cmdFlags changed during cmd mode").
    CMD_FLAGS_CHANGED = 10
    #: ``cmdFlags`` hold a bit the active strategy does not allow.
    CMD_FLAGS_INVALID = 11
    #: A set-point that does not match the KRC's state ("FRI interpolation error", "cmd.cartPos
    #: not properly initialized"): jntPos or cartPos far from the KRC's command at friStart,
    #: or cartPos not a rigid frame.
    SETPOINT_NOT_INITIALISED = 12
    #: Stiffness, damping or an additional torque/wrench outside its range.
    GAIN_LIMIT = 13
