# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
What the simulated KRC checks in each executed command (pure).

:func:`check_command`: the joint command against the position and per-cycle speed limits
(every strategy that commands ``jntPos``). :class:`StrategyGate`: the rules of the
impedance strategies, as ``msg_docs/krl_handshake.md`` documents them [inferred where
``shared/fri/IMPEDANCE_MODES.md`` 7 says no source tells]:

* the ``cmdFlags`` of the first command of a session must be allowed by the strategy
  (``CMD_FLAGS_INVALID``) and stay the same for the session (``CMD_FLAGS_CHANGED``, the KRC's
  "cmdFlags changed during cmd mode");
* the first ``jntPos`` of an impedance session must match the KRC's command
  (``SETPOINT_NOT_INITIALISED``, "FRI interpolation error"); ``cartPos`` must always be a
  rigid frame, and the first one must match the KRC's Cartesian command (the same reason,
  "cmd.cartPos not properly initialized"); it must not move faster than
  :data:`CART_SPEED_LIMIT_M_S` (``SPEED_LIMIT``);
* stiffness, damping, ``addJntTrq`` and ``addTcpFT`` must be in their ranges (``GAIN_LIMIT``).
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import NamedTuple

from lwr4_fri_bridge.fri import protocol
from lwr4_fri_bridge.fri.handshake import FallbackReason
from lwr4_fri_bridge.fri.protocol import CommandPacket
from lwr4_fri_bridge.fri.strategy import (ALLOWED_FLAGS, fields_of, frame_error, gains_problem,
                                          rotation_distance, Strategy)
from lwr4_fri_bridge.robot_types import JOINT_NAMES_FRI, JointLimits, LWR4_LIMITS

#: Slack on the position limits for float32 rounding, rad.
POSITION_TOLERANCE_RAD = 1e-6
#: Slack on the per-cycle step limit for float32 rounding of two values, rad.
SPEED_TOLERANCE_RAD = 1e-6


class LimitCheck(NamedTuple):
    """A command that broke a limit: which one, where, by how much."""

    reason: FallbackReason
    joint: int
    value_rad: float
    limit_rad: float


def check_command(q: Sequence[float], previous: Sequence[float], cycle_s: float,
                  limits: JointLimits = LWR4_LIMITS) -> LimitCheck | None:
    """
    Check one joint command against the position and per-cycle speed limits.

    Positions must lie in ``[lower, upper]`` (+- ``POSITION_TOLERANCE_RAD``, NaN fails);
    ``|q - previous|`` must not exceed ``velocity * cycle_s + SPEED_TOLERANCE_RAD``.

    :param q: the command, rad (FRI order)
    :param previous: the command executed in the previous cycle, rad
    :param cycle_s: the cycle time, s
    :param limits: the joint limits
    :return: the first violation (positions before speeds), or None
    """
    for i, (v, lo, hi) in enumerate(zip(q, limits.lower, limits.upper)):
        if not lo - POSITION_TOLERANCE_RAD <= v <= hi + POSITION_TOLERANCE_RAD:
            bound = lo if v < lo else hi
            return LimitCheck(FallbackReason.POSITION_LIMIT, i, v, bound)
    for i, (v, p, vmax) in enumerate(zip(q, previous, limits.velocity)):
        step_max = vmax * cycle_s + SPEED_TOLERANCE_RAD
        if abs(v - p) > step_max:
            return LimitCheck(FallbackReason.SPEED_LIMIT, i, v - p, step_max)
    return None


#: How far the first jntPos of an impedance session may lie from the KRC's command, rad.
SEED_TOLERANCE_RAD = 1e-3
#: How far the first cartPos may lie from the KRC's Cartesian command, m and rad.
SEED_TOLERANCE_M = 2e-3
SEED_TOLERANCE_ROT_RAD = 1e-2
#: Largest orthonormality error of a cartPos rotation (float32 rounding is ~1e-7).
FRAME_TOLERANCE = 1e-3
#: Fastest cartPos translation, m/s.
CART_SPEED_LIMIT_M_S = 1.5


class StrategyGate:
    """The impedance strategies' checks of one command-mode session; see the module."""

    def __init__(self) -> None:
        """Start outside a session."""
        self._flags: int | None = None
        self._cart_prev: tuple[float, ...] | None = None
        #: (time s, text) of every error the gate raised: the KRC's error messages.
        self.errors: list[tuple[float, str]] = []

    def begin(self) -> None:
        """Begin a new command-mode session: the next command fixes the flags."""
        self._flags = None
        self._cart_prev = None

    def check(self, time_s: float, cmd: CommandPacket, strategy: int,
              joint_cmd: Sequence[float], cart_cmd: Sequence[float],
              cycle_s: float) -> FallbackReason:
        """
        Check one executed command; return the fallback reason (NONE if it passes).

        :param strategy: the committed strategy
        :param joint_cmd: the KRC's joint command before this one, rad
        :param cart_cmd: the KRC's Cartesian command before this one (3x4, m)
        """
        flags = cmd.cmd_flags
        first = self._flags is None
        if first:
            self._flags = flags
            allowed = ALLOWED_FLAGS.get(strategy, 0)
            if flags & ~allowed:
                return self._error(time_s, FallbackReason.CMD_FLAGS_INVALID,
                                   f'cmdFlags 0x{flags:04x} not allowed in strategy {strategy} '
                                   f'(allowed 0x{allowed:04x})')
        elif flags != self._flags:
            return self._error(time_s, FallbackReason.CMD_FLAGS_CHANGED,
                               f'cmdFlags changed during cmd mode (0x{self._flags:04x} -> '
                               f'0x{flags:04x})')
        if strategy == Strategy.POSITION:
            return FallbackReason.NONE
        if first and flags & protocol.CMD_JNTPOS and strategy == Strategy.JOINT_IMPEDANCE:
            for name, a, b in zip(JOINT_NAMES_FRI, cmd.jnt_pos, joint_cmd):
                if not abs(a - b) <= SEED_TOLERANCE_RAD:
                    return self._error(time_s, FallbackReason.SETPOINT_NOT_INITIALISED,
                                       f'FRI interpolation error: cmd.jntPos {name} is '
                                       f'{a - b:+.4f} rad from cmdJntPos + cmdJntPosFriOffset')
        if flags & protocol.CMD_CARTPOS:
            reason = self._check_cart(time_s, cmd.cart_pos, cart_cmd, first, cycle_s)
            if reason is not FallbackReason.NONE:
                return reason
        problem = gains_problem(fields_of(cmd), flags)
        if problem:
            return self._error(time_s, FallbackReason.GAIN_LIMIT, problem)
        return FallbackReason.NONE

    def _check_cart(self, time_s: float, cart: tuple[float, ...], cart_cmd: Sequence[float],
                    first: bool, cycle_s: float) -> FallbackReason:
        if frame_error(cart) > FRAME_TOLERANCE:
            return self._error(time_s, FallbackReason.SETPOINT_NOT_INITIALISED,
                               'cmd.cartPos not properly initialized (not a rigid frame)')
        previous = cart_cmd if first else self._cart_prev
        step = math.dist(cart[3::4], previous[3::4])
        self._cart_prev = cart
        if first and (step > SEED_TOLERANCE_M
                      or rotation_distance(cart, previous) > SEED_TOLERANCE_ROT_RAD):
            return self._error(time_s, FallbackReason.SETPOINT_NOT_INITIALISED,
                               f'cmd.cartPos not properly initialized ({step * 1e3:.1f} mm, '
                               f'{math.degrees(rotation_distance(cart, previous)):.2f} deg '
                               "from the KRC's Cartesian command)")
        if step > CART_SPEED_LIMIT_M_S * cycle_s + 1e-6:
            return self._error(time_s, FallbackReason.SPEED_LIMIT,
                               f'cmd.cartPos moved {step * 1e3:.2f} mm in one cycle')
        return FallbackReason.NONE

    def _error(self, time_s: float, reason: FallbackReason, text: str) -> FallbackReason:
        self.errors.append((time_s, text))
        return reason
