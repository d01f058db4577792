# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Control modes of the loop: position, joint and Cartesian impedance, hand guiding.

:class:`ModeManager` is the loop thread's part of compliance. It holds the active
:class:`ControlMode`, the wanted :class:`Gains` and the additional torque or wrench, and
writes the impedance command fields (:data:`~lwr4_fri_bridge.fri.strategy.CMD_IMPEDANCE`)
into every answer: while the KRC is not commanded it mirrors them (``cartPos`` =
``cmdCartPos * cmdCartPosFriOffset``, no additional load, the KRL's default gains, which the
KRC uses in monitor mode); in command mode the set-point of the running motion becomes
``jntPos`` (joint impedance) or the flange frame ``cartPos`` (Cartesian impedance), the
stiffness is ramped towards the wanted one (:data:`JOINT_STIFFNESS_RATE`,
:data:`CART_STIFFNESS_RATE`) and the additional load is sent. Every motion type therefore
works as a set-point motion in both impedance modes. Hand guiding is joint impedance with
zero stiffness and the set-point kept on the measured joints (rate-limited,
:data:`FOLLOW_SPEED_FRACTION`), so the arm floats and does not snap back when stiffness
returns; motion goals are refused in it.

A switch to another strategy is the handshake of ``msg_docs/krl_handshake.md``: refused
while a goal runs or waits; leave command mode, then in monitor mode write the new
``cmdFlags`` (fixed for the whole session) and ``$FRI_FRM_INT[2]``, wait for the KRL echo
and ``msr.robot.control``, then ask for command mode again, seeded. Joint impedance and
hand guiding share strategy 30 and the flags: between them the switch is immediate, in
command mode. Each switch is a goal; it fails with the reason when its phase does not end
within ``mode_switch_timeout_s``.
"""

from __future__ import annotations

import enum
import math
import time
from typing import NamedTuple, Sequence

from lwr4_fri_bridge.fri import handshake
from lwr4_fri_bridge.fri.endpoint import FriEndpoint
from lwr4_fri_bridge.fri.protocol import MeasurementPacket, mirror_joint_position
from lwr4_fri_bridge.fri.strategy import (CART_ROTATION_STIFFNESS_RANGE,
                                          CART_TRANSLATION_STIFFNESS_RANGE, CMD_IMPEDANCE,
                                          control_of, ImpedanceFields, JOINT_STIFFNESS_RANGE,
                                          KRL_CART_DAMPING, KRL_CART_STIFFNESS, KRL_JOINT_DAMPING,
                                          KRL_JOINT_STIFFNESS, MAX_ADD_JOINT_TORQUE,
                                          MAX_ADD_WRENCH, rotation_distance, Strategy,
                                          STRATEGY_FLAGS, swap_rotation)
from lwr4_fri_bridge.kinematics import chain
from lwr4_fri_bridge.kinematics.frames import compose_frames
from lwr4_fri_bridge.loop.goals import GoalBook
from lwr4_fri_bridge.loop.messages import GoalStatus, LoopState, MotionKind, Request, RequestKind
from lwr4_fri_bridge.robot_types import enum_name, FriControl, FriState, LWR4_LIMITS, N_JOINTS

#: Stiffness ramps: joint Nm/rad per s; Cartesian N/m per s (x, y, z), Nm/rad per s (rot).
JOINT_STIFFNESS_RATE = 20000.0
CART_STIFFNESS_RATE = (20000.0,) * 3 + (2000.0,) * 3
#: Hand guiding moves the set-point towards the measurement at most this fraction of the
#: joint speed limits.
FOLLOW_SPEED_FRACTION = 0.5
#: How far the KRC's Cartesian command may lie from ours for a session to go on, m, rad.
JOIN_TOLERANCE_M = 2e-3
JOIN_TOLERANCE_RAD = 2e-2
_ZERO7 = (0.0,) * N_JOINTS
_ZERO6 = (0.0,) * 6


class ControlMode(enum.Enum):
    """The control modes (the ROS parameter ``control_mode`` takes the values)."""

    POSITION = 'position'
    JOINT_IMPEDANCE = 'joint_impedance'
    CARTESIAN_IMPEDANCE = 'cartesian_impedance'
    HAND_GUIDING = 'hand_guiding'


#: The KRL strategy of each mode.
MODE_STRATEGY = {ControlMode.POSITION: Strategy.POSITION,
                 ControlMode.JOINT_IMPEDANCE: Strategy.JOINT_IMPEDANCE,
                 ControlMode.CARTESIAN_IMPEDANCE: Strategy.CARTESIAN_IMPEDANCE,
                 ControlMode.HAND_GUIDING: Strategy.JOINT_IMPEDANCE}
#: The number of each mode in a snapshot (``Snapshot.control_mode``).
MODE_NUMBERS = {mode: i for i, mode in enumerate(ControlMode)}


class Gains(NamedTuple):
    """
    The wanted impedance gains.

    :param joint_stiffness: Nm/rad, FRI order, 0..5000
    :param joint_damping: normalised damping ratio, 0..1
    :param cartesian_stiffness: x, y, z in N/m (0..5000), rx, ry, rz in Nm/rad (0..300)
    :param cartesian_damping: damping ratio per axis, 0..1
    """

    joint_stiffness: tuple[float, ...] = KRL_JOINT_STIFFNESS
    joint_damping: tuple[float, ...] = KRL_JOINT_DAMPING
    cartesian_stiffness: tuple[float, ...] = swap_rotation(KRL_CART_STIFFNESS)
    cartesian_damping: tuple[float, ...] = KRL_CART_DAMPING

    def validated(self) -> Gains:
        """Return the gains as floats; raise ValueError naming the first bad value."""
        trans, rot = CART_TRANSLATION_STIFFNESS_RANGE[1], CART_ROTATION_STIFFNESS_RANGE[1]
        ranges = {'joint_stiffness': (N_JOINTS, (JOINT_STIFFNESS_RANGE[1],) * N_JOINTS),
                  'joint_damping': (N_JOINTS, (1.0,) * N_JOINTS),
                  'cartesian_stiffness': (6, (trans,) * 3 + (rot,) * 3),
                  'cartesian_damping': (6, (1.0,) * 6)}
        out = {}
        for name, (n, highs) in ranges.items():
            values = tuple(float(v) for v in getattr(self, name))
            if len(values) != n:
                raise ValueError(f'{name} needs {n} values, got {len(values)}')
            for i, (v, hi) in enumerate(zip(values, highs)):
                if not 0.0 <= v <= hi:
                    raise ValueError(f'{name}[{i}] = {v:g} is outside [0, {hi:g}]')
            out[name] = values
        return Gains(**out)


def load_problem(kind: str, values: Sequence[float]) -> str:
    """Return why an additional ``'torque'`` (7 Nm) or ``'wrench'`` (6) is invalid, or ''."""
    highs = MAX_ADD_JOINT_TORQUE if kind == 'torque' else (
        MAX_ADD_WRENCH if kind == 'wrench' else None)
    if highs is None:
        return f'unknown additional load {kind!r} (torque or wrench)'
    if len(values) != len(highs):
        return f'an additional {kind} needs {len(highs)} values, got {len(values)}'
    for i, (v, hi) in enumerate(zip(values, highs)):
        if not -hi <= v <= hi:
            return f'additional {kind}[{i}] = {v:g} is outside [{-hi:g}, {hi:g}]'
    return ''


def busy_text(goals: GoalBook, motion: MotionKind) -> str:
    """Say why the control mode cannot be switched now ('' if it can)."""
    if goals.active or goals.pending is not None:
        goal = goals.active or goals.pending.goal_id
        return f'refused: goal {goal} is running; stop it before switching the control mode'
    if motion is not MotionKind.IDLE:
        return 'refused: the arm is still stopping; switch the control mode at rest'
    return ''


def _ramp(current: list[float], target: Sequence[float], rates: Sequence[float],
          dt: float) -> None:
    for i, (c, t, r) in enumerate(zip(current, target, rates)):
        step = r * dt
        current[i] = t if abs(t - c) <= step else c + math.copysign(step, t - c)


class SwitchPhase(enum.Enum):
    """Where a switch of strategy is."""

    IDLE = 'idle'
    LEAVING = 'leaving command mode'
    COMMITTING = 'waiting for the KRL program to commit the strategy'
    ENTERING = 'waiting for command mode'


class ModeManager:
    """
    The control mode, gains, additional loads and the mode switch; loop thread only.

    :param endpoint: where the command fields, flags and strategy request are written
    :param goals: where the switch goals are reported
    :param timeout_s: how long each switch may take, s
    """

    def __init__(self, endpoint: FriEndpoint, goals: GoalBook, timeout_s: float) -> None:
        """Start in position mode, asking the KRL program for strategy 10."""
        self._endpoint = endpoint
        self._goals = goals
        self._timeout_s = timeout_s
        self.mode = ControlMode.POSITION
        self.gains = Gains()
        self.phase = SwitchPhase.IDLE
        self._target = ControlMode.POSITION
        self._goal = 0
        self._deadline = 0.0
        self._dt = 0.001
        self._k_joint = list(KRL_JOINT_STIFFNESS)
        self._k_cart = list(swap_rotation(KRL_CART_STIFFNESS))
        self._torque = _ZERO7
        self._wrench = _ZERO6
        self._pose_of: tuple = (None, None)
        #: The impedance fields sent with the last answer (wire order).
        self.sent = ImpedanceFields()
        self._step = tuple(v * FOLLOW_SPEED_FRACTION for v in LWR4_LIMITS.velocity)
        self._write_strategy(self.mode)

    # -- state ---------------------------------------------------------------------------
    @property
    def switching(self) -> bool:
        """Return True while a switch of strategy is under way."""
        return self.phase is not SwitchPhase.IDLE

    @property
    def guiding(self) -> bool:
        """Say whether the arm is hand guided (the set-point follows the measurement)."""
        return self.mode is ControlMode.HAND_GUIDING and not self.switching

    def set_cycle_time(self, dt: float) -> None:
        """Ramp and follow for the FRI cycle ``dt``, s."""
        self._dt = dt

    def ready(self, msr: MeasurementPacket) -> bool:
        """Return True if the KRC runs the strategy of the mode (command mode may be asked)."""
        if self.switching and self.phase is not SwitchPhase.ENTERING:
            return False
        strategy = MODE_STRATEGY[self.mode]
        echo = msr.krl_int[handshake.STRATEGY_ECHO_INDEX - 1]
        # A KRL program without strategy support echoes 0 and runs position control.
        return ((echo == strategy or (echo == 0 and strategy == Strategy.POSITION))
                and msr.control == control_of(strategy))

    def joint_command(self, msr: MeasurementPacket,
                      q_sent: tuple[float, ...]) -> tuple[float, ...] | None:
        """
        Return the KRC's joint set-point, rad, or None if it cannot be known.

        ``cmdJntPos + cmdJntPosFriOffset``, except in a Cartesian-impedance session, which
        has no joint set-point: there ``q_sent`` if its flange pose is the KRC's Cartesian
        command (within :data:`JOIN_TOLERANCE_M`, ``_RAD``; our own session goes on), else
        None (a session that cannot be continued without a jump).
        """
        if msr.state != FriState.CMD or MODE_STRATEGY[self.mode] != Strategy.CARTESIAN_IMPEDANCE:
            return mirror_joint_position(msr)
        krc = compose_frames(msr.cmd_cart_pos, msr.cmd_cart_pos_fri_offset)
        ours = self._pose(q_sent)
        if (math.dist(krc[3::4], ours[3::4]) <= JOIN_TOLERANCE_M
                and rotation_distance(krc, ours) <= JOIN_TOLERANCE_RAD):
            return q_sent
        return None

    def motion_refusal(self) -> str:
        """Return why a motion goal is refused now ('' if it is not)."""
        if self.switching:
            return f'refused: a switch to {self._target.value} is under way'
        if self.guiding:
            return ('refused: hand guiding keeps the set-point on the measured joints; '
                    'switch to joint_impedance to move')
        return ''

    # -- requests ------------------------------------------------------------------------
    def request(self, request: Request, busy: str, state: LoopState) -> bool:
        """
        Take a SET_CONTROL_MODE, SET_GAINS or SET_ADDITIONAL_LOAD request.

        :param busy: why a switch cannot start now ('' if it can): a goal runs or waits
        :param state: the loop's state
        :return: True if a switch began: the session leaves (or stays out of) command mode
        """
        goals, kind = self._goals, request.kind
        if kind is RequestKind.SET_GAINS:
            self.gains = request.payload
            goals.report(request.goal_id, GoalStatus.SUCCEEDED, 'gains set (stiffness ramped)')
            return False
        if kind is RequestKind.SET_ADDITIONAL_LOAD:
            self._set_load(request)
            return False
        target = request.payload
        refusal = (f'refused: a switch to {self._target.value} is under way' if self.switching
                   else busy or ('refused: no measurement from the KRC (the FRI link is down)'
                                 if state is LoopState.WAITING else ''))
        if refusal:
            goals.report(request.goal_id, GoalStatus.FAILED, refusal)
            return False
        self._torque, self._wrench = _ZERO7, _ZERO6
        if target is self.mode:
            goals.report(request.goal_id, GoalStatus.SUCCEEDED, f'already in {target.value}')
            return False
        if MODE_STRATEGY[target] is MODE_STRATEGY[self.mode] and state is LoopState.COMMAND:
            self.mode = target
            goals.report(request.goal_id, GoalStatus.SUCCEEDED,
                         f'{target.value} active (same strategy and cmdFlags: no restart)')
            return False
        self._target, self._goal = target, request.goal_id
        self.phase = SwitchPhase.LEAVING
        self._deadline = time.monotonic() + self._timeout_s
        goals.report(request.goal_id, GoalStatus.ACTIVE, f'switching to {target.value}')
        return True

    def _set_load(self, request: Request) -> None:
        kind, values = request.payload
        needed = (ControlMode.JOINT_IMPEDANCE if kind == 'torque'
                  else ControlMode.CARTESIAN_IMPEDANCE)
        problem = load_problem(kind, values)
        if not problem and (self.mode is not needed or self.switching):
            problem = (f'refused: an additional {kind} is used only in {needed.value} '
                       f'(the mode is {self.mode.value})')
        if problem:
            self._goals.report(request.goal_id, GoalStatus.FAILED, problem)
            return
        if kind == 'torque':
            self._torque = tuple(float(v) for v in values)
        else:
            self._wrench = tuple(float(v) for v in values)
        self._goals.report(request.goal_id, GoalStatus.SUCCEEDED, f'additional {kind} set')

    # -- each cycle ----------------------------------------------------------------------
    def mirror(self, msr: MeasurementPacket) -> bool:
        """
        Mirror the command fields (the KRC is not commanded) and advance a switch.

        :return: True if command mode should be asked for now (the new strategy is in)
        """
        phase = self.phase
        if phase is SwitchPhase.LEAVING and self._expired(msr) is None:
            krl_phase = msr.krl_int[handshake.PHASE_INDEX - 1]
            if msr.state != FriState.CMD and krl_phase == handshake.KrlPhase.OPENED_MONITOR:
                self._write_strategy(self._target)
                self.phase = phase = SwitchPhase.COMMITTING
        elif phase is SwitchPhase.COMMITTING and self._expired(msr) is None:
            strategy = MODE_STRATEGY[self._target]
            if (msr.krl_int[handshake.STRATEGY_ECHO_INDEX - 1] == strategy
                    and msr.control == control_of(strategy)):
                self.mode = self._target
                self.phase = phase = SwitchPhase.ENTERING
        elif phase is SwitchPhase.ENTERING:
            self._expired(msr)
        if self._uses_fields():
            self._k_joint = list(KRL_JOINT_STIFFNESS)
            self._k_cart = list(swap_rotation(KRL_CART_STIFFNESS))
            cart = compose_frames(msr.cmd_cart_pos, msr.cmd_cart_pos_fri_offset)
            self._send(ImpedanceFields(cart_pos=cart))
        return self.phase is SwitchPhase.ENTERING

    def entered(self, msr: MeasurementPacket) -> None:
        """Command mode began: a switch waiting for it succeeds."""
        if self.phase is SwitchPhase.ENTERING:
            strategy = MODE_STRATEGY[self.mode]
            self.phase = SwitchPhase.IDLE
            self._goals.report(self._goal, GoalStatus.SUCCEEDED,
                               f'{self.mode.value} active (strategy {int(strategy)}, cmdFlags '
                               f'0x{STRATEGY_FLAGS[strategy]:04x})')

    def fail(self, reason: str) -> None:
        """Fail a switch that was entering command mode: the session ended under it."""
        if self.phase is SwitchPhase.ENTERING:
            self.phase = SwitchPhase.IDLE
            self._goals.report(self._goal, GoalStatus.FAILED,
                               f'the switch to {self.mode.value} failed: {reason}')

    def link_lost(self, reason: str) -> None:
        """Fail a switch under way: the link went silent (the strategy stays the KRC's)."""
        if self.switching:
            if self.phase is SwitchPhase.COMMITTING:
                self._write_strategy(self.mode)
            self.phase = SwitchPhase.IDLE
            self._goals.report(self._goal, GoalStatus.FAILED,
                               f'the switch to {self._target.value} failed: {reason}')

    def command(self, q: tuple[float, ...], q_msr: Sequence[float]) -> tuple[float, ...]:
        """
        Return the joint command of this command-mode cycle and write its impedance fields.

        :param q: the executor's set-point, rad (ignored in hand guiding)
        :param q_msr: the measured joints, rad (hand guiding follows them)
        """
        mode, dt = self.mode, self._dt
        if mode is ControlMode.POSITION:
            return q
        if self.guiding:
            q = tuple([p + min(max(m - p, -s * dt), s * dt)
                       for p, m, s in zip(q, q_msr, self._step)])
        if mode is ControlMode.CARTESIAN_IMPEDANCE:
            _ramp(self._k_cart, self.gains.cartesian_stiffness, CART_STIFFNESS_RATE, dt)
            self._send(ImpedanceFields(
                cart_pos=self._pose(q), add_tcp_ft=swap_rotation(self._wrench),
                cart_stiffness=swap_rotation(tuple(self._k_cart)),
                cart_damping=swap_rotation(self.gains.cartesian_damping)))
        else:
            target = _ZERO7 if mode is ControlMode.HAND_GUIDING else self.gains.joint_stiffness
            _ramp(self._k_joint, target, (JOINT_STIFFNESS_RATE,) * N_JOINTS, dt)
            self._send(ImpedanceFields(
                add_jnt_trq=self._torque if mode is ControlMode.JOINT_IMPEDANCE else _ZERO7,
                jnt_stiffness=tuple(self._k_joint), jnt_damping=self.gains.joint_damping))
        return q

    def report(self) -> dict:
        """Return the snapshot's mode fields (Cartesian ones in the order x y z rx ry rz)."""
        sent, mode = self.sent, self.mode
        joint = MODE_STRATEGY[mode] is Strategy.JOINT_IMPEDANCE
        cart = mode is ControlMode.CARTESIAN_IMPEDANCE
        return {'control_mode': MODE_NUMBERS[mode],
                'jnt_stiffness': sent.jnt_stiffness if joint else _ZERO7,
                'jnt_damping': sent.jnt_damping if joint else _ZERO7,
                'cart_stiffness': swap_rotation(sent.cart_stiffness) if cart else _ZERO6,
                'cart_damping': swap_rotation(sent.cart_damping) if cart else _ZERO6,
                'add_jnt_trq': sent.add_jnt_trq, 'add_tcp_ft': swap_rotation(sent.add_tcp_ft)}

    @property
    def mirrors_fields(self) -> bool:
        """Return True while mirroring also sends the KRC's Cartesian command (not early)."""
        return self._uses_fields()

    # -- helpers -------------------------------------------------------------------------
    def _uses_fields(self) -> bool:
        return self.mode is not ControlMode.POSITION or self.switching

    def _send(self, fields: ImpedanceFields) -> None:
        if fields != self.sent:
            self.sent = fields
            self._endpoint.set_command_fields(CMD_IMPEDANCE, fields.flat())

    def _pose(self, q: tuple[float, ...]) -> tuple[float, ...]:
        if q != self._pose_of[0]:
            self._pose_of = (q, chain.flange_rows(q))
        return self._pose_of[1]

    def _write_strategy(self, mode: ControlMode) -> None:
        """Write the flags and the strategy request of ``mode`` (monitor mode only)."""
        strategy = MODE_STRATEGY[mode]
        self._endpoint.set_cmd_flags(STRATEGY_FLAGS[strategy])
        self._endpoint.set_krl_int(handshake.STRATEGY_INDEX, int(strategy))

    def _expired(self, msr: MeasurementPacket) -> str | None:
        """Fail the switch if its time is up; return the reason (None: still in time)."""
        if time.monotonic() <= self._deadline:
            return None
        phase, target = self.phase, self._target
        echo = msr.krl_int[handshake.STRATEGY_ECHO_INDEX - 1]
        reason = (f'the switch to {target.value} timed out after {self._timeout_s:g} s '
                  f'{phase.value} (strategy echo {echo}, robot.control '
                  f'{enum_name(FriControl, msr.control)}, KRL phase '
                  f'{enum_name(handshake.KrlPhase, msr.krl_int[handshake.PHASE_INDEX - 1])})')
        if phase is SwitchPhase.COMMITTING:
            self._write_strategy(self.mode)  # back to what the KRC runs
        self.phase = SwitchPhase.IDLE
        self._goals.report(self._goal, GoalStatus.FAILED, reason)
        return reason
