# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Compliance end to end: the loop process against the simulator over loopback UDP.

The simulator runs in a process of its own that the test tells when to push the arm
(``sim_process.SimProcess``: judged by state, not by time); the control loop runs in its own
process as in the node.
A deflection must be tau/k (F/K) within ``DEFLECTION_TOLERANCE`` of it plus
``DEFLECTION_FLOOR`` (float32 on the wire, the last micro-radians of settling).
"""

from __future__ import annotations

import math
import time

from lwr4_fri_bridge.fri.handshake import FallbackReason
from lwr4_fri_bridge.kinematics import forward_kinematics
from lwr4_fri_bridge.loop.client import LoopClient
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.messages import GoalStatus, LoopState, MotionKind, Snapshot
from lwr4_fri_bridge.loop.modes import ControlMode, Gains, MODE_NUMBERS
from lwr4_fri_bridge.loop.teach import TeachBook, timed_waypoints
from lwr4_fri_bridge.robot_types import FriControl, LWR4_LIMITS
import numpy as np
import pytest
from sim_process import SimProcess

#: 10 ms: statics and switches do not depend on the cycle (the model is implicit), and a
#: longer cycle keeps the session clear of the scheduling stalls of a loaded 2-vCPU machine.
CYCLE_MS = 10
DT = CYCLE_MS * 1e-3
DEFLECTION_TOLERANCE = 0.02
DEFLECTION_FLOOR = 5e-5
SWITCH_S = 20.0
SETTLE_S = 30.0
JOINT_K = 500.0
CART_K = (1000.0, 1000.0, 1000.0, 100.0, 100.0, 100.0)
#: A shared 2-vCPU test machine stalls a process for over 100 ms now and then (the loop's
#: default link timeout); what these tests judge does not depend on it.
LINK_TIMEOUT_S = 1.0


class Bench:
    """A loop process and an in-process simulator aimed at it."""

    def __init__(self, drives_off: bool = False, **loop) -> None:
        """Start both; wait for monitor mode."""
        loop.setdefault('link_timeout_s', LINK_TIMEOUT_S)
        self.client = LoopClient.in_process(LoopConfig(bind_address='127.0.0.1', port=0, **loop))
        self.sim = SimProcess(self.client.address[1], CYCLE_MS, drives_off)
        self.client.wait_for(lambda s: s.state is LoopState.MONITOR, 10.0)

    def switch(self, mode: ControlMode) -> Snapshot:
        """Switch the control mode; return the first snapshot in it, in command mode."""
        handle = self.client.set_control_mode(mode)
        assert handle.wait(SWITCH_S) is GoalStatus.SUCCEEDED, handle.reason
        return self.client.wait_for(lambda s: s.control_mode == MODE_NUMBERS[mode]
                                    and s.state is LoopState.COMMAND, 5.0)

    def settled(self, after: int = 0) -> Snapshot:
        """Wait until the arm is at rest (velocity estimate below 1e-4 rad/s)."""
        return self.client.wait_for(
            lambda s: s.cycle > after and max(abs(v) for v in s.qd_est) < 1e-4, SETTLE_S)

    def close(self) -> None:
        """Stop both."""
        self.sim.stop()
        self.client.close()


@pytest.fixture
def bench():
    """Provide a fault-free bench."""
    b = Bench()
    yield b
    b.close()


def _pose(q) -> np.ndarray:
    return forward_kinematics(q)


def test_joint_impedance_deflects_by_torque_over_stiffness(bench):
    """5 Nm on A3 at 500 Nm/rad: A3 sits tau/k off the set-point; the loop reports 5 Nm."""
    c = bench.client
    assert c.set_gains(Gains(joint_stiffness=(JOINT_K,) * 7)).wait(5) is GoalStatus.SUCCEEDED
    start = bench.switch(ControlMode.JOINT_IMPEDANCE)
    assert start.control == FriControl.JNT_IMP
    bench.sim.apply_load(joint_torque=(0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0))
    snap = bench.settled(c.wait_for(lambda s: abs(s.tau_ext[3] - 5.0) < 1e-4, 5.0).cycle + 250)
    assert snap.state is LoopState.COMMAND, snap.fault
    deflection = snap.q_msr[3] - snap.q_cmd[3]
    print(f'joint impedance: deflection {deflection:.6f} rad, tau/k {5.0 / JOINT_K:.6f} rad')
    assert deflection == pytest.approx(5.0 / JOINT_K, rel=DEFLECTION_TOLERANCE,
                                       abs=DEFLECTION_FLOOR)
    assert snap.tau_ext[3] == pytest.approx(5.0, abs=1e-4)
    assert snap.jnt_stiffness == (JOINT_K,) * 7 and snap.jnt_damping == (0.7,) * 7
    assert snap.control_mode == MODE_NUMBERS[ControlMode.JOINT_IMPEDANCE]


def test_cartesian_impedance_deflects_by_force_over_stiffness(bench):
    """-10 N along z at 1000 N/m: the flange sits F/K below the set-point frame."""
    c = bench.client
    assert c.set_gains(Gains(cartesian_stiffness=CART_K)).wait(5) is GoalStatus.SUCCEEDED
    start = bench.switch(ControlMode.CARTESIAN_IMPEDANCE)
    assert start.control == FriControl.CART_IMP
    bench.sim.apply_load(wrench=(0.0, 0.0, -10.0, 0.0, 0.0, 0.0))
    snap = bench.settled(c.wait_for(lambda s: abs(s.ft_ext[2] + 10.0) < 1e-4, 5.0).cycle + 250)
    assert snap.state is LoopState.COMMAND, snap.fault
    error = _pose(snap.q_msr)[:3, 3] - _pose(snap.q_cmd)[:3, 3]
    print(f'Cartesian impedance: dz {error[2]:.6f} m, F/K {-10.0 / CART_K[2]:.6f} m, '
          f'dx {error[0]:.2e}, dy {error[1]:.2e}')
    assert error[2] == pytest.approx(-10.0 / CART_K[2], rel=DEFLECTION_TOLERANCE,
                                     abs=DEFLECTION_FLOOR)
    assert abs(error[0]) < 1e-4 and abs(error[1]) < 1e-4
    assert snap.ft_ext[2] == pytest.approx(-10.0, abs=1e-4)
    assert snap.cart_stiffness == CART_K


def _steps_ok(rec) -> None:
    """
    Neither the KRC's joint command nor the measured joints move further than v_max a cycle.

    The KRC's command (``krc_cmd_jnt_pos``) is what it executes: our ``jntPos`` in position
    and joint impedance, the measured joints in Cartesian impedance (whose ``cartPos`` the
    KRC checks itself: a jump would be in ``krc_errors``), its hold position when mirrored.
    """
    v_max = np.array(LWR4_LIMITS.velocity) * DT * (1 + 1e-6) + 2e-7
    for name in ('krc_cmd_jnt_pos', 'msr_jnt_pos'):
        steps = np.abs(np.diff(rec[name].astype(np.float64), axis=0))
        assert np.all(steps <= v_max), (name, steps.max(axis=0))


def test_round_trip_through_every_mode_with_a_motion_in_each_and_no_jump(bench, tmp_path):
    """Go position, joint, Cartesian impedance, hand guiding, position; move in each."""
    c = bench.client
    q0 = c.latest().q_krc_cmd
    goal = tuple(q + (math.radians(4.0) if i == 0 else 0.0) for i, q in enumerate(q0))
    assert c.move_joints(goal).wait(20) is GoalStatus.SUCCEEDED
    bench.switch(ControlMode.JOINT_IMPEDANCE)
    assert c.move_joints(q0).wait(20) is GoalStatus.SUCCEEDED
    bench.switch(ControlMode.CARTESIAN_IMPEDANCE)
    handle = c.step_cartesian((0.0, 0.0, 0.02))
    assert handle.wait(20) is GoalStatus.SUCCEEDED, handle.reason
    guided = bench.switch(ControlMode.HAND_GUIDING)
    bench.sim.apply_load(joint_torque=(4.0,) + (0.0,) * 6)
    c.wait_for(lambda s: s.q_msr[0] - guided.q_msr[0] > 0.05, 10.0)
    bench.sim.apply_load(joint_torque=(0.0,) * 7)
    rest = bench.settled(c.latest().cycle)
    later = c.wait_for(lambda s: s.cycle > rest.cycle + 250, 10.0)
    assert later.state is LoopState.COMMAND, later.fault
    assert abs(later.q_msr[0] - rest.q_msr[0]) < 1e-3, 'hand guiding did not hold the arm'
    assert later.jnt_stiffness == (0.0,) * 7
    assert later.q_cmd == pytest.approx(later.q_msr, abs=1e-5)
    bench.switch(ControlMode.POSITION)
    assert c.move_joints(q0).wait(20) is GoalStatus.SUCCEEDED
    summary = bench.sim.summary()
    record = bench.sim.recording(tmp_path / 'record.npz')
    assert summary['krc_errors'] == [] and summary['limit_violations'] == []
    assert [t['strategy'] for t in summary['strategy_commits']] == [30, 20, 30, 10]
    assert {t['reason'] for t in summary['transitions']} <= {'NONE', 'STOP_REQUESTED'}
    _steps_ok(record)


def test_switch_is_refused_while_a_goal_runs(bench):
    """A switch during a motion fails naming the goal; the motion goes on to its end."""
    c = bench.client
    q0 = c.latest().q_krc_cmd
    move = c.move_joints(tuple(q + 0.3 for q in q0))
    c.wait_for(lambda s: s.goal_id == move.goal_id, 10.0)
    switch = c.set_control_mode('joint_impedance')
    assert switch.wait(5) is GoalStatus.FAILED
    assert f'goal {move.goal_id} is running' in switch.reason
    assert move.wait(20) is GoalStatus.SUCCEEDED


def test_loads_and_motions_are_refused_in_the_wrong_mode(bench):
    """Torque outside joint impedance, wrench outside Cartesian, motion in hand guiding."""
    c = bench.client
    torque = c.set_additional_load('torque', (1.0,) * 7)
    assert torque.wait(5) is GoalStatus.FAILED and 'only in joint_impedance' in torque.reason
    bench.switch(ControlMode.JOINT_IMPEDANCE)
    wrench = c.set_additional_load('wrench', (0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
    assert wrench.wait(5) is GoalStatus.FAILED and 'only in cartesian_impedance' in wrench.reason
    assert c.set_additional_load('torque', (0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0)).wait(5) \
        is GoalStatus.SUCCEEDED
    snap = c.wait_for(lambda s: s.add_jnt_trq[3] == 2.0, 5.0)
    assert snap.add_jnt_trq == (0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0)
    bench.switch(ControlMode.HAND_GUIDING)
    move = c.move_joints(c.latest().q_cmd)
    assert move.wait(5) is GoalStatus.FAILED and 'hand guiding' in move.reason
    with pytest.raises(ValueError, match='joint_damping'):
        c.set_gains(Gains(joint_damping=(1.2,) * 7))
    with pytest.raises(ValueError, match='cartesian_stiffness'):
        c.set_gains(Gains(cartesian_stiffness=(100.0,) * 3 + (400.0,) * 3))
    with pytest.raises(ValueError):
        c.set_additional_load('torque', (200.0,) * 7)
    with pytest.raises(ValueError):
        c.set_control_mode('gravity')


def test_switch_times_out_with_a_reason_when_command_mode_never_comes():
    """Drives off: the strategy is committed, command mode never granted; the switch fails."""
    bench = Bench(drives_off=True, mode_switch_timeout_s=2.0, command_mode_timeout_s=1.0)
    try:
        handle = bench.client.set_control_mode(ControlMode.JOINT_IMPEDANCE)
        assert handle.wait(10) is GoalStatus.FAILED
        assert 'timed out after 2 s waiting for command mode' in handle.reason
        assert 'strategy echo 30' in handle.reason
        snap = bench.client.latest()
        assert snap.state is not LoopState.COMMAND and snap.control == FriControl.JNT_IMP
    finally:
        bench.close()


def test_fallback_reasons_of_the_impedance_checks_have_names():
    """The loop names the KRC's new fallback reasons (the text of a failed goal)."""
    for reason in (FallbackReason.CMD_FLAGS_CHANGED, FallbackReason.SETPOINT_NOT_INITIALISED,
                   FallbackReason.GAIN_LIMIT, FallbackReason.CMD_FLAGS_INVALID):
        assert reason.name.lower().replace('_', ' ')


def test_teach_by_hand_guiding_then_replay_in_position_and_joint_impedance(bench):
    """Waypoints taken while hand guided are replayed as a trajectory, ending on the last."""
    c = bench.client
    book = TeachBook()
    start = bench.switch(ControlMode.HAND_GUIDING)
    book.record(start.q_msr)
    bench.sim.apply_load(joint_torque=(3.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0))
    c.wait_for(lambda s: s.q_msr[0] - start.q_msr[0] > 0.03, 10.0)
    book.record(c.latest().q_msr)
    c.wait_for(lambda s: s.q_msr[0] - start.q_msr[0] > 0.06, 10.0)
    bench.sim.apply_load(joint_torque=(0.0,) * 7)
    book.record(bench.settled(c.latest().cycle).q_msr)
    for mode in (ControlMode.POSITION, ControlMode.JOINT_IMPEDANCE):
        bench.switch(mode)
        back = c.move_joints(start.q_msr)
        assert back.wait(20) is GoalStatus.SUCCEEDED, back.reason
        here = c.latest().q_krc_cmd
        replay = c.move_trajectory(timed_waypoints(here, book.waypoints, LWR4_LIMITS.velocity))
        assert replay.wait(60) is GoalStatus.SUCCEEDED, replay.reason
        end = c.wait_for(lambda s: s.goal_id == 0, 5.0)
        assert end.q_cmd == pytest.approx(book.waypoints[-1], abs=1e-6)


def _moves(c: LoopClient, send, what: str) -> None:
    """Send ``send()`` every 20 ms for 0.6 s; the set-point must move, then come to rest."""
    before = c.latest().q_cmd
    start = time.monotonic()
    while time.monotonic() - start < 0.6:
        send()
        time.sleep(0.02)
    rest = c.wait_for(lambda s: s.motion is MotionKind.IDLE, 10.0)
    assert rest.state is LoopState.COMMAND, (what, rest.fault)
    assert max(abs(a - b) for a, b in zip(rest.q_cmd, before)) > 1e-3, what


@pytest.mark.parametrize('mode', [ControlMode.JOINT_IMPEDANCE, ControlMode.CARTESIAN_IMPEDANCE])
def test_stream_and_jogs_are_set_point_motions_in_impedance_modes(bench, mode):
    """A streamed target, a joint jog and a Cartesian jog move the set-point in either mode."""
    c = bench.client
    q0 = bench.switch(mode).q_cmd
    target = tuple(q + (0.05 if i == 0 else 0.0) for i, q in enumerate(q0))
    _moves(c, lambda: c.stream_joints(target), 'stream')
    _moves(c, lambda: c.jog_joints((0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0)), 'joint jog')
    _moves(c, lambda: c.jog_cartesian((0.03, 0.0, -0.03, 0.0, 0.0, 0.0), 'base'),
           'Cartesian jog')
    summary = bench.sim.summary()
    assert summary['krc_errors'] == [] and summary['limit_violations'] == []
