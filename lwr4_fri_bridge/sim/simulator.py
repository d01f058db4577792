# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
``lwr4_fri_sim``: a KRC2lr that speaks FRI 1.0 over UDP, for tests and demos.

:class:`RobotSimulator` owns the UDP socket and the timing; everything a cycle decides is
in :class:`~lwr4_fri_bridge.sim.krc.KrcCore` (no sockets). Measurements go out on absolute
deadlines, ``next_ns += period_ns``: the loop sleeps in ``select`` (microsecond timeouts,
waking for every command) until ``spin_us`` before the deadline, then busy-polls the
socket. If a measurement went out so late that the next deadline is less than half a
cycle away, that deadline is skipped (counted as an overrun) rather than squeezing the
remote's answer window or bursting; the grid of deadlines never drifts.

Commands are timed at their arrival: the kernel stamps each datagram as it reaches the
socket (``SO_TIMESTAMPNS``), so the simulator's own wake-up and scheduling delays (a real
KRC is a dedicated controller) do not count against the remote; how late the simulator
read them is kept apart (``read_delay_us`` in the summary).

Command line and fault options: ``msg_docs/simulator.md``; handshake: ``msg_docs/
krl_handshake.md``. Run it as ``lwr4_fri_sim`` or ``python -m lwr4_fri_bridge.sim.simulator``.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import select
import signal
import socket
import struct
import sys
import threading
import time

from lwr4_fri_bridge.fri import protocol
from lwr4_fri_bridge.realtime import raise_priority
from lwr4_fri_bridge.sim.config import DEFAULT_INITIAL_JOINTS_DEG, parse_host_port, SimulatorConfig
from lwr4_fri_bridge.sim.faults import FaultInjector, NetworkEmulator
from lwr4_fri_bridge.sim.krc import KrcCore, SimSnapshot
from lwr4_fri_bridge.sim.report import Histogram, Recording

__all__ = ['RobotSimulator', 'SimSnapshot', 'SimulatorConfig', 'main']

_RX_SIZE = 2048
#: Linux ``SO_TIMESTAMPNS`` (also the control message type): the kernel's arrival time of
#: each datagram, CLOCK_REALTIME, as a ``struct timespec``.
_SO_TIMESTAMPNS = 35
_TIMESPEC = struct.Struct('@qq')
_ANCILLARY_SPACE = socket.CMSG_SPACE(_TIMESPEC.size)
_PROG = 'lwr4_fri_sim'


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
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self._ran = False
        self._t0_ns = 0
        self.cycle_cost = Histogram()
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
        """Ask the loop to finish its cycle, send the CLOSING measurement and end."""
        self._stop.set()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the loop, wait for it and close the socket; never raises."""
        self._stop.set()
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
        t0 = time.perf_counter_ns()
        self._t0_ns = t0
        with self._lock:
            core.start(t0)
        end_ns = None if duration_s is None else t0 + int(duration_s * 1e9)
        next_ns = t0
        encode = protocol.encode_measurement
        perf_ns = time.perf_counter_ns
        while not self._stop.is_set() and (end_ns is None or next_ns < end_ns):
            self._wait_until(next_ns)
            self._drain()  # an answer that arrived in time counts, however late we woke
            now = perf_ns()
            self.wake_lateness.add((now - next_ns) * 1e-9)
            with self._lock:
                packet = core.step(now)
                data = encode(packet)
                sent = perf_ns()
                core.mark_sent(sent)
            network.submit(sent, packet.timestamp, data)
            self._send_due(sent)
            self.cycle_cost.add((perf_ns() - now) * 1e-9)
            if core.closed:
                break
            next_ns += period_ns
            # Leave the remote at least half a cycle to answer: if this send was that late,
            # skip deadlines (keeping the grid, so the schedule never drifts).
            behind = perf_ns() - (next_ns - half_period_ns)
            if behind > 0:
                skipped = behind // period_ns + 1
                next_ns += skipped * period_ns
                self.loop_counters['overruns'] += skipped
        now = perf_ns()
        with self._lock:
            if not core.closed:
                packet = core.close(now)
                data = encode(packet)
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
            if now >= deadline_ns:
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
        realtime_offset_ns = time.time_ns() - perf_ns()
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
            now = _arrival_ns(ancillary, realtime_offset_ns, read_ns)
            self.read_delay.add((read_ns - now) * 1e-9)
            if (source[0], source[1]) == self._remote and injector.drop_command(
                    (now - self._t0_ns) * 1e-9):
                self.loop_counters['dropped_cmd'] += 1
                continue
            with self._lock:
                core.receive(now, view[:n], source)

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
        return self._core.snapshot()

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
                       'wake_lateness_us': self.wake_lateness.summary_us(),
                       'kernel_timestamps': self.kernel_timestamps,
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


# -- command line -------------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        """Print ``lwr4_fri_sim: error: message`` and exit with 2."""
        self.exit(2, f'{self.prog}: error: {message}\n')


def _host_port(text: str) -> tuple[str, int]:
    try:
        return parse_host_port(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _fraction(text: str) -> float:
    value = _finite(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f'{text} is outside 0..1')
    return value


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'{text!r} is not finite')
    return value


def _cycle(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not an integer') from None
    if not 1 <= value <= 100:
        raise argparse.ArgumentTypeError(f'{value} is outside 1..100')
    return value


def build_parser() -> argparse.ArgumentParser:
    """Return the ``lwr4_fri_sim`` argument parser."""
    p = _Parser(prog=_PROG, description='Simulated KUKA KRC2lr speaking FRI 1.0 over UDP '
                '(loopback unless --allow-non-loopback). See msg_docs/simulator.md.')
    p.add_argument('--remote', type=_host_port, default=('127.0.0.1', 49938),
                   metavar='HOST:PORT', help='where measurements go (default 127.0.0.1:49938)')
    p.add_argument('--bind', type=_host_port, default=('127.0.0.1', 0), metavar='HOST:PORT',
                   help="the KRC's own address (default 127.0.0.1:0, a free port)")
    p.add_argument('--cycle-ms', type=_cycle, default=1, metavar='N',
                   help='FRI cycle, integer 1..100 ms (default 1)')
    p.add_argument('--duration-s', type=_finite, default=None, metavar='S',
                   help='stop after S seconds (default: until SIGINT/SIGTERM)')
    p.add_argument('--initial-joints-deg', type=_finite, nargs=7, default=None,
                   metavar='DEG', help='start pose A1 A2 E1 A3 A4 A5 A6, deg (default '
                   + ' '.join(f'{v:g}' for v in DEFAULT_INITIAL_JOINTS_DEG) + ')')
    p.add_argument('--realtime-priority', type=int, default=0, metavar='N',
                   help='SCHED_FIFO priority 1..99 when permitted, 0 for none (default 0: the '
                   'simulator spins before each deadline, and a spinning real-time process '
                   'starves the kernel threads that deliver loopback packets)')
    p.add_argument('--nice', type=int, default=0, metavar='N',
                   help='nice value -20..19 when --realtime-priority is 0 (default 0); the '
                   'benchmarks use -10 so that the planning they do beside the remote does not '
                   'delay the simulated controller')
    p.add_argument('--quality-hold-s', type=_finite, default=0.2, metavar='S',
                   help='quality must stay >= OK this long before friStart (default 0.2)')
    faults = p.add_argument_group('fault injection')
    faults.add_argument('--drop-msr', type=_fraction, default=0.0, metavar='F',
                        help='lose this fraction of measurements')
    faults.add_argument('--drop-cmd', type=_fraction, default=0.0, metavar='F',
                        help='lose this fraction of commands (answers)')
    faults.add_argument('--delay-ms', type=_finite, default=0.0, metavar='D',
                        help='delay every measurement by D ms')
    faults.add_argument('--jitter-ms', type=_finite, default=0.0, metavar='J',
                        help='add uniform +-J ms to that delay')
    faults.add_argument('--duplicate', type=_fraction, default=0.0, metavar='F',
                        help='deliver this fraction of measurements twice')
    faults.add_argument('--reorder', type=_fraction, default=0.0, metavar='F',
                        help='deliver this fraction of measurements after the next one')
    faults.add_argument('--faults-from', type=_finite, default=0.0, metavar='S',
                        help='network faults start at S seconds (default 0)')
    faults.add_argument('--faults-until', type=_finite, default=None, metavar='S',
                        help='network faults end at S seconds (default: never)')
    faults.add_argument('--monitor-at', type=_finite, default=None, metavar='S',
                        help='force a fallback to monitor mode at S seconds')
    faults.add_argument('--drives-off-at', type=_finite, default=None, metavar='S',
                        help='switch the drives off at S seconds')
    faults.add_argument('--drives-on-at', type=_finite, default=None, metavar='S',
                        help='switch the drives on again at S seconds')
    faults.add_argument('--seed', type=int, default=0, metavar='N',
                        help='seed of the random faults (default 0)')
    out = p.add_argument_group('output')
    out.add_argument('--record', default=None, metavar='PATH',
                     help='at exit, write every command and cycle to this .npz')
    out.add_argument('--summary', default=None, metavar='PATH',
                     help='at exit, write the JSON summary here')
    p.add_argument('--allow-non-loopback', action='store_true',
                   help='allow --remote/--bind outside 127.0.0.0/8')
    return p


def config_from_args(args: argparse.Namespace) -> SimulatorConfig:
    """
    Build the configuration from parsed arguments.

    :param args: the result of :func:`build_parser` ``.parse_args``
    :raises ValueError: an option is out of range
    """
    return SimulatorConfig(
        remote=args.remote, bind=args.bind, cycle_ms=args.cycle_ms, duration_s=args.duration_s,
        initial_joints_deg=(tuple(args.initial_joints_deg) if args.initial_joints_deg
                            else DEFAULT_INITIAL_JOINTS_DEG),
        quality_hold_s=args.quality_hold_s, drop_msr=args.drop_msr, drop_cmd=args.drop_cmd,
        delay_ms=args.delay_ms, jitter_ms=args.jitter_ms, duplicate=args.duplicate,
        reorder=args.reorder, monitor_at_s=args.monitor_at, drives_off_at_s=args.drives_off_at,
        drives_on_at_s=args.drives_on_at, faults_from_s=args.faults_from,
        faults_until_s=args.faults_until, seed=args.seed, record_path=args.record,
        summary_path=args.summary, allow_non_loopback=args.allow_non_loopback)


def main(argv: list[str] | None = None) -> int:
    """
    Run ``lwr4_fri_sim``; return the exit code (0 ok, 1 runtime failure, 2 bad arguments).

    :param argv: arguments without the program name (default ``sys.argv[1:]``)
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = config_from_args(args)
    except ValueError as err:
        parser.error(str(err))
    try:
        sim = RobotSimulator(config)
    except OSError as err:
        print(f'{_PROG}: error: cannot bind {args.bind[0]}:{args.bind[1]}: '
              f'{err.strerror or err}', file=sys.stderr)
        return 1
    host, port = sim.address
    if not 0 <= args.realtime_priority <= 99:
        parser.error(f'--realtime-priority {args.realtime_priority} is outside 0..99')
    if not -20 <= args.nice <= 19:
        parser.error(f'--nice {args.nice} is outside -20..19')
    print(f'{_PROG}: KRC at {host}:{port} -> remote {config.remote[0]}:{config.remote[1]}, '
          f'cycle {config.cycle_ms} ms, {raise_priority(args.realtime_priority, args.nice)}',
          file=sys.stderr, flush=True)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: sim.request_stop())
    # Everything allocated so far lives for the whole run: keep the collector off it.
    gc.collect()
    gc.freeze()
    try:
        summary = sim.run()
    except Exception as err:  # noqa: B902 - report any failure as one line
        print(f'{_PROG}: error: {err}', file=sys.stderr)
        sim.stop()
        return 1
    sim.stop()
    try:
        sim.write_outputs()
    except OSError as err:
        print(f'{_PROG}: error: cannot write the outputs: {err}', file=sys.stderr)
        return 1
    lat = summary['latency_us']
    print(f"{_PROG}: {summary['cycles_sent']} cycles, {summary['answered']} answered, "
          f"{summary['missed']} missed, latency median {lat['median']:.0f} us "
          f"p99 {lat['p99']:.0f} us, {summary['sessions']} command sessions",
          file=sys.stderr, flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
