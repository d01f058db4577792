# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The pendant's pure parts: key hold, goal entry, step targets, view text (no ROS, no UI)."""

import math
import time

from lwr4_fri_bridge.errors import ConfigError
from lwr4_fri_bridge.kinematics import forward_kinematics
from lwr4_fri_bridge.kinematics.pose import kuka_from_matrix, matrix_from_kuka
from lwr4_fri_bridge.robot_types import LWR4_LIMITS
from lwr4_fri_bridge.ros.pendant import arm_view, goals, keys, view
from lwr4_fri_bridge.ros.pendant.jog_hold import (DELAY_WINDOW, FIRST_HOLD_MARGIN_S,
                                                  FIRST_HOLD_S, INTERVAL_WINDOW, JogHold,
                                                  key_time, LATE_REPEAT_S, Press,
                                                  repeat_hold_for, REPEAT_HOLD_S)
from lwr4_fri_bridge.ros.pendant.jogger import Jogger
from lwr4_fri_bridge.ros.pendant.waypoints import Waypoints
import numpy as np
import pytest

J = ('joint', 0, 1, False)
K = ('joint', 0, -1, False)


def test_a_first_press_is_held_until_a_repeat_is_due_then_briefly_after_each():
    """First event: held FIRST_HOLD_S; after a repeat only REPEAT_HOLD_S."""
    hold = JogHold(learn=False)
    assert hold.press(J, 10.0) is Press.NEW
    assert hold.current(10.0 + FIRST_HOLD_S - 0.01) == J
    assert hold.press(J, 10.4) is Press.REPEAT
    assert hold.current(10.4 + REPEAT_HOLD_S - 0.001) == J
    assert hold.current(10.4 + REPEAT_HOLD_S + 0.001) is None
    assert hold.press(J, 11.0) is Press.NEW  # after the hold ran out: a new press


def test_the_first_hold_is_learnt_from_the_terminals_repeat_delay():
    """After one held key, a tap is held for the measured delay plus a margin."""
    hold = JogHold()
    hold.press(J, 0.0)
    hold.press(J, 0.25)                       # the terminal repeats after 250 ms
    assert hold.first_hold_s == pytest.approx(0.25 + FIRST_HOLD_MARGIN_S)
    hold.press(J, 0.28)
    assert hold.first_hold_s == pytest.approx(0.25 + FIRST_HOLD_MARGIN_S)  # learnt once


def _held(hold: JogHold, first: float, times: list[float]) -> list[Press]:
    """Press J at ``first`` and at each of ``times``; return what each repeat was."""
    hold.press(J, first)
    return [hold.press(J, t) for t in times]


def test_the_repeat_hold_is_learnt_from_the_terminals_repeat_interval():
    """80 ms until two repeats gave an interval, then 1.25 x the interval + 5 ms."""
    hold = JogHold()
    assert _held(hold, 0.0, [0.3]) == [Press.REPEAT]
    assert hold.repeat_hold_s == REPEAT_HOLD_S and hold.repeat_interval_s is None
    repeats = [0.3 + 0.033 * k for k in range(1, 10)]
    assert all(p is Press.REPEAT for p in [hold.press(J, t) for t in repeats])
    assert hold.repeat_interval_s == pytest.approx(0.033)
    assert hold.repeat_hold_s == pytest.approx(0.04625)
    last = repeats[-1]
    assert hold.current(last + 0.046) == J and hold.current(last + 0.047) is None


def test_the_learnt_repeat_hold_is_bounded():
    """1.25 x interval + 5 ms within 45..120 ms."""
    assert repeat_hold_for(0.033) == pytest.approx(0.04625)
    assert repeat_hold_for(0.06) == pytest.approx(0.08)
    assert repeat_hold_for(0.01) == pytest.approx(0.045)
    assert repeat_hold_for(0.0) == pytest.approx(0.045)
    assert repeat_hold_for(0.1) == pytest.approx(0.12)
    hold = JogHold()
    _held(hold, 0.0, [0.3, 0.301, 0.302])        # two repeats 1 ms apart (a burst)
    assert hold.repeat_hold_s == pytest.approx(0.045)


def test_one_early_repeat_does_not_make_the_jog_stutter():
    """A repeat 12 ms early shortens no hold: the next one, on time again, still holds."""
    hold = JogHold()
    times = [0.3 + 0.040 * k for k in range(6)]  # a terminal repeating every 40 ms: 55 ms hold
    times[3] -= 0.012                            # 28 ms after the one before, 52 ms before
    assert _held(hold, 0.0, times) == [Press.REPEAT] * len(times)
    assert hold.repeat_interval_s == pytest.approx(0.052)


def test_a_late_repeat_lengthens_the_hold_until_it_leaves_the_window():
    """The hold follows the longest of the last INTERVAL_WINDOW intervals."""
    hold = JogHold()
    _held(hold, 0.0, [0.3, 0.333, 0.378])        # 33 ms, then 45 ms
    assert hold.repeat_hold_s == pytest.approx(repeat_hold_for(0.045))
    t = 0.378
    for _ in range(INTERVAL_WINDOW - 1):
        t += 0.033
        hold.press(J, t)
    assert hold.repeat_hold_s == pytest.approx(repeat_hold_for(0.045))
    hold.press(J, t + 0.033)                     # the 45 ms interval leaves the window
    assert hold.repeat_hold_s == pytest.approx(repeat_hold_for(0.033))


def test_a_late_repeat_restarts_the_jog_and_lengthens_the_hold():
    """A repeat 70 ms after the last (hold 46 ms) is NEW, then held 1.25 x 70 + 5 ms."""
    hold = JogHold()
    assert _held(hold, 0.0, [0.3, 0.333, 0.366]) == [Press.REPEAT] * 3
    assert hold.current(0.366 + 0.047) is None           # the jog brakes here
    assert hold.press(J, 0.436) is Press.NEW             # and restarts at once
    assert hold.repeat_hold_s == pytest.approx(repeat_hold_for(0.07))
    assert hold.current(0.436 + 0.092) == J              # not the first hold: 92.5 ms
    assert hold.current(0.436 + 0.093) is None
    assert hold.press(J, 0.469) is Press.REPEAT
    assert hold.first_hold_s == pytest.approx(0.3 + FIRST_HOLD_MARGIN_S)


def test_a_stall_between_repeats_does_not_teach_a_short_first_hold():
    """A gap longer than LATE_REPEAT_S but shorter than the first hold teaches nothing."""
    hold = JogHold()
    _held(hold, 0.0, [0.3, 0.333, 0.366])
    learnt = hold.first_hold_s
    stall = 0.366 + LATE_REPEAT_S + 0.05
    assert hold.press(J, stall) is Press.NEW             # held for the first hold again
    assert hold.current(stall + learnt - 0.001) == J
    assert hold.press(J, stall + 0.033) is Press.REPEAT  # the next repeat, 33 ms on
    assert hold.first_hold_s == pytest.approx(learnt)    # not 33 ms + the margin


def test_one_short_first_gap_does_not_shorten_the_first_hold():
    """The first hold follows the longest of the last DELAY_WINDOW delays."""
    hold = JogHold()
    _held(hold, 0.0, [0.3])
    _held(hold, 5.0, [5.05])       # the first event taken 250 ms late, the repeat on time
    assert hold.first_hold_s == pytest.approx(0.3 + FIRST_HOLD_MARGIN_S)
    for k in range(DELAY_WINDOW):  # the terminal's delay is now 250 ms
        _held(hold, 10.0 + k, [10.25 + k])
    assert hold.first_hold_s == pytest.approx(0.25 + FIRST_HOLD_MARGIN_S)


def test_the_learnt_repeat_hold_stays_for_the_next_key_and_not_without_learning():
    """The interval is the terminal's: kept after a release; learn=False keeps 80 ms."""
    hold = JogHold()
    _held(hold, 0.0, [0.3, 0.333, 0.366])
    hold.release()
    assert _held(hold, 5.0, [5.3]) == [Press.REPEAT]
    assert hold.current(5.3 + 0.046) == J and hold.current(5.3 + 0.047) is None
    fixed = JogHold(learn=False)
    _held(fixed, 0.0, [0.3, 0.333, 0.366])
    assert fixed.repeat_hold_s == REPEAT_HOLD_S and fixed.first_hold_s == FIRST_HOLD_S


def test_a_key_counts_from_when_it_came_not_when_the_app_took_it():
    """The event's own stamp if it is recent, else the App's clock."""
    assert key_time(9.98, 10.0) == 9.98
    assert key_time(None, 10.0) == 10.0
    assert key_time(10.5, 10.0) == 10.0       # in the future: another clock
    assert key_time(2.0, 10.0) == 10.0        # too old: another clock


def test_the_jogger_restarts_for_a_repeat_handled_after_its_hold_ran_out():
    """A repeat that came within its hold but was handled late is sent at once."""
    sent = []
    jogger = Jogger(lambda command, moving: sent.append((command, moving)),
                    JogHold(first_hold_s=0.3, repeat_hold_s=60.0, learn=False), period_s=60.0)
    try:
        t = time.monotonic()
        assert jogger.key(J, t - 0.5) is Press.NEW      # handled after its hold: not sent
        assert sent == []
        assert jogger.key(J, t - 0.25) is Press.REPEAT  # came within it: held 60 s from then
        assert sent[0] == (J, True)
        assert jogger.key(K, t) is Press.NEW            # another key: a zero, then it
        assert (J, False) in sent and sent[-1] == (K, True)
    finally:
        jogger.close()
    assert sent[-1] == (K, False)


def test_another_key_or_a_release_ends_the_hold():
    """A different key is a new press; release() ends the hold at once."""
    hold = JogHold()
    hold.press(J, 0.0)
    assert hold.press(K, 0.1) is Press.NEW and hold.current(0.1) == K
    assert hold.release() == K and hold.current(0.1) is None and hold.release() is None


def test_joint_goal_entry_reads_degrees_and_a_speed():
    """Seven numbers in degrees, commas allowed, an optional speed %."""
    q, speed = goals.parse_joint_goal('10, 20 0 -45 5 30 15 50%')
    assert [math.degrees(v) for v in q] == pytest.approx([10, 20, 0, -45, 5, 30, 15])
    assert speed == 50.0
    assert goals.parse_joint_goal('0 0 0 0 0 0 0')[1] is None
    for bad, why in (('1 2 3', 'needs 7 numbers'), ('1 2 3 4 5 6 x', 'could not convert'),
                     ('0 0 0 0 0 0 0 0%', 'outside 1..100'), ('0 0 0 0 0 0 nan', 'finite')):
        with pytest.raises(goals.GoalEntryError, match=why):
            goals.parse_joint_goal(bad)


def test_cartesian_goal_entry_words_set_its_options():
    """Frame, PTP/LIN and speed words override the defaults; six numbers are needed."""
    default = goals.CartesianGoal((0.0,) * 6, 'world', False, None)
    goal = goals.parse_cartesian_goal('550 120 650 50 -10 100 tool LIN 30%', default)
    assert goal == goals.CartesianGoal((550, 120, 650, 50, -10, 100), 'tool', True, 30.0)
    assert goals.parse_cartesian_goal('1 2 3 4 5 6', default).frame == 'world'
    with pytest.raises(goals.GoalEntryError, match='needs 6 numbers'):
        goals.parse_cartesian_goal('1 2 3 4 5 base', default)


def test_entry_text_reads_back_as_the_same_goal():
    """The entry is filled with the current values in a form it reads back."""
    q = (0.1, -0.2, 0.0, 1.0, 0.5, -0.7, 2.0)
    back, _ = goals.parse_joint_goal(goals.joint_entry_text(q))
    assert back == pytest.approx(q, abs=math.radians(0.006))
    pose = (550.123, 120.0, 650.0, 50.0, -10.0, 100.0)
    default = goals.CartesianGoal((0.0,) * 6)
    assert goals.parse_cartesian_goal(goals.pose_entry_text(pose), default).values == \
        pytest.approx(pose, abs=0.006)


@pytest.mark.parametrize('axis', range(6))
@pytest.mark.parametrize('tool_frame', [False, True])
def test_a_cartesian_step_moves_or_turns_by_the_step_about_the_keyed_axis(axis, tool_frame):
    """A step of 2 (mm or deg) along or about one axis of the base or the tool."""
    tcp = forward_kinematics((0.3, 0.5, 0.0, -1.0, 0.2, 0.8, 0.1))
    target = matrix_from_kuka(goals.cartesian_step_target(tcp, axis, 2.0, tool_frame))
    frame = tcp[:3, :3] if tool_frame else np.eye(3)
    if axis < 3:
        assert target[:3, 3] - tcp[:3, 3] == pytest.approx(frame[:, axis] * 0.002, abs=1e-9)
        assert target[:3, :3] == pytest.approx(tcp[:3, :3], abs=1e-9)
    else:
        assert target[:3, 3] == pytest.approx(tcp[:3, 3], abs=1e-9)
        rel = tcp[:3, :3].T @ target[:3, :3] if tool_frame else target[:3, :3] @ tcp[:3, :3].T
        about = {3: 2, 4: 1, 5: 0}[axis]
        assert rel[about, about] == pytest.approx(1.0)
        assert math.degrees(math.acos((np.trace(rel) - 1) / 2)) == pytest.approx(2.0)
        assert goals.kuka_distance(kuka_from_matrix(tcp), kuka_from_matrix(target))[1] == \
            pytest.approx(2.0)


def test_joint_lines_show_degrees_bars_and_near_limit_marks():
    """One line per joint; the bar's mark moves with the value; near a limit: !."""
    q = [0.0, math.radians(119.0), 0.0, 0.0, 0.0, 0.0, math.radians(-169.5)]
    lines = view.joint_lines(q, LWR4_LIMITS.lower, LWR4_LIMITS.upper, 21)
    assert view.pose_lines('base', (1, 2, 3, 4, 5, 6))[0] == \
        'base  X    +1.0 Y    +2.0 Z    +3.0 mm'
    assert len(lines) == 7 and lines[0].startswith('A1    +0.00 ')
    assert '----------|----------' in lines[0]
    assert '+119.00!' in lines[1] and lines[1].count('|') == 1
    assert '-169.50!' in lines[6] and '|----' in lines[6]
    assert all('---' in line for line in view.joint_lines(None, LWR4_LIMITS.lower,
                                                          LWR4_LIMITS.upper))


def test_status_lines_say_how_the_last_goal_ended():
    """A refusal is bad and carries its reason; no goal yet says so."""
    status = {'state': 'COMMAND', 'motion': 'JOINT', 'active_goal': 'joint_command',
              'last_goal': 'move_to_pose', 'last_outcome': 'REFUSED',
              'last_reason': 'unreachable: 4.2 m away', 'last_goal_stamp_ns': '5'}
    assert view.outcome_line(status) == (
        'last goal: move_to_pose REFUSED: unreachable: 4.2 m away', True)
    assert view.motion_line(status) == 'COMMAND JOINT (joint_command)'
    assert view.outcome_line({}) == ('last goal: none', False)
    live = view.Live(link={'FRI state': 'CMD', 'quality': '3', 'KRC answer rate': '0.9990',
                           'KRC miss counter': '3', 'loop state': 'COMMAND'},
                     override=0.25, tool='tool1')
    assert view.link_line(live) == ('FRI CMD PERFECT  answers 99.9 %  missed 3  '
                                    'loop COMMAND')
    assert view.settings_line(live) == 'override 25 %  tool tool1'


def test_the_key_map_has_the_thesis_keys_and_no_key_twice():
    """1/2 A1 ... q/w A6 in FRI order; command keys do not collide with jog keys."""
    order = sorted(keys.JOINT_KEYS, key=lambda k: (keys.JOINT_KEYS[k][0], keys.JOINT_KEYS[k][1]))
    assert order == ['1', '2', '3', '4', 'e', 'r', '5', '6', '7', '8', '9', '0', 'q', 'w']
    command_keys = [c.key for c in keys.COMMANDS]
    assert len(set(command_keys)) == len(command_keys)
    assert not set(command_keys) & (set(keys.JOINT_KEYS) | set(keys.CARTESIAN_KEYS))
    assert keys.command_for('left_square_bracket') == 'step_down'
    assert keys.command_for('space') == keys.command_for('escape') == 'stop'


def test_waypoints_record_rename_delete_and_round_trip_through_yaml(tmp_path):
    """Names P1, P2 ...; unique names; the YAML file reads back the same list."""
    points = Waypoints()
    q = (0.1, 0.2, 0.0, -1.0, 0.3, 0.9, -0.4)
    assert points.record(q, (550, 120, 650, 50, -10, 100), 'flange').name == 'P1'
    assert points.record(q, (360, 630, 465, 175, 25, 150), 'tool1').name == 'P2'
    points.rename(0, 'home')
    with pytest.raises(ValueError, match='already'):
        points.rename(1, 'home')
    with pytest.raises(ValueError, match='one word'):
        points.rename(1, 'two words')
    assert points.record(q, (1, 2, 3, 4, 5, 6), 'flange').name == 'P1'
    assert points.delete(2).name == 'P1'
    path = tmp_path / 'w.yaml'
    points.save(path)
    back = Waypoints.load(path)
    assert [p.name for p in back.points] == ['home', 'P2']
    for a, b in zip(points.points, back.points):
        assert a.joints == pytest.approx(b.joints, abs=1e-7)  # 1e-6 deg in the file
        assert a.pose == pytest.approx(b.pose) and a.tool == b.tool
    assert 'joints_deg' in path.read_text()


@pytest.mark.parametrize('text, why', [
    ('waypoints: 3', 'needs a list'),
    ('waypoints:\n  - {name: a, joints_deg: [1, 2], pose_base: [1, 2, 3, 4, 5, 6]}',
     'entry 1: joints_deg needs 7'),
    ('waypoints:\n  - {name: a, pose_base: [1, 2, 3, 4, 5, 6]}', 'entry 1: needs name'),
    ('waypoints: [', 'waypoints file'),
])
def test_a_bad_waypoints_file_says_what_is_wrong(tmp_path, text, why):
    """A malformed file is refused with the entry and what it lacks."""
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=why):
        Waypoints.load(path)


def test_the_arm_views_show_the_chain_from_its_frames():
    """Upright: one column in the side view; A2 at 90 deg: a row; elbow up vs down differ."""
    upright = arm_view.side_view((0.0,) * 7, 21, 12)
    columns = {line.index(ch) for line in upright for ch in 'SEWT' if ch in line}
    assert len(columns) == 1 and ''.join(upright).count('T') == 1
    flat = arm_view.side_view((0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0), 61, 12)
    row = next(line for line in flat if 'T' in line)
    assert 'S' in row and 'E' in row and 'W' in row     # the arm lies at shoulder height
    top = arm_view.top_view((math.pi / 2, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0), 21, 11)
    column = {line.index('T') for line in top if 'T' in line}
    assert column == {10}                             # along y: straight above/below the base
    up = (0.0, 0.6, 0.0, -1.2, 0.0, 0.0, 0.0)
    down = (0.0, -0.6, 0.0, 1.2, 0.0, 0.0, 0.0)
    elbow_row = [next(i for i, line in enumerate(arm_view.side_view(q, 31, 15)) if 'E' in line)
                 for q in (up, down)]
    assert elbow_row[0] == elbow_row[1]               # mirrored, the elbow as high
    assert arm_view.side_view(up, 31, 15) != arm_view.side_view(down, 31, 15)
    text = arm_view.arm_views(up, 40, 8)
    assert text.splitlines()[0].startswith('top') and len(text.splitlines()) == 8
