# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""What the control loop's session reads from a measurement and says about it (pure)."""

from __future__ import annotations

import time
from typing import Sequence

from lwr4_fri_bridge.fri import handshake
from lwr4_fri_bridge.fri.endpoint import SeqEvent
from lwr4_fri_bridge.fri.protocol import MeasurementPacket
from lwr4_fri_bridge.robot_types import enum_name, FriQuality


def reason_text(msr: MeasurementPacket) -> str:
    """Say why the KRC left command mode (the drives, or the KRL's fallback reason)."""
    if msr.power == 0:
        return 'the drives were switched off'
    code = msr.krl_int[handshake.REASON_INDEX - 1]
    try:
        name = handshake.FallbackReason(code).name.lower().replace('_', ' ')
    except ValueError:
        name = f'reason code {code}'
    return f'the KRC fell back to monitor mode ({name})'


def resumed(event: SeqEvent, krc_q: Sequence[float] | None, q_sent: Sequence[float],
            reach_s: float, v_max: Sequence[float]) -> bool:
    """
    Return True if the KRC goes on with our command-mode session after a silence.

    Its counter (``event``) follows the last one, its joint command ``krc_q`` is ``q_sent``
    (our last) or at most ``reach_s`` of motion beyond it (the KRC bridges a lost answer by
    extrapolation); None (a set-point that cannot be known) is not.
    """
    if (event is not SeqEvent.IN_ORDER and event is not SeqEvent.GAP) or krc_q is None:
        return False
    for krc, sent, v in zip(krc_q, q_sent, v_max):
        if not abs(krc - sent) <= v * reach_s + 1e-6:
            return False
    return True


def grant_timeout_text(timeout_s: float, msr: MeasurementPacket, phase: int) -> str:
    """Say that command mode was not granted within ``timeout_s`` s, and what the KRC showed."""
    return (f'the KRC did not grant command mode within {timeout_s:g} s (quality '
            f'{enum_name(FriQuality, msr.quality)}, KRL phase '
            f'{enum_name(handshake.KrlPhase, phase)})')


def link_down_text(last_rx_ns: int) -> str:
    """Say why a motion request is refused while no measurement arrives."""
    if not last_rx_ns:
        return 'refused: no measurement from the KRC yet (the FRI link is down)'
    silent_s = (time.perf_counter_ns() - last_rx_ns) * 1e-9
    return (f'refused: no measurement from the KRC for {silent_s:.1f} s '
            '(the FRI link is down)')
