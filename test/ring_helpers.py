# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Test helpers for the state ring: synthetic snapshots and a writer process run by the tests.

``python test/ring_helpers.py NAME`` attaches as the ring's writer and obeys one command per
line on standard input, answering ``ok HEAD`` after each:

* ``write K PERIOD_S``: write the next K records, one every PERIOD_S (0: as fast as it can);
* ``begin``: start the next record and stop half-way (a writer preempted mid-record);
* ``finish``: write that record completely;
* ``quit``.
"""

from __future__ import annotations

import math
import mmap
import os
import struct
import subprocess
import sys
import time

from lwr4_fri_bridge.loop.messages import LoopState, MotionKind, Snapshot
from lwr4_fri_bridge.loop.ring import ring_path, RingWriter, slot_offset
from lwr4_fri_bridge.robot_types import FriQuality, FriState, wire_enum

STAMP_BASE_NS = 1_750_000_000_000_000_000
JOINT_NAMES = ['j1', 'j2', 'j3', 'j4', 'j5', 'j6', 'j7']
FRAME_ID = 'lwr_base_link'


def _rows(angle: float, x: float) -> tuple[float, ...]:
    c, s = math.cos(angle), math.sin(angle)
    return (c, -s, 0.0, x, s, c, 0.0, 0.2 * x, 0.0, 0.0, 1.0, 0.5 + x)


def synthetic_snapshot(n: int, tool: str = 'tool1', fault: str = '') -> Snapshot:
    """Return the snapshot written as record ``n``: every value follows from ``n``."""
    a = n * 1e-3

    def vec(k: int, count: int = 7) -> tuple[float, ...]:
        return tuple(k + a + 0.01 * i for i in range(count))
    return Snapshot(
        cycle=n + 7, stamp_ns=STAMP_BASE_NS + n * 1_000_003, state=LoopState(n % 5),
        fri_state=wire_enum(FriState, n % 4), quality=wire_enum(FriQuality, n % 5),
        control=n % 7, power=n % 128, drive_error=n % 5, drive_warning=n % 6,
        krl_phase=n % 9, krl_reason=n % 11, dt=0.001 * (1 + n % 4),
        q_msr=vec(1), qd_est=vec(2), tau_msr=vec(3), tau_ext=vec(4), ft_ext=vec(5, 6),
        q_cmd=vec(6), q_krc_cmd=vec(7), krc_tcp=_rows(a, 0.1 + a), tcp=_rows(-a, 0.3 - a),
        tool=tool, answer_rate=1.0 - a, latency=a * 0.5, jitter=a * 0.25, miss_rate=a * 0.125,
        miss_counter=n * 3, rx_period_s=0.001 + a * 1e-3, answer_time_s=4e-5 + a * 1e-6,
        lost=n // 10, duplicates=n // 11, stale=n // 12, rejected=n // 13, foreign=n // 14,
        timeouts=n // 15, guard_trips=n // 16, guard_rule='none' if n % 2 else 'velocity',
        motion=MotionKind(n % 8), goal_id=n // 3, override=0.5 + (n % 50) / 100, fault=fault)


class WriterProcess:
    """The ring's writer in a process of its own, driven line by line."""

    def __init__(self, name: str) -> None:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
        self.proc = subprocess.Popen([sys.executable, __file__, name], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=env)

    def command(self, line: str) -> int:
        """Send one command; return the writer's head after it."""
        self.proc.stdin.write(line + '\n')
        self.proc.stdin.flush()
        answer = self.proc.stdout.readline().split()
        assert answer and answer[0] == 'ok', f'writer answered {answer}'
        return int(answer[1])

    def close(self) -> None:
        """Quit and wait."""
        self.proc.stdin.write('quit\n')
        self.proc.stdin.close()
        assert self.proc.wait(10) == 0
        self.proc.stdout.close()


def main() -> None:
    """Attach to the ring named on the command line and obey stdin (see the module doc)."""
    writer = RingWriter(sys.argv[1])
    with open(ring_path(sys.argv[1]), 'r+b') as file:
        raw = mmap.mmap(file.fileno(), 0)  # to simulate a writer preempted mid-record
    for line in sys.stdin:
        words = line.split()
        if not words or words[0] == 'quit':
            break
        if words[0] == 'write':
            count, period = int(words[1]), float(words[2])
            start = time.perf_counter()
            for i in range(count):
                if period:
                    delay = start + i * period - time.perf_counter()
                    if delay > 0:
                        time.sleep(delay)
                writer.write(synthetic_snapshot(writer.written + 1))
        elif words[0] == 'begin':
            n = writer.written + 1
            base = slot_offset(n, writer.slots)
            struct.pack_into('<Q', raw, base, 2 * n - 1)
            raw[base + 16:base + 216] = bytes(range(200))
        elif words[0] == 'finish':
            writer.write(synthetic_snapshot(writer.written + 1))
        print(f'ok {writer.written}', flush=True)
    raw.close()
    writer.close()


if __name__ == '__main__':
    main()
