# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The fault campaign (issue 12): every simulator fault and the kill/stop cases, one row each.

Each row runs a loop process against a simulator process with the row's fault (no ROS),
sends a joint goal that is still moving while the fault acts, and asserts:

* the goal's outcome and reason are one the row allows; a fallback the reason names must be
  in the KRC's own record (its transitions), so that a failure tells the truth;
* the fault really happened (the simulator's counters, its drive events, the quality
  grades it reported, the loop's link timeouts);
* recovery without a restart: once the fault is over, a next goal succeeds on the same
  loop process (up to three, each one before failed only by a fallback for missed answers
  that the KRC recorded);
* no limit broken in the command stream the simulator recorded (each in-time answer judged
  by the measurement it answers, as ``test_control_loop.assert_within_limits`` does).

Random network faults act in a window that ends before the recovery goal. A fallback for
missed answers (two in a row, as a real KRC counts them) is an allowed end of any goal, if
the KRC recorded it: the faults cause them, and so does a 2-core VM shared with CPU hogs and
other loops at nice -20. A 20 ms cycle, the simulator at nice -10 (a controller of its own,
as in the benchmarks), the loop at its nice -20 and a link timeout of 0.3 s keep most of
the machine's own stalls out of the outcomes; the invariants hold at any cycle time.

The rows with bigger faults (30 % loss, command loss) are in ``benchmarks/fault_campaign.py``,
which runs this table and those with the same checks.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
import json
import os
from pathlib import Path
import signal
import time

from lwr4_fri_bridge.loop.messages import GoalStatus, LoopState, MotionKind
from lwr4_fri_bridge.robot_types import FriQuality
import numpy as np
from process_helpers import pause
import pytest
from test_loop_faults import _goal_from, assert_executed_within_limits, FaultRig

#: A fallback the KRC recorded, for each reason text the loop gives for it.
KRC_REASONS = {'missed answers': 'MISSED_ANSWERS', 'quality': 'QUALITY',
               'forced monitor': 'FORCED_MONITOR'}
CYCLE_MS = 20
#: The simulator's nice value, as the benchmarks run it (``bench_common.SIMULATOR_NICE``).
SIMULATOR_NICE = -10
#: Every simulator of the campaign: the cycle, and ahead of CPU hogs.
SIM_ARGS = ('--cycle-ms', str(CYCLE_MS), '--nice', str(SIMULATOR_NICE))
LINK_TIMEOUT_S = 0.3
SUCCEEDED = (GoalStatus.SUCCEEDED, '')
#: A goal cut by a fallback the KRC made for answers missed (or late) two in a row.
MISSED = (GoalStatus.FAILED, 'fell back to monitor mode (missed answers)')
NO_MEASUREMENT = (GoalStatus.FAILED, 'no measurement from the KRC')


@dataclass(frozen=True)
class Row:
    """
    One fault of the campaign.

    :param name: the row's id
    :param sim_args: the simulator's fault options
    :param outcomes: (status, text in the reason) the first goal may end with
    :param action: ``'sigstop'`` stops the simulator for ``stop_s`` mid-move, ``'kill'``
        kills it and starts a new one on the same port; ``''`` leaves it to the fault
    :param quiet_after_s: the fault is over this long after the simulator started, s
    :param evidence: what shows that the fault happened (see :func:`fault_evidence`)
    :param stop_s: how long ``'sigstop'`` stops the simulator, s
    :param degrees: how far the first goal turns A1, deg (at half speed)
    """

    name: str
    sim_args: tuple[str, ...]
    outcomes: tuple[tuple[GoalStatus, str], ...]
    action: str = ''
    quiet_after_s: float = 0.0
    evidence: str = ''
    stop_s: float = 2 * LINK_TIMEOUT_S
    degrees: float = 25.0


def _window(until_s: float, *args: str) -> tuple[str, ...]:
    return (*args, '--faults-until', str(until_s))


ROWS = (
    Row('measurement loss 5%', _window(2.5, '--drop-msr', '0.05', '--seed', '1'),
        (SUCCEEDED, MISSED), quiet_after_s=2.5, evidence='measurements_dropped'),
    Row('delay 1 ms', ('--delay-ms', '1.0'), (SUCCEEDED, MISSED),
        evidence='measurements_delayed'),
    Row('jitter 1 +- 1 ms', ('--delay-ms', '1.0', '--jitter-ms', '1.0', '--seed', '3'),
        (SUCCEEDED, MISSED), evidence='measurements_delayed'),
    Row('duplicates 5%', ('--duplicate', '0.05', '--seed', '4'), (SUCCEEDED, MISSED),
        evidence='measurements_duplicated'),
    Row('reorder 2%', _window(2.5, '--reorder', '0.02', '--seed', '5'), (SUCCEEDED, MISSED),
        quiet_after_s=2.5, evidence='measurements_reordered'),
    Row('quality flapping', ('--drop-cmd', '0.15', '--seed', '6', '--faults-from', '1.0',
                             '--faults-until', '2.5'),
        (SUCCEEDED, MISSED, (GoalStatus.FAILED, 'fell back to monitor mode (quality)')),
        quiet_after_s=2.5, evidence='quality'),
    Row('forced monitor mode', ('--monitor-at', '1.8'),
        ((GoalStatus.FAILED, 'fell back to monitor mode (forced monitor)'), MISSED),
        evidence='monitor_at_fired', degrees=40.0),
    Row('drives off', ('--drives-off-at', '1.8', '--drives-on-at', '2.4'),
        ((GoalStatus.FAILED, 'the drives were switched off'), MISSED), quiet_after_s=2.4,
        evidence='drive_events', degrees=40.0),
    Row('simulator stopped 0.6 s', (), (NO_MEASUREMENT, MISSED), action='sigstop',
        evidence='timeouts'),
    Row('simulator killed and restarted', (), (NO_MEASUREMENT, MISSED), action='kill',
        evidence='timeouts'),
)


@dataclass
class RowResult:
    """What a row did: the goals' ends, the KRC's summary and record, the loop's counters."""

    first: tuple[GoalStatus, str]
    recovery: list[tuple[GoalStatus, str]]
    summary: dict
    record: dict
    timeouts: int


def run_row(tmp: Path, row: Row, *, override: float = 0.5) -> RowResult:
    """Run one row (see the module); the loop and simulators are closed after it."""
    rig = FaultRig(tmp, start_sim=False, link_timeout_s=LINK_TIMEOUT_S)
    summary = tmp / 'summary.json'
    try:
        started = time.monotonic()
        rig.start_sim(*SIM_ARGS, *row.sim_args, '--summary', str(summary))
        c = rig.client
        c.set_override(override).wait(2.0)
        c.wait_for(lambda s: s.quality >= FriQuality.OK, 20.0)
        handle = c.move_joints(_goal_from(c.latest(), {0: row.degrees}))
        if row.action:
            c.wait_for(lambda s: s.motion is MotionKind.JOINT and abs(s.qd_est[0]) > 0.3, 20.0)
            sim = rig.sims[-1]
            if row.action == 'sigstop':
                pause(sim.pid)
                time.sleep(row.stop_s)
                os.kill(sim.pid, signal.SIGCONT)
            else:
                rig.kill_sim()
        handle.wait(30.0)
        first = (handle.status, handle.reason)
        if row.action == 'kill':
            started = time.monotonic()
            rig.start_sim(*SIM_ARGS, '--summary', str(summary))
        time.sleep(max(0.0, started + row.quiet_after_s + 0.5 - time.monotonic()))
        snap = c.wait_for(lambda s: (s.state in (LoopState.MONITOR, LoopState.COMMAND)
                                     and s.power != 0 and s.motion is MotionKind.IDLE
                                     and s.quality >= FriQuality.OK), 20.0)
        recovery = []
        while len(recovery) < 3 and GoalStatus.SUCCEEDED not in [r[0] for r in recovery]:
            again = c.move_joints(_goal_from(snap, {0: -5.0}))
            again.wait(30.0)
            recovery.append((again.status, again.reason))
            snap = c.wait_for(lambda s: s.motion is MotionKind.IDLE and s.power != 0, 20.0)
        timeouts = c.latest().timeouts
        record = rig.finish()
        return RowResult(first, recovery, json.loads(summary.read_text()), record, timeouts)
    finally:
        rig.close()


def fault_evidence(row: Row, result: RowResult) -> bool:
    """Return True if the row's fault shows in the simulator's summary or the loop's counters."""
    s, what = result.summary, row.evidence
    if what in s['faults']:
        return s['faults'][what] > 0
    if what == 'monitor_at_fired':
        return bool(s['monitor_at_fired'])
    if what == 'drive_events':
        return [e['power'] for e in s['drive_events']][:2] == [0, 0x7F]
    if what == 'quality':  # once the link was graded its best: down, and up again
        grades = result.record['cycle_quality'].astype(int)
        best = int(grades.max())
        after = grades[int(np.argmax(grades == best)):]
        dip = int(np.argmax(after < best)) if np.any(after < best) else len(after)
        return dip < len(after) and bool(np.any(after[dip:] == best))
    if what == 'timeouts':
        return result.timeouts >= 1
    raise ValueError(f'unknown evidence {what!r}')


def check_row(row: Row, result: RowResult) -> None:
    """Assert everything the module promises for one row."""
    status, reason = result.first
    assert any(status is want and text in reason for want, text in row.outcomes), (
        f'{row.name}: the goal ended {status.name} ({reason!r}), allowed: {row.outcomes}')
    assert result.recovery[-1][0] is GoalStatus.SUCCEEDED and all(
        r == MISSED[0] and MISSED[1] in why for r, why in result.recovery[:-1]), (
        f'{row.name}: the goals after the fault ended {result.recovery}')
    # Every fallback a goal names is in the KRC's record, as often as the goals name it (the
    # record of a killed simulator is lost: only the new one's fallbacks count there).
    fallbacks = Counter(t['reason'] for t in result.summary['transitions']
                        if t['phase'] == 'FAULT')
    goals = ([] if row.action == 'kill' else [result.first]) + result.recovery
    named = Counter(krc for _, why in goals for text, krc in KRC_REASONS.items()
                    if f'({text})' in why)
    assert all(fallbacks[k] >= n for k, n in named.items()), (
        f'{row.name}: the goals name fallbacks {dict(named)}, the KRC recorded '
        f'{dict(fallbacks)}')
    assert fault_evidence(row, result), f'{row.name}: no sign of the fault {row.evidence}'
    assert_executed_within_limits(result.record, CYCLE_MS * 1e-3)


@pytest.mark.parametrize('row', ROWS, ids=[row.name for row in ROWS])
def test_fault_campaign(tmp_path, row):
    """One row: a true outcome and reason, the fault seen, recovery, no limit broken."""
    check_row(row, run_row(tmp_path, row))
