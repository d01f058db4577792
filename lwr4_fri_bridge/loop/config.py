# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The settings of the control loop (:class:`LoopConfig`), checked when they are made."""

from __future__ import annotations

from dataclasses import dataclass, field

from lwr4_fri_bridge.kinematics.frames import Frame12
from lwr4_fri_bridge.motion import MotionLimits


@dataclass(frozen=True)
class LoopConfig:
    """
    Settings of the control loop.

    :param bind_address: local address of the FRI socket
    :param port: local UDP port (49938 by default; 0 picks a free one)
    :param krc_address: accept measurements only from this IP (None: from anyone)
    :param link_timeout_s: no measurement for this long counts as a lost link, s
    :param command_mode_timeout_s: how long a goal waits for command mode, s
    :param velocity_cutoff_hz: cut-off of the low-pass on the joint velocity estimate, Hz
    :param limits: motion limits (velocity, acceleration, jerk, Cartesian, margins)
    :param tools: tool name -> flange-to-TCP transform as 12 floats (3x4 row-major), or
        None for the bare flange
    :param active_tool: the tool whose pose is reported and used for Cartesian motion
    :param jog_timeout_s: dead-man time of jogging, s
    :param stream_timeout_s: a streamed target older than this is treated as ended, s
    :param realtime_priority: SCHED_FIFO priority (1..99) the loop process asks for, 0 for
        normal scheduling at ``nice``; without the permission (root or CAP_SYS_NICE) it
        runs at normal priority
    :param nice: the nice value (-20..19) the loop process asks for when
        ``realtime_priority`` is 0 (measured: -20 beats SCHED_FIFO on a VM, see
        :func:`~lwr4_fri_bridge.realtime.raise_priority`)
    :param cpu_affinity: the CPUs the loop process may run on (empty: wherever the kernel
        puts it); :func:`~lwr4_fri_bridge.realtime.plan_loop_scheduling` chooses them per
        machine for the node
    :param cpu_wake_latency_us: the loop process holds this limit on CPU wake-up from idle
        (:class:`~lwr4_fri_bridge.realtime.CpuWakeLatency`, ``/dev/cpu_dma_latency``) while
        it runs, us; 0 keeps idle CPUs polling (fastest answers, more power), -1 leaves
        the idle states alone; without the permission nothing changes
    :param early_answer: in command mode, compute the next command right after an answer
        and let the endpoint send it the moment the next measurement arrives (if that one is
        in order, in command mode, drives on; otherwise the cycle runs as usual); outside
        it (monitor, requesting, faulted) let the endpoint mirror the next measurement as it
        arrives (if in order and to be mirrored). Requests then take effect one cycle later;
        the stream is the same.
    :param manage_gc: take the cyclic garbage collector out of the cycle: automatic
        collection off, the young generation collected right after an answer every
        :data:`~lwr4_fri_bridge.loop.control.GC_YOUNG_EVERY` cycles, full collections only
        outside command mode. A full collection over a LIN's tables takes milliseconds,
        longer than a cycle. Set by the loop process, which owns its interpreter; a thread
        loop leaves the GC alone.
    :param mode_switch_timeout_s: how long a switch of control mode may take (leave command
        mode, commit the strategy, command mode again), s
    :param state_ring: name of the state ring (:mod:`lwr4_fri_bridge.loop.ring`) the loop
        writes every cycle's snapshot into, created by the caller (the node, with the
        metadata its readers need); empty: the transport creates one of its own and
        removes it when it closes
    """

    bind_address: str = '0.0.0.0'
    port: int = 49938
    krc_address: str | None = None
    link_timeout_s: float = 0.1
    command_mode_timeout_s: float = 5.0
    velocity_cutoff_hz: float = 30.0
    limits: MotionLimits = field(default_factory=MotionLimits.default)
    tools: dict[str, Frame12 | None] = field(
        default_factory=lambda: {'flange': None})
    active_tool: str = 'flange'
    jog_timeout_s: float = 0.1
    stream_timeout_s: float = 0.1
    realtime_priority: int = 0
    nice: int = -20
    cpu_wake_latency_us: int = 0
    early_answer: bool = True
    manage_gc: bool = False
    cpu_affinity: tuple[int, ...] = ()
    state_ring: str = ''
    mode_switch_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        """Reject settings the loop cannot run with."""
        if not 0.0 < self.link_timeout_s <= 10.0:
            raise ValueError(f'link_timeout_s {self.link_timeout_s} is outside (0, 10] s')
        if not 0.0 < self.command_mode_timeout_s <= 600.0:
            raise ValueError(f'command_mode_timeout_s {self.command_mode_timeout_s} is '
                             'outside (0, 600] s')
        if not 0.0 < self.mode_switch_timeout_s <= 600.0:
            raise ValueError(f'mode_switch_timeout_s {self.mode_switch_timeout_s} is outside '
                             '(0, 600] s')
        if not 0.0 < self.velocity_cutoff_hz <= 500.0:
            raise ValueError(f'velocity_cutoff_hz {self.velocity_cutoff_hz} is outside '
                             '(0, 500] Hz')
        if not 0 <= self.realtime_priority <= 99:
            raise ValueError(f'realtime_priority {self.realtime_priority} is outside 0..99')
        if not -20 <= self.nice <= 19:
            raise ValueError(f'nice {self.nice} is outside -20..19')
        if not -1 <= self.cpu_wake_latency_us <= 100_000:
            raise ValueError(f'cpu_wake_latency_us {self.cpu_wake_latency_us} is outside '
                             '-1 (leave alone) .. 100000 us')
        if any(type(cpu) is not int or cpu < 0 for cpu in self.cpu_affinity):
            raise ValueError(f'cpu_affinity {self.cpu_affinity} must hold CPU numbers >= 0')
        if self.active_tool not in self.tools:
            raise ValueError(f'active tool {self.active_tool!r} is not one of '
                             f'{sorted(self.tools)}')
