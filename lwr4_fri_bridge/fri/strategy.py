# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
FRI 1.0 control strategies and the command fields each one uses (pure, stdlib only).

``$STIFFNESS.STRATEGY`` 10 (joint position), 20 (Cartesian impedance) and 30 (joint
impedance) are reported by the KRC as ``msr.robot.control`` 1, 2 and 3
(:func:`control_of`). Each strategy has one ``cmdFlags`` set (:data:`STRATEGY_FLAGS`,
the Stanford/RCPRG sets of ``shared/fri/IMPEDANCE_MODES.md`` 2.2 and 6): the remote chooses
it in monitor mode and keeps it for the whole command-mode session.

:class:`ImpedanceFields` is the run of command fields after ``jntPos``: ``cartPos`` (3x4
row-major flange frame in the base frame, m), ``addJntTrq`` (Nm), ``addTcpFT`` (wire order
Fx, Fy, Fz, Tz, Ty, Tx; N, Nm), ``jntStiffness`` (Nm/rad), ``jntDamping`` (normalised,
0..1), ``cartStiffness`` (wire order x, y, z, A=rz, B=ry, C=rx; N/m, Nm/rad) and
``cartDamping`` (same order, 0..1). :data:`CMD_IMPEDANCE` packs the 51 floats in one go.
The rotation order on the wire is reversed; :func:`swap_rotation` converts between it and
the ROS order (x, y, z, rx, ry, rz), both ways.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

from lwr4_fri_bridge.fri import protocol
from lwr4_fri_bridge.robot_types import FriControl, N_JOINTS


class Strategy(enum.IntEnum):
    """``$STIFFNESS.STRATEGY`` values our KRL program commits."""

    POSITION = 10
    CARTESIAN_IMPEDANCE = 20
    JOINT_IMPEDANCE = 30


#: ``cmdFlags`` of each strategy, fixed for a command-mode session.
STRATEGY_FLAGS = {
    Strategy.POSITION: protocol.CMD_JNTPOS,
    Strategy.JOINT_IMPEDANCE: (protocol.CMD_JNTPOS | protocol.CMD_JNTTRQ
                               | protocol.CMD_JNTSTIFF | protocol.CMD_JNTDAMP),
    Strategy.CARTESIAN_IMPEDANCE: (protocol.CMD_CARTPOS | protocol.CMD_TCPFT
                                   | protocol.CMD_CARTSTIFF | protocol.CMD_CARTDAMP),
}
#: The flags a strategy lets the remote command (friComm.h's comments; the KRC falls back
#: on others). Strategy 20 may also command jntPos (a null-space reference).
ALLOWED_FLAGS = {
    Strategy.POSITION: protocol.CMD_JNTPOS,
    Strategy.JOINT_IMPEDANCE: STRATEGY_FLAGS[Strategy.JOINT_IMPEDANCE],
    Strategy.CARTESIAN_IMPEDANCE: STRATEGY_FLAGS[Strategy.CARTESIAN_IMPEDANCE]
    | protocol.CMD_JNTPOS,
}
_CONTROL = {Strategy.POSITION: FriControl.POSITION,
            Strategy.CARTESIAN_IMPEDANCE: FriControl.CART_IMP,
            Strategy.JOINT_IMPEDANCE: FriControl.JNT_IMP}

#: The KRL program's ``$STIFFNESS`` defaults (``krl/lwr4_fri_bridge.src``): what the KRC
#: uses in monitor mode and for a field the remote does not command.
KRL_JOINT_STIFFNESS = (1000.0,) * N_JOINTS
KRL_JOINT_DAMPING = (0.7,) * N_JOINTS
#: Wire order x, y, z, A (rz), B (ry), C (rx): N/m and Nm/rad.
KRL_CART_STIFFNESS = (2000.0, 2000.0, 2000.0, 200.0, 200.0, 200.0)
KRL_CART_DAMPING = (0.7,) * 6
#: ``$STIFFNESS.AXISMAXDELTATRQ`` in FRI order (A1, A2, E1, A3, A4, A5, A6), Nm: the
#: largest ``addJntTrq``.
MAX_ADD_JOINT_TORQUE = (100.0, 100.0, 30.0, 100.0, 100.0, 100.0, 30.0)
#: ``$STIFFNESS.MAXFORCE`` (N x3, Nm x3): the largest ``addTcpFT`` per component.
MAX_ADD_WRENCH = (300.0, 300.0, 300.0, 30.0, 30.0, 30.0)
#: Documented command ranges (``msg_docs/compliance.md``): joint stiffness Nm/rad,
#: Cartesian stiffness N/m and Nm/rad, damping ratio.
JOINT_STIFFNESS_RANGE = (0.0, 5000.0)
CART_TRANSLATION_STIFFNESS_RANGE = (0.0, 5000.0)
CART_ROTATION_STIFFNESS_RANGE = (0.0, 300.0)
DAMPING_RANGE = (0.0, 1.0)

#: ``cmd.cartPos`` .. ``cmd.cartDamping``: the 51 floats after ``jntPos``.
CMD_IMPEDANCE = protocol.field_span(protocol.CMD_FIELDS, 'cmd.cartPos', 'cmd.cartDamping')
IDENTITY_FRAME = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)


def control_of(strategy: int) -> FriControl:
    """Return the ``msr.robot.control`` a KRC reports for ``strategy`` (OTHER if unknown)."""
    return _CONTROL.get(strategy, FriControl.OTHER)


def swap_rotation(v: tuple[float, ...]) -> tuple[float, ...]:
    """Swap elements 3 and 5 of a 6-vector: wire (.., rz, ry, rx) <-> ROS (.., rx, ry, rz)."""
    return (v[0], v[1], v[2], v[5], v[4], v[3])


class ImpedanceFields(NamedTuple):
    """The command fields after ``jntPos``, in wire order and units (see the module)."""

    cart_pos: tuple[float, ...] = IDENTITY_FRAME
    add_jnt_trq: tuple[float, ...] = (0.0,) * N_JOINTS
    add_tcp_ft: tuple[float, ...] = (0.0,) * 6
    jnt_stiffness: tuple[float, ...] = KRL_JOINT_STIFFNESS
    jnt_damping: tuple[float, ...] = KRL_JOINT_DAMPING
    cart_stiffness: tuple[float, ...] = KRL_CART_STIFFNESS
    cart_damping: tuple[float, ...] = KRL_CART_DAMPING

    def flat(self) -> tuple[float, ...]:
        """Return the 51 floats in wire order (for :data:`CMD_IMPEDANCE`)."""
        return (self.cart_pos + self.add_jnt_trq + self.add_tcp_ft + self.jnt_stiffness
                + self.jnt_damping + self.cart_stiffness + self.cart_damping)


def fields_of(cmd: protocol.CommandPacket) -> ImpedanceFields:
    """Return the impedance fields of a decoded command."""
    return ImpedanceFields(cmd.cart_pos, cmd.add_jnt_trq, cmd.add_tcp_ft, cmd.jnt_stiffness,
                           cmd.jnt_damping, cmd.cart_stiffness, cmd.cart_damping)


def frame_error(frame: tuple[float, ...]) -> float:
    """
    Return how far a 3x4 row-major frame's rotation is from orthonormal (max abs error).

    ``inf`` for a frame with a non-finite element or of the wrong length.
    """
    if len(frame) != 12 or not math.isfinite(sum(frame)):
        return math.inf
    rows = (frame[0:3], frame[4:7], frame[8:11])
    worst = 0.0
    for i in range(3):
        for j in range(3):
            dot = sum(a * b for a, b in zip(rows[i], rows[j]))
            worst = max(worst, abs(dot - (1.0 if i == j else 0.0)))
    det = (rows[0][0] * (rows[1][1] * rows[2][2] - rows[1][2] * rows[2][1])
           - rows[0][1] * (rows[1][0] * rows[2][2] - rows[1][2] * rows[2][0])
           + rows[0][2] * (rows[1][0] * rows[2][1] - rows[1][1] * rows[2][0]))
    return max(worst, abs(det - 1.0))


def rotation_distance(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    """Return the angle between the rotations of two 3x4 row-major frames, rad."""
    trace = sum(a[4 * r + c] * b[4 * r + c] for r in range(3) for c in range(3))
    return math.acos(max(-1.0, min(1.0, 0.5 * (trace - 1.0))))


def gains_problem(fields: ImpedanceFields, flags: int) -> str:
    """
    Return why the commanded gains or additional loads are out of range ('' if none).

    Only the fields ``flags`` selects are checked: stiffness and damping against the
    documented ranges, ``addJntTrq``/``addTcpFT`` against :data:`MAX_ADD_JOINT_TORQUE` and
    :data:`MAX_ADD_WRENCH`; a non-finite value is always a problem.
    """
    rot_hi = CART_ROTATION_STIFFNESS_RANGE[1]
    trans_hi = CART_TRANSLATION_STIFFNESS_RANGE[1]
    checks = (
        (protocol.CMD_JNTSTIFF, 'jntStiffness', fields.jnt_stiffness,
         (JOINT_STIFFNESS_RANGE[1],) * N_JOINTS, 0.0),
        (protocol.CMD_JNTDAMP, 'jntDamping', fields.jnt_damping, (1.0,) * N_JOINTS, 0.0),
        (protocol.CMD_CARTSTIFF, 'cartStiffness', fields.cart_stiffness,
         (trans_hi,) * 3 + (rot_hi,) * 3, 0.0),
        (protocol.CMD_CARTDAMP, 'cartDamping', fields.cart_damping, (1.0,) * 6, 0.0),
        (protocol.CMD_JNTTRQ, 'addJntTrq', fields.add_jnt_trq, MAX_ADD_JOINT_TORQUE, None),
        (protocol.CMD_TCPFT, 'addTcpFT', fields.add_tcp_ft, MAX_ADD_WRENCH, None),
    )
    for flag, name, values, highs, low in checks:
        if not flags & flag:
            continue
        for i, (v, hi) in enumerate(zip(values, highs)):
            lo = -hi if low is None else low
            if not lo - 1e-3 <= v <= hi + 1e-3:  # NaN fails too; 1e-3: float32 rounding
                return f'{name}[{i}] = {v:g} is outside [{lo:g}, {hi:g}]'
    return ''
