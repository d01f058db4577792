# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Pausing a process for the tests that stall one (a KRC, a node, a recorder)."""

from __future__ import annotations

import os
from pathlib import Path
import signal
import time


def _state(stat: Path) -> str | None:
    """Return the scheduler state letter in a ``/proc/.../stat`` file (None once it is gone)."""
    try:
        return stat.read_text().rsplit(')', 1)[1].split()[0]
    except (OSError, IndexError):
        return None


def _task_states(pid: int) -> list[str]:
    """Return the scheduler state letter of every thread of ``pid`` (empty once it is gone)."""
    states = (_state(stat) for stat in Path(f'/proc/{pid}/task').glob('*/stat'))
    return [s for s in states if s is not None]  # None: a thread that just ended


def running(pid: int) -> bool:
    """Return True while process ``pid`` exists and has not ended (a zombie has)."""
    return _state(Path(f'/proc/{pid}/stat')) not in (None, 'Z')


def pause(pid: int, timeout_s: float = 10.0) -> None:
    """
    Stop process ``pid`` with SIGSTOP and return once every one of its threads has stopped.

    ``kill`` only queues the signal: on a loaded machine the threads of the process run on
    for milliseconds before each reaches the stop, and a test that acts on a "stopped"
    process at once races them.

    :raises TimeoutError: if the process has not stopped within ``timeout_s``
    """
    os.kill(pid, signal.SIGSTOP)
    deadline = time.monotonic() + timeout_s
    while True:
        states = _task_states(pid)
        if states and all(s in 'tT' for s in states):
            return
        if time.monotonic() > deadline:
            raise TimeoutError(f'process {pid} did not stop within {timeout_s} s: {states}')
        time.sleep(0.001)
