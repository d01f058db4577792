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
from lwr4_fri_bridge.robot_types import FriQuality, FriState, N_JOINTS

#: A wall-clock reading between two perf_counter readings at most this far apart (ns)
#: updates the offset between the clocks; a wider pair was split by a preemption.
_CLOCK_PAIR_NS = 20_000
_new_tuple = tuple.__new__
_PHASE = handshake.PHASE_INDEX - 1
_REASON = handshake.REASON_INDEX - 1
#: Wire value -> member (as ``wire_enum`` gives it; a value without one stays the number).
_FRI_STATES = {int(member): member for member in FriState}
_QUALITIES = {int(member): member for member in FriQuality}
_SNAPSHOT_FIELDS = (
    'cycle', 'stamp_ns', 'state', 'fri_state', 'quality', 'control', 'power', 'drive_error',
    'drive_warning', 'krl_phase', 'krl_reason', 'dt', 'q_msr', 'qd_est', 'tau_msr', 'tau_ext',
    'ft_ext', 'q_cmd', 'q_krc_cmd', 'krc_tcp', 'tcp', 'tool', 'answer_rate', 'latency',
    'jitter', 'miss_rate', 'miss_counter', 'rx_period_s', 'answer_time_s', 'lost',
    'duplicates', 'stale', 'rejected', 'foreign', 'timeouts', 'guard_trips', 'guard_rule',
    'motion', 'goal_id', 'override', 'fault')
#: The control-mode fields (``modes``) and their defaults, in record order after those.
_MODE_FIELDS = tuple(Snapshot._field_defaults.items())
_NO_MODES: dict = {}
assert Snapshot._fields == _SNAPSHOT_FIELDS + tuple(k for k, _ in _MODE_FIELDS), Snapshot._fields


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
        self._tcp_of: tuple = (None, None, ())  # (q, tool, TCP pose) of the last snapshot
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
        tool = executor.tool
        kept = self._tcp_of
        if q == kept[0] and tool is kept[1] and 0.0 not in q:
            # The arm stands still: the same pose, computed once (a zero angle is left out:
            # -0.0 == 0.0, but its pose may differ in the sign of a zero).
            tcp = kept[2]
        else:
            flange = chain.flange_rows(q)
            tcp = flange if tool is None else compose_frames(flange, tool)
            self._tcp_of = (q, tool, tcp)
        self.cycle += 1
        state_value, quality_value = msr.state, msr.quality
        krl_int = msr.krl_int
        extra = modes or _NO_MODES
        # Built by position, in the order of _SNAPSHOT_FIELDS and then _MODE_FIELDS (checked
        # against Snapshot's fields at import): a 48-keyword call costs about three times as
        # much, every cycle.
        return _new_tuple(Snapshot, (
            self.cycle, rx_ns + self._wall_offset(), state,
            _FRI_STATES.get(state_value, state_value),
            _QUALITIES.get(quality_value, quality_value),
            msr.control, msr.power, msr.error, msr.warning,
            krl_int[_PHASE], krl_int[_REASON], dt,
            q, tuple(self._qd), msr.msr_jnt_trq, msr.est_ext_jnt_trq, msr.est_ext_tcp_ft,
            q_cmd, mirror_joint_position(msr), msr.msr_cart_pos, tcp, executor.tool_name,
            msr.answer_rate, msr.latency, msr.jitter, msr.miss_rate, msr.miss_counter,
            self._rx_period_s, (sent_ns - rx_ns) * 1e-9,
            stats.lost, stats.duplicates, stats.stale, stats.rejected_total + stats.implausible,
            stats.foreign, timeouts, executor.guard_trips, executor.guard_rule, executor.kind,
            goal_id, executor.override, fault, *[extra.get(k, d) for k, d in _MODE_FIELDS]))

    def _wall_offset(self) -> int:
        """Return time.time_ns() - time.perf_counter_ns(), from a reading no preemption split."""
        before = time.perf_counter_ns()
        wall = time.time_ns()
        after = time.perf_counter_ns()
        if after - before < _CLOCK_PAIR_NS:
            self._wall_offset_ns = wall - ((before + after) >> 1)
        return self._wall_offset_ns
