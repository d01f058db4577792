# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Scheduling helpers for the processes that keep the 1 ms FRI deadline (stdlib only)."""

from __future__ import annotations

from dataclasses import dataclass
import gc
import os
import struct
from typing import Iterable, Sequence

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


#: From this many usable CPUs on, ``auto`` gives the loop process a CPU of its own (measured
#: on a 2-vCPU VM: fewer missed answers and fallbacks than ``shared``, p99 halved).
ISOLATE_FROM_CPUS = 2
#: SCHED_FIFO priority of a loop process on a CPU of its own (above the interrupt threads
#: of a PREEMPT_RT kernel, 50; the loop blocks on its socket, so it never starves them).
ISOLATED_PRIORITY = 80
#: The ways of placing the loop process (``auto`` picks one per machine).
SCHEDULING_MODES = ('auto', 'isolated', 'shared')


@dataclass(frozen=True)
class LoopScheduling:
    """
    Where and how the loop process runs, and where the rest of the driver may run.

    :param mode: ``isolated`` (the loop has a CPU to itself) or ``shared``
    :param realtime_priority: SCHED_FIFO priority of the loop process, 0 for none
    :param nice: its nice value when ``realtime_priority`` is 0
    :param loop_cpus: the CPUs the loop process may use (empty: any)
    :param other_cpus: the CPUs the rest of the driver (the node's threads) may use
        (empty: leave them alone)
    """

    mode: str
    realtime_priority: int
    nice: int
    loop_cpus: tuple[int, ...]
    other_cpus: tuple[int, ...]

    def describe(self) -> str:
        """Return one line for the log."""
        where = (f'on CPU {",".join(map(str, self.loop_cpus))}' if self.loop_cpus
                 else 'on any CPU')
        how = (f'SCHED_FIFO {self.realtime_priority}' if self.realtime_priority
               else f'nice {self.nice}')
        rest = (f', the rest on CPUs {",".join(map(str, self.other_cpus))}'
                if self.other_cpus else '')
        return f'{self.mode}: loop process {where} at {how}{rest}'


def plan_loop_scheduling(mode: str = 'auto', *, cpus: Iterable[int] | None = None,
                         realtime_priority: int = -1, nice: int = -20,
                         loop_cpu: int = -1) -> LoopScheduling:
    """
    Choose the loop process's CPU and priority for this machine.

    ``isolated``: the loop process alone on one CPU (``loop_cpu``, by default the last
    usable one, which takes fewer interrupts than CPU 0) at SCHED_FIFO, everything else
    of the driver on the other CPUs. ``shared``: no pinning, normal scheduling at ``nice``
    (a nice -20 task is woken on whichever CPU has room; it is what a single CPU gets).
    ``auto``: ``isolated`` from :data:`ISOLATE_FROM_CPUS` usable CPUs on, else ``shared``
    (the figures behind it: ``msg_docs/ros_interface.md``, "Scheduling").

    :param cpus: the usable CPUs (default: this process's affinity)
    :param realtime_priority: SCHED_FIFO priority 1..99, 0 for none, -1 for the mode's
        (:data:`ISOLATED_PRIORITY` isolated, none shared)
    :param nice: nice value of the loop process without SCHED_FIFO
    :param loop_cpu: the loop's CPU (-1: the mode's: the last usable one isolated, none
        shared)
    :raises ValueError: unknown mode, or a CPU that is not usable or leaves none for the rest
    """
    usable = sorted(os.sched_getaffinity(0) if cpus is None else cpus)
    if mode not in SCHEDULING_MODES:
        raise ValueError(f'loop scheduling {mode!r} is not one of {", ".join(SCHEDULING_MODES)}')
    if not -1 <= realtime_priority <= 99:
        raise ValueError(f'realtime priority {realtime_priority} is outside -1..99')
    if loop_cpu >= 0 and loop_cpu not in usable:
        raise ValueError(f'loop CPU {loop_cpu} is not one of the usable CPUs {usable}')
    if mode == 'auto':
        mode = 'isolated' if len(usable) >= ISOLATE_FROM_CPUS else 'shared'
    if mode == 'shared':
        return LoopScheduling(mode, max(0, realtime_priority), nice,
                              (loop_cpu,) if loop_cpu >= 0 else (), ())
    if len(usable) < 2:
        raise ValueError(f'isolated loop scheduling needs 2 usable CPUs, there is {usable}')
    cpu = usable[-1] if loop_cpu < 0 else loop_cpu
    priority = ISOLATED_PRIORITY if realtime_priority < 0 else realtime_priority
    return LoopScheduling(mode, priority, nice, (cpu,), tuple(c for c in usable if c != cpu))


def pin_to_cpus(cpus: Sequence[int]) -> str:
    """
    Restrict this process (its calling thread and the threads it starts) to ``cpus``.

    :return: a short description for the log (empty ``cpus``: nothing done)
    """
    if not cpus:
        return 'any CPU'
    try:
        os.sched_setaffinity(0, cpus)
    except (AttributeError, OSError) as err:
        return f'any CPU: pinning to {list(cpus)} failed ({err})'
    return f'CPU {",".join(map(str, cpus))}'


def keep_threads_on(cpus: Sequence[int]) -> str:
    """
    Move every thread of this process to ``cpus`` (threads started later inherit it).

    Used by the node to keep its executor, publisher and DDS threads off the loop's CPU.

    :return: a short description for the log (empty ``cpus``: nothing done)
    """
    if not cpus:
        return 'threads left on any CPU'
    moved = 0
    try:
        tids = [int(tid) for tid in os.listdir('/proc/self/task')]
    except OSError:
        tids = [0]
    for tid in tids:
        try:
            os.sched_setaffinity(tid, cpus)
            moved += 1
        except (AttributeError, OSError):
            pass  # a thread that ended meanwhile, or no permission
    return f'{moved} threads kept on CPUs {",".join(map(str, cpus))}'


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
