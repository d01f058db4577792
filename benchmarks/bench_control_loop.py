# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The control loop at 1 ms against the simulator, with motions running, beside the echo floor.

In one run: the bare UDP echo (the floor) for ``--seconds``, then the control loop in its own
process (the node's default) for ``--seconds`` while joint moves and LINs run back to back.
Printed: the loop's cycle computation time (receipt of the measurement to the answer sent,
including ``sendto``: median, p99, p99.9, max), the answer latency the simulator measured,
missed answers, CPU use of the remote, and the ratios against the floor.

Usage: ``python benchmarks/bench_control_loop.py --seconds 60``
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import sys
import tempfile
import threading
import time

from bench_common import (add_loop_scheduling_options, add_wake_latency_option, CpuMeter,
                          echo_floor, HEADER, hold_wake_latency, percentiles, ratios, read_summary,
                          RingTap, row, start_simulator)
from lwr4_fri_bridge.kinematics import forward_kinematics
from lwr4_fri_bridge.loop.client import LoopClient
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.messages import LoopState

POSES_DEG = ((0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0), (40.0, 10.0, -20.0, -80.0, 30.0, 40.0, 20.0))


def drive(client: LoopClient, until: float, counts: dict[str, int]) -> None:
    """Alternate joint moves and short LINs until ``until`` (monotonic time)."""
    k = 0
    while time.monotonic() < until:
        goal = [math.radians(v) for v in POSES_DEG[k % 2]]
        h = client.move_joints(goal)
        h.wait(max(0.0, until - time.monotonic()))
        counts[h.status.name] = counts.get(h.status.name, 0) + 1
        if time.monotonic() >= until:
            break
        pose = forward_kinematics(client.latest().q_cmd)
        pose[2, 3] -= 0.08
        try:
            h = client.move_linear(pose)
            h.wait(max(0.0, until - time.monotonic()))
            counts['LIN ' + h.status.name] = counts.get('LIN ' + h.status.name, 0) + 1
        except Exception as err:  # noqa: B902 - count refusals, keep the load going
            counts[f'refused: {err}'[:40]] = counts.get(f'refused: {err}'[:40], 0) + 1
        k += 1


def hold(client: LoopClient, until: float, counts: dict[str, int]) -> None:
    """Enter command mode and hold still until ``until``: the loop's cost without motion."""
    counts['command mode'] = int(client.request_command_mode(True).wait(5.0).value)
    while time.monotonic() < until:
        time.sleep(0.05)


def loop_run(seconds: float, summary: Path, transport: str, priority: int, nice: int,
             wake_us: int, motions: bool = True) -> tuple[dict, dict, dict]:
    """Run the loop with motions; return the sim summary, cycle times and goal counts."""
    config = LoopConfig(bind_address='127.0.0.1', port=0, realtime_priority=priority,
                        nice=nice, cpu_wake_latency_us=wake_us)
    client = (LoopClient.in_process(config) if transport == 'process'
              else LoopClient.in_thread(config))
    answers = RingTap(client.state_ring, 'answer_time_s')
    sim = start_simulator(client.address[1], seconds, summary)
    sim_end = time.monotonic() + seconds
    client.wait_for(lambda s: s.state is LoopState.MONITOR, 10.0)
    pid = client.pid if transport == 'process' else os.getpid()
    cpu = CpuMeter(pid)
    counts: dict[str, int] = {}
    # Stop issuing goals a little before the simulator ends (it was started first).
    driver = threading.Thread(target=drive if motions else hold,
                              args=(client, sim_end - 1.0, counts))
    driver.start()
    driver.join()
    result = read_summary(sim, summary)
    result['cpu_percent'] = cpu.percent()
    answer_s = answers.close()
    client.close()
    return result, percentiles([a * 1e6 for a in answer_s[200:]]), counts


def main() -> None:
    """Run the floor and the loop and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--seconds', type=float, default=60.0, help='length of each run, s')
    parser.add_argument('--transport', choices=('process', 'thread'), default='process')
    add_loop_scheduling_options(parser)
    parser.add_argument('--hold', action='store_true',
                        help='also run the loop in command mode holding still (no motion)')
    add_wake_latency_option(parser)
    args = parser.parse_args()
    print(f'machine: {os.cpu_count()} cores, python {sys.version.split()[0]}; '
          f'{args.seconds:.0f} s each at 1 ms; loop transport: {args.transport}, '
          f'real-time priority {args.rt_priority}, nice {args.nice}')
    wake_us = args.cpu_wake_latency_us
    with hold_wake_latency(wake_us), tempfile.TemporaryDirectory() as tmp:
        floor = echo_floor(args.seconds, Path(tmp) / 'echo.json')
        loop, cycle, counts = loop_run(args.seconds, Path(tmp) / 'loop.json', args.transport,
                                       args.rt_priority, args.nice, wake_us)
        still = None
        if args.hold:
            still, still_cycle, _ = loop_run(args.seconds, Path(tmp) / 'hold.json',
                                             args.transport, args.rt_priority, args.nice,
                                             wake_us, motions=False)
    print('answer latency as the simulator measures it (us):')
    print(HEADER)
    print(row('echo floor', floor))
    print(row(f'control loop ({args.transport}) + motions', loop))
    if still is not None:
        print(row(f'control loop ({args.transport}), holding', still))
    print(ratios('control loop', loop, floor))
    if still is not None:
        print(ratios('control loop holding', still, floor))
        print('holding: loop cycle computation (us): ' + ', '.join(
            f'{k} {v:.1f}' for k, v in still_cycle.items()))
    print('loop cycle computation, receipt -> answer sent (us): ' + ', '.join(
        f'{k} {v:.1f}' for k, v in cycle.items()))
    print(f'goals: {counts}; command-mode sessions: {loop["sessions"]}')


if __name__ == '__main__':
    main()
