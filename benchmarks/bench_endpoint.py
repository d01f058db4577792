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
the CPU use of the remote for each, and the ratios endpoint / echo.

Usage: ``python benchmarks/bench_endpoint.py --seconds 20 --segments 2``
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
import tempfile
import time

from lwr4_fri_bridge.fri import protocol
from lwr4_fri_bridge.fri.endpoint import FriEndpoint


def _echo_remote(sock: socket.socket, until: float) -> None:
    """Answer every datagram by patching the header of one prebuilt command."""
    tx = bytearray(protocol.encode_command(protocol.CommandPacket()))
    rx = bytearray(2048)
    header = struct.Struct('<4H')
    seq = 0
    sock.settimeout(0.2)
    while time.monotonic() < until:
        try:
            n, source = sock.recvfrom_into(rx)
        except socket.timeout:
            continue
        if n != protocol.MSR_SIZE:
            continue
        seq = (seq + 1) & 0xFFFF
        header.pack_into(tx, 0, seq, rx[0] | rx[1] << 8, protocol.CMD_SIZE,
                         protocol.DATAGRAM_ID_CMD)
        sock.sendto(tx, source)


def _endpoint_remote(endpoint: FriEndpoint, until: float) -> None:
    """Decode every measurement and answer with the KRC's own command."""
    while time.monotonic() < until:
        if endpoint.recv(0.2) is not None:
            endpoint.answer_mirror()


def _segment(mode: str, seconds: float, cycle_ms: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        summary_path = Path(tmp) / 'summary.json'
        if mode == 'echo':
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind(('127.0.0.1', 0))
            port = sock.getsockname()[1]
        else:
            endpoint = FriEndpoint('127.0.0.1', 0)
            port = endpoint.address[1]
        sim = subprocess.Popen([
            sys.executable, '-m', 'lwr4_fri_bridge.fri.simulator',
            '--remote', f'127.0.0.1:{port}', '--cycle-ms', str(cycle_ms),
            '--duration-s', str(seconds), '--summary', str(summary_path)])
        cpu0, wall0 = time.process_time(), time.monotonic()
        until = wall0 + seconds + 1.0
        if mode == 'echo':
            _echo_remote(sock, until)
            sock.close()
        else:
            _endpoint_remote(endpoint, until)
            endpoint.close()
        cpu = (time.process_time() - cpu0) / (time.monotonic() - wall0)
        sim.wait(timeout=30)
        summary = json.loads(summary_path.read_text())
    summary['cpu_percent'] = 100.0 * cpu
    return summary


def _row(mode: str, s: dict) -> str:
    lat = s['latency_us']
    return (f'{mode:9s} {lat["median"]:9.1f} {lat["p99"]:9.1f} {lat["p999"]:9.1f} '
            f'{lat["max"]:9.1f} {s["missed"]:7d} {s["cycles_sent"]:8d} {s["cpu_percent"]:6.1f}')


def main() -> None:
    """Run alternating echo / endpoint segments and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='length of one segment')
    parser.add_argument('--segments', type=int, default=2, help='segments per remote')
    parser.add_argument('--cycle-ms', type=int, default=1)
    args = parser.parse_args()
    print(f'machine: {os.cpu_count()} cores, python {sys.version.split()[0]}; '
          f'{args.segments} x {args.seconds:.0f} s per remote at {args.cycle_ms} ms')
    results: dict[str, list[dict]] = {'echo': [], 'endpoint': []}
    for _ in range(args.segments):
        for mode in results:
            results[mode].append(_segment(mode, args.seconds, args.cycle_ms))
    print(f'{"remote":9s} {"median":>9s} {"p99":>9s} {"p99.9":>9s} {"max":>9s} '
          f'{"missed":>7s} {"cycles":>8s} {"cpu%":>6s}   (latency in us, as the KRC sim measures)')
    for mode, runs in results.items():
        for s in runs:
            print(_row(mode, s))
    for key in ('median', 'p99', 'p999'):
        ratios = [e['latency_us'][key] / f['latency_us'][key]
                  for e, f in zip(results['endpoint'], results['echo'])]
        print(f'endpoint / echo {key:6s}: ' + ', '.join(f'{r:.2f}' for r in ratios))


if __name__ == '__main__':
    main()
