# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The control loop in a process of its own (``python -m lwr4_fri_bridge.loop.process``).

Started by :class:`~lwr4_fri_bridge.loop.transport.ProcessTransport` with two inherited Unix
sockets (their file descriptors are the arguments) and the pickled :class:`LoopConfig` on
standard input. Every cycle's snapshot goes into the state ring named by
``LoopConfig.state_ring`` (:class:`~lwr4_fri_bridge.loop.ring.RingWriter`: no lock, no
wait, nothing pickled); the event socket carries only the first event, ``('ready',
address)`` or ``('error', text)``, and the goal updates, which are kept and sent as soon as
there is room. The process ends when the request socket closes (its parent is gone) or on
a SHUTDOWN request. It ignores SIGINT: a Ctrl-C in a terminal reaches the whole process
group, and the parent, not the signal, ends the loop (after stopping the arm), so the
child neither dies first nor prints a traceback. (The transport starts it in a process
group of its own, so a terminal's Ctrl-C does not even reach it, also not while it is
still importing.)
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace
import os
import pickle
import signal
import socket
import sys
import threading

from lwr4_fri_bridge.errors import BridgeError
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.control import ControlLoop
from lwr4_fri_bridge.loop.messages import Request, RequestKind, Snapshot
from lwr4_fri_bridge.loop.ring import RingWriter
from lwr4_fri_bridge.realtime import CpuWakeLatency, freeze_heap, pin_to_cpus, raise_priority


def run_child(config: LoopConfig, requests: socket.socket, events: socket.socket) -> None:
    """
    Run the loop in this process: requests in, events out (never blocking the cycle).

    :param config: the loop's settings
    :param requests: stream socket with pickled :class:`Request` objects, each after its
        length (4 bytes, little-endian)
    :param events: DGRAM socket for the pickled goal updates (made non-blocking)
    """
    backlog: deque[bytes] = deque()
    dumps = pickle.dumps
    try:
        writer = RingWriter(config.state_ring)
    except BridgeError as err:
        events.send(pickle.dumps(('error', str(err))))
        return
    write = writer.write

    def outlet(event: object) -> None:
        if type(event) is Snapshot:
            write(event)
            return
        data = dumps(event, pickle.HIGHEST_PROTOCOL)
        if backlog:
            _flush(events, backlog)
            if backlog:  # keep goal updates in order behind the ones still waiting
                backlog.append(data)
                return
        try:
            events.send(data)
        except BlockingIOError:
            backlog.append(data)   # goal updates must arrive
        except OSError:
            pass

    events.setblocking(False)
    try:
        loop = ControlLoop(config, outlet)
    except BridgeError as err:
        events.setblocking(True)
        events.send(pickle.dumps(('error', str(err))))
        writer.close()
        return
    events.setblocking(True)
    events.send(pickle.dumps(('ready', loop.address)))
    events.setblocking(False)

    def read_requests() -> None:
        reader = requests.makefile('rb')
        while True:
            try:
                header = reader.read(4)
                data = reader.read(int.from_bytes(header, 'little')) if len(header) == 4 else b''
            except OSError:
                data = b''
            if not data:
                loop.post(Request(RequestKind.SHUTDOWN, 0))
                return
            loop.post(pickle.loads(data))

    threading.Thread(target=read_requests, name='lwr4_requests', daemon=True).start()
    loop.warm_up()
    freeze_heap()
    loop.run()
    loop.stop()
    writer.close()


def _flush(sock: socket.socket, backlog: deque[bytes]) -> None:
    while backlog:
        try:
            sock.send(backlog[0])
        except BlockingIOError:
            return
        backlog.popleft()


def main(argv: list[str] | None = None) -> None:
    """Entry point: ``python -m lwr4_fri_bridge.loop.process REQ_FD EVENT_FD``, config on stdin."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent ends the loop (module doc)
    # In a process group of its own (not the terminal's foreground one), writing to a
    # terminal with ``stty tostop`` would stop the process: SIGTTOU is ignored.
    signal.signal(signal.SIGTTOU, signal.SIG_IGN)
    args = sys.argv[1:] if argv is None else argv
    requests = socket.socket(fileno=int(args[0]))
    events = socket.socket(fileno=int(args[1]))
    config = replace(pickle.load(sys.stdin.buffer), manage_gc=True)
    # Unpickling a long LIN in the request thread must not hold the interpreter lock for
    # the default 5 ms: hand it to the loop thread within 0.1 ms.
    sys.setswitchinterval(1e-4)
    wake = CpuWakeLatency(config.cpu_wake_latency_us)  # held until the process ends
    where = pin_to_cpus(config.cpu_affinity)
    print(f'lwr4_fri_bridge loop process {os.getpid()}: {where}, '
          f'{raise_priority(config.realtime_priority, config.nice)}; {wake.description}',
          file=sys.stderr, flush=True)
    try:
        run_child(config, requests, events)
    finally:
        wake.close()


if __name__ == '__main__':
    main()
