# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
One record of the state ring: a whole :class:`Snapshot` as fixed-size little-endian bytes.

The record number (u64, 1 for the first record a ring ever held), then the integer fields
(int64), the float fields and the vectors (float64) in the order of :data:`FIELDS`, then the
texts (UTF-8, NUL-padded, cut with '...' when longer than their field). Joint vectors are
exactly the float64 arrays of a CDR message, so the ROS side copies them byte for byte.
Units and frames are those of :class:`Snapshot`: rad, rad/s, Nm, N, m, s; frames 3x4
row-major ``[R|p]`` in the robot base frame; ``stamp_ns`` is the wall-clock receipt stamp.
"""

from __future__ import annotations

import struct
import zlib

from lwr4_fri_bridge.loop.messages import LoopState, MotionKind, Snapshot
from lwr4_fri_bridge.robot_types import FriQuality, FriState, wire_enum

#: Integer fields of a record, after the record number (int64 each).
INT_FIELDS = ('cycle', 'stamp_ns', 'state', 'fri_state', 'quality', 'control', 'power',
              'drive_error', 'drive_warning', 'krl_phase', 'krl_reason', 'miss_counter', 'lost',
              'duplicates', 'stale', 'rejected', 'foreign', 'timeouts', 'guard_trips',
              'motion', 'goal_id', 'control_mode')
#: Float fields (float64 each).
FLOAT_FIELDS = ('dt', 'answer_rate', 'latency', 'jitter', 'miss_rate', 'rx_period_s',
                'answer_time_s', 'override')
#: Vector fields and their lengths (float64 each).
VECTOR_FIELDS = (('q_msr', 7), ('qd_est', 7), ('tau_msr', 7), ('tau_ext', 7), ('ft_ext', 6),
                 ('q_cmd', 7), ('q_krc_cmd', 7), ('krc_tcp', 12), ('tcp', 12),
                 ('jnt_stiffness', 7), ('jnt_damping', 7), ('cart_stiffness', 6),
                 ('cart_damping', 6), ('add_jnt_trq', 7), ('add_tcp_ft', 6))
#: Text fields and their sizes in bytes (UTF-8, NUL-padded; longer texts are cut).
TEXT_FIELDS = (('tool', 64), ('guard_rule', 64), ('fault', 384))
#: Every field in record order: (name, struct code, count).
FIELDS = (('record', 'q', 1), *((name, 'q', 1) for name in INT_FIELDS),
          *((name, 'd', 1) for name in FLOAT_FIELDS),
          *((name, 'd', n) for name, n in VECTOR_FIELDS),
          *((name, 's', n) for name, n in TEXT_FIELDS))

_NUMBERS = struct.Struct('<' + ''.join(code * count for _, code, count in FIELDS
                                       if code != 's'))
_RECORD = struct.Struct('<Q')
#: Offset of the texts in a record, after the numbers.
TEXT_OFFSET = _NUMBERS.size
#: Bytes of one record.
RECORD_SIZE = TEXT_OFFSET + sum(size for _, size in TEXT_FIELDS)
#: Changes with any change of the field table: a reader refuses a ring of another layout.
LAYOUT_ID = zlib.crc32(repr(FIELDS).encode())


def _offsets() -> dict[str, int]:
    out, offset = {}, 0
    for name, code, count in FIELDS:
        out[name] = offset
        offset += count if code == 's' else 8 * count
    return out


#: Byte offset of each field in a record.
OFFSETS = _offsets()


def pack_numbers(buffer, offset: int, n: int, snap: Snapshot) -> None:
    """Write record ``n``'s number and numeric fields from ``snap`` at ``offset`` (no texts)."""
    _NUMBERS.pack_into(
        buffer, offset, n, snap.cycle, snap.stamp_ns, snap.state, snap.fri_state,
        snap.quality, snap.control, snap.power, snap.drive_error, snap.drive_warning,
        snap.krl_phase, snap.krl_reason, snap.miss_counter, snap.lost, snap.duplicates,
        snap.stale, snap.rejected, snap.foreign, snap.timeouts, snap.guard_trips,
        snap.motion, snap.goal_id, snap.control_mode, snap.dt, snap.answer_rate, snap.latency,
        snap.jitter, snap.miss_rate, snap.rx_period_s, snap.answer_time_s, snap.override,
        *snap.q_msr, *snap.qd_est, *snap.tau_msr, *snap.tau_ext, *snap.ft_ext,
        *snap.q_cmd, *snap.q_krc_cmd, *snap.krc_tcp, *snap.tcp, *snap.jnt_stiffness,
        *snap.jnt_damping, *snap.cart_stiffness, *snap.cart_damping, *snap.add_jnt_trq,
        *snap.add_tcp_ft)


def decode(record: memoryview | bytes) -> Snapshot:
    """Return the :class:`Snapshot` held in one record's payload."""
    values = _NUMBERS.unpack_from(record, 0)
    fields: dict[str, object] = {}
    i = 1
    for name in INT_FIELDS + FLOAT_FIELDS:
        fields[name] = values[i]
        i += 1
    for name, count in VECTOR_FIELDS:
        fields[name] = values[i:i + count]
        i += count
    offset = _NUMBERS.size
    for name, size in TEXT_FIELDS:
        fields[name] = bytes(record[offset:offset + size]).rstrip(b'\0').decode()
        offset += size
    fields['state'] = LoopState(fields['state'])
    fields['motion'] = MotionKind(fields['motion'])
    fields['fri_state'] = wire_enum(FriState, fields['fri_state'])
    fields['quality'] = wire_enum(FriQuality, fields['quality'])
    return Snapshot(**fields)


def record_number(record: memoryview | bytes) -> int:
    """Return the ring's number of one record (1 for the first record ever written)."""
    return _RECORD.unpack_from(record, 0)[0]


def encode_texts(tool: str, guard_rule: str, fault: str) -> bytes:
    """Return the text block of a record (each text cut to its field if too long)."""
    return b''.join(_encode(text, size) for text, (_, size)
                    in zip((tool, guard_rule, fault), TEXT_FIELDS))


def _encode(text: str, size: int) -> bytes:
    """UTF-8, cut at a character boundary with '...' if too long, NUL-padded to ``size``."""
    data = text.encode()
    if len(data) > size:
        data = data[:size - 3].decode(errors='ignore').encode() + b'...'
    return data.ljust(size, b'\0')
