# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
lwr4_record at 1 kHz: its CPU, and every cycle counted back from the bag.

This process plays the loop: it writes one snapshot per millisecond into a state ring for
``--seconds`` (``RingWriter.write``, as the loop process will) while ``lwr4_record --ring``
records it in a child process. Then the bag is read back with rosbags and every message of
every per-cycle topic is counted.

Printed: cycles written, cycles and messages per topic in the bag, cycles lost, the
recorder's CPU (% of one core, user + system), the bag's size and write rate, and the
writer's cost per record against today's pickle + send, both timed once per ms as in the
loop. The loop's CPU wake-up limit is held throughout. ROS discovery stays on this host
(LOCALHOST, a private domain).

Usage: ``python benchmarks/bench_record.py --seconds 60 [--compress]``
"""

from __future__ import annotations

import argparse
from collections import Counter
import os
from pathlib import Path
import pickle
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time

from bench_cdr import make_snapshot, NAMES
from bench_common import add_wake_latency_option, CpuMeter, hold_wake_latency, percentiles
from lwr4_fri_bridge.loop.ring import RingWriter, StateRing
from lwr4_fri_bridge.ros.cycle_topics import ring_metadata
from rosbags.rosbag2 import Reader

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 100)))


def write_for(writer: RingWriter, seconds: float) -> tuple[int, dict, dict]:
    """
    Write one snapshot per ms for ``seconds``; return the count and two cost figures (us).

    Each cycle also does today's hand-off (pickle and send on a Unix datagram socket); the
    two take turns going first after the sleep, and only the one that went first, with the
    caches as cold as in the loop, is timed: (records, ring write, pickle + send).
    """
    count = int(seconds * 1000)
    ring_ns, pickle_ns = [], []
    outlet, drain = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    outlet.setblocking(False)
    clock = time.perf_counter_ns
    start = time.perf_counter()
    for i in range(count):
        delay = start + i * 1e-3 - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        snap = make_snapshot(i)
        t0 = clock()
        if i % 2:
            writer.write(snap)
            ring_ns.append(clock() - t0)
            outlet.send(pickle.dumps(snap, pickle.HIGHEST_PROTOCOL))
        else:
            outlet.send(pickle.dumps(snap, pickle.HIGHEST_PROTOCOL))
            pickle_ns.append(clock() - t0)
            writer.write(snap)
        drain.recv(65536)
    outlet.close()
    drain.close()
    return count, percentiles([t * 1e-3 for t in ring_ns]), percentiles(
        [t * 1e-3 for t in pickle_ns])


def main() -> None:
    """Record a synthetic 1 kHz ring and count the bag back."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--compress', action='store_true', help='zstd MCAP chunks')
    add_wake_latency_option(parser)
    args = parser.parse_args()
    metadata = ring_metadata('/lwr4_fri_bridge', NAMES, 'lwr_base_link')
    with (hold_wake_latency(args.cpu_wake_latency_us), tempfile.TemporaryDirectory() as tmp,
          StateRing(metadata=metadata) as ring):
        bag = Path(tmp) / 'bag'
        writer = RingWriter(ring.name)
        command = [sys.executable, '-m', 'lwr4_fri_bridge.ros.recorder', '-o', str(bag),
                   '--ring', ring.name] + (['--compress'] if args.compress else [])
        recorder = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
        print(recorder.stdout.readline().strip(), flush=True)
        cpu = CpuMeter(recorder.pid)
        written, ring_us, pickle_us = write_for(writer, args.seconds)
        time.sleep(0.1)
        recorder_cpu = cpu.percent()
        recorder.send_signal(signal.SIGINT)
        out, _ = recorder.communicate(timeout=120)
        print(out.strip())
        writer.close()
        size = sum(f.stat().st_size for f in bag.iterdir())
        with Reader(bag) as reader:
            counts = Counter(conn.topic for conn, _, _ in reader.messages())
    cycles = min(counts[t] for t in counts if t not in ('/diagnostics',
                                                        '/lwr4_fri_bridge/motion_status'))
    print(f'cycles written {written}, in the bag {cycles} per topic, lost {written - cycles}')
    for topic, count in sorted(counts.items()):
        print(f'  {topic:48s} {count:9d}')
    print(f'recorder CPU {recorder_cpu:.1f} % of a core; bag {size / 1e6:.1f} MB, '
          f'{size / 1e6 / args.seconds:.2f} MB/s' + (' (zstd)' if args.compress else ''))
    for name, figures in (('RingWriter.write', ring_us), ('today: pickle + send', pickle_us)):
        print(f'loop hand-off, once per ms, {name:22s} median {figures["median"]:6.2f} us, '
              f'p99 {figures["p99"]:6.2f} us')


if __name__ == '__main__':
    main()
