# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Scheduling helpers for the processes that keep the 1 ms FRI deadline (stdlib only)."""

from __future__ import annotations

import gc
import os
import struct

#: The kernel's CPU latency (PM QoS) device: while a file descriptor holds a value written
#: to it, no CPU enters an idle state that takes longer than that many us to leave.
CPU_LATENCY_DEVICE = '/dev/cpu_dma_latency'


def raise_priority(priority: int, nice: int = 0) -> str:
    """
    Ask for SCHED_FIFO at ``priority``, or else a ``nice`` value; return what happened.

    The FRI loop (and the simulated KRC, which stands in for a dedicated controller) spend
    their time blocked on a socket or a deadline; a higher priority lets them run as soon
    as they wake, ahead of ROS publishing and everything else. SCHED_FIFO always wins a CPU
    but the real-time scheduler wakes a task on the CPU it last ran on; a normal task at
    nice -20 gets nearly all of a contended CPU and is woken on whichever CPU has room
    (on a virtual machine whose host stalls a vCPU now and then, that is what keeps the
    answers coming: see ``msg_docs/ros_interface.md``). Without the permission (root or
    CAP_SYS_NICE) the process keeps its normal priority; that is reported, not raised.

    :param priority: 1..99 for SCHED_FIFO, or 0 for normal scheduling
    :param nice: with ``priority`` 0, the nice value to ask for (-20..19; 0 leaves it)
    :return: a short description for the log
    """
    if priority <= 0:
        if nice == 0:
            return 'normal priority'
        try:
            os.setpriority(os.PRIO_PROCESS, 0, nice)
        except (AttributeError, OSError) as err:
            return f'normal priority: nice {nice} not permitted ({err})'
        return f'normal scheduling at nice {nice}'
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as err:
        return f'normal priority: SCHED_FIFO {priority} not permitted ({err})'
    return f'SCHED_FIFO priority {priority}'


def freeze_heap() -> None:
    """Move everything allocated so far out of the collector's way (no GC pauses over it)."""
    gc.collect()
    gc.freeze()


class CpuWakeLatency:
    """
    Hold a limit on how long idle CPUs take to wake up, until :meth:`close` or process end.

    An idle CPU in a deep sleep state (or, in a virtual machine, a halted vCPU) takes tens
    of microseconds to wake when a measurement arrives; at 1 kHz that is a large part of
    the budget, on every cycle. With the limit at 0 idle CPUs poll instead of halting: the
    wake-up costs next to nothing, at the price of power while the request is held. This is
    what ``cyclictest`` does by default. Without the permission (the device is root-only
    unless a udev rule opens it) nothing changes; that is reported, not raised.

    :param max_us: the longest acceptable wake-up, us (0: poll); negative: leave it alone
    :param device: the PM QoS device
    """

    def __init__(self, max_us: int, device: str = CPU_LATENCY_DEVICE) -> None:
        """Open the device and write the limit (see :attr:`description` for the outcome)."""
        self._fd: int | None = None
        if max_us < 0:
            self.description = 'CPU idle states left alone'
            return
        try:
            fd = os.open(device, os.O_WRONLY)
        except OSError as err:
            self.description = f'CPU idle states left alone: cannot open {device} ({err})'
            return
        try:
            os.write(fd, struct.pack('=i', max_us))
        except OSError as err:
            os.close(fd)
            self.description = f'CPU idle states left alone: writing {device} failed ({err})'
            return
        self._fd = fd
        self.description = (f'CPU wake-up latency held at {max_us} us'
                            + (' (idle CPUs poll)' if max_us == 0 else ''))

    @property
    def held(self) -> bool:
        """Return True while the limit is in force."""
        return self._fd is not None

    def close(self) -> None:
        """Give the limit up (the kernel drops it when the descriptor closes); idempotent."""
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)

    def __enter__(self) -> CpuWakeLatency:
        """Hold the limit for a ``with`` block."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Give the limit up."""
        self.close()
