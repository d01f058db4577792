# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The node's /diagnostics and ~/motion_status messages, built from snapshots (no spinning)."""

from __future__ import annotations

from pathlib import Path
import re

from diagnostic_msgs.msg import DiagnosticStatus
from lwr4_fri_bridge.loop.messages import LoopState, MotionKind, Snapshot
from lwr4_fri_bridge.robot_types import FriQuality, FriState
from lwr4_fri_bridge.ros.diagnostics import link_status, motion_status, STALE_AFTER_S
from lwr4_fri_bridge.ros.goal_status import GoalReport, GoalState

INTERFACE_DOC = Path(__file__).resolve().parent.parent / 'msg_docs' / 'ros_interface.md'
IDENTITY = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)


#: An arm in command mode on a perfect link, running a joint motion.
HEALTHY = Snapshot(
    cycle=1200, stamp_ns=1_700_000_000_000_000_000, state=LoopState.COMMAND,
    fri_state=FriState.CMD, quality=FriQuality.PERFECT, control=1, power=0x7f, drive_error=0,
    drive_warning=0, krl_phase=3, krl_reason=0, dt=0.004, q_msr=(0.0,) * 7, qd_est=(0.0,) * 7,
    tau_msr=(0.0,) * 7, tau_ext=(0.0,) * 7, ft_ext=(0.0,) * 6, q_cmd=(0.0,) * 7,
    q_krc_cmd=(0.0,) * 7, krc_tcp=IDENTITY, tcp=IDENTITY, tool='flange', answer_rate=0.99875,
    latency=0.0012345, jitter=0.0000456, miss_rate=0.00125, miss_counter=3,
    rx_period_s=0.0040012, answer_time_s=0.0000187, lost=2, duplicates=1, stale=0, rejected=4,
    foreign=5, timeouts=0, guard_trips=1, guard_rule='velocity', motion=MotionKind.JOINT,
    goal_id=17, override=0.5, fault='')


#: Wall-clock time 4 ms after HEALTHY's measurement, ns.
NOW = HEALTHY.stamp_ns + 4_000_000


def _snapshot(**changes) -> Snapshot:
    """Return :data:`HEALTHY` with ``changes`` (field names as keywords)."""
    return HEALTHY._replace(**changes)


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_link_status_before_the_first_measurement_is_an_error():
    """No snapshot yet: ERROR with the reason, no values."""
    status = link_status(None, now_ns=NOW)
    assert (status.name, status.hardware_id) == ('lwr4_fri_bridge: FRI link', 'lwr4')
    assert status.level == DiagnosticStatus.ERROR
    assert status.message == 'no measurement from the KRC yet' and status.values == []


def test_link_status_of_a_healthy_link_carries_the_statistics():
    """Command mode, perfect quality: OK; the counters in their units and formats."""
    status = link_status(_snapshot(), now_ns=NOW)
    assert status.level == DiagnosticStatus.OK
    assert status.message == 'command, quality PERFECT'
    values = _values(status)
    assert values == {
        'loop state': 'COMMAND', 'FRI state': 'CMD', 'quality': '3', 'KRL phase': '3',
        'KRL fallback reason': '0', 'KRC answer rate': '0.9988', 'KRC latency [ms]': '1.234',
        'KRC jitter [ms]': '0.046', 'KRC miss rate': '0.0013', 'KRC miss counter': '3',
        'receive period [ms]': '4.001', 'answer time [us]': '18.7', 'cycle [ms]': '4.0',
        'lost measurements': '2', 'duplicated': '1', 'out of order': '0',
        'rejected datagrams': '4', 'foreign datagrams': '5', 'link timeouts': '0',
        'guard trips': '1', 'last guard rule': 'velocity', 'drive power': '0x7f',
        'drive errors': '0x00', 'drive warnings': '0x00', 'speed override': '0.50',
        'tool': 'flange', 'fault': '', 'control_mode': 'position',
        'joint_stiffness': '0 0 0 0 0 0 0',
        'joint_damping': '0 0 0 0 0 0 0', 'cartesian_stiffness': '0 0 0 0 0 0',
        'cartesian_damping': '0 0 0 0 0 0', 'additional_torque': '0 0 0 0 0 0 0',
        'additional_wrench': '0 0 0 0 0 0'}


def test_status_names_carry_the_node_name_and_namespace():
    """Two arms side by side publish /diagnostics entries told apart by name."""
    node = 'left/lwr4_fri_bridge'
    assert link_status(None, now_ns=NOW, node=node).name == 'left/lwr4_fri_bridge: FRI link'
    assert motion_status(None, None, None, now_ns=NOW, node=node).name == (
        'left/lwr4_fri_bridge: motion')


def test_link_status_levels():
    """Drive errors and lost links are errors; fallbacks and a poor link are warnings."""
    cases = [
        ({'drive_error': 0x12}, DiagnosticStatus.ERROR,
         'command, quality PERFECT, drive error 0x12'),
        ({'state': LoopState.WAITING}, DiagnosticStatus.ERROR, 'waiting: no measurements'),
        ({'state': LoopState.FAULTED, 'fault': 'the KRC fell back to monitor mode'},
         DiagnosticStatus.WARN, 'faulted, quality PERFECT: the KRC fell back to monitor mode'),
        ({'state': LoopState.MONITOR, 'quality': FriQuality.BAD}, DiagnosticStatus.WARN,
         'monitor, quality BAD'),
        ({'state': LoopState.MONITOR, 'quality': FriQuality.OK}, DiagnosticStatus.OK,
         'monitor, quality OK'),
    ]
    for changes, level, message in cases:
        status = link_status(_snapshot(**changes), now_ns=NOW)
        assert (status.level, status.message) == (level, message), changes


def test_link_status_names_values_outside_the_enums_by_number():
    """A quality or FRI state that no enum member has is shown as its number."""
    status = link_status(_snapshot(quality=7, fri_state=9), now_ns=NOW)
    assert status.message == 'command, quality 7'
    assert _values(status)['FRI state'] == '9' and _values(status)['quality'] == '7'


def test_motion_status_before_anything_happened():
    """No snapshot, no goal: waiting, idle, no last goal; every key present, in order."""
    status = motion_status(None, None, None, now_ns=NOW)
    assert (status.name, status.level) == ('lwr4_fri_bridge: motion', DiagnosticStatus.OK)
    assert status.message == 'waiting, idle; last goal: none'
    assert [(kv.key, kv.value) for kv in status.values] == [
        ('state', 'WAITING'), ('motion', 'IDLE'), ('active_goal', ''),
        ('active_goal_stamp_ns', '0'), ('active_reason', ''), ('last_goal', ''),
        ('last_outcome', ''), ('last_reason', ''), ('last_goal_stamp_ns', '0'), ('fault', ''),
        ('control_mode', ''), ('joint_stiffness', ''), ('joint_damping', ''),
        ('cartesian_stiffness', ''), ('cartesian_damping', ''), ('additional_torque', ''),
        ('additional_wrench', '')]


def test_motion_status_reports_the_active_and_the_last_goal():
    """The active goal's input and stamp; the last goal's outcome, reason and stamp."""
    active = GoalReport('move_linear', GoalState.ACTIVE, 'linear', 222)
    last = GoalReport('joint_command', GoalState.CANCELLED, 'superseded by goal 9', 111)
    status = motion_status(_snapshot(motion=MotionKind.LINEAR), active, last, now_ns=NOW)
    assert status.level == DiagnosticStatus.OK
    assert status.message == ('command, linear; last goal: joint_command cancelled '
                              '(superseded by goal 9)')
    assert _values(status) == {
        'state': 'COMMAND', 'motion': 'LINEAR', 'active_goal': 'move_linear',
        'active_goal_stamp_ns': '222', 'active_reason': 'linear', 'last_goal': 'joint_command',
        'last_outcome': 'CANCELLED', 'last_reason': 'superseded by goal 9',
        'last_goal_stamp_ns': '111', 'fault': '', 'control_mode': 'position',
        'joint_stiffness': '0 0 0 0 0 0 0',
        'joint_damping': '0 0 0 0 0 0 0', 'cartesian_stiffness': '0 0 0 0 0 0',
        'cartesian_damping': '0 0 0 0 0 0', 'additional_torque': '0 0 0 0 0 0 0',
        'additional_wrench': '0 0 0 0 0 0'}


def test_motion_status_says_why_an_active_jog_does_not_move():
    """A jog held at a limit says so in the message and in ``active_reason``."""
    why = 'joint jog stopped: A1 at its upper end 168.0 deg (joint range minus the margin)'
    active = GoalReport('jog/joint', GoalState.ACTIVE, why, 7)
    status = motion_status(_snapshot(motion=MotionKind.JOG_JOINT), active, None, now_ns=NOW)
    assert status.message == f'command, jog_joint ({why}); last goal: none'
    assert _values(status)['active_reason'] == why


def test_motion_status_warns_after_a_failure_or_refusal():
    """A failed or refused last goal raises the level to WARN; the fault is shown."""
    for state in (GoalState.FAILED, GoalState.REFUSED):
        last = GoalReport('cartesian_goal', state, 'out of reach', 5)
        snap = _snapshot(state=LoopState.FAULTED, motion=MotionKind.IDLE, fault='fell back')
        status = motion_status(snap, None, last, now_ns=NOW)
        assert status.level == DiagnosticStatus.WARN
        assert _values(status)['last_outcome'] == state.name
        assert _values(status)['fault'] == 'fell back'


def test_motion_status_is_equal_for_equal_inputs_only():
    """The node publishes on change: equal inputs give equal messages, a change differs."""
    last = GoalReport('commands', GoalState.SUCCEEDED, 'reached', 0)
    snap = _snapshot()
    status = motion_status(snap, None, last, now_ns=NOW)
    assert status == motion_status(_snapshot(cycle=9999), None, last, now_ns=NOW + 5_000_000)
    assert status != motion_status(snap, None, None, now_ns=NOW)
    assert status != motion_status(snap, GoalReport('jog/joint', GoalState.ACTIVE, '', 1), last,
                                   now_ns=NOW)


def test_a_silent_krc_shows_as_a_lost_link_not_as_the_last_state():
    """No snapshot for over STALE_AFTER_S: ERROR, and the loop is waiting, idle."""
    silent = HEALTHY.stamp_ns + int((STALE_AFTER_S + 1.25) * 1e9)
    status = link_status(HEALTHY, now_ns=silent)
    assert status.level == DiagnosticStatus.ERROR
    assert status.message == 'waiting: no measurement for 2.2 s'
    assert _values(status)['loop state'] == 'WAITING'
    assert _values(status)['lost measurements'] == '2'  # the counters of the last measurement
    motion = motion_status(HEALTHY, None, None, now_ns=silent)
    assert (_values(motion)['state'], _values(motion)['motion']) == ('WAITING', 'IDLE')
    assert motion == motion_status(HEALTHY, None, None, now_ns=silent + 10**9)
    just_in_time = HEALTHY.stamp_ns + int(STALE_AFTER_S * 1e9)
    assert link_status(HEALTHY, now_ns=just_in_time).level == DiagnosticStatus.OK
    assert _values(motion_status(HEALTHY, None, None, now_ns=just_in_time))['state'] == 'COMMAND'


def test_motion_status_keys_and_outcomes_are_the_documented_ones():
    """ros_interface.md names the keys of motion_status in order, and the ended states."""
    row = next(line for line in INTERFACE_DOC.read_text().splitlines()
               if line.startswith('| `~/motion_status`'))
    keys = row.split(' keys ', 1)[1].split(';', 1)[0]
    status = motion_status(None, None, None, now_ns=NOW)
    assert re.findall(r'`(\w+)`', keys) == [kv.key for kv in status.values]
    outcomes = re.search(r'`last_outcome` \(([A-Z, ]+)\)', keys).group(1).split(', ')
    assert outcomes == [state.name for state in GoalState if state.done]
