# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The simulated arm under the committed control strategy, with external loads (pure).

:class:`ImpedanceArm` moves the :class:`~lwr4_fri_bridge.sim.arm_model.ArmModel` one cycle:
in strategy 10 with the position servo (external loads do not move it), in 30 and 20 with
the laws of :mod:`~lwr4_fri_bridge.sim.impedance`, with the remote's set-point and gains
in command mode and the KRL program's ``$STIFFNESS`` defaults around the hold position in
monitor mode. With the drives off the brakes hold the arm. It also reports what the
measurement says about the loads: ``estExtJntTrq`` (the external joint torque, exact) and
``estExtTcpFT`` (the flange wrench in the base frame, wire order Fx Fy Fz Tz Ty Tx).
"""

from __future__ import annotations

from lwr4_fri_bridge.fri import protocol
from lwr4_fri_bridge.fri.protocol import CommandPacket
from lwr4_fri_bridge.fri.strategy import ImpedanceFields, Strategy, swap_rotation
from lwr4_fri_bridge.robot_types import LWR4_LIMITS, N_JOINTS
from lwr4_fri_bridge.sim.arm_model import ArmModel
from lwr4_fri_bridge.sim.impedance import external_joint_torque, external_wrench, ImpedanceDrive
from lwr4_fri_bridge.sim.loads import ExternalLoads

_ZERO_JOINTS = (0.0,) * N_JOINTS
_ZERO_WRENCH = (0.0,) * 6
_DEFAULTS = ImpedanceFields()


class ImpedanceArm:
    """
    One cycle of the arm under a strategy, and the external load it reports.

    :param arm: the arm model (its joints are the state)
    :param loads: the external loads
    """

    def __init__(self, arm: ArmModel, loads: ExternalLoads) -> None:
        """Start at rest, no load."""
        self.arm = arm
        self.loads = loads
        self._drive = ImpedanceDrive(LWR4_LIMITS)
        self._report = (None, _ZERO_JOINTS, _ZERO_WRENCH)

    def move(self, time_s: float, dt: float, strategy: int, drives_on: bool,
             q_cmd: tuple[float, ...], fields: ImpedanceFields | None,
             cart_cmd: tuple[float, ...], q_null: tuple[float, ...]) -> None:
        """
        Advance the arm by one cycle.

        :param strategy: the committed strategy
        :param q_cmd: the KRC's joint command (the set-point of 30; the servo's in 10), rad
        :param fields: the remote's impedance fields in command mode (the fields it did not
            flag already replaced by the KRL defaults); None in monitor mode
        :param cart_cmd: the Cartesian set-point of 20 (3x4 flange frame, base frame)
        :param q_null: the null-space rest position of 20, rad
        """
        loads = self.loads
        tau_push, wrench = loads.at(time_s) if loads.active else (_ZERO_JOINTS, _ZERO_WRENCH)
        arm = self.arm
        if not drives_on or strategy == Strategy.POSITION:
            arm.step(q_cmd, dt, drives_on)
            self._drive.rest()
            motor = None
        else:
            f = fields if fields is not None else _DEFAULTS
            pose, jac, mass = arm.model()
            tau_ext = external_joint_torque(tau_push, wrench, jac)
            if strategy == Strategy.JOINT_IMPEDANCE:
                q = self._drive.joint_step(
                    arm.q, mass, dt, q_d=q_cmd, stiffness=f.jnt_stiffness,
                    damping=f.jnt_damping, torque=f.add_jnt_trq, tau_ext=tau_ext)
            else:
                q = self._drive.cartesian_step(
                    arm.q, mass, dt, pose=pose, jacobian_wire=jac, x_d=cart_cmd,
                    stiffness=swap_rotation(f.cart_stiffness),
                    damping=swap_rotation(f.cart_damping), wrench=swap_rotation(f.add_tcp_ft),
                    q_null=q_null, tau_ext=tau_ext)
            arm.place(q)
            motor = self._drive.motor
        self._report = (motor, tau_push, wrench)

    def report(self) -> tuple[tuple[float, ...] | None, tuple[float, ...], tuple[float, ...]]:
        """
        Return (motor torque or None, estExtJntTrq, estExtTcpFT) of the arm now.

        The motor torque is the impedance law's (None under the position servo), Nm.
        """
        motor, tau_push, wrench = self._report
        if not any(tau_push) and not any(wrench):
            return motor, _ZERO_JOINTS, _ZERO_WRENCH
        jac = self.arm.model()[1]
        return (motor, external_joint_torque(tau_push, wrench, jac),
                swap_rotation(external_wrench(tau_push, wrench, jac)))


def commanded_fields(cmd: CommandPacket) -> ImpedanceFields:
    """Return the impedance fields of ``cmd``, the KRL defaults for those it does not flag."""
    flags, d = cmd.cmd_flags, _DEFAULTS
    return ImpedanceFields(
        cmd.cart_pos,
        cmd.add_jnt_trq if flags & protocol.CMD_JNTTRQ else d.add_jnt_trq,
        cmd.add_tcp_ft if flags & protocol.CMD_TCPFT else d.add_tcp_ft,
        cmd.jnt_stiffness if flags & protocol.CMD_JNTSTIFF else d.jnt_stiffness,
        cmd.jnt_damping if flags & protocol.CMD_JNTDAMP else d.jnt_damping,
        cmd.cart_stiffness if flags & protocol.CMD_CARTSTIFF else d.cart_stiffness,
        cmd.cart_damping if flags & protocol.CMD_CARTDAMP else d.cart_damping)
