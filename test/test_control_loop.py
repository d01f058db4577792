# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The control loop against the simulator process over loopback UDP (no ROS)."""

from __future__ import annotations

import importlib.util
import math
import os
from pathlib import Path
import signal
import subprocess
import time

from lwr4_fri_bridge.errors import (EndpointError, JointLimitError, KinematicsError,
                                    MotionError, StateRingError)
from lwr4_fri_bridge.fri.endpoint import FriEndpoint
from lwr4_fri_bridge.kinematics import forward_kinematics
from lwr4_fri_bridge.kinematics.pose import quaternion_from_matrix
from lwr4_fri_bridge.loop.client import LoopClient
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.messages import GoalStatus, LoopState, MotionKind
from lwr4_fri_bridge.loop.ring import ring_directory, ring_path, RingReader, StateRing
from lwr4_fri_bridge.loop.ring_record import decode
from lwr4_fri_bridge.loop.transport import PROCESS_MODULE
from lwr4_fri_bridge.motion import MotionLimits, stream_violations
import numpy as np
import pytest
from sim_helpers import sim_command

# 4 ms: the invariants hold at any cycle time, and on a shared 2-vCPU machine a 1 ms cycle
# sees scheduling stalls long enough to miss two answers (the benchmarks measure 1 ms).
CYCLE_MS = 4
DT = CYCLE_MS * 1e-3
LIMITS = MotionLimits.default()
STATE_CMD = 2


class Rig:
    """A control loop (thread or process transport) driving a simulator process."""

    def __init__(self, tmp: Path, sim_args: tuple[str, ...] = (), transport: str = 'process',
                 cycle_ms: int = CYCLE_MS, state_ring: str = '') -> None:
        """Start the loop on an ephemeral port and the simulator aimed at it."""
        config = LoopConfig(bind_address='127.0.0.1', port=0, state_ring=state_ring)
        self.client = (LoopClient.in_thread(config) if transport == 'thread'
                       else LoopClient.in_process(config))
        self.record = tmp / 'record.npz'
        self.summary = tmp / 'summary.json'
        self.sim = subprocess.Popen(sim_command(
            self.client.address[1], cycle_ms, '--record', str(self.record),
            '--summary', str(self.summary), *sim_args))
        self.client.wait_for(lambda s: s.state is LoopState.MONITOR, 10.0)

    def finish(self) -> dict:
        """Stop the simulator and the loop; return the simulator's recording."""
        self.sim.send_signal(signal.SIGINT)
        self.sim.wait(timeout=20)
        self.client.close()
        with np.load(self.record) as data:
            return {k: data[k] for k in data.files}

    def close(self) -> None:
        """Kill whatever still runs."""
        if self.sim.poll() is None:
            self.sim.kill()
            self.sim.wait()
        self.client.close()


@pytest.fixture
def rig(tmp_path):
    """Provide a rig with a fault-free simulator at 2 ms."""
    r = Rig(tmp_path)
    yield r
    r.close()


def _runs(rec: dict) -> list[np.ndarray]:
    """
    Commanded streams over consecutive KRC cycles in one KRC state.

    A lost cycle splits a run, and so does a change between commanding and mirroring: in
    monitor mode or with the drives off the command mirrors the KRC's own (after a
    fallback the KRC itself stops the arm). Each answer is judged by the measurement it
    answers, as the loop saw it: a late answer to a command-mode measurement that arrives
    after the KRC fell back still continues the commanded stream.
    """
    refl = rec['cmd_refl_seq'].astype(np.int64)
    seq = np.concatenate([[0], np.cumsum(np.diff(refl) & 0xFFFF)])
    q = rec['cmd_jnt_pos'].astype(np.float64)
    commanded = {s: st == STATE_CMD and p != 0 for s, st, p in zip(
        rec['cycle_seq'].tolist(), rec['cycle_state'].tolist(), rec['cycle_power'].tolist())}
    executed = np.array([commanded.get(r, False) for r in refl.tolist()])
    breaks = np.where((np.diff(seq) != 1) | (np.diff(executed.astype(int)) != 0))[0] + 1
    return [q[idx] for idx in np.split(np.arange(len(seq)), breaks) if len(idx) >= 4]


def assert_within_limits(rec: dict, dt: float = DT) -> None:
    """Each run respects every limit, and no command ever jumps further than v_max * dt."""
    runs = _runs(rec)
    assert sum(len(r) for r in runs) > 0.9 * len(rec['cmd_refl_seq'])
    for run in runs:
        problems = stream_violations(run, dt, LIMITS, quantised=True)
        assert not problems, problems[:5]
    refl = rec['cmd_refl_seq'].astype(np.int64)
    cycles = np.maximum(1, np.diff(refl) & 0xFFFF)[:, None]
    steps = np.abs(np.diff(rec['cmd_jnt_pos'].astype(np.float64), axis=0)) / cycles
    assert np.all(steps <= np.array(LIMITS.velocity) * dt * (1 + 1e-6) + 2e-7), steps.max()


def _goal_from(client: LoopClient, deltas_deg: dict[int, float]) -> tuple[float, ...]:
    q = list(client.latest().q_krc_cmd)
    for i, d in deltas_deg.items():
        q[i] += math.radians(d)
    return tuple(q)


def test_entering_command_mode_starts_exactly_at_the_krc_command(rig):
    """The first command in command mode equals the mirrored KRC command, bit for bit."""
    goal = _goal_from(rig.client, {0: 5.0})
    assert rig.client.move_joints(goal).wait(20) is GoalStatus.SUCCEEDED
    rec = rig.finish()
    state = rec['cmd_state']
    first_cmd = int(np.argmax(state == STATE_CMD))
    assert first_cmd > 0
    np.testing.assert_array_equal(rec['cmd_jnt_pos'][first_cmd], rec['cmd_jnt_pos'][first_cmd - 1])
    np.testing.assert_allclose(rec['cmd_jnt_pos'][-1], np.float32(goal), atol=2e-7)
    assert_within_limits(rec)


def test_retarget_override_and_stop_stay_within_limits(rig):
    """Re-targeting mid-move, override changes and a stop never break a limit."""
    c = rig.client
    first = c.move_joints(_goal_from(c, {0: 40.0, 3: 20.0}))
    time.sleep(0.4)
    second = c.move_joints(_goal_from(c, {0: -30.0, 1: 10.0, 5: -20.0}))
    assert first.wait(1.0) is GoalStatus.CANCELLED and 'superseded' in first.reason
    time.sleep(0.3)
    c.set_override(0.2).wait(1.0)
    time.sleep(0.3)
    c.set_override(1.0).wait(1.0)
    time.sleep(0.2)
    stop = c.stop()
    assert stop.wait(10) is GoalStatus.SUCCEEDED
    assert second.status is GoalStatus.CANCELLED
    c.wait_for(lambda s: s.motion is MotionKind.IDLE, 5.0)
    goal = _goal_from(c, {2: 15.0})
    assert c.move_joints(goal).wait(20) is GoalStatus.SUCCEEDED
    rec = rig.finish()
    np.testing.assert_allclose(rec['cmd_jnt_pos'][-1], np.float32(goal), atol=2e-7)
    assert_within_limits(rec)


def test_stream_and_jogs_stay_within_limits_and_stop_on_release(rig):
    """A 100 Hz streamed target, a joint jog and a Cartesian jog, each released."""
    c = rig.client
    c.request_command_mode(True).wait(2.0)
    c.wait_for(lambda s: s.state is LoopState.COMMAND, 10.0)
    q0 = c.latest().q_cmd
    start = time.monotonic()
    while (t := time.monotonic() - start) < 1.0:
        q = list(q0)
        q[0] += 0.2 * math.sin(2 * math.pi * 0.8 * t)
        c.stream_joints(q)
        time.sleep(0.01)
    c.wait_for(lambda s: s.motion is MotionKind.IDLE, 5.0)
    for _ in range(30):
        c.jog_joints((0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0))
        time.sleep(0.02)
    released = time.monotonic()
    c.wait_for(lambda s: s.motion is MotionKind.IDLE, 5.0)
    assert time.monotonic() - released < 1.5
    for _ in range(30):
        c.jog_cartesian((0.05, 0.0, -0.05, 0.0, 0.0, 0.0), 'base')
        time.sleep(0.02)
    c.wait_for(lambda s: s.motion is MotionKind.IDLE, 5.0)
    rest = np.array(c.latest().q_cmd)
    time.sleep(0.1)
    # At rest: any change stays below the float32 spacing the wire can carry (1.5e-8 rad).
    assert np.abs(np.array(c.latest().q_cmd) - rest).max() < 1e-8
    rec = rig.finish()
    assert_within_limits(rec)


def test_lin_is_straight_and_reaches_the_goal(rig):
    """Every commanded LIN pose is on the segment (< 0.05 mm) with the slerped orientation."""
    c = rig.client
    c.request_command_mode(True).wait(2.0)
    c.wait_for(lambda s: s.state is LoopState.COMMAND, 10.0)
    q0 = c.latest().q_cmd
    start = forward_kinematics(q0)
    goal = start.copy()
    goal[:3, 3] += (0.12, 0.08, -0.10)
    angle = math.radians(20.0)
    rz = np.array([[math.cos(angle), -math.sin(angle), 0], [math.sin(angle), math.cos(angle), 0],
                   [0, 0, 1]])
    goal[:3, :3] = goal[:3, :3] @ rz
    handle = c.move_linear(goal)
    assert handle.wait(30) is GoalStatus.SUCCEEDED, handle.reason
    rec = rig.finish()
    assert_within_limits(rec)
    q = rec['cmd_jnt_pos'].astype(np.float64)
    in_lin = rec['cmd_state'] == STATE_CMD
    p0, p1 = start[:3, 3], goal[:3, 3]
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    worst_pos, worst_rot = 0.0, 0.0
    q0_start = quaternion_from_matrix(start)
    q1_goal = quaternion_from_matrix(goal)
    for qi in q[in_lin]:
        pose = forward_kinematics(qi)
        d = pose[:3, 3] - p0
        s = float(np.clip(d @ axis / np.linalg.norm(p1 - p0), 0.0, 1.0))
        worst_pos = max(worst_pos, float(np.linalg.norm(d - (d @ axis) * axis)))
        expected = _slerp(q0_start, q1_goal, s)
        actual = quaternion_from_matrix(pose)
        dot = min(1.0, abs(float(np.dot(expected, actual))))
        worst_rot = max(worst_rot, 2.0 * math.acos(dot))
    assert worst_pos < 0.05e-3, worst_pos
    assert math.degrees(worst_rot) < 0.01, math.degrees(worst_rot)
    final = forward_kinematics(q[-1])
    assert np.linalg.norm(final[:3, 3] - p1) < 1e-5


def _slerp(a, b, s):
    a, b = np.asarray(a), np.asarray(b)
    if np.dot(a, b) < 0:
        b = -b
    omega = math.acos(min(1.0, float(np.dot(a, b))))
    if omega < 1e-12:
        return a
    return (math.sin((1 - s) * omega) * a + math.sin(s * omega) * b) / math.sin(omega)


def test_a_jog_held_at_a_joint_limit_says_so_and_its_goal_fails_with_the_reason(rig):
    """While held at its range end the jog's goal says why; released, it fails with that."""
    c = rig.client
    goal = _goal_from(c, {0: 0.0})
    goal = (math.radians(164.0),) + goal[1:]
    assert c.move_joints(goal).wait(30) is GoalStatus.SUCCEEDED
    handle = None
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        handle = c.jog_joints((0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        if 'upper end' in handle.reason:
            break
        time.sleep(0.02)
    assert handle is not None and handle.status is GoalStatus.ACTIVE, handle
    assert handle.reason.startswith('joint jog stopped: A1 at its upper end'), handle
    assert handle.wait(10) is GoalStatus.FAILED
    assert handle.reason.startswith('joint jog stopped: A1 at its upper end'), handle
    assert c.latest().q_cmd[0] == pytest.approx(LIMITS.upper[0], abs=1e-6)
    # Jogging away again works: a new goal that moves and ends normally.
    for _ in range(10):
        away = c.jog_joints((-0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        time.sleep(0.02)
    assert away.wait(10) is GoalStatus.SUCCEEDED, away
    assert c.latest().q_cmd[0] < LIMITS.upper[0] - 1e-3
    assert_within_limits(rig.finish())


def test_step_jogs_move_by_the_increment(rig):
    """A joint step moves by its increment at the capped speed; a Cartesian step is a LIN."""
    c = rig.client
    q0 = np.array(c.latest().q_krc_cmd)
    inc = np.radians([5.0, 0, 0, -3.0, 0, 0, 0])
    handle = c.step_joints(inc, speed=0.2)
    assert handle.wait(20) is GoalStatus.SUCCEEDED, handle.reason
    q1 = np.array(c.latest().q_cmd)
    np.testing.assert_allclose(q1, q0 + inc, atol=1e-9)
    start = forward_kinematics(q1)
    handle = c.step_cartesian((0.0, 0.0, -0.03), frame='base')
    assert handle.wait(20) is GoalStatus.SUCCEEDED, handle.reason
    moved = forward_kinematics(c.latest().q_cmd)[:3, 3] - start[:3, 3]
    np.testing.assert_allclose(moved, (0.0, 0.0, -0.03), atol=1e-6)
    rec = rig.finish()
    q = rec['cmd_jnt_pos'].astype(np.float64)
    step_end = int(np.argmax(np.abs(q - q1).max(axis=1) < 1e-6))
    assert step_end > 0
    speeds = np.abs(np.diff(q[:step_end + 1], axis=0)) / DT
    assert speeds.max() < 0.2 * 1.001 + 1e-4, speeds.max()
    assert_within_limits(rec)


def test_refused_goals_move_nothing(rig):
    """Out-of-limit, unreachable, malformed and impossible goals raise and nothing moves."""
    c = rig.client
    q = list(c.latest().q_krc_cmd)
    with pytest.raises(JointLimitError, match='A2'):
        c.move_joints(q[:1] + [math.radians(125.0)] + q[2:])
    with pytest.raises(ValueError, match='7 values'):
        c.move_joints(q[:6])
    with pytest.raises(ValueError, match='finite'):
        c.move_joints(q[:6] + [math.nan])
    far = forward_kinematics(q)
    far[:3, 3] = (1.2, 0.0, 0.5)
    with pytest.raises(KinematicsError, match='reach'):
        c.move_pose(far)
    with pytest.raises((KinematicsError, MotionError), match='LIN refused|reach'):
        c.move_linear(far)
    with pytest.raises(ValueError, match='override'):
        c.set_override(0.0)
    with pytest.raises(ValueError, match='unknown tool'):
        c.move_pose(far, tool='hammer')
    with pytest.raises(MotionError, match='time_from_start'):
        c.move_trajectory([(tuple(q), 1.0), (tuple(q), 0.5)])
    time.sleep(0.2)
    rec = rig.finish()
    moved = np.abs(rec['cmd_jnt_pos'] - rec['cmd_jnt_pos'][0]).max()
    assert moved == 0.0
    assert not np.any(rec['cmd_state'] == STATE_CMD)


def test_trajectory_follows_its_waypoints(rig):
    """A joint trajectory passes its waypoints at their times and ends at the last one."""
    c = rig.client
    q0 = c.latest().q_krc_cmd
    a = tuple(v + (0.2 if i == 0 else 0.0) for i, v in enumerate(q0))
    b = tuple(v + (0.1 if i in (0, 3) else 0.0) for i, v in enumerate(q0))
    handle = c.move_trajectory([(a, 1.5), (b, 2.5)])
    assert handle.wait(30) is GoalStatus.SUCCEEDED, handle.reason
    with pytest.raises(MotionError, match='needs a speed'):
        c.move_trajectory([(tuple(v + 1.0 for v in q0), 0.1)])
    rec = rig.finish()
    np.testing.assert_allclose(rec['cmd_jnt_pos'][-1], np.float32(b), atol=2e-7)
    assert_within_limits(rec)


def test_a_goal_waiting_for_a_stop_is_cancelled_by_a_stop(rig):
    """A joint goal behind a running trajectory (which must stop first) is ended by STOP."""
    c = rig.client
    q0 = c.latest().q_krc_cmd
    a = tuple(v + (0.3 if i == 0 else 0.0) for i, v in enumerate(q0))
    trajectory = c.move_trajectory([(a, 2.0), (q0, 4.0)])
    c.wait_for(lambda s: s.motion is MotionKind.TRAJECTORY, 10.0)
    waiting = c.move_joints(a)
    assert c.stop().wait(10) is GoalStatus.SUCCEEDED
    assert trajectory.wait(1.0) is GoalStatus.CANCELLED
    assert waiting.wait(1.0) is GoalStatus.CANCELLED, waiting
    assert waiting.reason == 'stopped'
    assert_within_limits(rig.finish())


def test_fallback_to_monitor_fails_the_motion_and_the_next_session_works(tmp_path):
    """--monitor-at ends command mode mid-move: the goal fails with the reason, then recovers."""
    rig = Rig(tmp_path, ('--monitor-at', '1.5'))
    try:
        c = rig.client
        c.set_override(0.25).wait(1.0)
        handle = c.move_joints(_goal_from(c, {0: 60.0}))
        assert handle.wait(20) is GoalStatus.FAILED
        assert 'forced monitor' in handle.reason
        c.wait_for(lambda s: s.state is LoopState.MONITOR, 10.0)
        again = c.move_joints(_goal_from(c, {0: 5.0}))
        assert again.wait(20) is GoalStatus.SUCCEEDED, again.reason
        rec = rig.finish()
    finally:
        rig.close()
    assert_within_limits(rec)


def test_drives_off_fails_the_motion_and_drives_on_recovers(tmp_path):
    """Drives off mid-move: specific reason, mirror, no jump; after drives on a move works."""
    rig = Rig(tmp_path, ('--drives-off-at', '2.0', '--drives-on-at', '3.0'))
    try:
        c = rig.client
        c.set_override(0.25).wait(1.0)
        handle = c.move_joints(_goal_from(c, {0: 80.0}))
        assert handle.wait(20) is GoalStatus.FAILED
        assert 'drives were switched off' in handle.reason
        c.wait_for(lambda s: s.power != 0 and s.state is LoopState.MONITOR, 10.0)
        again = c.move_joints(_goal_from(c, {0: -5.0}))
        assert again.wait(20) is GoalStatus.SUCCEEDED, again.reason
        rec = rig.finish()
    finally:
        rig.close()
    assert_within_limits(rec)


def test_a_jog_before_command_mode_waits_for_it_or_ends_with_the_reason(tmp_path):
    """
    A jog that comes before command mode moves once granted, or ends saying why.

    The KRC grants command mode 1.5 s after the request: a jog kept alive moves once it is
    granted; a single jog command ends at its dead-man time, saying why, and moves nothing.
    """
    rig = Rig(tmp_path, ('--quality-hold-s', '1.5'))
    try:
        c = rig.client
        q0 = np.array(c.latest().q_cmd)
        once = c.jog_joints((0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        assert once.wait(10) is GoalStatus.FAILED
        assert 'before command mode was granted' in once.reason, once
        np.testing.assert_array_equal(np.array(c.latest().q_cmd), q0)
        deadline = time.monotonic() + 20.0
        held = None
        while time.monotonic() < deadline:
            held = c.jog_joints((0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0))
            if c.latest().q_cmd[3] > q0[3] + 0.01:
                break
            time.sleep(0.02)
        assert held is not None and held.status is GoalStatus.ACTIVE, held
        assert held.wait(10) is GoalStatus.SUCCEEDED, held
        assert c.latest().q_cmd[3] > q0[3] + 0.01
        rec = rig.finish()
    finally:
        rig.close()
    assert_within_limits(rec)


def test_lost_duplicated_and_reordered_measurements_never_cause_a_jump(tmp_path):
    """With 1% of measurements lost, duplicated or reordered, the stream stays within limits."""
    rig = Rig(tmp_path, ('--drop-msr', '0.01', '--duplicate', '0.01', '--reorder', '0.01',
                         '--seed', '3'))
    try:
        c = rig.client
        handle = c.move_joints(_goal_from(c, {0: 30.0, 3: -15.0}))
        status = handle.wait(30)
        assert status is GoalStatus.SUCCEEDED or (status is GoalStatus.FAILED
                                                  and 'monitor mode' in handle.reason)
        snap = c.latest()
        assert snap.lost > 0 and snap.duplicates + snap.stale > 0
        rec = rig.finish()
    finally:
        rig.close()
    assert_within_limits(rec)


def test_thread_transport_runs_the_same_motions(tmp_path):
    """The loop in a thread of this process: a joint move and a LIN complete the same way."""
    rig = Rig(tmp_path, transport='thread')
    try:
        c = rig.client
        goal = _goal_from(c, {0: 10.0})
        assert c.move_joints(goal).wait(20) is GoalStatus.SUCCEEDED
        pose = forward_kinematics(c.latest().q_cmd)
        pose[2, 3] -= 0.05
        handle = c.move_linear(pose)
        assert handle.wait(20) is GoalStatus.SUCCEEDED, handle.reason
        rec = rig.finish()
    finally:
        rig.close()
    assert_within_limits(rec)


@pytest.mark.parametrize('transport', ['process', 'thread'])
def test_every_cycle_is_in_the_state_ring_and_latest_is_its_newest(tmp_path, transport):
    """Both transports write each cycle's snapshot into their own ring, removed on close."""
    rig = Rig(tmp_path, transport=transport)
    reader = RingReader(rig.client.state_ring, from_oldest=True)
    path = ring_path(rig.client.state_ring)
    try:
        snaps = []
        for _ in range(20):
            snaps += [decode(record) for record in reader.read()]
            time.sleep(0.05)
        latest = rig.client.latest()
        cycles = [s.cycle for s in snaps]
        assert cycles == list(range(1, len(cycles) + 1)) and len(cycles) > 100
        assert reader.lost == 0 and latest.cycle >= cycles[-1]
        assert snaps[-1].state is LoopState.MONITOR and latest.stamp_ns >= snaps[-1].stamp_ns
        assert os.path.exists(path)
    finally:
        reader.close()
        rig.close()
    assert not os.path.exists(path)


def test_a_ring_made_by_the_caller_is_written_and_left_to_it(tmp_path):
    """A named ring (the node's, with its metadata) is the one written; the loop keeps it."""
    with StateRing(slots=64, metadata={'made by': 'the test'}) as ring:
        rig = Rig(tmp_path, state_ring=ring.name)
        try:
            assert rig.client.state_ring == ring.name
            reader = RingReader(ring.name)
            assert reader.metadata == {'made by': 'the test'}
            assert reader.head > 0 and reader.latest().state is LoopState.MONITOR
            reader.close()
        finally:
            rig.close()
        assert os.path.exists(ring.path)
    with pytest.raises(StateRingError, match='is the node running'):
        LoopClient.in_process(LoopConfig(bind_address='127.0.0.1', port=0,
                                         state_ring=ring.name))


def test_the_loop_process_starts_and_reports_a_port_it_cannot_bind():
    """``python -m PROCESS_MODULE`` runs the loop; its bind error comes back as EndpointError."""
    assert importlib.util.find_spec(PROCESS_MODULE) is not None
    taken = FriEndpoint('127.0.0.1', 0)
    before = set(os.listdir(ring_directory()))
    try:
        with pytest.raises(EndpointError, match='cannot bind UDP 127.0.0.1:'):
            LoopClient.in_process(LoopConfig(bind_address='127.0.0.1', port=taken.address[1]))
    finally:
        taken.close()
    ours = f'lwr4_fri_state.{os.getpid()}.'
    assert not {n for n in set(os.listdir(ring_directory())) - before
                if n.startswith(ours)}, 'the ring of the failed start was left behind'
