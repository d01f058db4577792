# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Continuous teach by demonstration through the real node, simulator and lwr4_record.

The arm is hand guided by an external torque the test sets in the simulator
(``sim_process.SimProcess``) while a demonstration is captured, then replayed elsewhere in
position and joint impedance mode. The replay is judged by the measured path, not by time:
every measured sample of the demonstration has a replayed sample within
``PATH_TOLERANCE_RAD`` (max over the joints), every replayed sample from the first sample
on has a demonstrated one within it, and the arm ends at rest within
``END_TOLERANCE_RAD`` of the last sample.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from test_node import Bridge, NAMES

#: The pushes of a demonstration, Nm: A1 and A3 (about 0.08 and 0.03 rad/s at full push).
PUSH_NM = (2.0, 0.0, 0.0, -0.5, 0.0, 0.0, 0.0)
#: The push ends once A1 has moved this far, rad.
PUSHED_RAD = 0.06
#: The push rises and falls in this many steps, one each time A1 moved this far, rad.
RAMP_STEPS = 4
RAMP_STEP_RAD = 0.004
#: Path deviation of a replay from the demonstrated samples, rad (see the module docstring):
#: 10 Hz knots pass a sampled first-order push response within 0.3 mrad (test_demonstration);
#: joint impedance (1000 Nm/rad) lags by M a / k, about 1 mrad for 0.4 rad/s^2 on
#: 2.6 kg m^2 (A1). Measured: 0.17 mrad in position mode, 0.6 mrad in joint impedance.
PATH_TOLERANCE_RAD = 2e-3
#: Where a replay ends at rest, against the last demonstrated sample, rad.
END_TOLERANCE_RAD = 2e-4
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
RECORD = [sys.executable, '-m', 'lwr4_fri_bridge.ros.recorder']
MOVE = [sys.executable, '-m', 'lwr4_fri_bridge.ros.move_cli']


@pytest.fixture(scope='module')
def bridge():
    """Provide the node and a simulator the test pushes."""
    b = Bridge(pushable=True)
    yield b
    b.close()


def _mode(bridge: Bridge, mode: str) -> None:
    """Switch control_mode and wait until the node is in command mode in it."""
    if bridge.status.get('control_mode') != mode:
        assert bridge.set_param('control_mode', mode) == (True, '')
    assert bridge.spin_until(lambda: bridge.status.get('control_mode') == mode
                             and bridge.status.get('state') == 'COMMAND'
                             and bridge.status.get('motion') == 'IDLE', 60.0), bridge.status


def _positions(messages: list[JointState]) -> np.ndarray:
    return np.array([m.position for m in messages])


def _at_rest(bridge: Bridge) -> np.ndarray:
    """Wait until every measured joint speed is below 1e-4 rad/s; return the joints."""
    def still() -> bool:
        js = bridge.joint_states[-1] if bridge.joint_states else None
        return js is not None and max(abs(v) for v in js.velocity) < 1e-4
    bridge.spin_for(0.2)
    assert bridge.spin_until(still, 30.0)
    return np.array(bridge.joint_states[-1].position)


def _guide(bridge: Bridge, torque=PUSH_NM) -> None:
    """
    Push as a hand does until A1 moved ``PUSHED_RAD``, let go, wait until the arm rests.

    The torque rises in ``RAMP_STEPS`` steps, one each ``RAMP_STEP_RAD`` A1 moves, and
    falls so again: a step of the whole torque would be a step of acceleration, which no
    jerk-limited replay follows (the planner refuses it, naming the jerk it would need).
    """
    start = bridge.joint_states[-1].position[0]

    def moved_past(rad: float) -> None:
        assert bridge.spin_until(lambda: abs(bridge.joint_states[-1].position[0] - start)
                                 > rad, 30.0)
    levels = [k / RAMP_STEPS for k in range(1, RAMP_STEPS + 1)]
    for k, level in enumerate(levels):
        bridge.pusher.apply_load(joint_torque=tuple(level * t for t in torque))
        moved_past(k * RAMP_STEP_RAD)
    moved_past(PUSHED_RAD)
    for k, level in enumerate(reversed([0.0] + levels[:-1])):
        bridge.pusher.apply_load(joint_torque=tuple(level * t for t in torque))
        if level:
            moved_past(PUSHED_RAD + (k + 1) * RAMP_STEP_RAD)
    _at_rest(bridge)


def _move_away(bridge: Bridge, q: np.ndarray) -> None:
    """Move by joint goal to ``q`` offset by 0.1 rad on A1 and A2."""
    goal = list(q)
    goal[0] -= 0.1
    goal[1] += 0.1
    bridge.pubs['joint_command'].publish(JointState(position=goal))
    assert bridge.spin_until(lambda: bridge.status.get('motion') == 'JOINT', 20.0)
    assert bridge.spin_until(lambda: bridge.status.get('motion') == 'IDLE', 60.0)
    assert bridge.status['last_outcome'] == 'SUCCEEDED', bridge.status


def _path_deviation(demo: np.ndarray, replay: np.ndarray) -> tuple[float, float]:
    """
    Return how far the replay strays from the demonstration's samples, and back, rad.

    :returns: (the largest distance of a replayed sample, from where the approach ends
        (the replayed sample nearest to the demonstration's first, within 10 microrad),
        to the nearest demonstrated one; the largest distance of a demonstrated sample to
        the nearest replayed one); distances are the largest joint difference
    """
    def nearest(points: np.ndarray, to: np.ndarray) -> np.ndarray:
        return np.array([np.min(np.max(np.abs(to - p), axis=1)) for p in points])
    to_first = np.max(np.abs(replay - demo[0]), axis=1)
    assert to_first.min() < PATH_TOLERANCE_RAD, 'the replay never reached the first sample'
    follow = replay[int(np.argmax(to_first <= to_first.min() + 1e-5)):]
    return float(nearest(follow, demo).max()), float(nearest(demo, follow).max())


def _replay_and_judge(bridge: Bridge, demo: np.ndarray, what: str) -> None:
    """Replay (``what`` runs it), record the measured path, judge it against ``demo``."""
    mark = len(bridge.joint_states)
    what()
    end = _at_rest(bridge)
    replay = _positions(bridge.joint_states[mark:])
    stray, miss = _path_deviation(demo, replay)
    mode = bridge.status.get('control_mode')
    print(f'{mode}: replay strays {stray * 1e3:.3f} mrad, misses a sample by '
          f'{miss * 1e3:.3f} mrad, ends {np.max(np.abs(end - demo[-1])) * 1e3:.4f} mrad off '
          f'({len(demo)} demonstrated, {len(replay)} replayed samples)')
    assert stray < PATH_TOLERANCE_RAD and miss < PATH_TOLERANCE_RAD
    np.testing.assert_allclose(end, demo[-1], atol=END_TOLERANCE_RAD)


def _service_replay(bridge: Bridge) -> None:
    response = bridge.call(Trigger, 'teach/replay_demonstration', Trigger.Request(),
                           timeout_s=60.0)
    assert response.success, response.message
    assert response.message.startswith('replaying'), response.message
    assert bridge.spin_until(lambda: bridge.status.get('last_goal') ==
                             'teach/replay_demonstration'
                             and bridge.status.get('last_outcome') == 'SUCCEEDED', 120.0), \
        bridge.status


def test_nothing_to_replay_or_stop_is_refused(bridge):
    """Before any demonstration: replay says how to capture one; stop says not capturing."""
    replay = bridge.call(Trigger, 'teach/replay_demonstration', Trigger.Request())
    assert not replay.success and 'no demonstration captured' in replay.message
    stop = bridge.call(SetBool, 'teach/demonstration', SetBool.Request(data=False))
    assert not stop.success and stop.message == 'not capturing'


def test_hand_guided_demonstration_is_replayed_in_position_and_joint_impedance(bridge):
    """Capture while pushed in hand guiding; replay from elsewhere in two modes; refusals."""
    _mode(bridge, 'hand_guiding')
    _at_rest(bridge)
    start = bridge.call(SetBool, 'teach/demonstration', SetBool.Request(data=True))
    assert start.success and 'capturing' in start.message, start.message
    mark = len(bridge.joint_states)
    again = bridge.call(SetBool, 'teach/demonstration', SetBool.Request(data=True))
    assert not again.success and 'already' in again.message
    busy = bridge.call(Trigger, 'teach/replay_demonstration', Trigger.Request())
    assert not busy.success and 'stop it first' in busy.message
    _guide(bridge)
    demo = _positions(bridge.joint_states[mark:])
    stop = bridge.call(SetBool, 'teach/demonstration', SetBool.Request(data=False))
    assert stop.success and stop.message.startswith('demonstration: '), stop.message
    print(f'captured: {stop.message}')
    guided = bridge.call(Trigger, 'teach/replay_demonstration', Trigger.Request())
    assert not guided.success and 'hand_guiding' in guided.message
    for mode in ('position', 'joint_impedance'):
        _mode(bridge, mode)
        _move_away(bridge, demo[0])
        _replay_and_judge(bridge, demo, lambda: _service_replay(bridge))
    _move_away(bridge, demo[0])
    goal = list(demo[0])
    bridge.pubs['joint_command'].publish(JointState(position=goal))
    assert bridge.spin_until(lambda: bridge.status.get('motion') == 'JOINT', 20.0)
    running = bridge.call(Trigger, 'teach/replay_demonstration', Trigger.Request())
    assert not running.success and 'at rest' in running.message, running.message
    assert bridge.spin_until(lambda: bridge.status.get('motion') == 'IDLE', 60.0)
    _mode(bridge, 'position')


def _bag_positions(path) -> np.ndarray:
    with Reader(path) as reader:
        conns = [c for c in reader.connections if c.topic == '/joint_states']
        return np.array([TYPESTORE.deserialize_cdr(data, c.msgtype).position
                         for c, _, data in reader.messages(connections=conns)])


def _lwr4_move(bridge: Bridge, *args: str) -> subprocess.CompletedProcess:
    """Run lwr4_move, spinning the test's client meanwhile (its joint_states go on)."""
    proc = subprocess.Popen(MOVE + ['--bridge', bridge.bridge, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert bridge.spin_until(lambda: proc.poll() is not None, 180.0), 'lwr4_move hangs'
    out, err = proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def test_a_bag_of_lwr4_record_is_replayed_by_lwr4_move(bridge, tmp_path):
    """lwr4_record while hand guided; lwr4_move replay-demonstration follows the bag."""
    _mode(bridge, 'hand_guiding')
    _at_rest(bridge)
    bag = tmp_path / 'demo'
    recorder = subprocess.Popen(RECORD + ['-o', str(bag), '--node', bridge.bridge],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = recorder.stdout.readline()
        assert 'recording ring' in line, line + recorder.stderr.read()
        _guide(bridge, torque=tuple(-t for t in PUSH_NM))
    finally:
        os.kill(recorder.pid, signal.SIGINT)
        out, err = recorder.communicate(timeout=30)
    assert recorder.returncode == 0, out + err
    demo = _bag_positions(bag)
    assert len(demo) > 100
    _mode(bridge, 'position')
    _move_away(bridge, demo[0])
    before = bridge.status.get('last_goal_stamp_ns')
    for args, why in ((['--topic', '/nope'], "no JointState topic '/nope'"),
                      (['--start-s', '1e6'], 'a replay needs at least 2')):
        result = _lwr4_move(bridge, 'replay-demonstration', str(bag), *args)
        assert result.returncode == 2 and why in result.stderr, result
    bridge.spin_for(0.3)
    assert bridge.status.get('last_goal_stamp_ns') == before, 'something was sent'

    def replay() -> None:
        result = _lwr4_move(bridge, 'replay-demonstration', str(bag))
        assert result.returncode == 0 and 'done' in result.stdout, result
        assert 'knots' in result.stdout, result.stdout
        print(result.stdout.splitlines()[0])
    _replay_and_judge(bridge, demo, replay)


def test_a_bag_out_of_the_joint_limits_is_refused_before_anything_is_sent(bridge, tmp_path):
    """A1 at 3 rad (beyond 170 deg) in a bag: lwr4_move exits 2 naming it; nothing sent."""
    msgtype = 'sensor_msgs/msg/JointState'
    types = TYPESTORE.types
    bag = tmp_path / 'far'
    with Writer(bag, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/joint_states', msgtype, typestore=TYPESTORE)
        for k in range(3):
            q = np.array([3.0 if k == 2 else 0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0])
            msg = types[msgtype](
                header=types['std_msgs/msg/Header'](
                    stamp=types['builtin_interfaces/msg/Time'](sec=k, nanosec=0),
                    frame_id=''),
                name=list(NAMES), position=q, velocity=np.zeros(0), effort=np.zeros(0))
            writer.write(conn, k * 1_000_000_000, TYPESTORE.serialize_cdr(msg, msgtype))
    bridge.spin_for(0.3)
    before = bridge.status.get('last_goal_stamp_ns')
    result = _lwr4_move(bridge, 'replay-demonstration', str(bag))
    assert result.returncode == 2 and 'demonstration at 2.00 s' in result.stderr, result
    bridge.spin_for(0.3)
    assert bridge.status.get('last_goal_stamp_ns') == before, 'something was sent'
