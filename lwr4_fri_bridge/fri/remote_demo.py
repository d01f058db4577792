# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Drive the KRC simulator from monitor into command mode and back, printing what happens.

Starts ``lwr4_fri_sim`` as a separate process on loopback, answers every measurement with
a :class:`~lwr4_fri_bridge.fri.endpoint.FriEndpoint`, asks the KRL program for command
mode through the ``$FRI_FRM_INT[1]`` handshake, moves A1 by a few degrees on a smooth
cosine profile, asks for monitor mode again and prints the link statistics.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import time

from lwr4_fri_bridge import SIM_MODULE
from lwr4_fri_bridge.fri import handshake
from lwr4_fri_bridge.fri.endpoint import FriEndpoint
from lwr4_fri_bridge.fri.handshake import FallbackReason, KrlPhase
from lwr4_fri_bridge.fri.protocol import MeasurementPacket, mirror_joint_position, must_mirror
from lwr4_fri_bridge.robot_types import enum_name, FriQuality, FriState


class _Printer:
    """Print a line whenever the KRC's state, quality or KRL phase changes."""

    def __init__(self, start_s: float) -> None:
        self._start_s = start_s
        self._last: tuple[int, int, int] | None = None

    def update(self, msr: MeasurementPacket) -> None:
        now = (msr.state, msr.quality, msr.krl_int[handshake.PHASE_INDEX - 1])
        if now != self._last:
            reason = msr.krl_int[handshake.REASON_INDEX - 1]
            print(f'{time.monotonic() - self._start_s:7.3f} s'
                  f'  state {enum_name(FriState, msr.state):3s}'
                  f'  quality {enum_name(FriQuality, msr.quality):12s}'
                  f'  KRL phase {enum_name(KrlPhase, now[2])}'
                  + (f' (reason {enum_name(FallbackReason, reason)})' if reason else ''),
                  flush=True)
            self._last = now


def run(cycle_ms: int, move_deg: float, move_s: float, timeout_s: float) -> int:
    """
    Run the demo; return a process exit code (0 when every step happened).

    :param cycle_ms: FRI cycle of the simulator, ms
    :param move_deg: amplitude of the A1 move in command mode, degrees
    :param move_s: duration of the move there and back, seconds
    :param timeout_s: give up on any step after this long, seconds
    """
    endpoint = FriEndpoint('127.0.0.1', 0)
    port = endpoint.address[1]
    sim = subprocess.Popen([sys.executable, '-m', SIM_MODULE,
                            '--remote', f'127.0.0.1:{port}', '--cycle-ms', str(cycle_ms)])
    printer = _Printer(time.monotonic())
    print(f'simulator pid {sim.pid} streaming to 127.0.0.1:{port} every {cycle_ms} ms',
          flush=True)
    try:
        ok = _drive(endpoint, printer, cycle_ms * 1e-3, math.radians(move_deg), move_s,
                    timeout_s)
    finally:
        sim.terminate()
        sim.wait(timeout=10)
        endpoint.close()
    stats = endpoint.stats
    print(f'endpoint: {stats.accepted} measurements answered, {stats.lost} lost, '
          f'{stats.duplicates} duplicated, {stats.stale} stale, '
          f'{stats.rejected_total} rejected')
    print('demo ' + ('finished: monitor -> command -> monitor' if ok else 'FAILED'))
    return 0 if ok else 1


def _drive(endpoint: FriEndpoint, printer: _Printer, dt: float, amplitude: float,
           move_s: float, timeout_s: float) -> bool:
    msr = _wait(endpoint, printer, timeout_s, lambda m: m.state == FriState.MON)
    if msr is None:
        print('no measurement from the simulator', file=sys.stderr)
        return False
    print('asking the KRL program for command mode ($FRI_FRM_INT[1] = 1)', flush=True)
    endpoint.set_krl_int(handshake.REQUEST_INDEX, 1)
    msr = _wait(endpoint, printer, timeout_s, lambda m: not must_mirror(m))
    if msr is None:
        print('the KRC did not enter command mode', file=sys.stderr)
        return False
    start = mirror_joint_position(msr)
    print(f'command mode: moving A1 by {math.degrees(amplitude):.1f} deg and back '
          f'in {move_s:.1f} s', flush=True)
    steps = int(round(move_s / dt))
    peak_error = 0.0
    for k in range(1, steps + 1):
        target = list(start)
        target[0] += amplitude * 0.5 * (1.0 - math.cos(2.0 * math.pi * k / steps))
        endpoint.answer(target)
        msr = endpoint.recv(timeout_s)
        if msr is None or must_mirror(msr):
            print('left command mode during the move', file=sys.stderr)
            return False
        printer.update(msr)
        peak_error = max(peak_error, abs(msr.msr_jnt_pos[0] - target[0]))
    print(f'move done: largest A1 tracking error {math.degrees(peak_error):.3f} deg; '
          f'KRC reports answer rate {msr.answer_rate:.3f}, latency {msr.latency * 1e6:.0f} us,'
          f' jitter {msr.jitter * 1e6:.0f} us, {msr.miss_counter} missed', flush=True)
    print('asking the KRL program for monitor mode ($FRI_FRM_INT[1] = 0)', flush=True)
    endpoint.set_krl_int(handshake.REQUEST_INDEX, 0)
    endpoint.answer(mirror_joint_position(msr))
    return _wait(endpoint, printer, timeout_s, lambda m: m.state == FriState.MON) is not None


def _wait(endpoint: FriEndpoint, printer: _Printer, timeout_s: float, done) -> \
        MeasurementPacket | None:
    """Mirror the KRC's command every cycle until ``done(msr)`` or the timeout."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msr = endpoint.recv(timeout_s)
        if msr is None:
            return None
        printer.update(msr)
        if done(msr):
            return msr
        endpoint.answer_mirror()
    return None


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--cycle-ms', type=int, default=1, help='FRI cycle, 1..100 ms')
    parser.add_argument('--move-deg', type=float, default=10.0, help='A1 move amplitude, deg')
    parser.add_argument('--move-s', type=float, default=2.0, help='move duration, s')
    parser.add_argument('--timeout-s', type=float, default=10.0, help='per-step timeout, s')
    args = parser.parse_args(argv)
    if not 1 <= args.cycle_ms <= 100:
        parser.error(f'--cycle-ms {args.cycle_ms} is outside 1..100')
    return run(args.cycle_ms, args.move_deg, args.move_s, args.timeout_s)


if __name__ == '__main__':
    sys.exit(main())
