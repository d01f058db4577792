# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Answer latency of the FriEndpoint against the simulator, beside a bare UDP echo floor.

Runs the KRC simulator at 1 ms (a separate process) against two remotes in alternating
segments of the same run:

* ``echo``: the floor, a minimal stdlib loop that patches the header of a prebuilt command
  and sends it back (no decoding);
* ``endpoint``: :class:`FriEndpoint` decoding every measurement and answering with the
  mirror rule, as the bridge does outside motion.

It prints the latency the simulator measured (median, p99, p99.9, max), missed answers and
the CPU use of the remote for each, the simulator's own clock (deadlines it skipped,
``loop.overruns``, and its median cycle cost, ``loop.cycle_cost_us``), and the ratios
endpoint / echo.

Usage: ``python benchmarks/bench_endpoint.py --seconds 20 --segments 2``
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import tempfile
import time

from bench_common import (add_wake_latency_option, CpuMeter, echo_floor, HEADER,
                          hold_wake_latency, ratios, read_summary, row, start_simulator)
from lwr4_fri_bridge.fri.endpoint import FriEndpoint


def endpoint_run(seconds: float, summary: Path, cycle_ms: int) -> dict:
    """Decode every measurement and answer with the KRC's own command."""
    endpoint = FriEndpoint('127.0.0.1', 0)
    sim = start_simulator(endpoint.address[1], seconds, summary, cycle_ms)
    cpu = CpuMeter(os.getpid())
    until = time.monotonic() + seconds + 1.0
    while time.monotonic() < until:
        if endpoint.recv(0.2) is not None:
            endpoint.answer_mirror()
    endpoint.close()
    result = read_summary(sim, summary)
    result['cpu_percent'] = cpu.percent()
    return result


def main() -> None:
    """Run alternating echo / endpoint segments and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='length of one segment')
    parser.add_argument('--segments', type=int, default=2, help='segments per remote')
    parser.add_argument('--cycle-ms', type=int, default=1)
    add_wake_latency_option(parser)
    args = parser.parse_args()
    print(f'machine: {os.cpu_count()} cores, python {sys.version.split()[0]}; '
          f'{args.segments} x {args.seconds:.0f} s per remote at {args.cycle_ms} ms')
    echoes, endpoints = [], []
    with hold_wake_latency(args.cpu_wake_latency_us), tempfile.TemporaryDirectory() as tmp:
        for k in range(args.segments):
            echoes.append(echo_floor(args.seconds, Path(tmp) / f'echo{k}.json', args.cycle_ms))
            endpoints.append(endpoint_run(args.seconds, Path(tmp) / f'ep{k}.json',
                                          args.cycle_ms))
    print('answer latency as the simulator measures it (us):')
    print(HEADER)
    for k, (echo, ep) in enumerate(zip(echoes, endpoints)):
        print(row(f'echo, segment {k + 1}', echo))
        print(row(f'endpoint, segment {k + 1}', ep))
    for k, (echo, ep) in enumerate(zip(echoes, endpoints)):
        print(ratios(f'endpoint, segment {k + 1}', ep, echo))


if __name__ == '__main__':
    main()
