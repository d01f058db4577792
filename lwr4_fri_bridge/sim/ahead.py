# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The next cycle of the simulated KRC computed when its answer arrives: :class:`CycleAhead`.

A moving cycle under the position strategy spends most of its work on values that depend
only on the command it will execute: the limit check, the servo's next joints, their pose
and Jacobian, the model terms, the command frames, the packing of ~150 changed floats. That
command is known once the in-time answer is in, so the simulator calls
:meth:`~lwr4_fri_bridge.sim.krc.KrcCore.prepare` then. The same pure functions run now and
keep their results keyed by their inputs (:meth:`~lwr4_fri_bridge.sim.arm_model.ArmModel.prepare`,
:meth:`~lwr4_fri_bridge.sim.arm_model.CommandFrames.prepare`, :meth:`CycleAhead.check`); the
cycle takes them only if its own inputs turn out the same (no fallback, drives still on), so
its numbers and bytes are the same either way, only sooner after the deadline.
"""

from __future__ import annotations

from lwr4_fri_bridge.fri import protocol
from lwr4_fri_bridge.fri.protocol import CommandPacket, MeasurementPacket
from lwr4_fri_bridge.robot_types import JointLimits
from lwr4_fri_bridge.sim.arm_model import ArmModel, CommandFrames
from lwr4_fri_bridge.sim.command_checks import check_command, LimitCheck


class CycleAhead:
    """
    The limit check kept once, and the computing ahead of a KRC core's next cycle.

    :param cycle_s: the cycle time, s
    :param limits: the joint limits the commands are checked against
    """

    def __init__(self, cycle_s: float, limits: JointLimits) -> None:
        """Start with nothing computed."""
        self._cycle_s = cycle_s
        self._limits = limits
        self._checked: tuple = (None, None, None)  # (command, previous, the check of them)
        self._prepared: CommandPacket | None = None  # the answer computed ahead for
        #: The measurement the core returned last (the template of the likely next one).
        self.last: MeasurementPacket | None = None

    def check(self, candidate: tuple[float, ...], active: tuple[float, ...]
              ) -> LimitCheck | None:
        """Return :func:`check_command` of ``candidate`` after ``active`` (kept for the pair)."""
        memo = self._checked
        if memo[0] is candidate and memo[1] is active:
            return memo[2]
        result = check_command(candidate, active, self._cycle_s, self._limits)
        self._checked = (candidate, active, result)
        return result

    def prepare(self, answer: CommandPacket | None, opened: tuple | None,
                active: tuple[float, ...], start_pos: tuple[float, ...], arm: ArmModel,
                frames: CommandFrames, writer: protocol.MeasurementWriter | None) -> None:
        """
        Compute the next cycle as if ``answer`` is executed (once per answer).

        :param answer: the in-time answer of the open cycle (None: nothing to do)
        :param opened: the open cycle (seq, send time, executable: command mode, drives on)
        :param active: the command executed now, rad
        :param start_pos: the position at friStart (the base of the command frames), rad
        :param writer: the measurement writer, free again (the last measurement has gone
            out): the likely next measurement is written into it, so that the next write
            repacks only what differs
        """
        if answer is None or answer is self._prepared or opened is None or not opened[2]:
            return
        self._prepared = answer
        if not answer.cmd_flags & protocol.CMD_JNTPOS:
            return  # the arm holds
        candidate = answer.jnt_pos
        if self.check(candidate, active) is not None:
            return  # the program falls back: the next cycle holds
        q_cmd = tuple(candidate)
        data = arm.prepare(q_cmd, self._cycle_s)
        command = frames.prepare(q_cmd, start_pos)
        last = self.last
        if writer is not None and data is not None and last is not None:
            writer.write(last._replace(
                msr_jnt_pos=data.msr_jnt_pos, msr_cart_pos=data.msr_cart_pos,
                cmd_jnt_pos=command[0], cmd_jnt_pos_fri_offset=command[1],
                cmd_cart_pos=command[2], cmd_cart_pos_fri_offset=command[3],
                msr_jnt_trq=data.msr_jnt_trq, jacobian=data.jacobian,
                mass_matrix=data.mass_matrix, gravity=data.gravity))
