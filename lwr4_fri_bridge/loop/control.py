# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The control loop's FRI session: one thread owns the endpoint and answers every measurement.

The robot paces the loop. Each cycle it blocks on the next measurement, drains the request
mailbox, decides the command (mirror the KRC outside command mode; otherwise the
:class:`~lwr4_fri_bridge.loop.executor.MotionExecutor` steps the active motion and passes
it through the command guard) and sends it. Only then does it do the bookkeeping that the
answer does not depend on (:class:`~lwr4_fri_bridge.loop.snapshots.SnapshotMaker`) and hand
the :class:`Snapshot` to the ``outlet`` (the transports write it into the state ring and
queue goal updates: it must never block).

States (:class:`LoopState`): WAITING for the KRC -> MONITOR (mirror) -> REQUESTING (asked
the KRL program for command mode through ``$FRI_FRM_INT[1]``; still mirroring) ->
COMMAND (our commands move the arm; the first one is exactly the KRC's current command) ->
FAULTED when the KRC falls back to monitor mode by itself (the active goal fails with
the reason; the request goes to 0; once the KRL program is back to waiting the loop is in
MONITOR again and the next goal starts a clean session). A link timeout (no measurement
for ``link_timeout_s``) fails the goal as well and returns to WAITING. In command mode the
motion is stopped, not dropped: if the next measurement shows the KRC still executing our
last command (a controller that stalled, not one that fell back or restarted), the answers
brake jerk-limited from that setpoint and then hand the arm back, like any other stop.

Every goal is answered in time: one waiting for command mode fails after
``command_mode_timeout_s`` in any state; while the link is down (WAITING) a motion goal is
refused at the next link timeout, so a KRC that comes back never runs a stale goal. A jog
waiting for command mode ends once its newest command is older than its dead-man time, and
the commands of a jog or stream that failed or was cancelled (a fallback cut it) are
dropped: after a fallback nothing moves until a new one starts.

Requests (:class:`Request`) are posted from any thread with :meth:`ControlLoop.post`: a
``collections.deque`` append, so the loop takes no lock it could wait on. Goals report
back through :class:`GoalUpdate` events on the same outlet
(:class:`~lwr4_fri_bridge.loop.goals.GoalBook` keeps them). Heavy work (inverse kinematics
of a PTP goal, validating a LIN path) is done by the caller before posting; the loop only
executes.
"""

from __future__ import annotations

from collections import deque
import gc
import threading
import time
from typing import Callable, Sequence

from lwr4_fri_bridge.errors import EndpointError
from lwr4_fri_bridge.fri import handshake
from lwr4_fri_bridge.fri.endpoint import FriEndpoint
from lwr4_fri_bridge.fri.protocol import MeasurementPacket, mirror_joint_position, must_mirror
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.executor import MotionExecutor, RECIPES
from lwr4_fri_bridge.loop.goals import GoalBook
from lwr4_fri_bridge.loop.messages import GoalStatus, LoopState, Request, RequestKind
from lwr4_fri_bridge.loop.modes import busy_text, ModeManager
from lwr4_fri_bridge.loop.session_texts import (grant_timeout_text, link_down_text, reason_text,
                                                resumed)
from lwr4_fri_bridge.loop.snapshots import SnapshotMaker
from lwr4_fri_bridge.robot_types import N_JOINTS

Outlet = Callable[[object], None]

_MAX_CATCH_UP_STEPS = 5
#: With ``manage_gc``: collect the youngest generation every this many cycles.
GC_YOUNG_EVERY = 50
#: With ``manage_gc``: a full collection outside command mode every this many cycles.
GC_FULL_EVERY = 5000
#: How a stop ends while the KRC is silent in command mode (the brake waits for the KRC).
_BRAKE_PENDING = ' (the KRC is silent; it is braked from our last command if it answers again)'
#: Requests sent as a stream (one goal id for many); what each is called in a reason.
_STREAMED = {RequestKind.JOG_JOINTS: 'jog', RequestKind.JOG_CARTESIAN: 'jog',
             RequestKind.STREAM_JOINTS: 'stream'}
#: Requests of compliance (:class:`~lwr4_fri_bridge.loop.modes.ModeManager`).
_MODE_REQUESTS = (RequestKind.SET_CONTROL_MODE, RequestKind.SET_GAINS,
                  RequestKind.SET_ADDITIONAL_LOAD)


class ControlLoop:
    """
    The FRI session around one :class:`FriEndpoint`: state machine, fallbacks, link timeout.

    It answers every measurement, runs the request inbox and publishes the snapshots; what
    moves the arm in command mode is its :class:`MotionExecutor`, goal bookkeeping its
    :class:`GoalBook`.

    :param config: loop settings
    :param outlet: called with every :class:`Snapshot` and :class:`GoalUpdate`; must not block
    :param endpoint: an endpoint to use instead of binding one from ``config`` (tests)
    """

    def __init__(self, config: LoopConfig, outlet: Outlet, *,
                 endpoint: FriEndpoint | None = None) -> None:
        """Bind the endpoint (unless given); start WAITING for the KRC."""
        self.config = config
        self._outlet = outlet
        self._endpoint = endpoint or FriEndpoint(config.bind_address, config.port,
                                                 krc_address=config.krc_address)
        self._inbox: deque[Request] = deque()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._state = LoopState.WAITING
        self._dt = 0.0
        self._goals = GoalBook(outlet)
        self._executor = MotionExecutor(config, self._goals)
        self._modes = ModeManager(self._endpoint, self._goals, config.mode_switch_timeout_s)
        self._q_msr: tuple[float, ...] = (0.0,) * N_JOINTS
        self._want_command = False
        #: We asked for monitor mode in command mode: a motion posted now waits for the next
        #: session (the KRC is leaving this one), and the KRC leaving is not a fallback.
        self._releasing = False
        self._request_t = 0.0
        self._q_sent: tuple[float, ...] = (0.0,) * N_JOINTS
        self._fault, self._timeouts, self._lost_seen = '', 0, 0
        self._snapshots = SnapshotMaker(config.velocity_cutoff_hz)
        self._armed: tuple[float, ...] | None = None
        #: A link timeout came in command mode: the executor brakes if the KRC resumes.
        self._suspended = False

    # -- public, thread-safe -----------------------------------------------------------
    @property
    def address(self) -> tuple[str, int]:
        """Return the (address, port) the FRI socket is bound to."""
        return self._endpoint.address

    @property
    def running(self) -> bool:
        """Return True while the loop's thread (:meth:`start`) runs."""
        return self._thread is not None and self._thread.is_alive()

    def post(self, request: Request) -> None:
        """Hand a request to the loop (any thread; never blocks)."""
        self._inbox.append(request)
        if request.kind is RequestKind.SHUTDOWN:
            self._stop.set()  # also when no measurement arrives to drain the inbox

    def warm_up(self) -> None:
        """Exercise every motion type once before the first measurement (see the executor)."""
        self._executor.warm_up()

    def start(self) -> None:
        """Run the loop in a daemon thread."""
        self._thread = threading.Thread(target=self.run, name='lwr4_fri_loop', daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Ask the loop to end, wait for its thread and close the socket; never raises."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)
        self._endpoint.close()

    def run(self) -> None:
        """Answer measurements until :meth:`stop` or a SHUTDOWN request."""
        endpoint = self._endpoint
        if self.config.manage_gc:
            gc.disable()
        try:
            while not self._stop.is_set():
                try:
                    msr = endpoint.recv(self.config.link_timeout_s)
                except EndpointError as err:
                    self._goals.fail_all(f'FRI socket error: {err}')
                    break
                if msr is None:
                    self._on_link_timeout()
                    continue
                try:
                    self._cycle_once(msr)
                except Exception as err:  # noqa: B902 - the loop must survive any bug
                    self._on_cycle_error(msr, err)
        finally:
            if self.config.manage_gc:
                gc.enable()
            self._goals.flush()
            self._state = LoopState.STOPPED
            self._executor.abort('the control loop stopped')
            self._goals.fail_all('the control loop stopped')

    # -- one cycle ----------------------------------------------------------------------
    def _cycle_once(self, msr: MeasurementPacket) -> None:
        endpoint = self._endpoint
        rx_ns = endpoint.last_receive_ns
        self._q_msr = msr.msr_jnt_pos
        armed, self._armed = self._armed, None
        if armed is not None and endpoint.answered_early:
            # The endpoint sent the command prepared last cycle as the measurement arrived.
            sent_ns = endpoint.last_answer_ns
            self._q_sent = armed
            self._lost_seen = endpoint.stats.lost
            if self._inbox:
                self._drain_inbox()
        else:
            self._set_dt(msr)
            steps = 1 + min(endpoint.stats.lost - self._lost_seen, _MAX_CATCH_UP_STEPS)
            self._lost_seen = endpoint.stats.lost
            if self._inbox:
                self._drain_inbox()
            q = self._decide(msr, steps, armed)
            endpoint.answer(q)  # not sent again if the endpoint mirrored it on arrival
            sent_ns = endpoint.last_answer_ns
            self._q_sent = q
        # The snapshot of what was sent goes out before the goal updates that step made.
        self._publish(msr, rx_ns, sent_ns)
        self._goals.flush()
        if self.config.early_answer and self._state is LoopState.COMMAND:
            self._prepare_next()
        elif self.config.early_answer and not self._modes.mirrors_fields:
            self._endpoint.arm_mirror()  # monitor, requesting, faulted: mirrored on arrival
        if self.config.manage_gc:
            self._collect_garbage()

    def _prepare_next(self) -> None:
        """
        Step motion and guard once now and arm the endpoint with the result.

        A goal that this step completes is reported only once the step has been sent.
        """
        # Goal updates found while preparing the next command wait until it is sent.
        self._goals.hold()
        q = self._command_step(1)
        if self._state is LoopState.COMMAND:
            self._armed = q
            self._endpoint.arm_answer(q)

    def _collect_garbage(self) -> None:
        """Young generation now and then; everything only while the KRC is not commanded."""
        cycle = self._snapshots.cycle
        if cycle % GC_FULL_EVERY == 0 and self._state is not LoopState.COMMAND:
            gc.collect()
        elif cycle % GC_YOUNG_EVERY == 0:
            gc.collect(0)

    def _set_dt(self, msr: MeasurementPacket) -> None:
        dt = round(msr.desired_cmd_sample_time, 6)
        if not 0.001 <= dt <= 0.1:
            dt = 0.001 if dt < 0.001 else 0.1
        if dt != self._dt:
            # A new FRI cycle time only comes with a new friOpen: start over in monitor mode.
            self._dt = dt
            self._snapshots.set_cycle_time(dt)
            self._executor.set_cycle_time(dt)
            self._modes.set_cycle_time(dt)

    def _decide(self, msr: MeasurementPacket, steps: int,
                armed: tuple[float, ...] | None = None) -> tuple[float, ...]:
        """
        Run the state machine and return the joint command for this measurement.

        ``armed`` is the command prepared for this cycle that the endpoint did not send
        early (a lost measurement, a change of state): motion and guard already made that
        step, so it counts as the first of ``steps``.
        """
        mirror = must_mirror(msr)
        state = self._state
        phase = msr.krl_int[handshake.PHASE_INDEX - 1]
        if state is LoopState.COMMAND:
            if mirror:
                return self._on_fallback(msr)
            if armed is not None:
                return armed if steps <= 1 else self._command_step(steps - 1)
            return self._command_step(steps)
        if state is LoopState.WAITING:
            if self._suspended:
                self._suspended = False
                if not mirror and resumed(self._endpoint.last_event,
                                          self._modes.joint_command(msr, self._q_sent),
                                          self._q_sent, self._dt * steps,
                                          self.config.limits.velocity):
                    # Still our session: brake on from the setpoint (see _on_link_timeout).
                    self._state = LoopState.COMMAND
                    if armed is not None:
                        return armed if steps <= 1 else self._command_step(steps - 1)
                    return self._command_step(steps)
                self._executor.abort('the KRC did not resume the command-mode session')
                self._want_command = False
                self._endpoint.set_krl_int(handshake.REQUEST_INDEX, handshake.REQUEST_MONITOR)
            if phase == handshake.KrlPhase.FAULT:
                # A KRC that fell back before we saw it (a new loop process, a link that
                # came back): its program waits for a request other than command mode.
                self._fault = reason_text(msr)
                state = self._state = LoopState.FAULTED
            else:
                state = self._state = LoopState.MONITOR
        if self._goals.pending is not None:
            self._expire_pending(msr, phase)
            state = self._state
        if state is LoopState.FAULTED:
            if phase != handshake.KrlPhase.FAULT:
                self._state = LoopState.MONITOR
        elif not mirror:
            # Command mode granted (or started by the KRL program itself): begin exactly at
            # the KRC's current command, at rest (a Cartesian session of unknown joints: end).
            q0 = self._modes.joint_command(msr, self._q_sent)
            if q0 is not None:
                self._enter_command(q0, msr)
                return self._command_step(0)
            self._endpoint.set_krl_int(handshake.REQUEST_INDEX, handshake.REQUEST_MONITOR)
            self._want_command = False
            return self._q_sent
        elif state is LoopState.MONITOR and self._want_command and self._modes.ready(msr):
            self._endpoint.set_krl_int(handshake.REQUEST_INDEX, handshake.REQUEST_COMMAND)
            self._request_t = time.monotonic()
            self._state = LoopState.REQUESTING
        elif state is LoopState.REQUESTING:
            if not self._want_command:
                self._endpoint.set_krl_int(handshake.REQUEST_INDEX, handshake.REQUEST_MONITOR)
                self._state = LoopState.MONITOR
            elif time.monotonic() - self._request_t > self.config.command_mode_timeout_s:
                self._withdraw_request(self._grant_text(msr, phase))
        if self._modes.mirror(msr):
            self._want_command = True  # a mode switch goes on to command mode
        self._executor.leave()
        return mirror_joint_position(msr)

    def _expire_pending(self, msr: MeasurementPacket, phase: int) -> None:
        """
        Fail the pending goal if it waited too long, in any state (FAULTED included).

        A goal waits at most ``command_mode_timeout_s`` (then the request is withdrawn), a
        jog only while its newest command is within its dead-man time. (A stream's targets
        are positions: the newest is followed however old.)
        """
        goals = self._goals
        now = time.monotonic()
        dead_man = self.config.jog_timeout_s
        if (_STREAMED.get(goals.pending.kind) == 'jog'
                and now - goals.pending_renewed > dead_man):
            goals.fail_pending(f'the jog ended before command mode was granted: no new '
                               f'command within its dead-man time of {dead_man:g} s')
        elif now - goals.pending_since > self.config.command_mode_timeout_s:
            self._withdraw_request(self._grant_text(msr, phase))

    def _withdraw_request(self, reason: str) -> None:
        """Stop asking for command mode; fail the pending goal with ``reason``."""
        self._endpoint.set_krl_int(handshake.REQUEST_INDEX, handshake.REQUEST_MONITOR)
        self._want_command = False
        if self._state is LoopState.REQUESTING:
            self._state = LoopState.MONITOR
        self._goals.fail_pending(reason)

    def _grant_text(self, msr: MeasurementPacket, phase: int) -> str:
        return grant_timeout_text(self.config.command_mode_timeout_s, msr, phase)

    def _enter_command(self, q0: tuple[float, ...], msr: MeasurementPacket) -> None:
        self._state = LoopState.COMMAND
        self._want_command, self._releasing = True, False
        self._fault = ''
        self._executor.enter(q0)
        self._modes.entered(msr)
        pending = self._goals.take_pending()
        if pending is not None:
            self._executor.start(pending)

    def _command_step(self, steps: int) -> Sequence[float]:
        """Step the executor (:meth:`MotionExecutor.step`); leave command mode when released."""
        q, released = self._executor.step(steps)
        if released:
            self._leave_command_mode()
        if self._modes.guiding:
            q = self._modes.command(self._q_sent, self._q_msr)
            self._executor.hold_at(q)
            return q
        return self._modes.command(q, self._q_msr)

    def _leave_command_mode(self) -> None:
        self._want_command, self._releasing = False, True
        self._endpoint.set_krl_int(handshake.REQUEST_INDEX, handshake.REQUEST_MONITOR)

    def _on_fallback(self, msr: MeasurementPacket) -> tuple[float, ...]:
        releasing, self._releasing = self._releasing, False
        if (releasing or not self._want_command) and msr.power:
            # We asked for monitor mode ourselves: a normal end of the session.
            self._state = LoopState.MONITOR
            self._executor.leave()
            return mirror_joint_position(msr)
        reason = reason_text(msr)
        self._modes.fail(reason)
        self._fault = reason
        self._state = LoopState.FAULTED
        self._endpoint.set_krl_int(handshake.REQUEST_INDEX, handshake.REQUEST_MONITOR)
        self._want_command = False
        self._executor.abort(reason)
        self._goals.fail_all(reason)
        return mirror_joint_position(msr)

    def _on_link_timeout(self) -> None:
        """
        No measurement for ``link_timeout_s``: the link is down; refuse what was posted.

        In command mode the motion brakes: the step prepared for the next cycle (``_armed``)
        and the stop after it wait for the KRC; :meth:`_decide` sends them if it resumes.
        """
        self._endpoint.disarm()
        self._goals.flush()
        self._modes.link_lost(f'no measurement for {self.config.link_timeout_s * 1e3:.0f} ms')
        if self._state is not LoopState.WAITING:
            # Once per lost link: not the wait for a first KRC, nor each timeout of a silence.
            self._timeouts += 1
            reason = (f'no measurement from the KRC for '
                      f'{self.config.link_timeout_s * 1e3:.0f} ms')
            self._goals.fail_all(reason)
            if self._state is LoopState.COMMAND:
                self._suspended = True
                if self._executor.brake(reason):
                    self._leave_command_mode()
            else:
                self._armed = None
                self._executor.abort(reason)
                self._want_command = False
                self._endpoint.set_krl_int(handshake.REQUEST_INDEX, handshake.REQUEST_MONITOR)
            self._state = LoopState.WAITING
        if self._inbox:
            self._drain_inbox()

    def _on_cycle_error(self, msr: MeasurementPacket, err: Exception) -> None:
        """Never die silently: hold the KRC's command, report the fault, keep answering."""
        self._fault = f'internal error in the control loop: {type(err).__name__}: {err}'
        self._armed = None
        self._endpoint.disarm()
        self._executor.abort(self._fault, keep_setpoint=True)
        self._goals.fail_all(self._fault)
        hold = self._q_sent if self._state is LoopState.COMMAND else mirror_joint_position(msr)
        try:
            self._endpoint.answer(hold)
        except EndpointError:
            pass

    # -- requests -----------------------------------------------------------------------
    def _drain_inbox(self) -> None:
        inbox = self._inbox
        goals = self._goals
        while inbox:
            request = inbox.popleft()
            kind = request.kind
            if kind in _STREAMED and goals.was_cut(request.goal_id):
                continue  # a late command of a jog or stream that was cut: moves nothing
            if kind is RequestKind.SHUTDOWN:
                self._stop.set()
            elif kind is RequestKind.SET_OVERRIDE:
                self._executor.set_override(float(request.payload))
                goals.report(request.goal_id, GoalStatus.SUCCEEDED, 'override set')
            elif kind is RequestKind.COMMAND_MODE:
                self._on_command_mode(request)
            elif kind is RequestKind.SET_LIMITS:
                self._executor.set_limits(request.payload, self._q_sent)
                goals.report(request.goal_id, GoalStatus.SUCCEEDED,
                             'limits set (a running motion keeps its own until it ends)')
            elif kind in _MODE_REQUESTS:
                if self._modes.request(request, busy_text(goals, self._executor.kind),
                                       self._state):
                    self._leave_command_mode()  # a switch begins in monitor mode
            elif kind in RECIPES and self._modes.motion_refusal():
                goals.report(request.goal_id, GoalStatus.FAILED, self._modes.motion_refusal())
            elif kind is RequestKind.SET_TOOL:
                self._executor.set_tool(request.payload)
                goals.report(request.goal_id, GoalStatus.SUCCEEDED, 'tool set')
            elif self._state is LoopState.COMMAND and not self._releasing:
                self._executor.start(request)
            elif kind is RequestKind.STOP:
                goals.fail_pending('stopped')
                goals.report(request.goal_id, GoalStatus.SUCCEEDED, 'not moving' + (
                    _BRAKE_PENDING if self._suspended else ''))
            elif self._state is LoopState.WAITING:
                goals.report(request.goal_id, GoalStatus.FAILED,
                             link_down_text(self._snapshots.last_rx_ns))
            elif (kind in _STREAMED and goals.pending is not None
                  and goals.pending.goal_id == request.goal_id):
                goals.renew(request, time.monotonic())  # the newest command replaces it
            else:
                goals.queue(request, time.monotonic())
                self._want_command = True

    def _on_command_mode(self, request: Request) -> None:
        wanted = bool(request.payload)
        self._executor.cancel_release()
        if wanted:
            self._want_command = True
        elif self._state is LoopState.COMMAND or self._suspended:
            # Stop first (jerk-limited), then hand the arm back to the KRC.
            if self._executor.release():
                self._leave_command_mode()
        else:
            self._want_command = False
            self._goals.fail_pending('command mode was released')
        self._goals.report(request.goal_id, GoalStatus.SUCCEEDED,
                           'command mode requested' if wanted else 'monitor mode requested')

    # -- after the answer ------------------------------------------------------------------
    def _publish(self, msr: MeasurementPacket, rx_ns: int, sent_ns: int) -> None:
        """Velocity estimate, FK of the measured joints and the snapshot (after sending)."""
        self._outlet(self._snapshots.make(
            msr, rx_ns, sent_ns, state=self._state, q_cmd=self._q_sent,
            stats=self._endpoint.stats, timeouts=self._timeouts, executor=self._executor,
            goal_id=self._goals.active, fault=self._fault, modes=self._modes.report()))
