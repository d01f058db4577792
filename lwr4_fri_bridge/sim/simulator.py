# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
``lwr4_fri_sim``: a KRC2lr that speaks FRI 1.0 over UDP, for tests and demos.

:class:`RobotSimulator` owns the UDP socket and the timing; everything a cycle decides is
in :class:`~lwr4_fri_bridge.sim.krc.KrcCore` (no sockets). Measurements go out on absolute
deadlines, ``next_ns += period_ns``: the loop sleeps in ``select`` (microsecond timeouts
with a 1 us timer slack, waking for every command) until ``spin_us`` before the deadline,
then busy-polls the socket. If a measurement went out so late that the next deadline is
less than half a cycle away, that deadline is skipped (counted as an overrun) rather than
squeezing the remote's answer window or bursting; the grid of deadlines never drifts. When
an answer arrives in time, the costly part of the next cycle is computed then
(:meth:`~lwr4_fri_bridge.sim.krc.KrcCore.prepare`), so that at the deadline little is left
between the wake-up and the send.

Commands are timed at their arrival: the kernel stamps each datagram as it reaches the
socket (``SO_TIMESTAMPNS``), so the simulator's own wake-up and scheduling delays (a real
KRC is a dedicated controller) do not count against the remote; how late the simulator
read them is kept apart (``read_delay_us`` in the summary).

Command line and fault options: ``msg_docs/simulator.md``; handshake: ``msg_docs/
krl_handshake.md``. The command line is :mod:`lwr4_fri_bridge.sim.cli` (``lwr4_fri_sim``,
``python -m lwr4_fri_bridge.sim``).
"""

from __future__ import annotations

import ctypes
import json
import select
import socket
import struct
import threading
import time

from lwr4_fri_bridge.fri import protocol
from lwr4_fri_bridge.sim.config import SimulatorConfig
from lwr4_fri_bridge.sim.faults import FaultInjector, NetworkEmulator
from lwr4_fri_bridge.sim.krc import CommandStatus, KrcCore, SimSnapshot
from lwr4_fri_bridge.sim.report import Histogram, Recording

__all__ = ['RobotSimulator', 'SimSnapshot', 'SimulatorConfig']

_RX_SIZE = 2048
#: Linux ``SO_TIMESTAMPNS`` (also the control message type): the kernel's arrival time of
#: each datagram, CLOCK_REALTIME, as a ``struct timespec``.
_SO_TIMESTAMPNS = 35
_TIMESPEC = struct.Struct('@qq')
_ANCILLARY_SPACE = socket.CMSG_SPACE(_TIMESPEC.size)
#: Linux ``prctl`` options, and the timer slack the simulator's thread asks for, ns.
_PR_SET_TIMERSLACK = 29
_PR_GET_TIMERSLACK = 30
_TIMER_SLACK_NS = 1000


class RobotSimulator:
    """
    The simulated KRC on a UDP socket; runs once, in a background thread or the caller's.

    :param config: the options (see :class:`SimulatorConfig`)
    :raises OSError: the socket cannot be bound
    """

    def __init__(self, config: SimulatorConfig) -> None:
        """Bind the KRC's socket (nothing is sent before :meth:`start` or :meth:`run`)."""
        self.config = config
        self._remote = config.remote_address()
        self._core = KrcCore(config, record=config.record or config.record_path is not None)
        self._injector = FaultInjector(config.faults)
        self._network = NetworkEmulator(self._injector)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(config.bind_address())
            sock.setblocking(False)
        except OSError:
            sock.close()
            raise
        self._sock = sock
        self.kernel_timestamps = _enable_timestamps(sock)
        self._rx = bytearray(_RX_SIZE)
        self._rx_buffers = [self._rx]
        self._rx_view = memoryview(self._rx)
        self._writer = protocol.MeasurementWriter()
        self._lock = threading.Lock()
        # A plain flag, not an Event: request_stop() runs in signal handlers, which must
        # not take a lock (a second signal inside Event.set() would wait on it forever).
        self._stop_requested = False
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self._ran = False
        self._t0_ns = 0
        #: The timer slack of the loop's thread once it runs, ns (0: not set).
        self.timer_slack_ns = 0
        #: Wake-up to send, wall clock (with any time a remote woken by the send ran first).
        self.cycle_cost = Histogram()
        #: The same span in this thread's CPU time: what the cycle's work itself costs.
        self.cycle_cpu = Histogram()
        self.wake_lateness = Histogram()
        self.read_delay = Histogram()
        self.loop_counters = {'overruns': 0, 'dropped_cmd': 0, 'send_errors': 0,
                              'receive_errors': 0}
        self.error: BaseException | None = None

    @property
    def address(self) -> tuple[str, int]:
        """Return the KRC's bound (address, port): the source of every measurement."""
        return self._sock.getsockname()

    # -- running ---------------------------------------------------------------------
    def start(self) -> None:
        """Run in a background thread until :meth:`stop` or ``duration_s``."""
        self._claim()
        self._thread = threading.Thread(target=self._run_guarded, name='lwr4_fri_sim',
                                        daemon=True)
        self._thread.start()

    def run(self) -> dict:
        """
        Run in the calling thread until :meth:`request_stop`, ``duration_s`` or a close.

        :return: the summary
        """
        self._claim()
        self._run_guarded()
        if self.error is not None:
            raise self.error
        return self.summary()

    def run_for(self, seconds: float) -> dict:
        """
        Run in the calling thread for ``seconds`` (or until stopped, if earlier).

        :param seconds: how long, s
        :return: the summary
        """
        if not seconds > 0.0:
            raise ValueError(f'run_for needs a positive time, got {seconds}')
        self._claim()
        self._run_guarded(seconds)
        if self.error is not None:
            raise self.error
        return self.summary()

    def request_stop(self) -> None:
        """
        Ask the loop to finish its cycle, send the CLOSING measurement and end.

        Only sets a flag that the loop reads while it waits and once per cycle (no lock, no
        I/O), so it is safe in a signal handler, even one that interrupts itself.
        """
        self._stop_requested = True

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the loop, wait for it and close the socket; never raises."""
        self._stop_requested = True
        if self._thread is not None:
            self._thread.join(timeout_s)
        try:
            self._sock.close()
        except OSError:
            pass

    def wait(self, timeout_s: float | None = None) -> bool:
        """
        Wait until the loop has ended (``duration_s``, a close request or :meth:`stop`).

        :param timeout_s: how long to wait, s (None: forever)
        :return: True if it ended
        """
        return self._done.wait(timeout_s)

    def __enter__(self) -> RobotSimulator:
        """Start in the background."""
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        """Stop and close."""
        self.stop()

    def _claim(self) -> None:
        if self._ran:
            raise RuntimeError('a RobotSimulator runs only once; create a new one')
        self._ran = True

    def _run_guarded(self, seconds: float | None = None) -> None:
        try:
            self._loop(seconds if seconds is not None else self.config.duration_s)
        except BaseException as err:  # noqa: B902 - reported to the owner, not swallowed
            self.error = err
        finally:
            self._done.set()

    def _loop(self, duration_s: float | None) -> None:
        core, network = self._core, self._network
        period_ns = self.config.cycle_ms * 1_000_000
        half_period_ns = period_ns // 2
        self.timer_slack_ns = _set_timer_slack(_TIMER_SLACK_NS)
        t0 = time.perf_counter_ns()
        self._t0_ns = t0
        with self._lock:
            core.start(t0)
        end_ns = None if duration_s is None else t0 + int(duration_s * 1e9)
        next_ns = t0
        write = self._writer.write  # one reused buffer, changed fields only
        direct = network.transparent  # no network faults: send at once, no queue, no copy
        sock, remote = self._sock, self._remote
        perf_ns, cpu_ns = time.perf_counter_ns, time.thread_time_ns
        while not self._stop_requested and (end_ns is None or next_ns < end_ns):
            self._wait_until(next_ns)
            self._drain()  # an answer that arrived in time counts, however late we woke
            now, cpu = perf_ns(), cpu_ns()
            with self._lock:
                packet = core.step(now)
                data = write(packet)
                sent = perf_ns()
                core.mark_sent(sent)
            if direct:
                try:
                    sock.sendto(data, remote)
                except OSError:
                    self.loop_counters['send_errors'] += 1
            else:
                network.submit(sent, packet.timestamp, bytes(data))
                self._send_due(sent)
            # The cost is the wake-up to the send; the bookkeeping comes after it.
            self.cycle_cost.add((perf_ns() - now) * 1e-9)
            self.cycle_cpu.add((cpu_ns() - cpu) * 1e-9)
            self.wake_lateness.add((now - next_ns) * 1e-9)
            if core.closed:
                break
            next_ns += period_ns
            # Leave the remote at least half a cycle to answer: if this measurement went out
            # that late, skip deadlines (keeping the grid, so the schedule never drifts). It
            # is judged by its send time: a remote of higher priority that the send woke and
            # that ran before this process got the CPU back did not make the send late.
            behind = sent - (next_ns - half_period_ns)
            if behind > 0:
                skipped = behind // period_ns + 1
                next_ns += skipped * period_ns
                self.loop_counters['overruns'] += skipped
        now = perf_ns()
        with self._lock:
            if not core.closed:
                packet = core.close(now)
                data = protocol.encode_measurement(packet)
            else:
                data = None
        for datagram in network.flush():
            self._sendto(datagram)
        if data is not None:
            self._sendto(data)

    def _wait_until(self, deadline_ns: int) -> None:
        """Handle commands and delayed sends until the deadline (sleep, then spin)."""
        spin_ns = self.config.spin_us * 1000
        sock, network = self._sock, self._network
        perf_ns = time.perf_counter_ns
        while True:
            now = perf_ns()
            due = network.next_due_ns()
            if due is not None and due <= now:
                self._send_due(now)
                due = network.next_due_ns()
            if now >= deadline_ns or self._stop_requested:
                return
            wake = deadline_ns if due is None or due > deadline_ns else due
            remaining = wake - now
            if remaining > spin_ns:
                try:
                    readable, _, _ = select.select((sock,), (), (), (remaining - spin_ns) * 1e-9)
                except (OSError, ValueError):
                    return  # the socket was closed by stop()
                if readable:
                    self._drain()
            else:
                self._drain()

    def _drain(self) -> None:
        """Read every datagram waiting on the socket; each is timed at its arrival."""
        sock, core, buffers, view = self._sock, self._core, self._rx_buffers, self._rx_view
        injector = self._injector
        perf_ns = time.perf_counter_ns
        realtime_offset_ns = None  # taken at the first datagram (the spin mostly finds none)
        while True:
            try:
                n, ancillary, _, source = sock.recvmsg_into(buffers, _ANCILLARY_SPACE)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                # E.g. ICMP port unreachable while the remote is not listening yet.
                self.loop_counters['receive_errors'] += 1
                return
            read_ns = perf_ns()
            if realtime_offset_ns is None:
                realtime_offset_ns = time.time_ns() - read_ns
            now = _arrival_ns(ancillary, realtime_offset_ns, read_ns)
            self.read_delay.add((read_ns - now) * 1e-9)
            if (source[0], source[1]) == self._remote and injector.drop_command(
                    (now - self._t0_ns) * 1e-9):
                self.loop_counters['dropped_cmd'] += 1
                continue
            with self._lock:
                if core.receive(now, view[:n], source) is CommandStatus.IN_TIME:
                    # The measurement it answers has gone out: its buffer is free again.
                    core.prepare(self._writer)

    def _send_due(self, now_ns: int) -> None:
        for datagram in self._network.pop_due(now_ns):
            self._sendto(datagram)

    def _sendto(self, datagram: bytes) -> None:
        try:
            self._sock.sendto(datagram, self._remote)
        except OSError:
            self.loop_counters['send_errors'] += 1

    # -- results ---------------------------------------------------------------------
    def snapshot(self) -> SimSnapshot | None:
        """Return the KRC's state after the last cycle (thread-safe; None before it)."""
        with self._lock:
            return self._core.snapshot()

    def apply_load(self, joint_torque: tuple[float, ...] | None = None,
                   wrench: tuple[float, ...] | None = None) -> None:
        """
        Set the constant external load from now on (thread-safe); None keeps that part.

        :param joint_torque: seven joint torques, Nm (FRI order)
        :param wrench: Fx, Fy, Fz, Tx, Ty, Tz at the flange, base frame, N and Nm
        :raises ValueError: wrong length or not finite
        """
        with self._lock:
            self._core.apply_load(joint_torque, wrench)

    @property
    def frm_data(self) -> tuple[tuple[int, ...], tuple[float, ...], int]:
        """Return the newest ``$FRI_FRM_INT``, ``$FRI_FRM_REA`` and ``$FRI_FRM_BOOL``."""
        with self._lock:
            return self._core.frm_data

    def summary(self) -> dict:
        """Return the ``--summary`` JSON content so far as a dict; thread-safe."""
        with self._lock:
            out = self._core.summary()
        network = self._network
        out['faults'] = {'measurements_dropped': network.dropped,
                         'measurements_duplicated': network.duplicated,
                         'measurements_reordered': network.reordered,
                         'measurements_delayed': network.delayed,
                         'commands_dropped': self.loop_counters['dropped_cmd']}
        out['loop'] = {'overruns': self.loop_counters['overruns'],
                       'send_errors': self.loop_counters['send_errors'],
                       'receive_errors': self.loop_counters['receive_errors'],
                       'cycle_cost_us': self.cycle_cost.summary_us(),
                       'cycle_cpu_us': self.cycle_cpu.summary_us(),
                       'wake_lateness_us': self.wake_lateness.summary_us(),
                       'kernel_timestamps': self.kernel_timestamps,
                       'timer_slack_ns': self.timer_slack_ns,
                       'read_delay_us': self.read_delay.summary_us()}
        return out

    def recording(self) -> Recording | None:
        """Return the record (None unless ``record`` or ``record_path`` is set)."""
        with self._lock:
            return self._core.recording()

    def write_outputs(self) -> None:
        """Write ``summary_path`` and ``record_path`` if configured."""
        if self.config.summary_path:
            with open(self.config.summary_path, 'w', encoding='utf-8') as f:
                json.dump(self.summary(), f, indent=1)
                f.write('\n')
        if self.config.record_path:
            recording = self.recording()
            if recording is not None:
                recording.save(self.config.record_path)


def _set_timer_slack(slack_ns: int) -> int:
    """
    Let this thread's timed waits end within ``slack_ns`` of their time (Linux ``prctl``).

    A normal thread's ``select`` timeout may end up to 50 us late (the kernel's default
    timer slack, which lets it batch wake-ups); the simulated KRC waits for its deadlines.

    :return: the slack now in force, ns (0 where it cannot be set or read)
    """
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(slack_ns), 0, 0, 0) != 0:
            return 0
        return max(0, int(libc.prctl(_PR_GET_TIMERSLACK, 0, 0, 0, 0)))
    except (AttributeError, OSError):
        return 0


def _enable_timestamps(sock: socket.socket) -> bool:
    """Ask the kernel to stamp every received datagram; return False where it cannot."""
    try:
        sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
    except OSError:
        return False
    return True


def _arrival_ns(ancillary: list[tuple[int, int, bytes]], realtime_offset_ns: int,
                read_ns: int) -> int:
    """
    Return when a datagram reached the socket, on the ``perf_counter_ns`` clock.

    :param ancillary: the control messages from ``recvmsg_into``
    :param realtime_offset_ns: CLOCK_REALTIME minus ``perf_counter_ns`` (CLOCK_MONOTONIC)
    :param read_ns: when it was read; also the answer without a kernel timestamp
    """
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and \
                len(data) >= _TIMESPEC.size:
            sec, nsec = _TIMESPEC.unpack_from(data)
            return min(read_ns, sec * 1_000_000_000 + nsec - realtime_offset_ns)
    return read_ns


if __name__ == '__main__':
    # The spelling from before the command line had a module of its own (some tests and
    # the ROS demo still start it so); prefer ``python -m lwr4_fri_bridge.sim``.
    from lwr4_fri_bridge.sim.cli import main
    raise SystemExit(main())
