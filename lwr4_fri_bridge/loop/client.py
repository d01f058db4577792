# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The thread-safe API over a running control loop, in this process or in a child process.

:class:`LoopClient` is what the layers above use (the ROS node, the CLIs, tests). Every
motion call validates its input here, once: the layers below (the request, the loop, the
motion, the socket) take the vectors as given. It does the heavy planning in the caller's
thread (inverse kinematics of a PTP goal, validation of a LIN path) and posts a small
request; it returns a :class:`~lwr4_fri_bridge.loop.handles.MotionHandle` that completes,
fails or is cancelled. A jog or a stream is one goal: its commands return the same handle
until it ends (released, stopped, superseded, cut by a fallback); the next command starts a
new one. Callers never touch the socket.

Requests travel over a transport (:mod:`lwr4_fri_bridge.loop.transport`): the loop in a
thread of this process or in a child process. Every cycle's snapshot is in the loop's
state ring (:attr:`LoopClient.state_ring`): :meth:`LoopClient.latest` is the newest, and a
:class:`~lwr4_fri_bridge.loop.ring.RingReader` of that ring gets every one, in order,
without ever holding up the loop. A loop process that dies is started again
(:class:`ProcessTransport`), writing on into the same ring: :attr:`LoopClient.loop_alive`,
:attr:`LoopClient.loop_failure` and the loop listeners (:meth:`LoopClient.add_loop_listener`)
say so; while no loop runs, every call that posts a request raises
:class:`~lwr4_fri_bridge.errors.MotionError` with the cause.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from typing import Callable

from lwr4_fri_bridge import kinematics
from lwr4_fri_bridge.errors import BridgeError, MotionError
from lwr4_fri_bridge.kinematics.frames import Frame12, frame_from_matrix, matrix_from_frame
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.handles import MotionHandle
from lwr4_fri_bridge.loop.messages import LoopState, MotionKind, Request, RequestKind, Snapshot
from lwr4_fri_bridge.loop.modes import ControlMode, Gains, load_problem
from lwr4_fri_bridge.loop.transport import (LoopListener, ProcessTransport, ThreadTransport,
                                            Transport)
from lwr4_fri_bridge.motion import cartesian_step_path, MotionLimits, plan_linear_path, Setpoint
from lwr4_fri_bridge.motion.common import check_within
from lwr4_fri_bridge.motion.trajectory import plan_trajectory
from lwr4_fri_bridge.robot_types import JOINT_NAMES_FRI, N_JOINTS

#: Poses in the path returned with a PTP or LIN goal.
PATH_SAMPLES = 25


class LoopClient:
    """
    Thread-safe motion API over a control loop.

    :param transport: a started :class:`~lwr4_fri_bridge.loop.transport.ThreadTransport` or
        :class:`~lwr4_fri_bridge.loop.transport.ProcessTransport`
    :param config: the loop's configuration (limits and tools are needed for planning)
    """

    def __init__(self, transport: Transport, config: LoopConfig) -> None:
        """Wrap a started transport."""
        self._transport = transport
        self.config = config
        self._ids = itertools.count(1)
        self._override = 1.0
        self._tool = config.active_tool
        self._limits = config.limits
        self._stream_lock = threading.Lock()
        self._stream: tuple[MotionHandle, object] | None = None

    @classmethod
    def in_thread(cls, config: LoopConfig) -> LoopClient:
        """Start a loop in a thread of this process."""
        return cls(ThreadTransport(config), config)

    @classmethod
    def in_process(cls, config: LoopConfig, *, max_restarts: int = 3) -> LoopClient:
        """
        Start a loop in a child process.

        :param max_restarts: a loop process that dies is started again, unless it died
            more often than this within a minute (0: never)
        """
        return cls(ProcessTransport(config, max_restarts=max_restarts), config)

    # -- state ---------------------------------------------------------------------------
    @property
    def address(self) -> tuple[str, int]:
        """Return the FRI socket's (address, port)."""
        return self._transport.address

    @property
    def pid(self) -> int:
        """Return the process id the loop runs in (this one for a thread loop)."""
        return self._transport.pid

    @property
    def loop_alive(self) -> bool:
        """Return True while the control loop runs and takes requests."""
        return self._transport.alive

    @property
    def loop_failure(self) -> str:
        """Return why the control loop does not run, e.g. how its process died ('' if it runs)."""
        return self._transport.failure

    @property
    def loop_restarts(self) -> int:
        """Return how often the loop process was started again after it died."""
        return self._transport.restarts

    def add_loop_listener(self, listener: LoopListener) -> None:
        """Call ``listener(text)`` when the loop process dies or a new one takes over."""
        self._transport.dispatch.loop_listeners.append(listener)

    @property
    def state_ring(self) -> str:
        """Return the name of the state ring the loop writes every cycle's snapshot into."""
        return self._transport.feed.name

    def latest(self) -> Snapshot | None:
        """Return the newest snapshot (None before the first measurement); any thread."""
        return self._transport.feed.latest()

    def wait_for(self, predicate: Callable[[Snapshot], bool], timeout_s: float) -> Snapshot:
        """
        Wait until the latest snapshot satisfies ``predicate``.

        :raises TimeoutError: with the last state seen
        """
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            snap = self.latest()
            if snap is not None and predicate(snap):
                return snap
            time.sleep(0.002)
        snap = self.latest()
        state = 'no snapshot' if snap is None else f'state {snap.state.name}'
        raise TimeoutError(f'condition not met within {timeout_s:g} s ({state})')

    # -- motion API ------------------------------------------------------------------------
    def move_joints(self, q: object) -> MotionHandle:
        """
        Move to a joint goal (jerk-limited, all joints synchronised).

        :param q: seven joint angles, rad, FRI order
        :raises ValueError: wrong length or non-finite values
        :raises JointLimitError: a value outside the joint limits (with the margin)
        """
        return self._move_to(_finite_vector(q, N_JOINTS, 'joint goal'), None)

    def step_joints(self, increment: object, *, speed: float | None = None) -> MotionHandle:
        """
        Step jog: move the joints by ``increment`` (rad) at joint speeds up to ``speed``.

        :param increment: seven increments, rad, FRI order (zeros for joints that stay)
        :param speed: cap on every joint speed, rad/s (None: the limits)
        :raises ValueError: malformed increment or speed
        :raises JointLimitError: the goal lies outside the joint range
        """
        inc = _finite_vector(increment, N_JOINTS, 'joint increment')
        if speed is not None and not (math.isfinite(speed) and speed > 0.0):
            raise ValueError(f'step speed must be a positive number of rad/s, got {speed!r}')
        return self._move_to(tuple(a + b for a, b in zip(self.start_position(), inc)), speed)

    def step_cartesian(self, translation_m: object = (0.0, 0.0, 0.0),
                       rotation_rad: object = (0.0, 0.0, 0.0), *, frame: str = 'base',
                       speed: float | None = None, tool: str | None = None) -> MotionHandle:
        """
        Step jog of the TCP: a straight line by a translation and a rotation vector.

        :param translation_m: TCP displacement, m, in base or tool axes
        :param rotation_rad: rotation vector about the TCP, rad, in base or tool axes
        :param frame: ``'base'`` or ``'tool'``
        :param speed: TCP speed cap, m/s (None: the limits)
        :raises MotionError: the arm is moving, or the step cannot be done (reason given)
        """
        self._at_rest('a Cartesian step')
        path = cartesian_step_path(self._limits, Setpoint.at_rest(self.start_position()),
                                   translation_m, rotation_rad, frame=frame,
                                   tool=self._tool_matrix(tool), speed=speed)
        return self._post(RequestKind.MOVE_LINEAR, path)

    def move_pose(self, pose: object, *, tool: str | None = None,
                  elbow_angle: float | None = None, with_path: bool = False
                  ) -> MotionHandle | tuple[MotionHandle, list[Frame12]]:
        """
        Move PTP to a Cartesian pose: IK at the goal, then a joint move.

        The IK takes the branch nearest the current joints (weighted, A1 costs most).

        :param pose: 4x4 base -> TCP transform, metres
        :param tool: tool name (default: the active tool)
        :param elbow_angle: hold this arm angle, rad (default: stay near the current one)
        :param with_path: also return the TCP path (3x4 row-major frames) of the joint move
        :raises KinematicsError: unreachable or outside the joint limits
        """
        seed = self.start_position()
        tool_matrix = self._tool_matrix(tool)
        q = tuple(float(v) for v in kinematics.inverse_kinematics(
            pose, seed, tool=tool_matrix, elbow_angle=elbow_angle))
        handle = self._move_to(q, None)
        if not with_path:
            return handle
        path = []
        for k in range(PATH_SAMPLES):
            w = k / (PATH_SAMPLES - 1)
            qk = [a + w * (b - a) for a, b in zip(seed, q)]
            path.append(frame_from_matrix(kinematics.forward_kinematics(qk, tool_matrix)))
        return handle, path

    def move_linear(self, pose: object, *, tool: str | None = None, with_path: bool = False
                    ) -> MotionHandle | tuple[MotionHandle, list[Frame12]]:
        """
        Move the TCP on a straight line (orientation by slerp) to ``pose``.

        The whole path is validated here, before anything moves; the arm must be at rest.
        The elbow angle is held if that stays within the joint limits, else it turns
        smoothly along the path (:func:`~lwr4_fri_bridge.motion.plan_linear_path`).

        :param pose: 4x4 base -> TCP transform, metres
        :param tool: tool name (default: the active tool)
        :param with_path: also return the straight TCP path (3x4 row-major frames)
        :raises MotionError: the arm is moving, or the path cannot be done (the reason says
            where and why)
        :raises KinematicsError: a point of the path is unreachable or out of the joint range
        """
        self._at_rest('LIN')
        path = plan_linear_path(self._limits, Setpoint.at_rest(self.start_position()), pose,
                                tool=self._tool_matrix(tool))
        handle = self._post(RequestKind.MOVE_LINEAR, path)
        if not with_path:
            return handle
        return handle, [frame_from_matrix(path.pose_at(k / (PATH_SAMPLES - 1)))
                        for k in range(PATH_SAMPLES)]

    def move_trajectory(self, points: list[tuple[tuple[float, ...], float]],
                        velocities: list[tuple[float, ...]] | None = None,
                        accelerations: list[tuple[float, ...]] | None = None) -> MotionHandle:
        """
        Execute a joint trajectory through timed waypoints from the current position.

        :param points: ``(positions rad, time_from_start s)`` per waypoint, FRI order
        :param velocities: optional waypoint velocities, rad/s
        :param accelerations: optional waypoint accelerations, rad/s^2 (with ``velocities``)
        :raises MotionError: refused (the reason names segment, joint and time needed)
        :raises JointLimitError: a waypoint outside the joint range
        """
        self._at_rest('a trajectory')
        plan = plan_trajectory(self.start_position(), points, self._limits,
                               override=self._override, velocities=velocities,
                               accelerations=accelerations)
        return self._post(RequestKind.MOVE_TRAJECTORY, plan)

    def stream_joints(self, q: object) -> MotionHandle:
        """
        Set a streamed joint target (e.g. 30-200 Hz), followed smoothly at the FRI rate.

        :return: the stream's handle (the same for every target until the stream ends)
        """
        goal = _finite_vector(q, N_JOINTS, 'joint goal')
        self._check_range(goal)
        return self._post_streamed(RequestKind.STREAM_JOINTS, goal, None)

    def jog_joints(self, velocities: object) -> MotionHandle:
        """
        Jog with joint velocities (rad/s); repeat within the dead-man time to keep going.

        :return: the jog's handle (the same for every command until the jog ends)
        """
        v = _finite_vector(velocities, N_JOINTS, 'joint velocities')
        limits = self._limits.velocity
        for i, (vi, lim) in enumerate(zip(v, limits)):
            if abs(vi) > lim:
                raise ValueError(f'jog speed {vi:.3f} rad/s of {JOINT_NAMES_FRI[i]} exceeds '
                                 f'its limit {lim:.3f} rad/s')
        return self._post_streamed(RequestKind.JOG_JOINTS, v, None)

    def jog_cartesian(self, twist: object, frame: str = 'base') -> MotionHandle:
        """
        Jog the TCP with a twist (vx, vy, vz in m/s, wx, wy, wz in rad/s).

        :param frame: ``'base'`` or ``'tool'`` (the twist's coordinates)
        :return: the jog's handle (the same for every command in this frame until it ends)
        """
        if frame not in ('base', 'tool'):
            raise ValueError(f"jog frame must be 'base' or 'tool', got {frame!r}")
        t = _finite_vector(twist, 6, 'twist')
        return self._post_streamed(RequestKind.JOG_CARTESIAN, (t, frame), frame)

    def stop(self) -> MotionHandle:
        """Stop any motion, time-optimal and jerk-limited; the handle completes at rest."""
        return self._post(RequestKind.STOP, None)

    def set_override(self, override: float) -> MotionHandle:
        """
        Set the speed override applied to every motion.

        :param override: 0.01 .. 1.0
        :raises ValueError: outside that range
        """
        value = float(override)
        if not 0.01 <= value <= 1.0:
            raise ValueError(f'speed override {value} is outside 0.01 .. 1.0 (1% .. 100%)')
        self._override = value
        return self._post(RequestKind.SET_OVERRIDE, value)

    def set_tool(self, name: str) -> MotionHandle:
        """Make ``name`` the active tool (reported TCP, Cartesian jog)."""
        if name not in self.config.tools:
            raise ValueError(f'unknown tool {name!r}; known tools: {sorted(self.config.tools)}')
        self._tool = name
        return self._post(RequestKind.SET_TOOL, name)

    @property
    def limits(self) -> MotionLimits:
        """Return the motion limits the next motion is planned with (:meth:`set_limits`)."""
        return self._limits

    def set_limits(self, limits: MotionLimits) -> MotionHandle:
        """
        Use new motion limits from the next motion on (the running one keeps its own).

        :raises ValueError: a limit above the datasheet or not positive
        """
        if not isinstance(limits, MotionLimits):
            raise ValueError(f'limits must be a MotionLimits, got {limits!r}')
        for i, (v, v_max) in enumerate(zip(limits.velocity, self.config.limits.velocity)):
            if v > v_max * (1.0 + 1e-12):
                raise ValueError(f'joint {JOINT_NAMES_FRI[i]} speed limit {v:.4f} rad/s is '
                                 f'above the datasheet speed {v_max:.4f} rad/s')
        self._limits = limits
        return self._post(RequestKind.SET_LIMITS, limits)

    def set_control_mode(self, mode: ControlMode | str) -> MotionHandle:
        """
        Switch the control mode (``loop/modes.py``); the handle ends when the mode is active.

        Refused while a goal runs or waits; fails with the reason if the KRC does not follow.

        :raises ValueError: not a :class:`ControlMode` (or its value)
        """
        return self._post(RequestKind.SET_CONTROL_MODE, ControlMode(mode))

    def set_gains(self, gains: Gains) -> MotionHandle:
        """Set the impedance gains (ramped in command mode); ValueError if out of range."""
        return self._post(RequestKind.SET_GAINS, Gains(*gains).validated())

    def set_additional_load(self, kind: str, values: object) -> MotionHandle:
        """
        Add a joint torque or a flange wrench to the impedance law, until changed.

        ``'torque'``: 7 values, Nm; ``'wrench'``: Fx Fy Fz Tx Ty Tz, N and Nm, base frame.

        Refused by the loop outside joint_impedance (torque) or cartesian_impedance (wrench).

        :raises ValueError: wrong length, not finite or beyond the KRL limits
        """
        vector = _finite_vector(values, 7 if kind == 'torque' else 6, f'additional {kind}')
        problem = load_problem(kind, vector)
        if problem:
            raise ValueError(problem)
        return self._post(RequestKind.SET_ADDITIONAL_LOAD, (kind, vector))

    def request_command_mode(self, enable: bool) -> MotionHandle:
        """Ask the KRL program for command mode (True) or hand the arm back (False)."""
        return self._post(RequestKind.COMMAND_MODE, bool(enable))

    def close(self) -> None:
        """Stop the loop; never raises."""
        self._transport.close()

    # -- helpers ---------------------------------------------------------------------------
    def _post(self, kind: RequestKind, payload: object) -> MotionHandle:
        handle = self._register()
        try:
            self._transport.post(Request(kind, handle.goal_id, payload))
        except BridgeError:
            del self._transport.dispatch.handles[handle.goal_id]
            raise
        return handle

    def _post_streamed(self, kind: RequestKind, payload: object, frame: str | None
                       ) -> MotionHandle:
        """Post one command of a jog or stream under its goal (a new one once it ended)."""
        with self._stream_lock:
            key = (kind, frame)
            if self._stream is None or self._stream[0].done or self._stream[1] != key:
                handle = self._register()
                self._stream = (handle, key)
            handle = self._stream[0]
            try:
                self._transport.post(Request(kind, handle.goal_id, payload))
            except BridgeError:
                self._stream = None
                self._transport.dispatch.handles.pop(handle.goal_id, None)
                raise
        return handle

    def _register(self) -> MotionHandle:
        """Return a new handle that the dispatcher updates."""
        handle = MotionHandle(next(self._ids), self.stop)
        self._transport.dispatch.handles[handle.goal_id] = handle
        return handle

    def _snapshot(self) -> Snapshot:
        snap = self.latest()
        if snap is None:
            raise MotionError('no measurement from the KRC yet: the arm position is unknown')
        return snap

    def _at_rest(self, what: str) -> Snapshot:
        """Return the latest snapshot; raise MotionError unless the loop runs no motion."""
        snap = self._snapshot()
        if snap.motion is not MotionKind.IDLE:
            raise MotionError(f'{what} needs the arm at rest; it is executing a '
                              f'{snap.motion.name.lower()} motion (stop it or wait)')
        return snap

    def start_position(self) -> tuple[float, ...]:
        """Return where the next motion starts: our last command, else the KRC's, rad."""
        snap = self._snapshot()
        if snap.state is LoopState.COMMAND:
            return snap.q_cmd
        return snap.q_krc_cmd

    def _tool_matrix(self, tool: str | None) -> list[list[float]] | None:
        """Return the flange -> TCP transform (4x4) of ``tool`` (default: the active one)."""
        name = self._tool if tool is None else tool
        if name not in self.config.tools:
            raise ValueError(f'unknown tool {name!r}; known tools: {sorted(self.config.tools)}')
        rows = self.config.tools[name]
        return None if rows is None else matrix_from_frame(rows)

    def _check_range(self, goal: tuple[float, ...]) -> None:
        """Raise JointLimitError unless ``goal`` (finite floats) is within the motion range."""
        check_within(goal, self._limits.lower, self._limits.upper, 'joint goal')

    def _move_to(self, goal: tuple[float, ...], speed: float | None) -> MotionHandle:
        """Post a joint goal of finite floats (rad), within the range, at ``speed`` (rad/s)."""
        self._check_range(goal)
        return self._post(RequestKind.MOVE_JOINTS, (goal, speed))


def _finite_vector(values: object, n: int, what: str) -> tuple[float, ...]:
    """
    Return ``n`` finite floats: the one check of a vector entering the loop API.

    :raises ValueError: not ``n`` numbers, or one of them NaN or infinite
    """
    try:
        out = tuple(float(v) for v in values)  # type: ignore[union-attr]
    except (TypeError, ValueError) as err:
        raise ValueError(f'{what} must be {n} numbers, got {values!r}') from err
    if len(out) != n:
        raise ValueError(f'{what} must have {n} values, got {len(out)}')
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f'{what} must be finite, got {out}')
    return out
