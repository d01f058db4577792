# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
How requests reach a running control loop and its results come back: the two transports.

* :class:`ThreadTransport` runs the :class:`~lwr4_fri_bridge.loop.control.ControlLoop` in a
  thread of this process;
* :class:`ProcessTransport` runs it in a child process of its own
  (``python -m`` :data:`PROCESS_MODULE`), so that the interpreter lock of this process (ROS
  callbacks, publishing at 1 kHz) never delays an answer to the KRC.

Both hand the loop's output on the same two ways. Every cycle's :class:`Snapshot` goes into
a shared-memory state ring (:mod:`lwr4_fri_bridge.loop.ring`; :class:`StateFeed` holds it
on this side): the loop never waits for a reader, any number of readers (the node's
publisher, ``lwr4_record``) copy every record, and :meth:`StateFeed.latest` is the newest.
Goal updates come back as events (a deque, or a Unix datagram socket from the process,
kept until sent) to a :class:`Dispatch` in a dispatcher thread, which updates the handles.

A loop process that dies (``kill -9``, a crash) is noticed at once (its end of the request
socket closes): the running goals fail with its exit status, the latest snapshot is
dropped, the loop listeners are told and a new loop process is started on the same FRI
port, a new session in monitor mode (nothing moves until a new goal), with the speed
override, tool and limits set last. While it starts, and for good after
``max_restarts`` deaths within :data:`RESTART_WINDOW_S`, every request raises
:class:`~lwr4_fri_bridge.errors.MotionError` saying how the process died.
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace
import os
import pickle
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import Callable, Protocol

from lwr4_fri_bridge.errors import EndpointError, MotionError, StateRingError
from lwr4_fri_bridge.loop import process
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.control import ControlLoop
from lwr4_fri_bridge.loop.handles import MotionHandle
from lwr4_fri_bridge.loop.messages import GoalStatus, GoalUpdate, Request, RequestKind, Snapshot
from lwr4_fri_bridge.loop.ring import RingReader, RingWriter, StateRing

#: Told what happened when the loop process dies or is started again (a line of text).
LoopListener = Callable[[str], None]

#: The module the loop process runs (``python -m``); taken from the import, so a move of
#: that module breaks here at import time rather than when a process fails to start.
PROCESS_MODULE = process.__name__
#: How long the thread transport's dispatcher sleeps when no event is waiting, s.
_POLL_S = 0.0005
#: Interpreter switch interval while a loop thread runs, s (CPython's default is 5 ms).
THREAD_SWITCH_INTERVAL_S = 1e-4
#: A loop process is not started again once it died more than ``max_restarts`` times
#: within this many seconds (a crash that would repeat), s.
RESTART_WINDOW_S = 60.0
#: The requests that set the loop up rather than move it: a new loop process gets the
#: newest of each again.
_SETTINGS = (RequestKind.SET_OVERRIDE, RequestKind.SET_TOOL, RequestKind.SET_LIMITS,
             RequestKind.SET_GAINS)


class StateFeed:
    """
    This side of the state ring: the ring itself when the transport made it, and a reader.

    :param config: the loop's settings; with ``state_ring`` empty a ring is created here
        (no metadata) and removed on :meth:`close`, else the named ring is used as it is
    :raises StateRingError: the ring cannot be created or opened
    """

    def __init__(self, config: LoopConfig) -> None:
        """Create or attach the ring; :attr:`config` names it for the loop."""
        self._owned = None if config.state_ring else StateRing()
        name = config.state_ring or self._owned.name
        try:
            self._reader = RingReader(name)
        except StateRingError:
            self.close()
            raise
        #: The loop's settings with ``state_ring`` set.
        self.config = replace(config, state_ring=name)
        self.name = name
        self._open = True
        self._forgotten = 0

    def latest(self) -> Snapshot | None:
        """Return the newest snapshot (None before the first, after :meth:`forget`, closed)."""
        if not self._open:
            return None
        try:
            if self._reader.head <= self._forgotten:
                return None
            return self._reader.latest()
        except ValueError:  # closed by another thread meanwhile
            return None

    def forget(self) -> None:
        """Let :meth:`latest` be None until the loop writes its next record (a new loop)."""
        self._forgotten = self._reader.head

    def close(self) -> None:
        """Unmap the ring and remove it if it was made here; never raises."""
        self._open = False
        reader = getattr(self, '_reader', None)
        if reader is not None:
            reader.close()
        if self._owned is not None:
            self._owned.close()


class Dispatch:
    """Shared goal-update handling of both transports: the open goals, the loop listeners."""

    def __init__(self) -> None:
        """Start with no handle and no listener."""
        self.handles: dict[int, MotionHandle] = {}
        self.loop_listeners: list[LoopListener] = []

    def apply(self, event: object) -> None:
        """Take one event of the loop: a :class:`GoalUpdate` (anything else is ignored)."""
        if type(event) is GoalUpdate:
            handle = self.handles.get(event.goal_id)
            if handle is not None:
                handle.update(event.status, event.reason)
                if handle.done:
                    del self.handles[event.goal_id]

    def fail_all(self, reason: str) -> None:
        """Fail every goal still open (the loop is gone)."""
        for goal_id, handle in list(self.handles.items()):
            handle.update(GoalStatus.FAILED, reason)
            self.handles.pop(goal_id, None)

    def tell(self, text: str) -> None:
        """Tell the loop listeners that the loop process died or started again."""
        for listener in self.loop_listeners:
            listener(text)


class Transport(Protocol):
    """What :class:`~lwr4_fri_bridge.loop.client.LoopClient` needs of a transport."""

    dispatch: Dispatch
    feed: StateFeed

    @property
    def address(self) -> tuple[str, int]:
        """Return the FRI socket's (address, port)."""

    @property
    def pid(self) -> int:
        """Return the process id the loop runs in."""

    @property
    def alive(self) -> bool:
        """Return True while the loop runs (and takes requests)."""

    @property
    def failure(self) -> str:
        """Return why the loop does not run ('' while it does)."""

    @property
    def restarts(self) -> int:
        """Return how often the loop was started again after it died."""

    def post(self, request: Request) -> None:
        """Hand a request to the loop; raise MotionError if it does not run."""

    def close(self) -> None:
        """Stop the loop; never raises."""


class ThreadTransport:
    """
    Run the control loop in a thread of this process.

    Planning (IK, LIN validation) in another thread of this process holds the interpreter
    lock for long stretches; CPython hands it over only every switch interval, 5 ms by
    default, longer than a 1 ms FRI cycle. While a thread transport exists the interval is
    lowered to :data:`THREAD_SWITCH_INTERVAL_S` for the whole process (restored on close).
    Prefer :class:`ProcessTransport` next to anything busy, such as ROS.
    """

    def __init__(self, config: LoopConfig) -> None:
        """Bind the FRI socket and start the loop and the dispatcher threads."""
        self.dispatch = Dispatch()
        self.feed = StateFeed(config)
        try:
            self._writer = RingWriter(self.feed.name)
        except StateRingError:
            self.feed.close()
            raise
        self._events: deque[object] = deque()
        write, updates = self._writer.write, self._events.append

        def outlet(event: object) -> None:
            if type(event) is Snapshot:
                write(event)
            else:
                updates(event)
        try:
            self._loop = ControlLoop(self.feed.config, outlet)
        except BaseException:
            self._writer.close()
            self.feed.close()
            raise
        self._switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch_interval, THREAD_SWITCH_INTERVAL_S))
        self._running = True
        self._loop.start()
        self._thread = threading.Thread(target=self._pump, name='lwr4_dispatch', daemon=True)
        self._thread.start()

    @property
    def address(self) -> tuple[str, int]:
        """Return the FRI socket's (address, port)."""
        return self._loop.address

    @property
    def pid(self) -> int:
        """Return this process's id (the loop runs in a thread of it)."""
        return os.getpid()

    @property
    def alive(self) -> bool:
        """Return True while the loop thread runs."""
        return self._loop.running

    @property
    def failure(self) -> str:
        """Return why the loop does not run ('' while it does)."""
        return '' if self._loop.running else 'the control loop thread has ended'

    @property
    def restarts(self) -> int:
        """Return 0: a loop thread is not started again."""
        return 0

    def post(self, request: Request) -> None:
        """Hand a request to the loop; raise MotionError once its thread has ended."""
        if not self._loop.running:
            raise MotionError(self.failure)
        self._loop.post(request)

    def _pump(self) -> None:
        events = self._events
        while self._running:
            if not events:
                time.sleep(_POLL_S)
                continue
            while events:
                self.dispatch.apply(events.popleft())

    def close(self) -> None:
        """Stop the loop and the dispatcher; never raises."""
        self._loop.stop()
        self._running = False
        self._thread.join(2.0)
        while self._events:
            self.dispatch.apply(self._events.popleft())
        self._writer.close()
        self.feed.close()
        sys.setswitchinterval(self._switch_interval)


class _Child:
    """One loop process and this end of its two sockets."""

    def __init__(self, config: LoopConfig, start_timeout_s: float) -> None:
        """
        Start the loop process and wait until its FRI socket is bound.

        :raises EndpointError: the child could not bind or did not start in time
        """
        req_parent, req_child = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        evt_parent, evt_child = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
        fds = (req_child.fileno(), evt_child.fileno())
        # A fresh interpreter (not multiprocessing): nothing of this process is re-imported.
        # A process group of its own: a terminal's Ctrl-C (SIGINT to the foreground group)
        # reaches this process only, which closes the loop in order; the child ends when
        # its request socket closes, also if this process is killed. Not a session of its
        # own: with autogrouped scheduling a new session would be a CPU group of its own,
        # where the loop's nice value no longer counts against anything else.
        self.process = subprocess.Popen(
            [sys.executable, '-m', PROCESS_MODULE, str(fds[0]), str(fds[1])],
            stdin=subprocess.PIPE, pass_fds=fds, process_group=0)
        req_child.close()
        evt_child.close()
        self.requests = req_parent
        self.events = evt_parent
        self.address: tuple[str, int] = ('', 0)
        try:
            self.process.stdin.write(pickle.dumps(config, pickle.HIGHEST_PROTOCOL))
            self.process.stdin.close()
            self.events.settimeout(start_timeout_s)
            kind, value = pickle.loads(self.events.recv(65536))
        except (OSError, EOFError, pickle.UnpicklingError) as err:
            self.stop()
            raise EndpointError(f'the control loop process did not start: {err}') from err
        if kind == 'error':
            self.stop()
            raise EndpointError(value)
        self.address = tuple(value)
        self.events.setblocking(False)

    def send(self, request: Request) -> None:
        """
        Send one request: its pickle after its length (4 bytes, little-endian).

        :raises OSError: the process's end of the socket is closed
        """
        data = pickle.dumps(request, pickle.HIGHEST_PROTOCOL)
        self.requests.sendall(len(data).to_bytes(4, 'little') + data)

    def exit_text(self, timeout_s: float = 2.0) -> str:
        """Wait for the process to end; say how it ended."""
        try:
            code = self.process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return f'the control loop process {self.process.pid} stopped answering'
        if code < 0:
            try:
                how = f'killed by signal {signal.Signals(-code).name}'
            except ValueError:
                how = f'killed by signal {-code}'
        else:
            how = f'exit code {code}'
        return f'the control loop process {self.process.pid} died ({how})'

    def stop(self) -> None:
        """End the process (EOF on its request socket), close the sockets; never raises."""
        try:
            self.requests.shutdown(socket.SHUT_WR)
        except OSError:
            pass
        try:
            self.process.wait(3.0)
        except subprocess.TimeoutExpired:
            self.process.terminate()
            try:
                self.process.wait(2.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.requests.close()
        self.events.close()


class ProcessTransport:
    """
    Run the control loop in a child process (its own interpreter lock); restart it if it dies.

    :param config: the loop's settings
    :param start_timeout_s: how long the loop process may take to start, s
    :param max_restarts: deaths within :data:`RESTART_WINDOW_S` after which the loop
        process is not started again (0: never restart)
    :raises EndpointError: the loop process could not bind or did not start in time
    :raises StateRingError: the state ring cannot be created or opened
    """

    def __init__(self, config: LoopConfig, *, start_timeout_s: float = 20.0,
                 max_restarts: int = 3) -> None:
        """Start the loop process and wait until its FRI socket is bound."""
        if max_restarts < 0:
            raise ValueError(f'max_restarts must not be negative, got {max_restarts}')
        self.dispatch = Dispatch()
        self.feed = StateFeed(config)
        config = self._config = self.feed.config
        self._start_timeout_s = start_timeout_s
        self._max_restarts = max_restarts
        self._lock = threading.Lock()
        self._settings: dict[RequestKind, Request] = {}
        self._deaths: deque[float] = deque()
        self._closing = False
        self._restarts = 0
        self._failure = ''
        try:
            self._child: _Child | None = _Child(config, start_timeout_s)
        except BaseException:
            self.feed.close()
            raise
        self._address = self._child.address
        self._pid = self._child.process.pid
        self._thread = threading.Thread(target=self._pump, name='lwr4_dispatch', daemon=True)
        self._thread.start()

    @property
    def address(self) -> tuple[str, int]:
        """Return the FRI socket's (address, port) in the loop process."""
        return self._address

    @property
    def pid(self) -> int:
        """Return the process id of the (newest) loop process."""
        return self._pid

    @property
    def alive(self) -> bool:
        """Return True while a loop process runs and takes requests."""
        return self._child is not None

    @property
    def failure(self) -> str:
        """Return why no loop process runs ('' while one does)."""
        return self._failure

    @property
    def restarts(self) -> int:
        """Return how often a loop process was started again after one died."""
        return self._restarts

    def post(self, request: Request) -> None:
        """
        Send a request to the loop process.

        :raises MotionError: no loop process runs (the text says how the last one ended)
        """
        with self._lock:
            child = self._child
            if child is None:
                raise MotionError(self._failure)
            try:
                child.send(request)
            except OSError as err:
                raise MotionError(child.exit_text(1.0)) from err
            if request.kind in _SETTINGS:
                self._settings[request.kind] = request._replace(goal_id=0)

    def _pump(self) -> None:
        child = self._child
        while child is not None:
            self._serve(child)
            if self._closing:
                break
            child = self._replace(child)
        self.dispatch.fail_all('the control loop process ended')

    def _serve(self, child: _Child) -> None:
        """Apply the events of ``child`` until it ends or the transport closes."""
        watched = (child.events, child.requests)
        while not self._closing:
            try:
                readable, _, _ = select.select(watched, (), (), 0.2)
            except (OSError, ValueError):
                return
            ended = child.requests in readable or child.process.poll() is not None
            if child.events in readable or ended:
                self._drain(child.events)
            if ended:  # the child never writes: readable means its end closed
                return

    def _drain(self, events: socket.socket) -> None:
        apply = self.dispatch.apply
        while True:
            try:
                data = events.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            apply(pickle.loads(data))

    def _replace(self, dead: _Child) -> _Child | None:
        """Report the death of ``dead``; start a new loop process if allowed."""
        text = dead.exit_text()
        now = time.monotonic()
        deaths = self._deaths
        deaths.append(now)
        while deaths[0] < now - RESTART_WINDOW_S:
            deaths.popleft()
        restart = len(deaths) <= self._max_restarts
        with self._lock:
            self._child = None
            self._failure = text + ('; a new one is starting' if restart else
                                    f'; not started again ({len(deaths)} deaths within '
                                    f'{RESTART_WINDOW_S:g} s, {self._max_restarts} restarts '
                                    'allowed)')
        dead.stop()
        self.feed.forget()  # its newest record described a session that is over
        self.dispatch.fail_all(text)
        self.dispatch.tell(self._failure)
        if not restart:
            return None
        try:
            child = _Child(replace(self._config, port=self._address[1]), self._start_timeout_s)
        except EndpointError as err:
            self._failure = f'{text}; starting a new one failed: {err}'
            self.dispatch.tell(self._failure)
            return None
        with self._lock:
            if self._closing:
                child.stop()
                return None
            try:
                for request in self._settings.values():
                    child.send(request)
            except OSError:
                pass  # it died already: serving it finds out and goes on from there
            self._child, self._pid, self._failure = child, child.process.pid, ''
            self._restarts += 1
        self.dispatch.tell(f'the control loop process {child.process.pid} took over on UDP '
                           f'{child.address[0]}:{child.address[1]} (restart '
                           f'{self._restarts}): a new session, in monitor mode')
        return child

    def close(self) -> None:
        """End the loop process and the dispatcher; never raises."""
        with self._lock:
            self._closing = True
            child, self._child = self._child, None
            self._failure = 'the control loop was closed'
        if child is not None:
            child.stop()
        if self._thread is not threading.current_thread():
            self._thread.join(5.0)
        self.feed.close()
