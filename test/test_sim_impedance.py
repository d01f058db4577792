# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated KRC's control strategies: commit and echo, impedance laws, loads, refusals."""

import math

from lwr4_fri_bridge.fri import protocol
from lwr4_fri_bridge.fri.handshake import FallbackReason, STRATEGY_ECHO_INDEX, STRATEGY_INDEX
from lwr4_fri_bridge.fri.strategy import Strategy, STRATEGY_FLAGS
from lwr4_fri_bridge.kinematics.frames import compose_frames
from lwr4_fri_bridge.robot_types import FriControl, FriState
from lwr4_fri_bridge.sim.cli import build_parser, config_from_args
from lwr4_fri_bridge.sim.loads import ExternalLoads, parse_push, parse_push_wrench, Push
import pytest
from test_krc_core import FakeRemote, reason

#: A deflection is tau/k (F/K) within this fraction, plus DEFLECTION_FLOOR (float32, settling).
DEFLECTION_TOLERANCE = 0.02
DEFLECTION_FLOOR = 2e-5
JOINT = STRATEGY_FLAGS[Strategy.JOINT_IMPEDANCE]
CART = STRATEGY_FLAGS[Strategy.CARTESIAN_IMPEDANCE]


def _commit(remote: FakeRemote, strategy: int) -> None:
    remote.ints[STRATEGY_INDEX - 1] = strategy
    remote.until(lambda m: m.krl_int[STRATEGY_ECHO_INDEX - 1] == strategy, max_cycles=5)


def _seeded_cart(msr: protocol.MeasurementPacket) -> tuple[float, ...]:
    return compose_frames(msr.cmd_cart_pos, msr.cmd_cart_pos_fri_offset)


def test_strategy_is_committed_in_monitor_mode_and_echoed():
    """$FRI_FRM_INT[2] = 30 in monitor mode: echo 30, robot.control JNT_IMP; 0 keeps it."""
    remote = FakeRemote()
    assert remote.msr.krl_int[STRATEGY_ECHO_INDEX - 1] == 10
    assert remote.msr.control == FriControl.POSITION
    _commit(remote, 30)
    assert remote.msr.control == FriControl.JNT_IMP
    remote.ints[STRATEGY_INDEX - 1] = 0
    remote.cycle()
    assert remote.msr.krl_int[STRATEGY_ECHO_INDEX - 1] == 30
    _commit(remote, 20)
    assert remote.msr.control == FriControl.CART_IMP
    remote.ints[STRATEGY_INDEX - 1] = 40  # not a strategy: ignored
    remote.cycle()
    assert remote.msr.krl_int[STRATEGY_ECHO_INDEX - 1] == 20


def test_strategy_request_in_command_mode_waits_for_monitor_mode():
    """In command mode the program does not commit; once in monitor mode it does."""
    remote = FakeRemote()
    remote.enter_command()
    remote.ints[STRATEGY_INDEX - 1] = 30
    for _ in range(10):
        remote.cycle()
    assert remote.msr.state == FriState.CMD
    assert remote.msr.krl_int[STRATEGY_ECHO_INDEX - 1] == 10
    assert remote.msr.control == FriControl.POSITION
    assert remote.core.summary()['strategy_requests_refused_in_command_mode'] == 1
    remote.request = 0
    remote.until(lambda m: m.krl_int[STRATEGY_ECHO_INDEX - 1] == 30)
    assert remote.msr.state == FriState.MON


def _joint_session(remote: FakeRemote, stiffness: float) -> tuple[float, ...]:
    _commit(remote, 30)
    fields = {'cmd_flags': JOINT, 'jnt_stiffness': (stiffness,) * 7,
              'jnt_damping': (0.7,) * 7}
    remote.request = 1
    remote.until(lambda m: m.state == FriState.CMD, **fields)
    return fields


def test_joint_impedance_deflects_by_torque_over_stiffness():
    """5 Nm on A3 at k = 500 Nm/rad: A3 sits 0.01 rad off the set-point, estExtJntTrq 5."""
    remote = FakeRemote()
    fields = _joint_session(remote, 500.0)
    q_d = protocol.mirror_joint_position(remote.msr)
    remote.core.apply_load(joint_torque=(0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0))
    for _ in range(1500):
        remote.cycle(q_d, **fields)
    msr = remote.msr
    assert msr.state == FriState.CMD and msr.control == FriControl.JNT_IMP
    deflection = msr.msr_jnt_pos[3] - q_d[3]
    assert deflection == pytest.approx(5.0 / 500.0, rel=DEFLECTION_TOLERANCE,
                                       abs=DEFLECTION_FLOOR)
    others = [abs(a - b) for i, (a, b) in enumerate(zip(msr.msr_jnt_pos, q_d)) if i != 3]
    assert max(others) < DEFLECTION_FLOOR
    assert msr.est_ext_jnt_trq[3] == pytest.approx(5.0, abs=1e-5)
    assert protocol.mirror_joint_position(msr) == pytest.approx(q_d, abs=1e-7)


def test_cartesian_impedance_deflects_by_force_over_stiffness():
    """-10 N along z at K = 1000 N/m: the flange sits 10 mm lower; estExtTcpFT says -10 N."""
    remote = FakeRemote()
    _commit(remote, 20)
    remote.request = 1
    stiffness = (1000.0, 1000.0, 1000.0, 100.0, 100.0, 100.0)
    fields = {'cmd_flags': CART, 'cart_stiffness': stiffness, 'cart_damping': (0.7,) * 6}
    remote.until(lambda m: m.state == FriState.CMD, cart_pos=_seeded_cart(remote.msr),
                 **fields)
    x_d = _seeded_cart(remote.msr)
    remote.core.apply_load(wrench=(0.0, 0.0, -10.0, 0.0, 0.0, 0.0))
    for _ in range(2500):
        remote.cycle(cart_pos=x_d, **fields)
    msr = remote.msr
    assert msr.state == FriState.CMD and msr.control == FriControl.CART_IMP
    dz = msr.msr_cart_pos[11] - x_d[11]
    assert dz == pytest.approx(-10.0 / 1000.0, rel=DEFLECTION_TOLERANCE, abs=DEFLECTION_FLOOR)
    assert abs(msr.msr_cart_pos[3] - x_d[3]) < 1e-4 and abs(msr.msr_cart_pos[7] - x_d[7]) < 1e-4
    assert msr.est_ext_tcp_ft == pytest.approx((0.0, 0.0, -10.0, 0.0, 0.0, 0.0), abs=1e-5)
    assert _seeded_cart(msr) == pytest.approx(x_d, abs=1e-6)


def test_hand_guiding_floats_under_a_push_and_holds_after():
    """Zero stiffness, set-point on the measurement: a push moves A1; afterwards it stays."""
    remote = FakeRemote()
    fields = _joint_session(remote, 0.0)
    start = remote.msr.msr_jnt_pos[0]
    remote.core.apply_load(joint_torque=(4.0,) + (0.0,) * 6)
    for _ in range(300):
        remote.cycle(remote.msr.msr_jnt_pos, **fields)
    remote.core.apply_load(joint_torque=(0.0,) * 7)
    for _ in range(500):
        remote.cycle(remote.msr.msr_jnt_pos, **fields)
    moved = remote.msr.msr_jnt_pos[0]
    for _ in range(250):
        remote.cycle(remote.msr.msr_jnt_pos, **fields)
    assert remote.msr.state == FriState.CMD
    assert moved - start > 0.05
    assert abs(remote.msr.msr_jnt_pos[0] - moved) < 1e-4


def test_monitor_mode_in_joint_impedance_uses_the_krl_stiffness():
    """Strategy 30 in monitor mode: the KRL's 1000 Nm/rad around the hold position."""
    remote = FakeRemote()
    _commit(remote, 30)
    hold = remote.msr.cmd_jnt_pos
    remote.core.apply_load(joint_torque=(0.0, 10.0) + (0.0,) * 5)
    for _ in range(1000):
        remote.cycle()
    assert remote.msr.state == FriState.MON
    assert remote.msr.msr_jnt_pos[1] - hold[1] == pytest.approx(0.01, rel=DEFLECTION_TOLERANCE)


def test_position_strategy_reports_the_load_but_does_not_move():
    """Strategy 10: the servo holds; estExtJntTrq reports the push all the same."""
    remote = FakeRemote()
    q0 = remote.msr.msr_jnt_pos
    remote.core.apply_load(joint_torque=(0.0,) * 6 + (2.0,))
    for _ in range(50):
        remote.cycle()
    assert remote.msr.msr_jnt_pos == q0
    assert remote.msr.est_ext_jnt_trq[6] == pytest.approx(2.0)


def _krc_error(remote: FakeRemote) -> str:
    return remote.core.summary()['krc_errors'][-1]['text']


def test_cmd_flags_changed_in_command_mode_falls_back():
    """A different cmdFlags set within a session: fallback CMD_FLAGS_CHANGED."""
    remote = FakeRemote()
    fields = _joint_session(remote, 500.0)
    for _ in range(5):
        remote.cycle(**fields)
    fields['cmd_flags'] = protocol.CMD_JNTPOS | protocol.CMD_JNTSTIFF
    remote.until(lambda m: m.state == FriState.MON, max_cycles=5, **fields)
    assert reason(remote.msr) is FallbackReason.CMD_FLAGS_CHANGED
    assert 'cmdFlags changed during cmd mode' in _krc_error(remote)


def test_flags_outside_the_strategy_fall_back():
    """JNTTRQ in strategy 10: fallback CMD_FLAGS_INVALID at the first command."""
    remote = FakeRemote()
    remote.request = 1
    flags = {'cmd_flags': protocol.CMD_JNTPOS | protocol.CMD_JNTTRQ}
    remote.until(lambda m: m.state == FriState.CMD, **flags)
    remote.until(lambda m: m.state == FriState.MON, max_cycles=5, **flags)
    assert reason(remote.msr) is FallbackReason.CMD_FLAGS_INVALID


def test_badly_seeded_joint_set_point_is_an_interpolation_error():
    """The first jntPos of a joint-impedance session 0.01 rad off: SETPOINT_NOT_INITIALISED."""
    remote = FakeRemote()
    fields = _joint_session(remote, 500.0)
    off = list(protocol.mirror_joint_position(remote.msr))
    off[2] += 0.01
    remote.until(lambda m: m.state == FriState.MON, max_cycles=5, jnt_pos=off, **fields)
    assert reason(remote.msr) is FallbackReason.SETPOINT_NOT_INITIALISED
    assert 'FRI interpolation error' in _krc_error(remote)


@pytest.mark.parametrize('frame', ['zero', 'far'])
def test_badly_seeded_cart_pos_is_not_properly_initialised(frame):
    """A zero cartPos, or one 5 cm from the KRC's: "cmd.cartPos not properly initialized"."""
    remote = FakeRemote()
    _commit(remote, 20)
    remote.request = 1
    seeded = _seeded_cart(remote.msr)
    bad = (0.0,) * 12 if frame == 'zero' else seeded[:3] + (seeded[3] + 0.05,) + seeded[4:]
    remote.until(lambda m: m.state == FriState.CMD, cmd_flags=CART, cart_pos=seeded)
    remote.until(lambda m: m.state == FriState.MON, max_cycles=5, cmd_flags=CART, cart_pos=bad)
    assert reason(remote.msr) is FallbackReason.SETPOINT_NOT_INITIALISED
    assert 'cmd.cartPos not properly initialized' in _krc_error(remote)


def test_gains_out_of_range_fall_back():
    """Joint damping 1.5: fallback GAIN_LIMIT naming the field."""
    remote = FakeRemote()
    fields = _joint_session(remote, 500.0)
    fields['jnt_damping'] = (1.5,) * 7
    remote.until(lambda m: m.state == FriState.MON, max_cycles=5, **fields)
    assert reason(remote.msr) is FallbackReason.GAIN_LIMIT
    assert 'jntDamping[0]' in _krc_error(remote)


def test_push_options_parse_and_schedule():
    """--push A3=5.0@3-4 and --push-wrench build the schedule; bad text is refused."""
    args = build_parser().parse_args(['--push', 'A3=5.0@3-4', '--push', 'e1=-1@0-1',
                                      '--push-wrench', '0,0,-20,0,0,1@2-3'])
    pushes = config_from_args(args).pushes
    assert pushes == (Push(3, (5.0,), 3.0, 4.0), Push(2, (-1.0,), 0.0, 1.0),
                      Push(-1, (0.0, 0.0, -20.0, 0.0, 0.0, 1.0), 2.0, 3.0))
    loads = ExternalLoads(pushes)
    assert loads.at(0.5)[0][2] == -1.0 and loads.at(3.5)[0][3] == 5.0
    assert loads.at(2.5)[1] == (0.0, 0.0, -20.0, 0.0, 0.0, 1.0)
    assert loads.at(4.0) == ((0.0,) * 7, (0.0,) * 6)
    for bad in ('A7=1@0-1', 'A3=x@0-1', 'A3=1@2-1', 'A3=1', 'A3=nan@0-1'):
        with pytest.raises(ValueError):
            parse_push(bad)
    for bad in ('1,2,3@0-1', '1,2,3,4,5,6', '1,2,3,4,5,inf@0-1'):
        with pytest.raises(ValueError):
            parse_push_wrench(bad)
    assert math.isfinite(parse_push(' a1 = 2 @ 0 - 1 ').values[0])
