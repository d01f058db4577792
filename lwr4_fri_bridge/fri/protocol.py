# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
FRI 1.0 datagrams: ``tFriMsrData`` (916 bytes) and ``tFriCmdData`` (376 bytes).

The layout is the one in ``shared/fri/FRI1_PROTOCOL.md`` and ``fri1_layout.json``:
little-endian, no implicit padding, every field at the offset gcc computes for KUKA's
``friComm.h``. Each datagram is described once, as an ordered table of fields; the
``struct.Struct`` codecs, the dataclasses' field order, the offsets checked by the
tests and the :class:`FieldSpan` codecs of the fast paths (the endpoint patches header,
joints and KRL data in place; the simulator's measurement writer) all come from that table.

Units on the wire are SI: rad, m, Nm, N, s. Frames are 3x4 row-major ``[R|p]`` with the
translation at indices 3, 7, 11. The Jacobian rows are X, Y, Z, RZ, RY, RX and wrenches
are Fx, Fy, Fz, Tz, Ty, Tx (note the reversed rotation order).

Everything here is pure (stdlib only) and allocation-light: decoding is one ``unpack_from``
plus slicing, encoding is one ``pack_into`` a caller-owned buffer.
"""

from __future__ import annotations

import enum
import math
import operator
import struct
from typing import NamedTuple

from lwr4_fri_bridge.errors import ProtocolError
from lwr4_fri_bridge.robot_types import FriControl, FriQuality, FriState

MSR_SIZE = 916
CMD_SIZE = 376
DATAGRAM_ID_MSR = 0x2006
DATAGRAM_ID_CMD = 0x1005
HEADER_SIZE = 8
SEQ_MODULO = 0x10000
USER_SIZE = 16
N_JNT = 7

# Command flags (cmd.cmdFlags). The velocity bits 0x0002 and 0x0200 are reserved.
CMD_JNTPOS = 0x0001
CMD_JNTTRQ = 0x0004
CMD_JNTSTIFF = 0x0010
CMD_JNTDAMP = 0x0020
CMD_CARTPOS = 0x0100
CMD_TCPFT = 0x0400
CMD_CARTSTIFF = 0x1000
CMD_CARTDAMP = 0x2000

#: Drive power with all seven drives on (one bit per drive, A1 = bit 0).
POWER_ALL_ON = 0x7F
#: No LWR4 joint turns past 170 deg: a joint value (measured, commanded, FRI offset) beyond one
#: turn, rad, is garbage; the bound also keeps the mirrored sum far inside a float32.
MAX_JOINT_VALUE_RAD = 2.0 * math.pi


class Field(NamedTuple):
    """One leaf field: spec name, attribute name, struct code, element count."""

    spec_name: str
    attr: str
    code: str
    count: int = 1


_f = Field

_HEADER_FIELDS = (
    _f('head.sendSeqCount', 'send_seq_count', 'H'),
    _f('head.reflSeqCount', 'refl_seq_count', 'H'),
    _f('head.packetSize', 'packet_size', 'H'),
    _f('head.datagramId', 'datagram_id', 'H'),
)

_KRL_FIELDS = (
    _f('krl.realData', 'krl_real', 'f', USER_SIZE),
    _f('krl.intData', 'krl_int', 'i', USER_SIZE),
    _f('krl.boolData', 'krl_bool', 'H'),
    _f('krl.fill', 'krl_fill', 'H'),
)

#: Leaf fields of ``tFriMsrData`` in wire order.
MSR_FIELDS: tuple[Field, ...] = _HEADER_FIELDS + _KRL_FIELDS + (
    _f('intf.timestamp', 'timestamp', 'f'),
    _f('intf.state', 'state', 'H'),
    _f('intf.quality', 'quality', 'H'),
    _f('intf.desiredMsrSampleTime', 'desired_msr_sample_time', 'f'),
    _f('intf.desiredCmdSampleTime', 'desired_cmd_sample_time', 'f'),
    _f('intf.safetyLimits', 'safety_limits', 'f'),
    _f('intf.stat.answerRate', 'answer_rate', 'f'),
    _f('intf.stat.latency', 'latency', 'f'),
    _f('intf.stat.jitter', 'jitter', 'f'),
    _f('intf.stat.missRate', 'miss_rate', 'f'),
    _f('intf.stat.missCounter', 'miss_counter', 'I'),
    _f('robot.power', 'power', 'H'),
    _f('robot.control', 'control', 'H'),
    _f('robot.error', 'error', 'H'),
    _f('robot.warning', 'warning', 'H'),
    _f('robot.temperature', 'temperature', 'f', N_JNT),
    _f('data.msrJntPos', 'msr_jnt_pos', 'f', N_JNT),
    _f('data.msrCartPos', 'msr_cart_pos', 'f', 12),
    _f('data.cmdJntPos', 'cmd_jnt_pos', 'f', N_JNT),
    _f('data.cmdJntPosFriOffset', 'cmd_jnt_pos_fri_offset', 'f', N_JNT),
    _f('data.cmdCartPos', 'cmd_cart_pos', 'f', 12),
    _f('data.cmdCartPosFriOffset', 'cmd_cart_pos_fri_offset', 'f', 12),
    _f('data.msrJntTrq', 'msr_jnt_trq', 'f', N_JNT),
    _f('data.estExtJntTrq', 'est_ext_jnt_trq', 'f', N_JNT),
    _f('data.estExtTcpFT', 'est_ext_tcp_ft', 'f', 6),
    _f('data.jacobian', 'jacobian', 'f', 42),
    _f('data.massMatrix', 'mass_matrix', 'f', 49),
    _f('data.gravity', 'gravity', 'f', N_JNT),
)

#: Leaf fields of ``tFriCmdData`` in wire order.
CMD_FIELDS: tuple[Field, ...] = _HEADER_FIELDS + _KRL_FIELDS + (
    _f('cmd.cmdFlags', 'cmd_flags', 'I'),
    _f('cmd.jntPos', 'jnt_pos', 'f', N_JNT),
    _f('cmd.cartPos', 'cart_pos', 'f', 12),
    _f('cmd.addJntTrq', 'add_jnt_trq', 'f', N_JNT),
    _f('cmd.addTcpFT', 'add_tcp_ft', 'f', 6),
    _f('cmd.jntStiffness', 'jnt_stiffness', 'f', N_JNT),
    _f('cmd.jntDamping', 'jnt_damping', 'f', N_JNT),
    _f('cmd.cartStiffness', 'cart_stiffness', 'f', 6),
    _f('cmd.cartDamping', 'cart_damping', 'f', 6),
)


def _struct_for(table: tuple[Field, ...]) -> struct.Struct:
    return struct.Struct('<' + ''.join(f'{f.count}{f.code}' for f in table))


def field_offsets(table: tuple[Field, ...]) -> dict[str, tuple[int, int]]:
    """
    Compute each field's byte offset and size from the table.

    :param table: ``MSR_FIELDS`` or ``CMD_FIELDS``
    :return: spec name -> (offset, size) in bytes
    """
    offsets = {}
    offset = 0
    for f in table:
        size = struct.calcsize('<' + f.code) * f.count
        offsets[f.spec_name] = (offset, size)
        offset += size
    return offsets


#: Little-endian codec of the whole measurement datagram.
MSR_STRUCT_LE = _struct_for(MSR_FIELDS)
#: Little-endian codec of the whole command datagram.
CMD_STRUCT_LE = _struct_for(CMD_FIELDS)
#: The header alone (the same in both datagrams), for a cheap first look at any datagram.
HEADER_STRUCT_LE = _struct_for(_HEADER_FIELDS)

assert (MSR_STRUCT_LE.size, CMD_STRUCT_LE.size, HEADER_STRUCT_LE.size) == (
    MSR_SIZE, CMD_SIZE, HEADER_SIZE)


class FieldSpan(NamedTuple):
    """A run of consecutive fields of one datagram: its byte offset and its codec."""

    offset: int
    codec: struct.Struct


def field_span(table: tuple[Field, ...], first: str, last: str | None = None) -> FieldSpan:
    """
    Return the offset and codec of the fields ``first`` .. ``last`` (inclusive) of a table.

    :param table: ``MSR_FIELDS`` or ``CMD_FIELDS``
    :param first: spec name of the first field, e.g. ``'cmd.jntPos'``
    :param last: spec name of the last field (default: ``first`` alone)
    :raises KeyError: a name is not in the table, or ``last`` comes before ``first``
    """
    names = [f.spec_name for f in table]
    last = last or first
    if first not in names or last not in names or names.index(last) < names.index(first):
        raise KeyError(f'no run of fields {first!r}..{last!r} in the table')
    i, j = names.index(first), names.index(last)
    return FieldSpan(field_offsets(table)[first][0], _struct_for(table[i:j + 1]))


def element_span(table: tuple[Field, ...], name: str, index: int) -> FieldSpan:
    """
    Return the offset and codec of element ``index`` (0-based) of the array field ``name``.

    :raises KeyError: no such field
    :raises IndexError: ``index`` is outside the array
    """
    field = next((f for f in table if f.spec_name == name), None)
    if field is None:
        raise KeyError(f'no field {name!r} in the table')
    if not 0 <= index < field.count:
        raise IndexError(f'{name} has {field.count} elements, not {index + 1}')
    codec = struct.Struct('<' + field.code)
    return FieldSpan(field_offsets(table)[name][0] + index * codec.size, codec)


#: The command's KRL user data: ``realData[16]``, ``intData[16]``, ``boolData``, ``fill``.
CMD_KRL_REAL = field_span(CMD_FIELDS, 'krl.realData')
CMD_KRL_INT = field_span(CMD_FIELDS, 'krl.intData')
CMD_KRL_BOOL = field_span(CMD_FIELDS, 'krl.boolData')
CMD_KRL_FILL = field_span(CMD_FIELDS, 'krl.fill')
#: ``$FRI_FRM_INT[k]`` alone is ``CMD_KRL_INT_ITEMS[k - 1]``.
CMD_KRL_INT_ITEMS = tuple(element_span(CMD_FIELDS, 'krl.intData', i) for i in range(USER_SIZE))
#: The command's ``cmdFlags`` and ``jntPos[7]``.
CMD_FLAGS = field_span(CMD_FIELDS, 'cmd.cmdFlags')
CMD_JNT_POS = field_span(CMD_FIELDS, 'cmd.jntPos')
#: The measurement's ``intf.state`` and ``robot.power``.
MSR_STATE = field_span(MSR_FIELDS, 'intf.state')
MSR_POWER = field_span(MSR_FIELDS, 'robot.power')


def _slices(table: tuple[Field, ...]) -> tuple[tuple[int, int, bool], ...]:
    """Flat-tuple (start, stop, is_scalar) for each field, in table order."""
    out, pos = [], 0
    for f in table:
        out.append((pos, pos + f.count, f.count == 1))
        pos += f.count
    return tuple(out)


class RejectReason(enum.Enum):
    """Why a received datagram was not accepted as a measurement."""

    WRONG_SIZE = 'wrong size'
    WRONG_ID = 'wrong datagram id'
    WRONG_PACKET_SIZE = 'packetSize field disagrees with the datagram length'
    NON_FINITE = 'non-finite joint values'
    OUT_OF_RANGE = 'joint values beyond one turn'


def _zeros(n: int) -> tuple[float, ...]:
    return (0.0,) * n


class MeasurementPacket(NamedTuple):
    """
    One decoded ``tFriMsrData`` (KRC -> remote), field for field.

    An immutable NamedTuple (cheap to build every cycle). Attribute names are the spec's
    in snake_case; arrays are tuples of Python floats (float32 values widened). Joint
    arrays are in FRI order A1, A2, E1, A3, A4, A5, A6. ``state``, ``quality`` and
    ``control`` are decoded as :class:`FriState`, :class:`FriQuality` and
    :class:`FriControl`; a value outside its enum (no KRC sends one) stays the plain int,
    as :func:`~lwr4_fri_bridge.robot_types.wire_enum` would give it, so name them with
    :func:`~lwr4_fri_bridge.robot_types.enum_name`.
    """

    send_seq_count: int = 0
    refl_seq_count: int = 0
    packet_size: int = MSR_SIZE
    datagram_id: int = DATAGRAM_ID_MSR
    krl_real: tuple[float, ...] = _zeros(USER_SIZE)
    krl_int: tuple[int, ...] = (0,) * USER_SIZE
    krl_bool: int = 0
    krl_fill: int = 0
    timestamp: float = 0.0
    state: FriState | int = FriState.OFF
    quality: FriQuality | int = FriQuality.UNACCEPTABLE
    desired_msr_sample_time: float = 0.0
    desired_cmd_sample_time: float = 0.0
    safety_limits: float = 0.0
    answer_rate: float = 0.0
    latency: float = 0.0
    jitter: float = 0.0
    miss_rate: float = 0.0
    miss_counter: int = 0
    power: int = 0
    control: FriControl | int = FriControl.OTHER
    error: int = 0
    warning: int = 0
    temperature: tuple[float, ...] = _zeros(N_JNT)
    msr_jnt_pos: tuple[float, ...] = _zeros(N_JNT)
    msr_cart_pos: tuple[float, ...] = _zeros(12)
    cmd_jnt_pos: tuple[float, ...] = _zeros(N_JNT)
    cmd_jnt_pos_fri_offset: tuple[float, ...] = _zeros(N_JNT)
    cmd_cart_pos: tuple[float, ...] = _zeros(12)
    cmd_cart_pos_fri_offset: tuple[float, ...] = _zeros(12)
    msr_jnt_trq: tuple[float, ...] = _zeros(N_JNT)
    est_ext_jnt_trq: tuple[float, ...] = _zeros(N_JNT)
    est_ext_tcp_ft: tuple[float, ...] = _zeros(6)
    jacobian: tuple[float, ...] = _zeros(42)
    mass_matrix: tuple[float, ...] = _zeros(49)
    gravity: tuple[float, ...] = _zeros(N_JNT)

    def krl_bool_at(self, k: int) -> bool:
        """Return ``$FRI_TO_BOOL[k]`` for KRL index k = 1..16 (bit k-1 of ``krl_bool``)."""
        return bool(self.krl_bool >> (k - 1) & 1)


class CommandPacket(NamedTuple):
    """
    One ``tFriCmdData`` (remote -> KRC), field for field.

    Only the fields selected by ``cmd_flags`` are used by the KRC; the others are sent
    as they are (zero by default).
    """

    send_seq_count: int = 0
    refl_seq_count: int = 0
    packet_size: int = CMD_SIZE
    datagram_id: int = DATAGRAM_ID_CMD
    krl_real: tuple[float, ...] = _zeros(USER_SIZE)
    krl_int: tuple[int, ...] = (0,) * USER_SIZE
    krl_bool: int = 0
    krl_fill: int = 0
    cmd_flags: int = CMD_JNTPOS
    jnt_pos: tuple[float, ...] = _zeros(N_JNT)
    cart_pos: tuple[float, ...] = _zeros(12)
    add_jnt_trq: tuple[float, ...] = _zeros(N_JNT)
    add_tcp_ft: tuple[float, ...] = _zeros(6)
    jnt_stiffness: tuple[float, ...] = _zeros(N_JNT)
    jnt_damping: tuple[float, ...] = _zeros(N_JNT)
    cart_stiffness: tuple[float, ...] = _zeros(6)
    cart_damping: tuple[float, ...] = _zeros(6)


def _check_field_order(cls: type, table: tuple[Field, ...]) -> None:
    names = cls._fields
    expected = tuple(f.attr for f in table)
    assert names == expected, (cls.__name__, names, expected)


_check_field_order(MeasurementPacket, MSR_FIELDS)
_check_field_order(CommandPacket, CMD_FIELDS)


def _grouper(table: tuple[Field, ...]) -> operator.itemgetter:
    """Build a C-level getter that turns the flat unpacked tuple into per-field items."""
    return operator.itemgetter(*(a if scalar else slice(a, b) for a, b, scalar in _slices(table)))


_MSR_GROUP = _grouper(MSR_FIELDS)
_CMD_GROUP = _grouper(CMD_FIELDS)
_new_tuple = tuple.__new__
_MSR_INDEX = {name: i for i, name in enumerate(MeasurementPacket._fields)}
# (packet index, value -> member) of each enum field: decoding looks members up in a dict,
# which costs a fraction of calling the enum.
_MSR_ENUMS = tuple((_MSR_INDEX[attr], {int(member): member for member in kind})
                   for attr, kind in (('state', FriState), ('quality', FriQuality),
                                      ('control', FriControl)))


def _flatten(packet: object, table: tuple[Field, ...]) -> list:
    flat: list = []
    for f in table:
        value = getattr(packet, f.attr)
        if f.count == 1:
            flat.append(value)
        else:
            if len(value) != f.count:
                raise ValueError(f'{f.spec_name} needs {f.count} values, got {len(value)}')
            flat.extend(value)
    return flat


def _check_header(data: bytes | bytearray | memoryview, size: int, datagram_id: int) -> None:
    if len(data) != size:
        raise ProtocolError(RejectReason.WRONG_SIZE,
                            f'wrong size: datagram has {len(data)} bytes, expected {size}')
    _, _, packet_size, dgram_id = HEADER_STRUCT_LE.unpack_from(data)
    if dgram_id != datagram_id:
        raise ProtocolError(RejectReason.WRONG_ID,
                            f'wrong datagram id 0x{dgram_id:04x}, expected 0x{datagram_id:04x}')
    if packet_size != size:
        raise ProtocolError(RejectReason.WRONG_PACKET_SIZE,
                            f'packetSize field says {packet_size} bytes, datagram has {size}')


def decode_measurement(data: bytes | bytearray | memoryview) -> MeasurementPacket:
    """
    Decode one measurement datagram (KRC -> remote).

    :param data: exactly 916 bytes
    :return: the decoded packet
    :raises ProtocolError: wrong length, datagram id or ``packetSize`` field, non-finite
        joint values or one beyond :data:`MAX_JOINT_VALUE_RAD` (``reason``: a RejectReason)
    """
    _check_header(data, MSR_SIZE, DATAGRAM_ID_MSR)
    items = list(_MSR_GROUP(MSR_STRUCT_LE.unpack_from(data)))
    for index, members in _MSR_ENUMS:
        value = items[index]
        items[index] = members.get(value, value)
    packet = _new_tuple(MeasurementPacket, items)
    joints = packet.msr_jnt_pos + packet.cmd_jnt_pos + packet.cmd_jnt_pos_fri_offset
    # The sum is finite only if every term is (no NaN, no inf); then the range.
    if not (math.isfinite(sum(joints)) and -MAX_JOINT_VALUE_RAD <= min(joints)
            and max(joints) <= MAX_JOINT_VALUE_RAD):
        why = RejectReason.OUT_OF_RANGE if math.isfinite(sum(joints)) else RejectReason.NON_FINITE
        raise ProtocolError(why, f'{why.value} in measurement {packet.send_seq_count} '
                            f'(msrJntPos, cmdJntPos, cmdJntPosFriOffset): {joints}')
    return packet


def encode_measurement(packet: MeasurementPacket) -> bytes:
    """Encode a measurement datagram (used by the KRC simulator and tests)."""
    return MSR_STRUCT_LE.pack(*_flatten(packet, MSR_FIELDS))


class MeasurementWriter:
    """
    Encode measurements into one reused 916-byte buffer, repacking only what changed.

    The fast path of a KRC (the simulator) that sends a measurement every millisecond:
    the header and the run of scalars from ``krl.boolData`` to ``robot.warning`` are packed
    every time; each array field only when the packet holds a different object than the one
    written last (a KRC core hands the same tuple on while a value stands still, so a cycle
    at rest packs little). Arrays must be tuples for that (any other sequence is packed every
    time). The bytes are those of :func:`encode_measurement`.
    """

    def __init__(self) -> None:
        """Start with a zeroed buffer (the first :meth:`write` packs every field)."""
        self.buffer = bytearray(MSR_SIZE)
        offsets = field_offsets(MSR_FIELDS)
        self._last: list[object] = [None] * len(MSR_FIELDS)
        self._arrays = tuple((i, offsets[f.spec_name][0], _struct_for((f,)).pack_into, f)
                             for i, f in enumerate(MSR_FIELDS) if f.count > 1)
        scalars = [i for i, f in enumerate(MSR_FIELDS) if f.count == 1]
        # Two runs of scalars: the header (fields 0-3) and krl.boolData .. robot.warning.
        self._tail = slice(scalars[4], scalars[-1] + 1)
        assert scalars == list(range(4)) + list(range(self._tail.start, self._tail.stop))
        self._tail_offset = offsets[MSR_FIELDS[self._tail.start].spec_name][0]
        self._pack_tail = _struct_for(MSR_FIELDS[self._tail]).pack_into

    def write(self, packet: MeasurementPacket) -> bytearray:
        """
        Encode ``packet`` into :attr:`buffer` and return the buffer (valid until the next call).

        :raises ValueError: an array field has the wrong length (named in the message)
        """
        buf, last = self.buffer, self._last
        for index, offset, pack, f in self._arrays:
            value = packet[index]
            if value is not last[index]:
                try:
                    pack(buf, offset, *value)
                except struct.error as err:
                    raise ValueError(f'{f.spec_name} needs {f.count} values, got {len(value)}'
                                     if len(value) != f.count else f'{f.spec_name}: {err}'
                                     ) from None
                last[index] = value if type(value) is tuple else None
        HEADER_STRUCT_LE.pack_into(buf, 0, packet[0], packet[1], packet[2], packet[3])
        self._pack_tail(buf, self._tail_offset, *packet[self._tail])
        return buf


def decode_command(data: bytes | bytearray | memoryview) -> CommandPacket:
    """
    Decode one command datagram (remote -> KRC).

    :param data: exactly 376 bytes
    :return: the decoded packet
    :raises ProtocolError: wrong length, id or ``packetSize`` field
    """
    _check_header(data, CMD_SIZE, DATAGRAM_ID_CMD)
    return _new_tuple(CommandPacket, _CMD_GROUP(CMD_STRUCT_LE.unpack_from(data)))


def encode_command(packet: CommandPacket) -> bytes:
    """Encode a command datagram."""
    return CMD_STRUCT_LE.pack(*_flatten(packet, CMD_FIELDS))


def encode_command_into(packet: CommandPacket, buffer: bytearray) -> None:
    """Encode a command datagram into a caller-owned 376-byte buffer (no allocation of bytes)."""
    CMD_STRUCT_LE.pack_into(buffer, 0, *_flatten(packet, CMD_FIELDS))


def seq_next(seq: int) -> int:
    """Return the uint16 counter after ``seq`` (65535 wraps to 0)."""
    return (seq + 1) & 0xFFFF


def seq_step(seq: int, last: int) -> int:
    """
    Return how far the uint16 counter moved from ``last`` to ``seq``, 0..65535.

    1 is the next packet; 0 the same one again; ``SEQ_MODULO // 2`` and more an older
    packet arriving late (the counter cannot move that far forward between two packets).
    """
    return (seq - last) & 0xFFFF


def mirror_joint_position(msr: MeasurementPacket) -> tuple[float, ...]:
    """
    Return the KRC's current total joint command, ``cmdJntPos + cmdJntPosFriOffset``.

    This is what the remote must send outside command mode or with the drives off, so
    that the switch into command mode is free of jumps.
    """
    return tuple(a + b for a, b in zip(msr.cmd_jnt_pos, msr.cmd_jnt_pos_fri_offset))


def must_mirror(msr: MeasurementPacket) -> bool:
    """Return True when the KRC ignores commands: not in command mode, or drives off."""
    return msr.state != FriState.CMD or msr.power == 0
