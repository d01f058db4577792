# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The bookkeeping after each answer that the answer does not depend on: :class:`SnapshotMaker`.

It keeps the joint velocity estimate (a first-order low-pass of the measured positions'
differences), the receive period and the offset from the endpoint's receive clock
(``time.perf_counter_ns``) to the wall clock, counts the cycles, computes the TCP pose of
the measured joints and builds the immutable :class:`~lwr4_fri_bridge.loop.messages.Snapshot`
of one cycle. Used by the loop thread only.
"""

from __future__ import annotations

import math
import time

from lwr4_fri_bridge.fri import handshake
from lwr4_fri_bridge.fri.endpoint import EndpointStats
from lwr4_fri_bridge.fri.protocol import MeasurementPacket, mirror_joint_position
from lwr4_fri_bridge.kinematics import chain
from lwr4_fri_bridge.kinematics.frames import compose_frames
from lwr4_fri_bridge.loop.executor import MotionExecutor
from lwr4_fri_bridge.loop.messages import LoopState, Snapshot
from lwr4_fri_bridge.robot_types import FriQuality, FriState, N_JOINTS, wire_enum

#: A wall-clock reading between two perf_counter readings at most this far apart (ns)
#: updates the offset between the clocks; a wider pair was split by a preemption.
_CLOCK_PAIR_NS = 20_000


class SnapshotMaker:
    """
    Velocity estimate, receive period, wall-clock stamps and the snapshot of each cycle.

    :param velocity_cutoff_hz: cut-off of the low-pass on the joint velocity estimate, Hz
    """

    def __init__(self, velocity_cutoff_hz: float) -> None:
        """Start before the first measurement."""
        self._cutoff_hz = velocity_cutoff_hz
        self._dt = 0.0
        self._alpha = 0.0
        #: Snapshots made so far.
        self.cycle = 0
        #: ``time.perf_counter_ns()`` when the last measurement was received (0: none yet).
        self.last_rx_ns = 0
        self._rx_period_s = 0.0
        self._q_prev: tuple[float, ...] | None = None
        self._qd: list[float] = [0.0] * N_JOINTS
        # time.time_ns() - time.perf_counter_ns(): puts the endpoint's receive time on the
        # wall clock for the snapshot's stamp.
        self._wall_offset_ns = time.time_ns() - time.perf_counter_ns()

    def set_cycle_time(self, dt: float) -> None:
        """Filter the velocity estimate for the FRI cycle ``dt``, s."""
        self._dt = dt
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * self._cutoff_hz * dt)

    def make(self, msr: MeasurementPacket, rx_ns: int, sent_ns: int, *, state: LoopState,
             q_cmd: tuple[float, ...], stats: EndpointStats, timeouts: int,
             executor: MotionExecutor, goal_id: int, fault: str,
             modes: dict | None = None) -> Snapshot:
        """
        Return the snapshot of the cycle that answered ``msr`` with ``q_cmd``.

        :param rx_ns: when ``msr`` was received, ``time.perf_counter_ns()``
        :param sent_ns: when the answer was sent, same clock
        :param modes: the control-mode fields (:meth:`ModeManager.report`)
        """
        q = msr.msr_jnt_pos
        dt = self._dt
        if self.last_rx_ns:
            self._rx_period_s = (rx_ns - self.last_rx_ns) * 1e-9
        self.last_rx_ns = rx_ns
        q_prev = self._q_prev
        if q_prev is not None:
            alpha = self._alpha
            qd = self._qd
            for i in range(N_JOINTS):
                qd[i] += alpha * ((q[i] - q_prev[i]) / dt - qd[i])
        self._q_prev = q
        flange = chain.flange_rows(q)
        tool = executor.tool
        tcp = flange if tool is None else compose_frames(flange, tool)
        self.cycle += 1
        return Snapshot(
            cycle=self.cycle,
            stamp_ns=rx_ns + self._wall_offset(),
            state=state,
            fri_state=wire_enum(FriState, msr.state),
            quality=wire_enum(FriQuality, msr.quality),
            control=msr.control,
            power=msr.power,
            drive_error=msr.error,
            drive_warning=msr.warning,
            krl_phase=msr.krl_int[handshake.PHASE_INDEX - 1],
            krl_reason=msr.krl_int[handshake.REASON_INDEX - 1],
            dt=dt,
            q_msr=q,
            qd_est=tuple(self._qd),
            tau_msr=msr.msr_jnt_trq,
            tau_ext=msr.est_ext_jnt_trq,
            ft_ext=msr.est_ext_tcp_ft,
            q_cmd=q_cmd,
            q_krc_cmd=mirror_joint_position(msr),
            krc_tcp=msr.msr_cart_pos,
            tcp=tcp,
            tool=executor.tool_name,
            answer_rate=msr.answer_rate,
            latency=msr.latency,
            jitter=msr.jitter,
            miss_rate=msr.miss_rate,
            miss_counter=msr.miss_counter,
            rx_period_s=self._rx_period_s,
            answer_time_s=(sent_ns - rx_ns) * 1e-9,
            lost=stats.lost,
            duplicates=stats.duplicates,
            stale=stats.stale,
            rejected=stats.rejected_total + stats.implausible,
            foreign=stats.foreign,
            timeouts=timeouts,
            guard_trips=executor.guard_trips,
            guard_rule=executor.guard_rule,
            motion=executor.kind,
            goal_id=goal_id,
            override=executor.override,
            fault=fault, **(modes or {}))

    def _wall_offset(self) -> int:
        """Return time.time_ns() - time.perf_counter_ns(), from a reading no preemption split."""
        before = time.perf_counter_ns()
        wall = time.time_ns()
        after = time.perf_counter_ns()
        if after - before < _CLOCK_PAIR_NS:
            self._wall_offset_ns = wall - ((before + after) >> 1)
        return self._wall_offset_ns
