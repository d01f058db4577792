# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
How requests reach a running control loop and its events come back: the two transports.

* :class:`ThreadTransport` runs the :class:`~lwr4_fri_bridge.loop.control.ControlLoop` in a
  thread of this process;
* :class:`ProcessTransport` runs it in a child process of its own
  (``python -m`` :data:`PROCESS_MODULE`), so that the interpreter lock of this process (ROS
  callbacks, publishing at 1 kHz) never delays an answer to the KRC. Events come back over
  a non-blocking Unix datagram socket: the loop drops a snapshot rather than wait, and keeps
  goal updates until they are sent.

Both hand every event to a :class:`Dispatch` in a dispatcher thread of this process: it
keeps the latest snapshot, calls the listeners in order and updates the goal handles.
"""

from __future__ import annotations

from collections import deque
import os
import pickle
import socket
import subprocess
import sys
import threading
import time
from typing import Callable, Protocol

from lwr4_fri_bridge.errors import EndpointError, MotionError
from lwr4_fri_bridge.loop import process
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.control import ControlLoop
from lwr4_fri_bridge.loop.handles import MotionHandle
from lwr4_fri_bridge.loop.messages import GoalStatus, GoalUpdate, Request, Snapshot

Listener = Callable[[Snapshot], None]

#: The module the loop process runs (``python -m``); taken from the import, so a move of
#: that module breaks here at import time rather than when a process fails to start.
PROCESS_MODULE = process.__name__
#: How long the thread transport's dispatcher sleeps when no event is waiting, s.
_POLL_S = 0.0005
#: Interpreter switch interval while a loop thread runs, s (CPython's default is 5 ms).
THREAD_SWITCH_INTERVAL_S = 1e-4


class Dispatch:
    """Shared event handling of both transports: handles, latest snapshot, listeners."""

    def __init__(self) -> None:
        """Start with no snapshot, no handle and no listener."""
        self.latest: Snapshot | None = None
        self.handles: dict[int, MotionHandle] = {}
        self.listeners: list[Listener] = []

    def apply(self, event: object) -> None:
        """Take one event of the loop: a :class:`Snapshot` or a :class:`GoalUpdate`."""
        if type(event) is Snapshot:
            self.latest = event
            for listener in self.listeners:
                listener(event)
        elif type(event) is GoalUpdate:
            handle = self.handles.get(event.goal_id)
            if handle is not None:
                handle.update(event.status, event.reason)
                if handle.done:
                    del self.handles[event.goal_id]

    def fail_all(self, reason: str) -> None:
        """Fail every goal still open (the loop is gone)."""
        for handle in list(self.handles.values()):
            handle.update(GoalStatus.FAILED, reason)


class Transport(Protocol):
    """What :class:`~lwr4_fri_bridge.loop.client.LoopClient` needs of a transport."""

    dispatch: Dispatch

    @property
    def address(self) -> tuple[str, int]:
        """Return the FRI socket's (address, port)."""

    @property
    def pid(self) -> int:
        """Return the process id the loop runs in."""

    def post(self, request: Request) -> None:
        """Hand a request to the loop."""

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
        self._switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch_interval, THREAD_SWITCH_INTERVAL_S))
        self.dispatch = Dispatch()
        self._events: deque[object] = deque()
        self._loop = ControlLoop(config, self._events.append)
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

    def post(self, request: Request) -> None:
        """Hand a request to the loop."""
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
        sys.setswitchinterval(self._switch_interval)


class ProcessTransport:
    """Run the control loop in a child process (its own interpreter lock)."""

    def __init__(self, config: LoopConfig, *, start_timeout_s: float = 20.0) -> None:
        """
        Start the loop process and wait until its FRI socket is bound.

        :raises EndpointError: the child could not bind or did not start in time
        """
        self.dispatch = Dispatch()
        self._thread: threading.Thread | None = None
        req_parent, req_child = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        evt_parent, evt_child = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
        evt_parent.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        fds = (req_child.fileno(), evt_child.fileno())
        # A fresh interpreter (not multiprocessing): nothing of this process is re-imported.
        # A process group of its own: a terminal's Ctrl-C (SIGINT to the foreground group)
        # reaches this process only, which closes the loop in order; the child ends when
        # its request socket closes, also if this process is killed. Not a session of its
        # own: with autogrouped scheduling a new session would be a CPU group of its own,
        # where the loop's nice value no longer counts against anything else.
        self._process = subprocess.Popen(
            [sys.executable, '-m', PROCESS_MODULE, str(fds[0]), str(fds[1])],
            stdin=subprocess.PIPE, pass_fds=fds, process_group=0)
        self._process.stdin.write(pickle.dumps(config, pickle.HIGHEST_PROTOCOL))
        self._process.stdin.close()
        req_child.close()
        evt_child.close()
        self._requests = req_parent
        self._events = evt_parent
        self._events.settimeout(start_timeout_s)
        try:
            kind, value = pickle.loads(self._events.recv(65536))
        except (OSError, EOFError, pickle.UnpicklingError) as err:
            self.close()
            raise EndpointError(f'the control loop process did not start: {err}') from err
        if kind == 'error':
            self.close()
            raise EndpointError(value)
        self._address = tuple(value)
        self._events.settimeout(0.2)
        self._running = True
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._pump, name='lwr4_dispatch', daemon=True)
        self._thread.start()

    @property
    def address(self) -> tuple[str, int]:
        """Return the FRI socket's (address, port) in the loop process."""
        return self._address

    @property
    def pid(self) -> int:
        """Return the process id of the loop process."""
        return self._process.pid

    def post(self, request: Request) -> None:
        """Send a request to the loop process."""
        data = pickle.dumps(request, pickle.HIGHEST_PROTOCOL)
        with self._lock:
            try:
                self._requests.sendall(len(data).to_bytes(4, 'little') + data)
            except OSError as err:
                raise MotionError(f'the control loop process is gone: {err}') from err

    def _pump(self) -> None:
        while self._running:
            try:
                data = self._events.recv(65536)
            except socket.timeout:
                if self._process.poll() is not None:
                    break
                continue
            except OSError:
                break
            self.dispatch.apply(pickle.loads(data))
        self.dispatch.fail_all('the control loop process ended')

    def close(self) -> None:
        """End the loop process and the dispatcher; never raises."""
        self._running = False
        try:
            self._requests.close()
        except OSError:
            pass
        try:
            self._process.wait(3.0)
        except subprocess.TimeoutExpired:
            self._process.terminate()
            self._process.wait(2.0)
        if self._thread is not None:
            self._thread.join(2.0)
        self._events.close()
