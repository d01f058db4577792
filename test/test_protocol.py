# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""FRI 1.0 codec: offsets against the spec's layout file, round trips, golden bytes, rejects."""

import json
import math
from pathlib import Path
import struct

from lwr4_fri_bridge.errors import ProtocolError
from lwr4_fri_bridge.fri import protocol as p
from lwr4_fri_bridge.fri.protocol import CommandPacket, MeasurementPacket, RejectReason
from lwr4_fri_bridge.robot_types import enum_name, FriControl, FriQuality, FriState
import pytest

LAYOUT = json.loads((Path(__file__).parent / 'data' / 'fri1_layout.json').read_text())
WIRE_CODES = {'uint16_le': 'H', 'uint32_le': 'I', 'int32_le': 'i', 'float32_le': 'f'}


def _table(kind: str) -> tuple:
    return p.MSR_FIELDS if kind == 'msr' else p.CMD_FIELDS


@pytest.mark.parametrize('kind', ['msr', 'cmd'])
def test_every_field_offset_and_size_matches_layout(kind):
    """Each leaf field sits at the offset and has the size gcc computed for friComm.h."""
    spec = LAYOUT['datagrams'][kind]
    ours = p.field_offsets(_table(kind))
    assert list(ours) == [f['name'] for f in spec['fields']]
    for f in spec['fields']:
        assert ours[f['name']] == (f['offset'], f['size']), f['name']


@pytest.mark.parametrize('kind', ['msr', 'cmd'])
def test_every_field_type_and_count_matches_layout(kind):
    """Each field's element type and count agree with the layout file."""
    spec = {f['name']: f for f in LAYOUT['datagrams'][kind]['fields']}
    for f in _table(kind):
        assert WIRE_CODES[spec[f.spec_name]['wire_type']] == f.code, f.spec_name
        assert spec[f.spec_name]['count'] == f.count, f.spec_name


def test_sizes_and_ids_match_constants():
    """Datagram sizes and ids are the spec's constants."""
    c = LAYOUT['constants']
    assert p.MSR_STRUCT_LE.size == c['FRI_MSR_DATA_SIZE'] == p.MSR_SIZE == 916
    assert p.CMD_STRUCT_LE.size == c['FRI_CMD_DATA_SIZE'] == p.CMD_SIZE == 376
    assert p.DATAGRAM_ID_MSR == c['FRI_DATAGRAM_ID_MSR'] == 0x2006
    assert p.DATAGRAM_ID_CMD == c['FRI_DATAGRAM_ID_CMD'] == 0x1005
    flags = c['FRI_CMD_FLAGS']
    assert (p.CMD_JNTPOS, p.CMD_JNTTRQ, p.CMD_JNTSTIFF, p.CMD_JNTDAMP) == (
        flags['FRI_CMD_JNTPOS'], flags['FRI_CMD_JNTTRQ'], flags['FRI_CMD_JNTSTIFF'],
        flags['FRI_CMD_JNTDAMP'])
    assert (p.CMD_CARTPOS, p.CMD_TCPFT, p.CMD_CARTSTIFF, p.CMD_CARTDAMP) == (
        flags['FRI_CMD_CARTPOS'], flags['FRI_CMD_TCPFT'], flags['FRI_CMD_CARTSTIFF'],
        flags['FRI_CMD_CARTDAMP'])


def _f32(x: float) -> float:
    return struct.unpack('<f', struct.pack('<f', x))[0]


def _distinct_values(table: tuple, cls: type) -> object:
    """Fill every field with a distinct, float32-exact value (so a swap would show)."""
    values = {}
    counter = 1
    for f in table:
        items = []
        for _ in range(f.count):
            if f.code == 'f':
                items.append(_f32(counter * 0.125 - 7.0))
            elif f.code == 'i':
                items.append(-counter * 1000)
            else:
                items.append(counter % 65536)
            counter += 1
        values[f.attr] = items[0] if f.count == 1 else tuple(items)
    values['packet_size'] = p.MSR_SIZE if cls is MeasurementPacket else p.CMD_SIZE
    values['datagram_id'] = p.DATAGRAM_ID_MSR if cls is MeasurementPacket else p.DATAGRAM_ID_CMD
    return cls(**values)


def test_measurement_round_trip_is_exact():
    """decode(encode(m)) == m for a packet whose every field is distinct."""
    msr = _distinct_values(p.MSR_FIELDS, MeasurementPacket)
    data = p.encode_measurement(msr)
    assert len(data) == 916
    assert p.decode_measurement(data) == msr
    assert p.encode_measurement(p.decode_measurement(data)) == data


def test_command_round_trip_is_exact():
    """decode(encode(c)) == c, and encode_command_into writes the same bytes."""
    cmd = _distinct_values(p.CMD_FIELDS, CommandPacket)
    data = p.encode_command(cmd)
    assert len(data) == 376
    assert p.decode_command(data) == cmd
    buf = bytearray(376)
    p.encode_command_into(cmd, buf)
    assert bytes(buf) == data


def test_each_measurement_field_lands_at_its_layout_offset():
    """Writing one field at a time changes exactly the bytes at that field's offset."""
    spec = {f['name']: f for f in LAYOUT['datagrams']['msr']['fields']}
    base = p.encode_measurement(MeasurementPacket())
    for f in p.MSR_FIELDS:
        if f.attr in ('packet_size', 'datagram_id'):
            continue
        value = 3 if f.code != 'f' else 1.5
        packet = MeasurementPacket()._replace(**{f.attr: value if f.count == 1
                                                 else (value,) * f.count})
        data = p.encode_measurement(packet)
        changed = [i for i in range(916) if data[i] != base[i]]
        start, size = spec[f.spec_name]['offset'], spec[f.spec_name]['size']
        assert changed and min(changed) >= start and max(changed) < start + size, f.spec_name


def test_golden_command_datagram():
    """A command built by hand, byte by byte, from the spec's table decodes as expected."""
    data = bytearray(376)
    data[0:8] = bytes([0x34, 0x12, 0xFF, 0xFF, 0x78, 0x01, 0x05, 0x10])  # 0x1234, 65535, 376
    data[72:76] = bytes([0x01, 0x00, 0x00, 0x00])      # krl.intData[0] = 1
    data[136:138] = bytes([0x01, 0x80])                # boolData: bits 0 and 15
    data[140:144] = bytes([0x01, 0x00, 0x00, 0x00])    # cmdFlags = JNTPOS
    data[144:148] = bytes([0xDB, 0x0F, 0x49, 0x40])    # jntPos[0] = pi (float32)
    data[168:172] = bytes([0x00, 0x00, 0x80, 0xBF])    # jntPos[6] = -1.0
    cmd = p.decode_command(bytes(data))
    assert (cmd.send_seq_count, cmd.refl_seq_count, cmd.packet_size, cmd.datagram_id) == (
        0x1234, 65535, 376, 0x1005)
    assert cmd.krl_int[0] == 1 and cmd.krl_int[1:] == (0,) * 15
    assert cmd.krl_bool == 0x8001
    assert cmd.cmd_flags == p.CMD_JNTPOS
    assert cmd.jnt_pos[0] == _f32(math.pi) and cmd.jnt_pos[6] == -1.0
    assert p.encode_command(cmd) == bytes(data)


def test_golden_measurement_datagram():
    """Hand-placed measurement bytes decode into the right fields."""
    data = bytearray(916)
    data[0:8] = bytes([0x01, 0x00, 0x02, 0x00, 0x94, 0x03, 0x06, 0x20])  # seq 1, refl 2, 916
    data[72:76] = (30).to_bytes(4, 'little', signed=True)               # $FRI_TO_INT[1] = 30
    data[144:148] = bytes([0x02, 0x00, 0x03, 0x00])                     # CMD, PERFECT
    data[148:152] = struct.pack('<f', 0.001)                            # desiredMsrSampleTime
    data[176:180] = (7).to_bytes(4, 'little')                           # missCounter
    data[180:182] = bytes([0x7F, 0x00])                                 # power: all drives
    data[216:220] = struct.pack('<f', 0.5)                              # msrJntPos[0]
    data[244 + 4 * 3:244 + 4 * 4] = struct.pack('<f', 0.25)             # msrCartPos x
    data[888 + 4 * 6:916] = struct.pack('<f', -2.0)                     # gravity[6]
    msr = p.decode_measurement(bytes(data))
    assert (msr.send_seq_count, msr.refl_seq_count) == (1, 2)
    assert msr.krl_int[0] == 30 and msr.state == 2 and msr.quality == 3
    assert msr.desired_msr_sample_time == _f32(0.001)
    assert msr.miss_counter == 7 and msr.power == 0x7F
    assert msr.msr_jnt_pos[0] == 0.5 and msr.msr_cart_pos[3] == 0.25
    assert msr.gravity[6] == -2.0


@pytest.mark.parametrize('length', [0, 8, 375, 915, 917, 2000])
def test_wrong_size_measurement_is_rejected(length):
    """A datagram of any other length than 916 is rejected as wrong size."""
    with pytest.raises(ProtocolError, match='size') as info:
        p.decode_measurement(bytes(length))
    assert info.value.reason is RejectReason.WRONG_SIZE


def test_wrong_id_and_packet_size_field_are_rejected():
    """Right length, wrong id or a lying packetSize field: rejected with the reason."""
    good = p.encode_measurement(MeasurementPacket())
    bad_id = good[:6] + struct.pack('<H', p.DATAGRAM_ID_CMD) + good[8:]
    with pytest.raises(ProtocolError, match='datagram id 0x1005') as info:
        p.decode_measurement(bad_id)
    assert info.value.reason is RejectReason.WRONG_ID
    bad_size = good[:4] + struct.pack('<H', 376) + good[6:]
    with pytest.raises(ProtocolError, match='packetSize') as info:
        p.decode_measurement(bad_size)
    assert info.value.reason is RejectReason.WRONG_PACKET_SIZE
    with pytest.raises(ProtocolError, match='size'):
        p.decode_command(good)


def test_non_finite_joint_values_are_rejected():
    """A right-sized measurement carrying NaN or infinity in the joints is refused."""
    for bad in (math.nan, math.inf, -math.inf):
        packet = MeasurementPacket()._replace(msr_jnt_pos=(0.0,) * 6 + (bad,))
        with pytest.raises(ProtocolError, match='non-finite') as info:
            p.decode_measurement(p.encode_measurement(packet))
        assert info.value.reason is RejectReason.NON_FINITE


@pytest.mark.parametrize('field', ['msr_jnt_pos', 'cmd_jnt_pos', 'cmd_jnt_pos_fri_offset'])
def test_joint_values_beyond_one_turn_are_rejected(field):
    """A finite joint value no arm reaches is refused; one turn itself is still taken."""
    turn = p.MAX_JOINT_VALUE_RAD
    inside = (_f32(turn) - 1e-6, -_f32(turn) + 1e-6) + (0.0,) * 5
    edge = MeasurementPacket()._replace(**{field: inside})
    p.decode_measurement(p.encode_measurement(edge))
    for bad in (turn + 1e-3, -3e38):
        packet = MeasurementPacket()._replace(**{field: (0.0,) * 6 + (bad,)})
        with pytest.raises(ProtocolError, match='beyond one turn') as info:
            p.decode_measurement(p.encode_measurement(packet))
        assert info.value.reason is RejectReason.OUT_OF_RANGE


def test_measurement_writer_writes_what_encode_measurement_does():
    """The reused-buffer writer repacks changed fields only, yet gives the same bytes."""
    writer = p.MeasurementWriter()
    pose = (0.5,) * 12
    packets = [MeasurementPacket(send_seq_count=1, msr_cart_pos=pose, timestamp=0.001),
               MeasurementPacket(send_seq_count=2, msr_cart_pos=pose, timestamp=0.002,
                                 krl_int=(30,) + (0,) * 15, state=FriState.CMD),
               MeasurementPacket(send_seq_count=3, msr_cart_pos=(0.25,) * 12,
                                 jacobian=(1.0,) * 42, miss_counter=7),
               MeasurementPacket(send_seq_count=4, msr_jnt_pos=[0.125] * 7)]
    for packet in packets:
        assert bytes(writer.write(packet)) == p.encode_measurement(packet)
    assert writer.write(packets[0]) is writer.buffer
    with pytest.raises(ValueError, match='data.gravity needs 7 values'):
        writer.write(MeasurementPacket(gravity=(0.0,) * 6))


def test_encode_rejects_wrong_array_length():
    """Encoding a command with six joints is an error that names the field."""
    with pytest.raises(ValueError, match='cmd.jntPos needs 7 values'):
        p.encode_command(CommandPacket(jnt_pos=(0.0,) * 6))


def test_sequence_counter_wraps():
    """The uint16 counter after 65535 is 0."""
    assert p.seq_next(0) == 1
    assert p.seq_next(65534) == 65535
    assert p.seq_next(65535) == 0


def test_sequence_step_is_the_forward_distance():
    """seq_step counts forward modulo 2^16: 1 next, 0 same, past half the range: older."""
    assert p.seq_step(5, 4) == 1 and p.seq_step(0, 65535) == 1
    assert p.seq_step(7, 7) == 0
    assert p.seq_step(3, 5) == 65534 >= p.SEQ_MODULO // 2


def test_field_spans_patch_exactly_their_fields():
    """Each fast-path span packs into the field the table names (decoded back)."""
    buf = bytearray(p.encode_command(CommandPacket()))
    p.CMD_JNT_POS.codec.pack_into(buf, p.CMD_JNT_POS.offset, *(0.5,) * 7)
    p.CMD_FLAGS.codec.pack_into(buf, p.CMD_FLAGS.offset, p.CMD_JNTTRQ)
    p.CMD_KRL_REAL.codec.pack_into(buf, p.CMD_KRL_REAL.offset, *(0.25,) * 16)
    p.CMD_KRL_BOOL.codec.pack_into(buf, p.CMD_KRL_BOOL.offset, 0x8001)
    item = p.CMD_KRL_INT_ITEMS[15]
    item.codec.pack_into(buf, item.offset, -7)
    cmd = p.decode_command(buf)
    assert cmd.jnt_pos == (0.5,) * 7 and cmd.cmd_flags == p.CMD_JNTTRQ
    assert cmd.krl_real == (0.25,) * 16 and cmd.krl_bool == 0x8001
    assert cmd.krl_int == (0,) * 15 + (-7,)
    assert cmd._replace(jnt_pos=CommandPacket().jnt_pos, cmd_flags=p.CMD_JNTPOS,
                        krl_real=(0.0,) * 16, krl_bool=0, krl_int=(0,) * 16) == CommandPacket()
    msr = bytearray(p.encode_measurement(MeasurementPacket(state=FriState.CMD, power=0x7F)))
    assert p.MSR_STATE.codec.unpack_from(msr, p.MSR_STATE.offset) == (FriState.CMD,)
    assert p.MSR_POWER.codec.unpack_from(msr, p.MSR_POWER.offset) == (0x7F,)
    with pytest.raises(KeyError):
        p.field_span(p.CMD_FIELDS, 'cmd.jntPos', 'krl.realData')
    with pytest.raises(IndexError):
        p.element_span(p.CMD_FIELDS, 'krl.intData', 16)


def test_decoded_state_quality_and_control_are_enums():
    """Known values decode as enum members; a value outside its enum stays a plain int."""
    data = p.encode_measurement(MeasurementPacket(state=2, quality=3, control=1))
    msr = p.decode_measurement(data)
    assert msr.state is FriState.CMD and msr.quality is FriQuality.PERFECT
    assert msr.control is FriControl.POSITION
    odd = p.decode_measurement(p.encode_measurement(MeasurementPacket(state=7, quality=9)))
    assert type(odd.state) is int and odd.state == 7 and type(odd.quality) is int
    assert enum_name(FriState, msr.state) == 'CMD' and enum_name(FriQuality, odd.quality) == '9'


def test_mirror_rule():
    """Outside command mode or with drives off the command mirrors cmdJntPos + offset."""
    msr = MeasurementPacket(cmd_jnt_pos=(0.5,) * 7, cmd_jnt_pos_fri_offset=(0.25,) * 7,
                            state=1, power=p.POWER_ALL_ON)
    assert p.mirror_joint_position(msr) == (0.75,) * 7
    assert p.must_mirror(msr)
    assert not p.must_mirror(msr._replace(state=2))
    assert p.must_mirror(msr._replace(state=2, power=0))


def test_krl_bool_indexing():
    """$FRI_TO_BOOL[k] is bit k-1 of boolData."""
    msr = MeasurementPacket(krl_bool=0b1000_0000_0000_0101)
    assert [k for k in range(1, 17) if msr.krl_bool_at(k)] == [1, 3, 16]
