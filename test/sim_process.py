# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
A simulator process a test can push around: ``python test/sim_process.py PORT CYCLE_MS [off]``.

It runs :class:`~lwr4_fri_bridge.sim.simulator.RobotSimulator` (drives off from the start
with ``off``) aimed at ``127.0.0.1:PORT``, prints ``ready`` and obeys one command per line
on stdin, answering one line on stdout: ``torque T1 .. T7`` and ``wrench FX FY FZ TX TY TZ``
(``RobotSimulator.apply_load``) answer ``ok``; ``summary`` answers the summary as JSON;
``record PATH`` writes the record and answers ``ok``; ``quit`` stops. A process of its own,
so that nothing in the test process (its garbage collector, its threads) delays the KRC; it
bridges ``MISSED_IN_ROW`` missed answers in a row (100 ms at the bench's 10 ms: these
tests judge statics and switches, not the link) and runs at nice -10 where permitted.
"""

from __future__ import annotations

import json
from pathlib import Path
import subprocess
import sys

SCRIPT = Path(__file__)
#: Missed answers in a row the simulated KRC bridges.
MISSED_IN_ROW = 10


class SimProcess:
    """The test's side: start the process, send commands, read the answers."""

    def __init__(self, port: int, cycle_ms: int, drives_off: bool = False) -> None:
        """Start it and wait for ``ready``."""
        args = [sys.executable, str(SCRIPT), str(port), str(cycle_ms)] + (
            ['off'] if drives_off else [])
        self._proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True, bufsize=1)
        assert self._proc.stdout.readline().strip() == 'ready'

    @property
    def process(self) -> subprocess.Popen:
        """Return the simulator's process."""
        return self._proc

    def _ask(self, line: str) -> str:
        self._proc.stdin.write(line + '\n')
        self._proc.stdin.flush()
        return self._proc.stdout.readline().strip()

    def apply_load(self, joint_torque=None, wrench=None) -> None:
        """Set the constant external load (None keeps a part)."""
        if joint_torque is not None:
            assert self._ask('torque ' + ' '.join(map(str, joint_torque))) == 'ok'
        if wrench is not None:
            assert self._ask('wrench ' + ' '.join(map(str, wrench))) == 'ok'

    def summary(self) -> dict:
        """Return the simulator's summary so far."""
        return json.loads(self._ask('summary'))

    def recording(self, path: Path) -> dict:
        """Write the record to ``path`` and return its arrays."""
        import numpy as np
        assert self._ask(f'record {path}') == 'ok'
        with np.load(path) as data:
            return {k: data[k] for k in data.files}

    def stop(self) -> None:
        """Stop the process (kill it if it does not end)."""
        if self._proc.poll() is None:
            try:
                self._proc.stdin.write('quit\n')
                self._proc.stdin.flush()
                self._proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self._proc.kill()
                self._proc.wait()


def _main() -> None:
    import gc

    from lwr4_fri_bridge.realtime import raise_priority
    from lwr4_fri_bridge.sim.faults import FaultConfig
    from lwr4_fri_bridge.sim.simulator import RobotSimulator, SimulatorConfig

    port, cycle_ms = int(sys.argv[1]), int(sys.argv[2])
    faults = FaultConfig(drives_off_at_s=0.0) if 'off' in sys.argv[3:] else FaultConfig()
    sim = RobotSimulator(SimulatorConfig(remote=('127.0.0.1', port), cycle_ms=cycle_ms,
                                         record=True, faults=faults,
                                         max_missed_in_row=MISSED_IN_ROW))
    raise_priority(0, -10)  # as the benchmarks: a real KRC is a machine of its own
    gc.collect()
    gc.freeze()
    sim.start()
    print('ready', flush=True)
    for line in sys.stdin:
        word, *rest = line.split()
        if word == 'quit':
            break
        if word == 'torque':
            sim.apply_load(joint_torque=tuple(map(float, rest)))
        elif word == 'wrench':
            sim.apply_load(wrench=tuple(map(float, rest)))
        elif word == 'summary':
            print(json.dumps(sim.summary()), flush=True)
            continue
        elif word == 'record':
            sim.recording().save(rest[0])
        print('ok', flush=True)
    sim.stop()


if __name__ == '__main__':
    _main()
