# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The simulator command line of the end-to-end tests (simulator, loop, node)."""

from __future__ import annotations

import sys

from lwr4_fri_bridge import SIM_MODULE

#: Missed answers in a row the simulated KRC bridges in the functional tests. Its default, 1,
#: ends a goal on any stall of two cycles; on a shared 2-vCPU test machine the test processes
#: are stalled for 10-20 ms now and then, which says nothing about the code under test. The
#: tests of fallbacks and link faults keep the default (``strict=True``).
FUNCTIONAL_MISSED_IN_ROW = 5


def sim_command(remote_port: int, cycle_ms: int, *args: str, strict: bool = False) -> list[str]:
    """
    Return the argv that starts a simulator aimed at ``127.0.0.1:remote_port``.

    :param remote_port: the remote's (loop's) UDP port
    :param cycle_ms: the FRI cycle, ms
    :param args: further simulator options
    :param strict: keep the simulator's own missed-answer rule (tests of fallbacks)
    """
    argv = [sys.executable, '-m', SIM_MODULE, '--remote', f'127.0.0.1:{remote_port}',
            '--cycle-ms', str(cycle_ms)]
    if not strict:
        argv += ['--max-missed-in-row', str(FUNCTIONAL_MISSED_IN_ROW)]
    # A KRC is a controller of its own: keep the simulated one's clock ahead of the test
    # processes, as the benchmarks do (nothing changes without the permission).
    argv += ['--nice', '-10']
    return argv + list(args)
