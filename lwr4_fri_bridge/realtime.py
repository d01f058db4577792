# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Scheduling helpers for the processes that keep the 1 ms FRI deadline (stdlib only)."""

from __future__ import annotations

import gc
import os


def raise_priority(priority: int) -> str:
    """
    Ask for SCHED_FIFO at ``priority`` for the calling process; return what happened.

    The FRI loop (and the simulated KRC, which stands in for a dedicated controller) spend
    their time blocked on a socket or a deadline; real-time priority lets them run as soon
    as they wake, ahead of ROS publishing and everything else. Without the permission (root
    or CAP_SYS_NICE) the process keeps its normal priority; that is reported, not raised.

    :param priority: 1..99, or 0 to leave the scheduling alone
    :return: a short description for the log
    """
    if priority <= 0:
        return 'normal priority (real-time priority 0)'
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as err:
        return f'normal priority: SCHED_FIFO {priority} not permitted ({err})'
    return f'SCHED_FIFO priority {priority}'


def freeze_heap() -> None:
    """Move everything allocated so far out of the collector's way (no GC pauses over it)."""
    gc.collect()
    gc.freeze()
