# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The goal vocabulary of the node and lwr4_move, and the node's goal bookkeeping (no ROS)."""

from __future__ import annotations

from dataclasses import dataclass

from lwr4_fri_bridge.loop.messages import GoalStatus
from lwr4_fri_bridge.ros.goal_status import GoalReport, GoalState, GoalTracker


@dataclass
class _Handle:
    """A goal handle as the loop client hands it out: a status and a reason."""

    status: GoalStatus = GoalStatus.PENDING
    reason: str = ''


def test_goal_state_is_the_loop_status_plus_refused():
    """Every loop status maps to the state of the same name and value; REFUSED comes last."""
    for status in GoalStatus:
        state = GoalState.of(status)
        assert (state.name, int(state)) == (status.name, int(status))
        assert state.done == status.done
    assert [s.name for s in GoalState] == [s.name for s in GoalStatus] + ['REFUSED']
    assert GoalState.REFUSED.done and GoalState.REFUSED.failed and GoalState.FAILED.failed
    assert not GoalState.CANCELLED.failed and not GoalState.SUCCEEDED.failed
    assert GoalState.parse('CANCELLED') is GoalState.CANCELLED
    assert GoalState.parse('') is None and GoalState.parse('done') is None


def test_report_round_trips_through_the_motion_status_keys():
    """What the node writes for the last goal, lwr4_move reads back unchanged."""
    report = GoalReport('move_linear', GoalState.REFUSED, 'out of reach', 1_700_000_000_123)
    values = GoalReport.last_values(report)
    assert values == {'last_goal': 'move_linear', 'last_outcome': 'REFUSED',
                      'last_reason': 'out of reach', 'last_goal_stamp_ns': '1700000000123'}
    assert GoalReport.from_last_values(values) == report
    assert GoalReport.last_values(None) == {'last_goal': '', 'last_outcome': '',
                                            'last_reason': '', 'last_goal_stamp_ns': '0'}
    assert GoalReport.from_last_values(GoalReport.last_values(None)) is None
    assert GoalReport.from_last_values({}) is None
    assert report.summary() == 'move_linear refused (out of reach)'
    assert GoalReport('commands', GoalState.SUCCEEDED).summary() == 'commands succeeded'


def test_tracker_reports_the_newest_goal_in_flight_and_the_newest_ended():
    """The newest running goal is active; of those ended, the newest is the last."""
    tracker = GoalTracker()
    assert tracker.poll() == (None, None)
    first, second = _Handle(), _Handle(GoalStatus.ACTIVE)
    tracker.track(first, 'joint_command', 1)
    tracker.track(second, 'move_to_pose', 2)
    assert tracker.poll() == (GoalReport('move_to_pose', GoalState.ACTIVE, '', 2), None)
    second.status, second.reason = GoalStatus.SUCCEEDED, 'reached'
    first.status, first.reason = GoalStatus.CANCELLED, 'superseded by goal 2'
    assert tracker.poll() == (None, GoalReport('move_to_pose', GoalState.SUCCEEDED, 'reached', 2))
    refused = tracker.refuse('cartesian_goal', 'unknown goal frame', 3)
    assert tracker.poll() == (None, refused)


def test_a_goal_that_ends_before_the_next_is_tracked_is_still_reported():
    """A goal that ends between two polls is not lost when a new goal arrives meanwhile."""
    tracker = GoalTracker()
    done = _Handle()
    tracker.track(done, 'joint_command', 1)
    done.status, done.reason = GoalStatus.FAILED, 'the KRC fell back to monitor mode'
    tracker.track(_Handle(GoalStatus.PENDING), 'joint_command', 2)
    active, last = tracker.poll()
    assert active.stamp_ns == 2 and active.state is GoalState.PENDING
    assert last == GoalReport('joint_command', GoalState.FAILED, done.reason, 1)


def test_tracker_follows_at_most_keep_goals():
    """Beyond ``keep`` goals in flight the oldest is let go, never reported."""
    tracker = GoalTracker(keep=2)
    handles = [_Handle() for _ in range(3)]
    for stamp, handle in enumerate(handles):
        tracker.track(handle, 'joint_command', stamp)
    handles[0].status = GoalStatus.SUCCEEDED
    assert tracker.poll()[1] is None
    handles[1].status = GoalStatus.SUCCEEDED
    assert tracker.poll()[1].stamp_ns == 1


def test_a_handle_tracked_with_every_command_of_a_jog_is_one_goal():
    """A jog's handle, tracked once per command, fails once and pushes no other goal out."""
    tracker = GoalTracker(keep=3)
    move, jog = _Handle(GoalStatus.ACTIVE), _Handle(GoalStatus.ACTIVE)
    tracker.track(move, 'joint_command', 1)
    for _ in range(10):
        tracker.track(jog, 'jog/joint', 0)
    jog.status, jog.reason = GoalStatus.FAILED, 'the KRC fell back to monitor mode'
    assert tracker.poll() == (GoalReport('joint_command', GoalState.ACTIVE, '', 1),
                              GoalReport('jog/joint', GoalState.FAILED,
                                         'the KRC fell back to monitor mode', 0))
    assert len(tracker.take_failed()) == 1
