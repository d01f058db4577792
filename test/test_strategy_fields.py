# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The command fields per control strategy: flag sets, byte layout, echo indices, checks."""

import json
import math
from pathlib import Path
import struct

from lwr4_fri_bridge.fri import handshake, protocol as p
from lwr4_fri_bridge.fri import strategy as s
from lwr4_fri_bridge.fri.endpoint import FriEndpoint
from lwr4_fri_bridge.robot_types import FriControl

LAYOUT = json.loads((Path(__file__).parent / 'data' / 'fri1_layout.json').read_text())
OFFSETS = {f['name']: f['offset'] for f in LAYOUT['datagrams']['cmd']['fields']}


def test_flag_sets_are_the_documented_bits():
    """Position: JNTPOS; joint impedance 0x35; Cartesian impedance 0x3500."""
    assert s.STRATEGY_FLAGS[s.Strategy.POSITION] == 0x0001
    assert s.STRATEGY_FLAGS[s.Strategy.JOINT_IMPEDANCE] == 0x0001 | 0x0004 | 0x0010 | 0x0020
    assert s.STRATEGY_FLAGS[s.Strategy.CARTESIAN_IMPEDANCE] == 0x0100 | 0x0400 | 0x1000 | 0x2000
    for strategy, flags in s.STRATEGY_FLAGS.items():
        assert flags & ~s.ALLOWED_FLAGS[strategy] == 0


def test_strategies_map_to_robot_control():
    """10/20/30 are reported as POSITION, CART_IMP, JNT_IMP; anything else as OTHER."""
    assert s.control_of(10) is FriControl.POSITION
    assert s.control_of(20) is FriControl.CART_IMP
    assert s.control_of(30) is FriControl.JNT_IMP
    assert s.control_of(101) is FriControl.OTHER


def test_impedance_fields_land_at_the_layout_offsets():
    """Each field of the 51-float block is packed where friComm.h has it, little-endian."""
    fields = s.ImpedanceFields(
        cart_pos=tuple(float(i) for i in range(12)),
        add_jnt_trq=tuple(100.0 + i for i in range(7)),
        add_tcp_ft=tuple(200.0 + i for i in range(6)),
        jnt_stiffness=tuple(300.0 + i for i in range(7)),
        jnt_damping=tuple(0.1 * i for i in range(7)),
        cart_stiffness=tuple(400.0 + i for i in range(6)),
        cart_damping=tuple(0.05 * i for i in range(6)))
    with FriEndpoint('127.0.0.1', 0) as endpoint:
        endpoint.set_command_fields(s.CMD_IMPEDANCE, fields.flat())
        raw = endpoint.last_command_bytes()
    assert s.CMD_IMPEDANCE.offset == OFFSETS['cmd.cartPos'] == 172
    for name, values in (('cmd.cartPos', fields.cart_pos), ('cmd.addJntTrq', fields.add_jnt_trq),
                         ('cmd.addTcpFT', fields.add_tcp_ft),
                         ('cmd.jntStiffness', fields.jnt_stiffness),
                         ('cmd.jntDamping', fields.jnt_damping),
                         ('cmd.cartStiffness', fields.cart_stiffness),
                         ('cmd.cartDamping', fields.cart_damping)):
        got = struct.unpack_from(f'<{len(values)}f', raw, OFFSETS[name])
        assert all(math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-6)
                   for a, b in zip(got, values)), name
    decoded = s.fields_of(p.decode_command(raw))
    assert decoded.jnt_stiffness == tuple(300.0 + i for i in range(7))
    assert decoded.cart_pos == tuple(float(i) for i in range(12))


def test_handshake_indices_do_not_collide():
    """The strategy request and its echo use KRL indices of their own."""
    assert handshake.STRATEGY_INDEX not in (handshake.REQUEST_INDEX, handshake.ECHO_INDEX)
    assert handshake.STRATEGY_ECHO_INDEX not in (
        handshake.PHASE_INDEX, handshake.REASON_INDEX, handshake.SESSIONS_INDEX,
        handshake.ECHO_INDEX)


def test_swap_rotation_is_its_own_inverse():
    """Wire (Fx Fy Fz Tz Ty Tx) <-> ROS (Fx Fy Fz Tx Ty Tz)."""
    v = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert s.swap_rotation(v) == (1.0, 2.0, 3.0, 6.0, 5.0, 4.0)
    assert s.swap_rotation(s.swap_rotation(v)) == v


def test_frame_error_flags_non_rigid_frames():
    """Identity is rigid; a zero frame, a scaled one and a NaN are not."""
    assert s.frame_error(s.IDENTITY_FRAME) < 1e-12
    assert s.frame_error((0.0,) * 12) >= 1.0
    scaled = tuple(2.0 * v for v in s.IDENTITY_FRAME)
    assert s.frame_error(scaled) > 1.0
    assert s.frame_error((math.nan,) + s.IDENTITY_FRAME[1:]) == math.inf


def test_gains_problem_checks_only_the_commanded_fields():
    """Out-of-range gains are named; fields outside the flags are not looked at."""
    joint = s.STRATEGY_FLAGS[s.Strategy.JOINT_IMPEDANCE]
    cart = s.STRATEGY_FLAGS[s.Strategy.CARTESIAN_IMPEDANCE]
    ok = s.ImpedanceFields()
    assert s.gains_problem(ok, joint) == '' and s.gains_problem(ok, cart) == ''
    bad = ok._replace(jnt_damping=(0.7,) * 6 + (1.5,))
    assert 'jntDamping[6]' in s.gains_problem(bad, joint)
    assert s.gains_problem(bad, cart) == ''
    assert 'jntStiffness' in s.gains_problem(ok._replace(jnt_stiffness=(-1.0,) * 7), joint)
    assert 'addTcpFT[3]' in s.gains_problem(
        ok._replace(add_tcp_ft=(0.0, 0.0, 0.0, 31.0, 0.0, 0.0)), cart)
    assert 'cartStiffness[4]' in s.gains_problem(
        ok._replace(cart_stiffness=(100.0,) * 4 + (math.nan, 1.0)), cart)
