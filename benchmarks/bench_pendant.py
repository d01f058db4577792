# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
How fast the pendant's continuous jog answers a key and stops after the last one.

The real pendant App runs headless (textual's ``run_test``) against the real node and
simulator, at a 1 ms and a 2 ms FRI cycle. Each trial holds a jog key as a terminal
sends it, from a thread on a fixed grid (one event, ``--first-gap`` s, then a repeat every
``--repeat`` s for ``--hold`` s in all), and reads every cycle from the node's state ring
(no DDS in the measurement):

- ``key -> first moving command``: from sending the first key event to the receipt of the
  measurement answered by the first command that differs from the resting position
  (the answer leaves within the same cycle);
- ``last key -> braking``: from the last key event to the first cycle after it whose
  commanded step is below 99.9 % of the largest step (the jog decelerates: within 3 ms of
  the start of a jerk-limited stop from 10 %; 99 % took 6-9 ms);
- ``last key -> standstill``: from the last key event to the last cycle whose command
  differs from the one before (the arm then stands).

The first trial of each cycle time is a warm-up (the first jog waits for command mode) and
is not counted, nor is a trial during which the KRC was not in command mode throughout
(a fallback on a loaded machine, and the wait for command mode after it: printed with the
reason). Directions alternate so the arm stays in range. Each cycle time also prints the
key hold the pendant learnt from the repeats (``JogHold``) and the load average before and
after it (the machine may be shared).

    PYTHONPATH=$PWD python benchmarks/bench_pendant.py --trials 15
"""

from __future__ import annotations

import argparse
import asyncio
import os
from pathlib import Path
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'test'))
from bench_common import start_simulator  # noqa: E402
from lwr4_fri_bridge.loop.ring import RingReader  # noqa: E402
from lwr4_fri_bridge.loop.ring_record import OFFSETS  # noqa: E402
from lwr4_fri_bridge.robot_types import FriState  # noqa: E402
from textual import events  # noqa: E402


class CommandTap:
    """Every cycle's receipt stamp (ns), commanded A1 (rad) and FRI state from the ring."""

    def __init__(self, ring: str) -> None:
        """Attach and read every 50 ms in a thread."""
        self.rows: list[tuple[int, float, int]] = []
        self._reader = RingReader(ring)
        self._stamp = struct.Struct('<q').unpack_from
        self._q = struct.Struct('<d').unpack_from
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.05):
            self.take()

    def take(self) -> list[tuple[int, float, int]]:
        """Read what is new; return every row so far."""
        with self._lock:
            self.rows += [(self._stamp(r, OFFSETS['stamp_ns'])[0], self._q(r, OFFSETS['q_cmd'])[0],
                           self._stamp(r, OFFSETS['fri_state'])[0])
                          for r in self._reader.read()]
            return list(self.rows)

    def close(self) -> None:
        """Stop reading and detach."""
        self._stop.set()
        self._thread.join()
        self._reader.close()


def terminal_hold(app, key: str, seconds: float, first_gap_s: float,
                  interval_s: float) -> float:
    """
    Send ``key`` held for ``seconds`` as a terminal does, from a thread of its own.

    One event, then after ``first_gap_s`` one every ``interval_s`` on a fixed grid,
    whatever the App is doing (the terminal's repeats do not wait for the pendant; the
    App takes them as its event loop allows). Blocks; returns when the last event was
    sent (monotonic s).
    """
    start = time.monotonic()
    times = [start]
    while first_gap_s + (len(times) - 1) * interval_s < seconds:
        times.append(start + first_gap_s + (len(times) - 1) * interval_s)
    last = start
    for when in times:
        time.sleep(max(0.0, when - time.monotonic()))
        event = events.Key(key, key)
        event.set_sender(app)
        last = time.monotonic()
        app._driver.send_message(event)
    return last


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def _delays(rows: list[tuple[int, float, int]], press_ns: int,
            last_ns: int) -> tuple | str:
    """Return (first move, braking, standstill) delays in ms for one trial, or why not."""
    before = [q for stamp, q, _ in rows if stamp < press_ns]
    after = [(stamp, q) for stamp, q, _ in rows if stamp >= press_ns]
    if not before or len(after) < 3:
        return 'no cycles recorded'
    if any(fri != FriState.CMD for stamp, _, fri in rows if stamp >= press_ns - 100_000_000):
        return 'not in command mode throughout (a fallback, or command mode asked first)'

    rest = before[-1]
    moving = [stamp for stamp, q in after if abs(q - rest) > 1e-9]
    if not moving:
        return 'no motion seen'
    steps = [(after[i][0], abs(after[i][1] - after[i - 1][1])) for i in range(1, len(after))]
    peak = max(step for _, step in steps)
    braking = next((s for s, step in steps if s > last_ns and step < 0.999 * peak), None)
    still = max(s for s, step in steps if step > 1e-12)
    if braking is None:
        return 'no braking seen'
    return ((moving[0] - press_ns) / 1e6, (braking - last_ns) / 1e6, (still - last_ns) / 1e6)


async def _trials(client, tap: CommandTap, args: argparse.Namespace) -> tuple[list, str]:
    from lwr4_fri_bridge.ros.pendant.app import PendantApp
    results = []
    app = PendantApp(client, args.jog_speed / 100.0)
    async with app.run_test(size=(80, 24)):
        for trial in range(args.trials + 1):
            await asyncio.sleep(args.rest)
            press_ns = time.time_ns()
            last = await asyncio.to_thread(terminal_hold, app, '2' if trial % 2 == 0 else '1',
                                           args.hold, args.first_gap, args.repeat)
            # The ring's stamps are wall-clock ns; ``last`` is monotonic.
            last_ns = time.time_ns() - int((time.monotonic() - last) * 1e9)
            await asyncio.sleep(1.0)
            delays = _delays(tap.take(), press_ns, last_ns)
            if trial == 0:
                continue
            if isinstance(delays, str):
                print(f'  trial {trial}: not counted: {delays}', flush=True)
                continue
            results.append(delays)
            print(f'  trial {trial}: first move {delays[0]:6.1f} ms, braking '
                  f'{delays[1]:6.1f} ms, standstill {delays[2]:6.1f} ms', flush=True)
        learnt = _learnt(app.jogger.hold)
        print(f'  {learnt}', flush=True)
    return results, learnt


def _learnt(hold) -> str:
    """Return the key hold the pendant learnt (or was given), for the print-out."""
    interval = getattr(hold, 'repeat_interval_s', None)  # None: not learnt (or older code)
    measured = f'{interval * 1e3:.1f} ms' if interval is not None else 'not measured'
    return (f'key hold: first {hold.first_hold_s * 1e3:.0f} ms, after a repeat '
            f'{hold.repeat_hold_s * 1e3:.1f} ms (repeat interval {measured})')


def run(cycle_ms: int, args: argparse.Namespace, tmp: Path) -> tuple[list, str]:
    """Start node and simulator at ``cycle_ms``; return the trials' delays and the hold."""
    import rclpy
    from lwr4_fri_bridge.ros.pendant.client import PendantClient
    port = _free_port()
    node = subprocess.Popen([sys.executable, '-m', 'lwr4_fri_bridge.ros.node', '--ros-args',
                             '-p', f'fri_port:={port}', '-p', 'bind_address:=127.0.0.1'],
                            stderr=subprocess.DEVNULL)
    sim = start_simulator(port, 3600.0, tmp / f'sim{cycle_ms}.json', cycle_ms)
    context = rclpy.Context()
    rclpy.init(context=context)
    client = PendantClient(context=context)
    tap = None
    try:
        client.read_setup(timeout_s=30.0)
        tap = CommandTap(client.get_parameters(['state_ring'])['state_ring'])
        return asyncio.run(_trials(client, tap, args))
    finally:
        if tap is not None:
            tap.close()
        client.close()
        rclpy.try_shutdown(context=context)
        for proc in (sim, node):
            proc.send_signal(signal.SIGINT)
        for proc in (sim, node):
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()


def _stats(values: list[float]) -> str:
    v = sorted(values)
    if not v:
        return '     -        -'
    return f'{v[len(v) // 2]:8.1f} {v[min(len(v) - 1, int(0.95 * len(v)))]:8.1f}'


def _load() -> str:
    return ' '.join(f'{v:.2f}' for v in os.getloadavg())


def main() -> None:
    """Run the benchmark and print medians and p95."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--trials', type=int, default=15, help='trials per cycle time')
    parser.add_argument('--cycles-ms', default='1,2', help='FRI cycle times, ms')
    parser.add_argument('--hold', type=float, default=0.8, help='key held this long, s')
    parser.add_argument('--first-gap', type=float, default=0.3,
                        help="the terminal's repeat delay, s")
    parser.add_argument('--repeat', type=float, default=0.033,
                        help="the terminal's repeat interval, s")
    parser.add_argument('--rest', type=float, default=0.5, help='pause between trials, s')
    parser.add_argument('--jog-speed', type=float, default=10.0, help='jog speed, %%')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(60 + os.getpid() % 40))
    table = []
    with tempfile.TemporaryDirectory() as tmp:
        for cycle_ms in (int(c) for c in args.cycles_ms.split(',')):
            print(f'{cycle_ms} ms FRI cycle (load {_load()}):', flush=True)
            results, learnt = run(cycle_ms, args, Path(tmp))
            table.append((cycle_ms, results, learnt))
            print(f'  load after: {_load()}', flush=True)
    print(f"\njog at {args.jog_speed:g} % of A1's speed; key held {args.hold:g} s "
          f'(first repeat after {args.first_gap:g} s, then every {args.repeat * 1e3:g} ms)')
    print(f'{"cycle":>5s} {"n":>3s}   {"key -> first moving cmd":>23s}   '
          f'{"last key -> braking":>19s}   {"last key -> standstill":>22s}')
    print(f'{"":>5s} {"":>3s}   {"median      p95 ms":>23s}   {"median      p95 ms":>19s}   '
          f'{"median      p95 ms":>22s}')
    for cycle_ms, results, _ in table:
        cols = [_stats([r[i] for r in results]) for i in range(3)]
        print(f'{cycle_ms:4d}ms {len(results):3d}   {cols[0]:>23s}   {cols[1]:>19s}   '
              f'{cols[2]:>22s}')
    for cycle_ms, _, learnt in table:
        print(f'{cycle_ms:4d}ms {learnt}')


if __name__ == '__main__':
    main()
