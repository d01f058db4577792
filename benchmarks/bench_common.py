# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Shared pieces of the benchmarks: the simulator process, the echo floor, CPU and tables.

Latency is what the simulator measures: from its ``sendto`` of a measurement to the arrival
of the answer at its socket (kernel timestamp). The columns ``read med``/``read p99`` show
how much later the simulator process itself got to read datagrams (its own wake-up),
which is not billed to the remote. ``overrun`` and ``krc cost`` are the simulated KRC's own
clock: deadlines it skipped because it sent too late (``loop.overruns``, of ``cycles`` +
``overrun`` deadlines) and the median time from its wake-up to the send
(``loop.cycle_cost_us``; ``krc cpu``, ``loop.cycle_cpu_us``, is the same span in the
simulator's CPU time, without the time a remote of higher priority woken by the send ran
first); a KRC that misses its clock makes every other figure doubtful.
Every benchmark holds the same CPU wake-up limit (``--cpu-wake-latency-us``, the loop's
default) for all its runs, the echo floor included, so each comparison is made on the same
machine settings.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import socket
import struct
import subprocess
import sys
import threading
import time

from lwr4_fri_bridge import SIM_MODULE
from lwr4_fri_bridge.fri import handshake, protocol
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.ring import RingReader
from lwr4_fri_bridge.loop.ring_record import INT_FIELDS, OFFSETS
from lwr4_fri_bridge.realtime import CpuWakeLatency, LoopScheduling


def add_wake_latency_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--cpu-wake-latency-us`` (default: the control loop's own setting)."""
    parser.add_argument('--cpu-wake-latency-us', type=int,
                        default=LoopConfig.cpu_wake_latency_us,
                        help='CPU wake-up limit held for every run, the loop process '
                        'included, us (0: idle CPUs poll; -1: leave the idle states alone)')


def add_loop_scheduling_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--rt-priority`` and ``--nice`` for the loop process (defaults: the loop's own)."""
    parser.add_argument('--rt-priority', type=int, default=LoopConfig.realtime_priority,
                        help='SCHED_FIFO priority of the loop process (0: normal, at --nice)')
    parser.add_argument('--nice', type=int, default=LoopConfig.nice,
                        help='nice value of the loop process when --rt-priority is 0')


def hold_wake_latency(max_us: int) -> CpuWakeLatency:
    """Hold the CPU wake-up limit for the whole benchmark and print what was done."""
    request = CpuWakeLatency(max_us)
    print(f'machine setting for every run: {request.description}')
    return request


#: The simulator stands in for a controller of its own: nice -10 keeps the benchmark's own
#: work (planning LINs, the ROS subscriber) from delaying its measurements, in every run.
SIMULATOR_NICE = -10
#: How the simulator runs beside a loop process on a CPU of its own: on that CPU, this much
#: above the loop's SCHED_FIFO priority (see :func:`place_simulator`).
SIMULATOR_ABOVE_LOOP = 10
_simulator_scheduling: list[str] = ['--nice', str(SIMULATOR_NICE)]


def place_simulator(plan: LoopScheduling) -> str:
    """
    Choose where every later simulator runs, for the loop scheduling ``plan``; describe it.

    Opt-in (``bench_node.py --sim-on-loop-cpu``): with the loop on a CPU of its own at
    SCHED_FIFO (``isolated``) the simulator shares that CPU at a higher SCHED_FIFO priority,
    so that ROS on the other CPUs cannot delay its clock and the loop it wakes does not run
    inside its sendto. Measured on the 2-vCPU VM (msg_docs/simulator.md, Timing): far fewer
    skipped deadlines (0.3-1 % against 3-33 %) and the simulator's own cost as its cycle
    cost, but on a quiet machine the remotes, the bare echo too, missed 10x more answers
    (anything long the simulator does, e.g. a garbage collection, holds their CPU), so it
    is not the default. Otherwise (``shared``) it runs at nice -10 wherever the kernel puts
    it, as by default.
    """
    global _simulator_scheduling
    if plan.loop_cpus and plan.realtime_priority:
        priority = min(99, plan.realtime_priority + SIMULATOR_ABOVE_LOOP)
        _simulator_scheduling = ['--cpus', ','.join(map(str, plan.loop_cpus)),
                                 '--realtime-priority', str(priority)]
        return f'simulator on CPU {",".join(map(str, plan.loop_cpus))} at SCHED_FIFO {priority}'
    _simulator_scheduling = ['--nice', str(SIMULATOR_NICE)]
    return f'simulator on any CPU at nice {SIMULATOR_NICE}'


def start_simulator(port: int, seconds: float, summary: Path, cycle_ms: int = 1,
                    extra: tuple[str, ...] = ()) -> subprocess.Popen:
    """Start the KRC simulator aimed at 127.0.0.1:port for ``seconds`` (see place_simulator)."""
    return subprocess.Popen([
        sys.executable, '-m', SIM_MODULE,
        '--remote', f'127.0.0.1:{port}', '--cycle-ms', str(cycle_ms),
        '--duration-s', str(seconds), '--summary', str(summary),
        *_simulator_scheduling, *extra])


def read_summary(sim: subprocess.Popen, summary: Path) -> dict:
    """Wait for the simulator to end and return its summary."""
    sim.wait(timeout=60)
    return json.loads(summary.read_text())


_MSR = protocol.field_offsets(protocol.MSR_FIELDS)
_CMD = protocol.field_offsets(protocol.CMD_FIELDS)
#: The KRC's command and its FRI offset (14 float32, one after the other).
_KRC_COMMAND = struct.Struct('<14f')
_JOINTS = struct.Struct('<7f')
_INT32 = struct.Struct('<i')


def echo_floor(seconds: float, summary: Path, cycle_ms: int = 1,
               command_mode: bool = False) -> dict:
    """
    Run the bare UDP echo against the simulator: the floor any remote is compared with.

    A minimal stdlib loop that patches the header of one prebuilt command and sends it back.
    With ``command_mode`` it also asks the KRL program for command mode and answers with the
    KRC's own command (``cmdJntPos + cmdJntPosFriOffset``: the arm holds still), asking
    again after each fallback; the simulator's fallbacks are then what a remote as fast as
    this one would suffer (``fallbacks``).
    """
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(('127.0.0.1', 0))
    sim = start_simulator(sock.getsockname()[1], seconds, summary, cycle_ms)
    tx = bytearray(protocol.encode_command(protocol.CommandPacket()))
    rx = bytearray(2048)
    pack_header = protocol.HEADER_STRUCT_LE.pack_into
    krc = _MSR['data.cmdJntPos'][0]
    phase = _MSR['krl.intData'][0] + 4 * (handshake.PHASE_INDEX - 1)
    request = _CMD['krl.intData'][0] + 4 * (handshake.REQUEST_INDEX - 1)
    joints = _CMD['cmd.jntPos'][0]
    fault = handshake.KrlPhase.FAULT
    if command_mode:
        struct.pack_into('<I', tx, _CMD['cmd.cmdFlags'][0], protocol.CMD_JNTPOS)
    seq = 0
    sock.settimeout(0.2)
    cpu = CpuMeter(os.getpid())
    until = time.monotonic() + seconds + 1.0
    while time.monotonic() < until:
        try:
            n, source = sock.recvfrom_into(rx)
        except socket.timeout:
            continue
        if n != protocol.MSR_SIZE:
            continue
        seq = protocol.seq_next(seq)
        pack_header(tx, 0, seq, rx[0] | rx[1] << 8, protocol.CMD_SIZE, protocol.DATAGRAM_ID_CMD)
        if command_mode:
            c = _KRC_COMMAND.unpack_from(rx, krc)
            _JOINTS.pack_into(tx, joints, c[0] + c[7], c[1] + c[8], c[2] + c[9], c[3] + c[10],
                              c[4] + c[11], c[5] + c[12], c[6] + c[13])
            _INT32.pack_into(tx, request, _INT32.unpack_from(rx, phase)[0] != fault)
        sock.sendto(tx, source)
    sock.close()
    result = read_summary(sim, summary)
    result['cpu_percent'] = cpu.percent()
    return result


def fallbacks(summary: dict) -> int:
    """Return how often the simulated KRC fell back to monitor mode by itself (a fault)."""
    return sum(t['phase'] == 'FAULT' for t in summary['transitions'])


class RingTap:
    """
    Collects one number field of every record of a loop's state ring, in a thread.

    :param ring: the ring's name (``LoopClient.state_ring``)
    :param field: an int or float field of :class:`~lwr4_fri_bridge.loop.messages.Snapshot`
    """

    def __init__(self, ring: str, field: str) -> None:
        """Attach and start reading every 50 ms (the ring holds seconds)."""
        self.values: list = []
        self._reader = RingReader(ring)
        self._unpack = struct.Struct('<q' if field in INT_FIELDS else '<d').unpack_from
        self._offset = OFFSETS[field]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.05):
            self._take()

    def _take(self) -> None:
        self.values += [self._unpack(r, self._offset)[0] for r in self._reader.read()]

    def close(self) -> list:
        """Stop, take what is left and return the values (lost records: ``lost``)."""
        self._stop.set()
        self._thread.join()
        self._take()
        self.lost = self._reader.lost
        self._reader.close()
        return self.values


class CpuMeter:
    """CPU use of some processes (user + system) as a percentage of one core."""

    def __init__(self, *pids: int) -> None:
        """Start measuring ``pids`` now."""
        self._pids = pids
        self._start = self._ticks()
        self._t0 = time.monotonic()

    def _ticks(self) -> int:
        total = 0
        for pid in self._pids:
            try:
                fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
            except OSError:
                continue
            total += int(fields[11]) + int(fields[12])
        return total

    def percent(self) -> float:
        """Return the CPU use since the start, % of one core."""
        ticks = self._ticks() - self._start
        return 100.0 * ticks / os.sysconf('SC_CLK_TCK') / (time.monotonic() - self._t0)


def percentiles(values: list[float]) -> dict[str, float]:
    """Return median, p99, p99.9 and max of ``values``."""
    v = sorted(values)
    if not v:
        return {'median': 0.0, 'p99': 0.0, 'p999': 0.0, 'max': 0.0}

    def at(q: float) -> float:
        return v[min(len(v) - 1, int(q * len(v)))]
    return {'median': at(0.5), 'p99': at(0.99), 'p999': at(0.999), 'max': v[-1]}


HEADER = (f'{"run":34s} {"median":>8s} {"p99":>8s} {"p99.9":>8s} {"max":>8s} '
          f'{"missed":>7s} {"cycles":>7s} {"cpu%":>6s} {"read med":>8s} {"read p99":>8s} '
          f'{"overrun":>7s} {"krc cost":>8s} {"krc cpu":>7s} {"fallb":>5s}')


def row(name: str, summary: dict) -> str:
    """
    Format one run: latency (us), misses, CPU, the KRC's read delay, overruns and cost.

    ``fallb``: how often the simulated KRC fell back to monitor mode by itself.
    """
    lat = summary['latency_us']
    loop = summary['loop']
    read = loop['read_delay_us']
    return (f'{name:34s} {lat["median"]:8.1f} {lat["p99"]:8.1f} {lat["p999"]:8.1f} '
            f'{lat["max"]:8.1f} {summary["missed"]:7d} {summary["cycles_sent"]:7d} '
            f'{summary.get("cpu_percent", 0.0):6.1f} {read["median"]:8.1f} {read["p99"]:8.1f} '
            f'{loop["overruns"]:7d} {loop["cycle_cost_us"]["median"]:8.1f} '
            f'{loop["cycle_cpu_us"]["median"]:7.1f} {fallbacks(summary):5d}')


def ratios(name: str, run: dict, floor: dict) -> str:
    """Format run / floor latency ratios at the median, p99 and p99.9."""
    parts = []
    for key in ('median', 'p99', 'p999'):
        base = floor['latency_us'][key] or float('nan')
        parts.append(f'{key} {run["latency_us"][key] / base:.2f}')
    return f'{name} / echo floor: ' + ', '.join(parts)
