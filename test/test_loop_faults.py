# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Faults of the link and of the loop process against the simulator (issue 12, no ROS).

A silent KRC, a fallback under a jog, a killed loop process, a stalled KRC, a forged
measurement, a KRC restarted on the same port and Ctrl-C: each ends with a clear reason and
nothing moves by itself.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
import signal
import socket
import subprocess
import sys
import time

from lwr4_fri_bridge.errors import MotionError
from lwr4_fri_bridge.fri import protocol
from lwr4_fri_bridge.loop.client import LoopClient
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.messages import GoalStatus, LoopState, MotionKind, Snapshot
from lwr4_fri_bridge.robot_types import FriQuality, FriState
from lwr4_fri_bridge.sim.config import SimulatorConfig
from lwr4_fri_bridge.sim.krc import CommandStatus
from lwr4_fri_bridge.sim.simulator import RobotSimulator
import numpy as np
from process_helpers import pause
import pytest
from sim_helpers import sim_command
from test_control_loop import assert_within_limits, CYCLE_MS, DT, STATE_CMD

REST = (0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def _goal_from(snap: Snapshot, deltas_deg: dict[int, float]) -> tuple[float, ...]:
    q = list(snap.q_krc_cmd)
    for i, d in deltas_deg.items():
        q[i] += math.radians(d)
    return tuple(q)


def assert_executed_within_limits(rec: dict, dt: float = DT) -> None:
    """
    Check what the KRC executed: :func:`assert_within_limits` on the in-time answers.

    An answer that came late is not executed (the KRC extrapolates instead): after a stall
    of this machine it may arrive when the KRC has already fallen back, and would otherwise
    join the mirrored run that follows.
    """
    in_time = rec['cmd_status'] == CommandStatus.IN_TIME
    assert_within_limits({k: (v[in_time] if k.startswith('cmd_') else v)
                          for k, v in rec.items()}, dt)


def _eventually(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f'{what} not within {timeout_s:g} s'
        time.sleep(0.01)


class FaultRig:
    """A loop process and simulator processes that bind one fixed KRC port (restartable)."""

    def __init__(self, tmp: Path, sim_args: tuple[str, ...] = (), *, start_sim: bool = True,
                 **config: object) -> None:
        """Start the loop on an ephemeral port and, unless told not to, a simulator."""
        self.client = LoopClient.in_process(
            LoopConfig(bind_address='127.0.0.1', port=0, **config))
        self.krc_port = _free_port()
        self.tmp = tmp
        self.sims: list[subprocess.Popen] = []
        if start_sim:
            self.start_sim(*sim_args)

    def start_sim(self, *args: str) -> subprocess.Popen:
        """Start a simulator on the rig's KRC port; wait until the loop mirrors a new cycle."""
        snap = self.client.latest()
        seen = snap.cycle if snap else 0
        sim = subprocess.Popen(sim_command(
            self.client.address[1], CYCLE_MS, '--bind', f'127.0.0.1:{self.krc_port}',
            '--record', str(self.tmp / f'record{len(self.sims)}.npz'), *args))
        self.sims.append(sim)
        self.client.wait_for(lambda s: s.cycle > seen + 5 and s.state is LoopState.MONITOR, 15.0)
        return sim

    def kill_sim(self) -> None:
        """SIGKILL the newest simulator: the KRC goes silent without a CLOSING measurement."""
        sim = self.sims[-1]
        sim.kill()
        sim.wait()

    def finish(self) -> dict:
        """Stop the newest simulator (SIGINT) and return its recording."""
        sim = self.sims[-1]
        sim.send_signal(signal.SIGINT)
        sim.wait(timeout=20)
        with np.load(self.tmp / f'record{len(self.sims) - 1}.npz') as data:
            return {k: data[k] for k in data.files}

    def close(self) -> None:
        """Kill whatever still runs."""
        for sim in self.sims:
            if sim.poll() is None:
                sim.kill()
                sim.wait()
        self.client.close()


@pytest.fixture
def make_rig(tmp_path):
    """Provide a factory of rigs that are closed after the test."""
    rigs = []

    def make(*sim_args: str, **kwargs: object) -> FaultRig:
        rigs.append(FaultRig(tmp_path, sim_args, **kwargs))
        return rigs[-1]

    yield make
    for rig in rigs:
        rig.close()


# -- 1: a goal while the KRC is silent ----------------------------------------------------------
def test_a_goal_sent_while_the_krc_is_silent_is_refused_and_never_runs_later(make_rig):
    """Goals sent to a silent KRC are refused at once; the KRC that comes back runs none."""
    rig = make_rig(command_mode_timeout_s=1.0)
    c = rig.client
    # The KRC grades a new link up over its first cycles; the short timeout of this test is
    # for the silent KRC below, so the first goal waits until the link is good enough.
    c.wait_for(lambda s: s.quality >= FriQuality.OK, 20.0)
    assert c.move_joints(_goal_from(c.latest(), {0: 5.0})).wait(20) is GoalStatus.SUCCEEDED
    snap = c.latest()
    rig.kill_sim()
    just_after = c.move_joints(_goal_from(snap, {0: 10.0}))
    time.sleep(0.3)
    later = c.move_joints(_goal_from(snap, {0: 15.0}))
    jog = c.jog_joints((0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    for handle in (just_after, later, jog):
        assert handle.wait(3.0) is GoalStatus.FAILED, handle
        assert 'no measurement from the KRC' in handle.reason, handle
    time.sleep(0.3)
    rig.start_sim()
    time.sleep(0.5)
    rec = rig.finish()
    assert not np.any(rec['cmd_state'] == STATE_CMD)
    assert np.abs(rec['cmd_jnt_pos'] - rec['cmd_jnt_pos'][0]).max() == 0.0


# -- 2: the dead-man across a fallback ----------------------------------------------------------
def test_a_fallback_ends_the_jog_and_nothing_moves_until_a_new_command(make_rig):
    """A jog cut by a fallback fails with the reason; its late commands move nothing."""
    rig = make_rig('--monitor-at', '2.0')
    c = rig.client
    c.request_command_mode(True).wait(2.0)
    c.wait_for(lambda s: s.state is LoopState.COMMAND, 10.0)
    velocities = (0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0)
    handles = []
    deadline = time.monotonic() + 10.0
    while c.latest().state is LoopState.COMMAND and time.monotonic() < deadline:
        handles.append(c.jog_joints(velocities))
        time.sleep(0.02)
    for _ in range(3):  # the operator lets go only after the fallback
        c.jog_joints(velocities)
        time.sleep(0.02)
    time.sleep(1.0)
    # The forced fallback, or one that a stall of this machine caused before it.
    cut = [h for h in set(handles) if h.status is GoalStatus.FAILED]
    assert cut and all('fell back to monitor mode' in h.reason for h in cut), set(handles)
    rec = rig.finish()
    state = rec['cycle_state']
    commanded = np.flatnonzero(state == STATE_CMD)
    fallback = commanded[0] + int(np.argmax(state[commanded[0]:] != STATE_CMD))
    after = rec['krc_cmd_jnt_pos'][fallback:]
    assert np.abs(after - after[0]).max() < 1e-6, 'the arm moved after the fallback'


# -- 4: the loop process dies -------------------------------------------------------------------
def test_a_killed_loop_process_fails_the_goal_and_a_new_one_takes_over(make_rig):
    """A loop process killed (-9): the goal fails with the cause; a new loop process runs."""
    rig = make_rig()
    c = rig.client
    c.set_override(0.25).wait(1.0)
    handle = c.move_joints(_goal_from(c.latest(), {0: 40.0}))
    c.wait_for(lambda s: s.motion is MotionKind.JOINT, 10.0)
    old = c.pid
    os.kill(old, signal.SIGKILL)
    assert handle.wait(5.0) is GoalStatus.FAILED
    assert 'loop process' in handle.reason and 'SIGKILL' in handle.reason, handle.reason
    _eventually(lambda: c.loop_restarts == 1 and c.loop_alive, 30.0, 'a restarted loop')
    assert c.pid != old and c.loop_failure == ''
    snap = c.wait_for(lambda s: s.state is LoopState.MONITOR, 15.0)
    assert snap.override == 0.25, 'the override was not carried over'
    again = c.move_joints(_goal_from(snap, {0: -3.0}))
    assert again.wait(20) is GoalStatus.SUCCEEDED, again
    assert_executed_within_limits(rig.finish())


def test_a_loop_process_that_stays_dead_refuses_requests_with_the_cause():
    """Without restarts, a killed loop process makes every request fail with its exit."""
    client = LoopClient.in_process(LoopConfig(bind_address='127.0.0.1', port=0),
                                   max_restarts=0)
    try:
        assert client.loop_alive
        os.kill(client.pid, signal.SIGKILL)
        _eventually(lambda: not client.loop_alive, 5.0, 'the death noticed')
        assert 'SIGKILL' in client.loop_failure
        for request in (lambda: client.move_joints(REST), lambda: client.set_override(0.5),
                        lambda: client.jog_joints((0.1,) * 7)):
            with pytest.raises(MotionError, match=r'loop process \d+ died \(killed by '
                                                  r'signal SIGKILL\)') as err:
                request()
            assert 'Broken pipe' not in str(err.value)
    finally:
        client.close()


# -- 5: a link timeout in command mode ----------------------------------------------------------
def test_a_link_timeout_in_command_mode_brakes_jerk_limited_from_the_last_command(make_rig):
    """A KRC stalled for 150 ms in command mode: the goal fails, the arm brakes smoothly."""
    rig = make_rig()
    c = rig.client
    handle = c.move_joints(_goal_from(c.latest(), {0: 90.0}))
    c.wait_for(lambda s: s.motion is MotionKind.JOINT and abs(s.qd_est[0]) > 1.0, 10.0)
    sim = rig.sims[-1]
    pause(sim.pid)
    time.sleep(0.03)
    stop = c.stop()  # answered while the KRC is silent: the brake waits for the KRC
    assert stop.wait(1.0) is GoalStatus.SUCCEEDED and 'braked' in stop.reason, stop
    time.sleep(0.05)
    os.kill(sim.pid, signal.SIGCONT)
    assert handle.wait(5.0) is GoalStatus.FAILED, handle
    assert 'no measurement from the KRC' in handle.reason
    c.wait_for(lambda s: s.state is LoopState.MONITOR and s.motion is MotionKind.IDLE, 10.0)
    again = c.move_joints(_goal_from(c.latest(), {0: -5.0}))
    assert again.wait(20) is GoalStatus.SUCCEEDED, again
    assert_executed_within_limits(rig.finish())


def test_a_goal_posted_while_the_arm_is_handed_back_runs_in_the_next_session(make_rig):
    """
    Found by the fault campaign: a goal that came while the loop had asked for monitor mode.

    It was started in the session the KRC was leaving, then neither moved nor ended. It now
    waits for the next session (the loop asks for command mode again) and is reached.
    """
    rig = make_rig()
    c = rig.client
    c.request_command_mode(True).wait(2.0)
    snap = c.wait_for(lambda s: s.state is LoopState.COMMAND, 10.0)
    c.request_command_mode(False)
    handle = c.move_joints(_goal_from(snap, {0: 5.0}))  # the same cycle as the release
    assert handle.wait(20.0) is GoalStatus.SUCCEEDED, handle
    assert_executed_within_limits(rig.finish())


# -- 6: a forged measurement --------------------------------------------------------------------
def test_a_forged_measurement_is_rejected_and_never_commanded(tmp_path):
    """Measurements from the KRC's own port with the next counter, 1.8 rad off, are dropped."""
    client = LoopClient.in_process(LoopConfig(bind_address='127.0.0.1', port=0))
    sim = RobotSimulator(SimulatorConfig(remote=('127.0.0.1', client.address[1]),
                                         cycle_ms=CYCLE_MS, record=True))
    sim.start()
    try:
        client.wait_for(lambda s: s.state is LoopState.MONITOR, 10.0)
        client.request_command_mode(True).wait(2.0)
        snap = client.wait_for(lambda s: s.state is LoopState.COMMAND, 10.0)
        q0 = snap.q_cmd
        off = tuple(v + (1.8 if i == 0 else 0.0) for i, v in enumerate(q0))
        forged = protocol.MeasurementPacket(
            state=int(FriState.MON), quality=int(FriQuality.PERFECT),
            desired_msr_sample_time=DT, desired_cmd_sample_time=DT,
            power=protocol.POWER_ALL_ON, msr_jnt_pos=off, cmd_jnt_pos=off)
        # The spoofer sends from the KRC's address and port: the simulator's own socket.
        spoof = sim._sock
        for _ in range(25):
            seq = sim.snapshot().cycles + 1
            for s in (seq, seq + 1):
                data = protocol.encode_measurement(forged._replace(send_seq_count=s & 0xFFFF))
                spoof.sendto(data, client.address)
            time.sleep(0.012)
        time.sleep(0.1)
        snap = client.latest()
        krc = sim.snapshot()
    finally:
        sim.stop()
        client.close()
    assert snap.state is LoopState.COMMAND and snap.fault == '', snap.fault
    # Each forged datagram is dropped: implausible, or as a duplicate or stale counter if
    # the real measurement with that counter was first.
    assert snap.rejected > 0 and snap.rejected + snap.duplicates + snap.stale == 50
    assert krc.state is FriState.CMD and krc.sessions == 1
    sent = sim.recording()['cmd_jnt_pos'].astype(np.float64)
    assert np.abs(sent - np.float32(q0)).max() < 1e-6, 'a forged position was commanded'


# -- 7: link counters and a KRC restarted on the same port -----------------------------------
def test_link_counters_skip_the_wait_for_a_krc_and_a_restart_loses_nothing(make_rig):
    """No link timeout before a KRC connects; a KRC back on the same port is in order."""
    rig = make_rig(start_sim=False)
    time.sleep(0.5)
    rig.start_sim()
    assert rig.client.latest().timeouts == 0
    time.sleep(0.3)
    rig.kill_sim()
    time.sleep(0.7)
    rig.start_sim()
    snap = rig.client.latest()
    assert snap.timeouts == 1
    assert snap.stale == 0 and snap.duplicates == 0


# -- 7c: Ctrl-C ---------------------------------------------------------------------------------
_CTRL_C_SCRIPT = """
import time
from lwr4_fri_bridge.loop.client import LoopClient
from lwr4_fri_bridge.loop.config import LoopConfig
client = LoopClient.in_process(LoopConfig(bind_address='127.0.0.1', port=0))
print(client.pid, flush=True)
try:
    time.sleep(30)
except KeyboardInterrupt:
    client.close()
    print('closed', flush=True)
"""


def test_ctrl_c_ends_the_loop_process_without_a_traceback():
    """SIGINT to the whole process group (Ctrl-C): the parent closes, the child says nothing."""
    proc = subprocess.Popen([sys.executable, '-c', _CTRL_C_SCRIPT], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        child = int(proc.stdout.readline())
        time.sleep(0.5)  # the child is in its loop now
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0 and 'closed' in out, err
    assert 'Traceback' not in err and 'KeyboardInterrupt' not in err, err
    with pytest.raises(ProcessLookupError):
        os.kill(child, 0)
