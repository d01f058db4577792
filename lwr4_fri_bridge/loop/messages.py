# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
What crosses the boundary of the control loop: requests in, snapshots and goal updates out.

Everything here is an immutable, picklable value (NamedTuples of Python numbers and
tuples), so the same messages travel through an in-process deque or between processes.
Units: rad, rad/s, Nm, m, s; frames are 3x4 row-major ``[R|p]`` tuples in the robot base
frame. Joint order is FRI order A1, A2, E1, A3, A4, A5, A6.
"""

from __future__ import annotations

import enum
from typing import NamedTuple

from lwr4_fri_bridge.robot_types import FriQuality, FriState


class LoopState(enum.IntEnum):
    """What the control loop is doing with the FRI link."""

    #: No measurement from the KRC yet, or none for longer than the link timeout.
    WAITING = 0
    #: Measurements arrive; the KRC is in monitor mode; we mirror its command.
    MONITOR = 1
    #: We asked the KRL program for command mode and mirror until it is granted.
    REQUESTING = 2
    #: Command mode with drives on: the commands we send move the arm.
    COMMAND = 3
    #: The KRC fell back to monitor mode on its own (reason in the snapshot); we mirror.
    FAULTED = 4
    #: The loop has ended.
    STOPPED = 5


class GoalStatus(enum.IntEnum):
    """Life of one motion goal."""

    PENDING = 0
    ACTIVE = 1
    SUCCEEDED = 2
    FAILED = 3
    CANCELLED = 4

    @property
    def done(self) -> bool:
        """Return True for the three final states."""
        return self >= GoalStatus.SUCCEEDED


class MotionKind(enum.IntEnum):
    """Kind of motion the loop executes."""

    IDLE = 0
    JOINT = 1
    STREAM = 2
    LINEAR = 3
    JOG_JOINT = 4
    JOG_CARTESIAN = 5
    STOPPING = 6
    TRAJECTORY = 7


class RequestKind(enum.IntEnum):
    """Kinds of request posted to the loop."""

    MOVE_JOINTS = 1
    STREAM_JOINTS = 2
    MOVE_LINEAR = 3
    JOG_JOINTS = 4
    JOG_CARTESIAN = 5
    STOP = 6
    SET_OVERRIDE = 7
    COMMAND_MODE = 8
    SET_TOOL = 9
    MOVE_TRAJECTORY = 10
    SHUTDOWN = 11
    SET_LIMITS = 12
    SET_CONTROL_MODE = 13
    SET_GAINS = 14
    SET_ADDITIONAL_LOAD = 15


class Request(NamedTuple):
    """
    One request to the loop; ``payload`` depends on ``kind``.

    MOVE_JOINTS ``(goal, speed cap or None)``, STREAM_JOINTS and JOG_JOINTS a joint vector,
    JOG_CARTESIAN ``(twist, frame)``, MOVE_LINEAR a validated ``LinearPath``,
    MOVE_TRAJECTORY a ``TrajectoryPlan``, SET_OVERRIDE a float, COMMAND_MODE a bool,
    SET_TOOL a name, SET_LIMITS a ``MotionLimits``, SET_CONTROL_MODE a
    :class:`~lwr4_fri_bridge.loop.modes.ControlMode`, SET_GAINS a validated
    :class:`~lwr4_fri_bridge.loop.modes.Gains`, SET_ADDITIONAL_LOAD ``('torque', 7 Nm)`` or
    ``('wrench', Fx Fy Fz Tx Ty Tz in N, Nm, base frame)``; STOP and SHUTDOWN none.
    """

    kind: RequestKind
    goal_id: int
    payload: object = None


class GoalUpdate(NamedTuple):
    """A goal changed status (sent by the loop)."""

    goal_id: int
    status: GoalStatus
    reason: str = ''


class Snapshot(NamedTuple):
    """
    The loop's view of the arm after one cycle (immutable; built by keyword).

    ``stamp_ns`` is the wall-clock time (``time.time_ns()`` scale) at which the endpoint
    received the measurement, for ROS headers; ``q_cmd`` is exactly what was sent in answer
    to it and ``q_krc_cmd`` the KRC's own ``cmdJntPos + cmdJntPosFriOffset``. ``fri_state``
    and ``quality`` are enum members (a plain number only if the KRC sent a value FRI 1.0
    does not define; :func:`~lwr4_fri_bridge.robot_types.enum_name` names either).
    ``rejected`` counts the datagrams that were not valid measurements and the measurements
    whose joints jumped farther than the arm can move (possibly forged, see
    :mod:`~lwr4_fri_bridge.fri.endpoint`). ``control_mode`` is the active
    :class:`~lwr4_fri_bridge.loop.modes.ControlMode`'s number (``MODE_NUMBERS``); the gains
    and additional loads are those sent with this answer (ramped; Cartesian ones in the
    order x, y, z, rx, ry, rz; KRL defaults while mirroring; zero in modes that do not use
    them), stiffness Nm/rad, N/m, damping 0..1, torque Nm, wrench N and Nm.
    """

    cycle: int
    stamp_ns: int
    state: LoopState
    fri_state: FriState | int
    quality: FriQuality | int
    control: int
    power: int
    drive_error: int
    drive_warning: int
    krl_phase: int
    krl_reason: int
    dt: float
    q_msr: tuple[float, ...]
    qd_est: tuple[float, ...]
    tau_msr: tuple[float, ...]
    tau_ext: tuple[float, ...]
    ft_ext: tuple[float, ...]
    q_cmd: tuple[float, ...]
    q_krc_cmd: tuple[float, ...]
    krc_tcp: tuple[float, ...]
    tcp: tuple[float, ...]
    tool: str
    answer_rate: float
    latency: float
    jitter: float
    miss_rate: float
    miss_counter: int
    rx_period_s: float
    answer_time_s: float
    lost: int
    duplicates: int
    stale: int
    rejected: int
    foreign: int
    timeouts: int
    guard_trips: int
    guard_rule: str
    motion: MotionKind
    goal_id: int
    override: float
    fault: str
    control_mode: int = 0
    jnt_stiffness: tuple[float, ...] = (0.0,) * 7
    jnt_damping: tuple[float, ...] = (0.0,) * 7
    cart_stiffness: tuple[float, ...] = (0.0,) * 6
    cart_damping: tuple[float, ...] = (0.0,) * 6
    add_jnt_trq: tuple[float, ...] = (0.0,) * 7
    add_tcp_ft: tuple[float, ...] = (0.0,) * 6
