# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The simulated KRC's per-cycle logic, without sockets or clocks (times are passed in).

:class:`KrcCore` is driven by two calls: :meth:`KrcCore.receive` for every datagram that
reaches the KRC's port and :meth:`KrcCore.step` once per cycle, which closes the previous
cycle, runs the KRL program, moves the arm and returns the next measurement.

Rules it implements (spec sections 3.3-3.6; the inferred ones as chosen in
``msg_docs/krl_handshake.md``):

* **Answers.** Measurement ``n`` is answered if a command with ``reflSeqCount == n``
  arrives before measurement ``n + 1`` is sent; latency is the time between the send of
  ``n`` and the arrival of that command (the receipt time passed to :meth:`receive`).
  Later answers count as *late* (the cycle is missed). Commands from a source other than
  the configured remote, garbage, duplicated and stale (older ``sendSeqCount``) commands
  are dropped and counted. ``$FRI_FRM_*`` take the values of the newest command.
* **Monitor mode.** The KRC's command stays at the hold position: ``cmdJntPos = hold``,
  ``cmdJntPosFriOffset = 0``; the remote's ``jntPos`` is ignored.
* **Command mode.** The in-time answer to a measurement sent in command mode with the
  drives on is the command of the next cycle (``cmdJntPos`` = the position at friStart,
  ``cmdJntPosFriOffset`` = command - that position, so the mirror rule yields the active
  command). A missed answer is bridged by extrapolating the last command one cycle, up
  to ``max_missed_in_row`` in a row (default 1); the program falls back on more. Each
  command is checked against the datasheet limits (:func:`check_command`); a violation
  is rejected and the program falls back.
* **Fallback.** The robot holds the last executed command, and that is the mirror value.
* **Drives off.** ``power = 0``, the arm stays on its brakes, commands are ignored; the
  state stays CMD until the program reacts (``DRIVES_OFF``).
"""

from __future__ import annotations

import enum
from typing import NamedTuple

from lwr4_fri_bridge.errors import ProtocolError
from lwr4_fri_bridge.fri import handshake, protocol
from lwr4_fri_bridge.fri.handshake import FallbackReason, KrlPhase
from lwr4_fri_bridge.fri.protocol import CommandPacket, MeasurementPacket
from lwr4_fri_bridge.fri.strategy import control_of, ImpedanceFields, Strategy
from lwr4_fri_bridge.kinematics.frames import relative_frame
from lwr4_fri_bridge.robot_types import FriQuality, FriState, LWR4_LIMITS
from lwr4_fri_bridge.sim.ahead import CycleAhead
from lwr4_fri_bridge.sim.arm_model import ArmModel, CommandFrames
from lwr4_fri_bridge.sim.command_checks import (check_command, LimitCheck,  # noqa: F401
                                                POSITION_TOLERANCE_RAD, SPEED_TOLERANCE_RAD,
                                                StrategyGate)
from lwr4_fri_bridge.sim.config import SimulatorConfig
from lwr4_fri_bridge.sim.faults import FaultInjector
from lwr4_fri_bridge.sim.impedance_arm import commanded_fields, ImpedanceArm
from lwr4_fri_bridge.sim.krl_program import KrlProgram, ProgramInputs, Transition
from lwr4_fri_bridge.sim.link_stats import LinkSnapshot, LinkStats
from lwr4_fri_bridge.sim.loads import ExternalLoads
from lwr4_fri_bridge.sim.report import CommandRow, CycleRow, Histogram, Recorder, Recording

#: How far back a reflected counter still counts as a late answer (not garbage), cycles.
_LATE_WINDOW = 1000
_HALF_RANGE = protocol.SEQ_MODULO // 2
_new_tuple = tuple.__new__
_ECHO = handshake.ECHO_INDEX - 1
_ECHO_BIT = 1 << _ECHO


class CommandStatus(enum.IntEnum):
    """What the KRC made of one datagram (the record's ``cmd_status``)."""

    IN_TIME = 0
    LATE = 1
    EXTRA = 2
    DUPLICATE = 3
    STALE = 4
    UNKNOWN_REFL = 5
    FOREIGN = 6
    INVALID = 7


class SimSnapshot(NamedTuple):
    """A consistent view of the simulated KRC after a cycle (immutable)."""

    time_s: float
    cycles: int
    state: FriState
    phase: KrlPhase
    reason: FallbackReason
    quality: FriQuality
    stats: LinkSnapshot
    power: int
    msr_jnt_pos: tuple[float, ...]
    krc_cmd_jnt_pos: tuple[float, ...]
    sessions: int
    answered: int
    missed: int
    late: int
    foreign: int
    rejected: int
    closed: bool
    strategy: int = Strategy.POSITION


class KrcCore:
    """
    The KRC: KRL program, link statistics, arm and measurement packing.

    :param config: the simulator configuration
    :param record: keep every command and cycle for :meth:`recording`
    """

    def __init__(self, config: SimulatorConfig, *, record: bool = False) -> None:
        """Prepare everything; :meth:`start` calls friOpen."""
        self.config = config
        self._cycle_s = config.cycle_s
        self._remote = config.remote_address()
        self._faults = FaultInjector(config.faults)
        self._program = KrlProgram(quality_hold_s=config.quality_hold_s,
                                   max_missed_in_row=config.max_missed_in_row)
        self._stats = LinkStats(self._cycle_s)
        q0 = config.initial_joints_rad
        self._arm = ArmModel(q0)
        self._moved = ImpedanceArm(self._arm, ExternalLoads(config.pushes))
        self._gate = StrategyGate()
        self._executed: CommandPacket | None = None  # the answer executed this cycle
        self._fields: ImpedanceFields | None = None  # the impedance fields in command mode
        self._cart_cmd: tuple[float, ...] = ()  # the Cartesian set-point of strategy 20
        self._hold = q0
        self._active = q0
        self._previous_active = q0
        self._start_pos = q0
        self._limits = LWR4_LIMITS
        self._t0_ns: int | None = None
        self._seq = 0
        self._open: tuple[int, int, bool] | None = None  # (seq, send time ns, executable)
        self._answer: CommandPacket | None = None
        self._answer_latency_s = 0.0
        self._last_cmd_seq: int | None = None
        self._frm_int = (0,) * protocol.USER_SIZE
        self._frm_real = (0.0,) * protocol.USER_SIZE
        self._frm_bool = 0
        self._monitor_fired = False
        self._power = protocol.POWER_ALL_ON
        self._frames = CommandFrames()
        # The KRL output data and what it was built from (see _krl_out).
        self._krl_of: tuple = ()
        self._krl: tuple[tuple[float, ...], tuple[int, ...]] = ((), ())
        self._recorder = Recorder(self._cycle_s) if record else None
        self.transitions: list[Transition] = []
        self.drive_events: list[tuple[float, int]] = []
        self.limit_violations: list[tuple[float, LimitCheck]] = []
        self.latency = Histogram()
        self._quality_time = [0.0] * len(FriQuality)  # s, indexed by the grade's value
        self.counters = {'cycles': 0, 'commands': 0, 'late': 0, 'extra': 0, 'foreign': 0,
                         'cmd_lost': 0, 'bridged': 0, 'no_jntpos': 0}
        self.rejected = {status.name.lower(): 0 for status in (
            CommandStatus.DUPLICATE, CommandStatus.STALE, CommandStatus.UNKNOWN_REFL)}
        self.rejected.update({reason.value: 0 for reason in protocol.RejectReason})
        # Time, measured and commanded joints of the last measurement (None before it).
        self._last_cycle: tuple[float, tuple[float, ...], tuple[float, ...]] | None = None
        self._ahead = CycleAhead(self._cycle_s, self._limits)

    # -- life cycle ------------------------------------------------------------------
    def start(self, t_ns: int) -> None:
        """Call friOpen at ``t_ns`` (time zero of the run)."""
        self._t0_ns = t_ns
        self.transitions.append(self._program.fri_open(0.0))

    @property
    def closed(self) -> bool:
        """Return True once the program has closed the interface."""
        return self._program.closed

    def _time_s(self, t_ns: int) -> float:
        if self._t0_ns is None:
            raise RuntimeError('KrcCore.start() was not called')
        return (t_ns - self._t0_ns) * 1e-9

    # -- incoming --------------------------------------------------------------------
    def receive(self, t_ns: int, data: bytes | bytearray | memoryview,
                source: tuple[str, int]) -> CommandStatus:
        """
        Handle one datagram that reached the KRC's port.

        :param t_ns: arrival time, ns (same clock as :meth:`step`)
        :param data: the datagram
        :param source: the sender's (address, port)
        :return: what the KRC made of it
        """
        if (source[0], source[1]) != self._remote:
            self.counters['foreign'] += 1
            return CommandStatus.FOREIGN
        try:
            cmd = protocol.decode_command(data)
        except ProtocolError as err:
            self.rejected[err.reason.value] += 1
            return CommandStatus.INVALID
        self.counters['commands'] += 1
        status = self._classify(t_ns, cmd)
        if status in (CommandStatus.DUPLICATE, CommandStatus.STALE,
                      CommandStatus.UNKNOWN_REFL):
            self.rejected[status.name.lower()] += 1
        if self._recorder is not None:
            program = self._program
            self._recorder.command(CommandRow(
                t_ns - (self._t0_ns or 0), cmd.send_seq_count, cmd.refl_seq_count, cmd.jnt_pos,
                program.state, program.phase, status))
        return status

    def _classify(self, t_ns: int, cmd: CommandPacket) -> CommandStatus:
        last = self._last_cmd_seq
        if last is not None:
            step = protocol.seq_step(cmd.send_seq_count, last)
            if step == 0:
                return CommandStatus.DUPLICATE
            if step >= _HALF_RANGE:
                return CommandStatus.STALE
            self.counters['cmd_lost'] += step - 1
        self._last_cmd_seq = cmd.send_seq_count
        self._frm_int = cmd.krl_int
        self._frm_real = cmd.krl_real
        self._frm_bool = cmd.krl_bool
        opened = self._open
        if opened is None:
            return CommandStatus.UNKNOWN_REFL
        seq, sent_ns, _ = opened
        if cmd.refl_seq_count == seq:
            if self._answer is not None:
                self.counters['extra'] += 1
                return CommandStatus.EXTRA
            self._answer = cmd
            self._answer_latency_s = max(0.0, (t_ns - sent_ns) * 1e-9)
            return CommandStatus.IN_TIME
        behind = protocol.seq_step(seq, cmd.refl_seq_count)
        if 0 < behind <= min(_LATE_WINDOW, self.counters['cycles']):
            self.counters['late'] += 1
            return CommandStatus.LATE
        return CommandStatus.UNKNOWN_REFL

    # -- the cycle -------------------------------------------------------------------
    def prepare(self, writer: protocol.MeasurementWriter | None = None) -> None:
        """Compute the costly part of the next :meth:`step` now (:class:`CycleAhead`)."""
        if self._program.strategy == Strategy.POSITION:
            self._ahead.prepare(self._answer, self._open, self._active, self._start_pos,
                                self._arm, self._frames, writer)

    def mark_sent(self, t_ns: int) -> None:
        """Set the send time of the measurement :meth:`step` just returned (latency origin)."""
        if self._open is not None:
            self._open = (self._open[0], t_ns, self._open[2])

    def step(self, t_ns: int) -> MeasurementPacket:
        """
        Run one cycle: close the previous one, run the program, move the arm.

        :param t_ns: the time of this cycle, ns
        :return: the measurement to send now
        """
        time_s = self._time_s(t_ns)
        candidate = self._close_cycle()
        program = self._program
        drives_on = self._faults.drives_on(time_s)
        self._set_power(time_s, drives_on)
        was_command = program.state == FriState.CMD
        violation = None
        reason = FallbackReason.NONE
        strategy = program.strategy
        if was_command and drives_on and self._executed is not None:
            reason = self._gate.check(time_s, self._executed, strategy, self._active,
                                      self._cart_cmd, self._cycle_s)
        if was_command and drives_on and candidate is not None and not reason:
            violation = self._ahead.check(candidate, self._active)
            if violation is not None:
                self.limit_violations.append((time_s, violation))
                reason = violation.reason
        force = False
        monitor_at_s = self.config.faults.monitor_at_s
        if (monitor_at_s is not None and not self._monitor_fired
                and time_s >= monitor_at_s and program.phase == KrlPhase.COMMAND):
            force = self._monitor_fired = True
        stats = self._stats
        transition = program.step(ProgramInputs(
            time_s=time_s, request=self._frm_int[handshake.REQUEST_INDEX - 1],
            quality=stats.quality, drives_on=drives_on, missed_in_row=stats.consecutive_misses,
            violation=reason, force_monitor=force,
            strategy=self._frm_int[handshake.STRATEGY_INDEX - 1]))
        if transition is not None:
            self.transitions.append(transition)
        strategy = program.strategy
        commanding = program.state == FriState.CMD
        cartesian = strategy == Strategy.CARTESIAN_IMPEDANCE
        if commanding:
            if not was_command:
                self._start_pos = self._previous_active = self._active = self._hold
                self._gate.begin()
            elif drives_on:
                self._execute(candidate)
                executed = self._executed
                if executed is not None and strategy != Strategy.POSITION:
                    self._fields = commanded_fields(executed)
                    if cartesian and executed.cmd_flags & protocol.CMD_CARTPOS:
                        self._cart_cmd = executed.cart_pos
        elif was_command:
            self._hold = self._arm.q if cartesian else self._active
            self._fields = None
        if cartesian and not (commanding and was_command):
            self._cart_cmd = self._frames.pose(self._hold)
        q_cmd = self._active if commanding else self._hold
        self._moved.move(time_s, self._cycle_s, strategy, drives_on, q_cmd,
                         self._fields if commanding else None, self._cart_cmd,
                         self._start_pos if commanding else self._hold)
        if commanding and cartesian:
            q_cmd = self._arm.q  # no joint set-point: the KRC's joint command is the arm's
        return self._measurement(t_ns, time_s, q_cmd)

    def apply_load(self, joint_torque: tuple[float, ...] | None = None,
                   wrench: tuple[float, ...] | None = None) -> None:
        """Set the constant external load (:meth:`ExternalLoads.set_constant`)."""
        self._moved.loads.set_constant(joint_torque, wrench)

    def close(self, t_ns: int) -> MeasurementPacket:
        """
        End the program (friStop, phase CLOSING) and return the last measurement.

        :param t_ns: the time, ns
        """
        time_s = self._time_s(t_ns)
        self._close_cycle()
        if not self._program.closed:
            was_command = self._program.state == FriState.CMD
            self.transitions.append(self._program.fri_close(time_s))
            if was_command:
                self._hold = self._active
        return self._measurement(t_ns, time_s, self._hold)

    def _close_cycle(self) -> tuple[float, ...] | None:
        """Grade the open cycle; return its command if it is to be executed."""
        opened, answer = self._open, self._answer
        self._open = None
        self._answer = None
        self._executed = None
        if opened is None:
            return None
        self._stats.record(answer is not None, self._answer_latency_s)
        if answer is None:
            return None
        self.latency.add(self._answer_latency_s)
        if not opened[2]:
            return None
        self._executed = answer
        if not answer.cmd_flags & protocol.CMD_JNTPOS:
            if self._program.strategy == Strategy.POSITION:
                self.counters['no_jntpos'] += 1
            return self._active
        return answer.jnt_pos

    def _execute(self, candidate: tuple[float, ...] | None) -> None:
        """Make this cycle's command active (bridging one missed answer)."""
        active = self._active
        if candidate is None:
            # Missed answer: extrapolate the last command by one cycle (the program falls
            # back after more than max_missed_in_row in a row).
            self.counters['bridged'] += 1
            lower, upper = self._limits.lower, self._limits.upper
            candidate = tuple(min(max(2.0 * a - p, lo), hi) for a, p, lo, hi in
                              zip(active, self._previous_active, lower, upper))
        self._previous_active = active
        self._active = tuple(candidate)

    def _set_power(self, time_s: float, drives_on: bool) -> None:
        power = protocol.POWER_ALL_ON if drives_on else 0
        if power != self._power:
            self._power = power
            self.drive_events.append((time_s, power))

    # -- outgoing --------------------------------------------------------------------
    def _krl_out(self) -> tuple[tuple[float, ...], tuple[int, ...]]:
        """Return ``$FRI_TO_REA`` and ``$FRI_TO_INT`` (built again only when one changes)."""
        program = self._program
        key = (program.phase, program.reason, program.sessions, self._frm_int[_ECHO],
               self._frm_real[_ECHO], program.strategy)
        if key != self._krl_of:
            to_int = [0] * protocol.USER_SIZE
            to_int[handshake.PHASE_INDEX - 1] = program.phase
            to_int[handshake.REASON_INDEX - 1] = program.reason
            to_int[handshake.SESSIONS_INDEX - 1] = program.sessions
            to_int[handshake.STRATEGY_ECHO_INDEX - 1] = program.strategy
            to_int[_ECHO] = self._frm_int[_ECHO]
            to_real = [0.0] * protocol.USER_SIZE
            to_real[_ECHO] = self._frm_real[_ECHO]
            self._krl = (tuple(to_real), tuple(to_int))
            self._krl_of = key
        return self._krl

    def _measurement(self, t_ns: int, time_s: float, q_cmd: tuple[float, ...]
                     ) -> MeasurementPacket:
        program, stats = self._program, self._stats
        state = program.state
        dt = self._cycle_s
        motor, tau_ext, ft_ext = self._moved.report()
        data = self._arm.data(q_cmd, dt, motor)
        base, offset, base_pose, cart_offset = self._frames.of(
            q_cmd, self._start_pos if state == FriState.CMD else None)
        if state == FriState.CMD and program.strategy == Strategy.CARTESIAN_IMPEDANCE:
            cart_offset = relative_frame(base_pose, self._cart_cmd)
        to_real, to_int = self._krl_out()
        self._seq = seq = protocol.seq_next(self._seq)
        quality = stats.quality
        # The one wide record built by position (a keyword call costs three times as much,
        # every cycle): the order is MeasurementPacket's, which encoding and the tests check.
        packet = _new_tuple(MeasurementPacket, (
            seq, self._last_cmd_seq or 0, protocol.MSR_SIZE, protocol.DATAGRAM_ID_MSR,
            to_real, to_int, self._frm_bool & _ECHO_BIT, 0,  # krl: real, int, bool, fill
            time_s, state, quality, dt, dt, 1.0,  # timestamp .. safetyLimits
            stats.answer_rate, stats.latency_s, stats.jitter_s, stats.miss_rate,
            stats.miss_counter & 0xFFFFFFFF,
            self._power, control_of(program.strategy), 0, 0, data.temperature,  # robot
            data.msr_jnt_pos, data.msr_cart_pos, base, offset, base_pose, cart_offset,
            data.msr_jnt_trq, tau_ext, ft_ext, data.jacobian, data.mass_matrix,
            data.gravity))
        executable = state == FriState.CMD and self._power != 0
        self._open = (seq, t_ns, executable)
        self.counters['cycles'] += 1
        self._quality_time[quality] += dt
        if self._recorder is not None:
            self._recorder.cycle(CycleRow(t_ns - (self._t0_ns or 0), seq, state, program.phase,
                                          quality, self._power, data.msr_jnt_pos, q_cmd))
        self._last_cycle = (time_s, data.msr_jnt_pos, q_cmd)
        self._ahead.last = packet
        return packet

    # -- results ---------------------------------------------------------------------
    def snapshot(self) -> SimSnapshot | None:
        """Return the state after the last cycle (None before the first)."""
        if self._last_cycle is None:
            return None
        time_s, msr_jnt_pos, q_cmd = self._last_cycle
        program, stats = self._program, self._stats
        return SimSnapshot(
            time_s=time_s, cycles=self.counters['cycles'], state=program.state,
            phase=program.phase, reason=program.reason, quality=stats.quality,
            stats=stats.snapshot(), power=self._power, msr_jnt_pos=msr_jnt_pos,
            krc_cmd_jnt_pos=q_cmd, sessions=program.sessions, answered=stats.answered_total,
            missed=stats.miss_counter, late=self.counters['late'],
            foreign=self.counters['foreign'], rejected=sum(self.rejected.values()),
            closed=program.closed, strategy=program.strategy)

    @property
    def quality_time_s(self) -> dict[FriQuality, float]:
        """Return how long each quality grade was reported, s."""
        return {q: self._quality_time[q] for q in FriQuality}

    def recording(self) -> Recording | None:
        """Return the record so far (None if recording is off)."""
        return self._recorder.recording() if self._recorder is not None else None

    @property
    def frm_data(self) -> tuple[tuple[int, ...], tuple[float, ...], int]:
        """Return the newest ``$FRI_FRM_INT``, ``$FRI_FRM_REA`` and ``$FRI_FRM_BOOL``."""
        return self._frm_int, self._frm_real, self._frm_bool

    def summary(self) -> dict:
        """Return the ``--summary`` JSON content as a dict (without the loop's timing)."""
        stats = self._stats
        snap = self.snapshot()
        return {
            'cycle_ms': self.config.cycle_ms,
            'duration_s': snap.time_s if snap is not None else 0.0,
            'cycles_sent': self.counters['cycles'],
            'answered': stats.answered_total,
            'missed': stats.miss_counter,
            'late': self.counters['late'],
            'bridged': self.counters['bridged'],
            'latency_us': self.latency.summary_us(),
            'jitter_us': self.latency.mean_abs_deviation_us(),
            'quality_time_s': {q.name: round(t, 6) for q, t in self.quality_time_s.items()},
            'final_quality': (snap.quality.name if snap is not None
                              else FriQuality.UNACCEPTABLE.name),
            'sessions': self._program.sessions,
            'transitions': [{'time_s': round(t.time_s, 6), 'state': t.state.name,
                             'phase': t.phase.name, 'reason': t.reason.name}
                            for t in self.transitions],
            'drive_events': [{'time_s': round(t, 6), 'power': p} for t, p in self.drive_events],
            'commands_received': self.counters['commands'],
            'commands_rejected': dict(self.rejected),
            'commands_extra': self.counters['extra'],
            'commands_without_jntpos': self.counters['no_jntpos'],
            'command_seq_gaps': self.counters['cmd_lost'],
            'foreign_datagrams': self.counters['foreign'],
            'limit_violations': [{'time_s': round(t, 6), 'reason': v.reason.name,
                                  'joint': v.joint + 1, 'value_rad': v.value_rad,
                                  'limit_rad': v.limit_rad}
                                 for t, v in self.limit_violations],
            'monitor_at_fired': self._monitor_fired,
            'strategy': int(self._program.strategy),
            'strategy_commits': [{'time_s': round(t, 6), 'strategy': int(v)}
                                 for t, v in self._program.commits],
            'strategy_requests_refused_in_command_mode': self._program.refused,
            'krc_errors': [{'time_s': round(t, 6), 'text': text} for t, text in self._gate.errors],
        }
