# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
CDR bytes of the per-cycle messages, from fixed templates (no rclpy, no message objects).

Each template is built once: a ``bytearray`` holding the whole serialized message
(encapsulation header, frame id, joint names, sequence lengths) in which only the stamp and
the numbers change. A cycle then costs a ``struct.pack_into`` of those and one copy into
``bytes``, which rclpy publishes as is (``Publisher.publish(bytes)``) and rosbags writes as
is. The encoding is plain CDR (XCDR1) little-endian, what ROS 2 puts on the wire and in
bags: primitives aligned to their size (at most 8) counted from the end of the 4-byte
encapsulation header, padding bytes zero, nothing after the last field. rclpy's
``serialize_message`` (rmw_fastrtps) gives the same bytes except that it leaves the padding
uninitialised and, for empty arrays, returns 8 bytes more than the message holds.

Units are those of the messages: stamps ``builtin_interfaces/Time`` from nanoseconds since
the epoch, joint values rad, rad/s, Nm; poses m and unit quaternions ``(x, y, z, w)``;
wrenches N and Nm.
"""

from __future__ import annotations

import struct
from typing import Sequence

#: CDR little-endian, no options.
ENCAPSULATION = b'\x00\x01\x00\x00'
_STAMP = struct.Struct('<iI')
_STAMP_OFFSET = len(ENCAPSULATION)
_JOINT_FIELDS = ('position', 'velocity', 'effort')


class CdrBuilder:
    """Appends CDR fields to a buffer and notes the offsets of the ones that change."""

    def __init__(self) -> None:
        """Start with the encapsulation header."""
        self.data = bytearray(ENCAPSULATION)
        #: Where the alignment padding is (byte ranges).
        self.padding: list[range] = []

    def align(self, size: int) -> None:
        """Pad with zeros to a multiple of ``size`` counted from the end of the header."""
        pad = -(len(self.data) - len(ENCAPSULATION)) % size
        if pad:
            self.padding.append(range(len(self.data), len(self.data) + pad))
            self.data += bytes(pad)

    def uint32(self, value: int) -> int:
        """Append a uint32; return its offset."""
        self.align(4)
        offset = len(self.data)
        self.data += struct.pack('<I', value)
        return offset

    def string(self, text: str) -> None:
        """Append a string: its length with the terminating NUL, the UTF-8 bytes, the NUL."""
        data = text.encode()
        self.uint32(len(data) + 1)
        self.data += data + b'\0'

    def float64s(self, count: int) -> int:
        """Append ``count`` zero float64 values; return the offset of the first."""
        self.align(8)
        offset = len(self.data)
        self.data += bytes(8 * count)
        return offset

    def float64_sequence(self, count: int) -> int:
        """Append a sequence of ``count`` zero float64 values; return the first's offset."""
        self.uint32(count)
        return self.float64s(count) if count else -1

    def header(self, frame_id: str) -> int:
        """Append a ``std_msgs/Header`` with a zero stamp; return the stamp's offset."""
        offset = self.uint32(0)
        self.uint32(0)
        self.string(frame_id)
        return offset


class _Template:
    """A serialized message whose stamp and numbers are rewritten in place."""

    def __init__(self, builder: CdrBuilder) -> None:
        self._buffer = builder.data
        self._view = memoryview(self._buffer)  # slice assignment cannot resize it
        #: Bytes of the message.
        self.size = len(self._buffer)
        #: Byte ranges of alignment padding (rmw_fastrtps leaves them uninitialised).
        self.padding = tuple(builder.padding)

    def _stamp(self, stamp_ns: int) -> None:
        _STAMP.pack_into(self._buffer, _STAMP_OFFSET, *divmod(stamp_ns, 1_000_000_000))


class JointStateTemplate(_Template):
    """
    ``sensor_msgs/JointState`` with fixed names and a fixed set of filled arrays.

    :param names: the joint names (their count is the length of every filled array)
    :param fields: which of position, velocity, effort are filled; the others are empty
    :param frame_id: the header's frame id
    """

    def __init__(self, names: Sequence[str], fields: Sequence[str] = _JOINT_FIELDS,
                 frame_id: str = '') -> None:
        """Build the template."""
        unknown = set(fields) - set(_JOINT_FIELDS)
        if unknown or not names:
            raise ValueError(f'JointState template: bad fields {sorted(unknown)} or no names')
        self.count = len(names)
        builder = CdrBuilder()
        builder.header(frame_id)
        builder.uint32(len(names))
        for name in names:
            builder.string(name)
        self.fields = tuple(f for f in _JOINT_FIELDS if f in fields)
        self._offsets = {f: builder.float64_sequence(self.count if f in fields else 0)
                         for f in _JOINT_FIELDS}
        super().__init__(builder)
        self._array = struct.Struct(f'<{self.count}d')
        self._nbytes = 8 * self.count
        self._slices = [slice(self._offsets[f], self._offsets[f] + self._nbytes)
                        for f in self.fields]

    def serialize(self, stamp_ns: int, *arrays: Sequence[float]) -> bytes:
        """
        Return the message's CDR bytes.

        :param stamp_ns: header stamp, ns since the epoch
        :param arrays: one sequence of floats per filled field, in the order of
            :attr:`fields` (position, velocity, effort)
        :raises ValueError: wrong number of arrays or of values
        """
        if len(arrays) != len(self.fields):
            raise ValueError(f'JointState template fills {self.fields}, got {len(arrays)} '
                             'arrays')
        self._stamp(stamp_ns)
        try:
            for cut, values in zip(self._slices, arrays):
                self._array.pack_into(self._buffer, cut.start, *values)
        except struct.error as err:
            raise ValueError(f'JointState template needs {self.count} values per array: '
                             f'{err}') from err
        return bytes(self._buffer)

    def serialize_raw(self, stamp_ns: int, *arrays: bytes | memoryview) -> bytes:
        """
        Return the message's CDR bytes from arrays already packed as little-endian float64.

        :param arrays: one buffer of ``8 * count`` bytes per filled field, as in
            :meth:`serialize` (a record of the state ring holds them that way)
        """
        self._stamp(stamp_ns)
        view = self._view
        for cut, data in zip(self._slices, arrays):
            view[cut] = data
        return bytes(self._buffer)


class _StampedFloats(_Template):
    """A header in a fixed frame followed by a fixed number of float64 (a pose, a wrench)."""

    def __init__(self, frame_id: str, count: int) -> None:
        builder = CdrBuilder()
        builder.header(frame_id)
        self._offset = builder.float64s(count)
        self._floats = struct.Struct(f'<{count}d')
        super().__init__(builder)

    def _pack(self, stamp_ns: int, *values: float) -> bytes:
        self._stamp(stamp_ns)
        self._floats.pack_into(self._buffer, self._offset, *values)
        return bytes(self._buffer)


class PoseStampedTemplate(_StampedFloats):
    """``geometry_msgs/PoseStamped`` in a fixed frame."""

    def __init__(self, frame_id: str) -> None:
        """Build the template."""
        super().__init__(frame_id, 7)

    def serialize(self, stamp_ns: int, position: Sequence[float],
                  orientation: Sequence[float]) -> bytes:
        """
        Return the message's CDR bytes.

        :param position: x, y, z in m
        :param orientation: unit quaternion x, y, z, w
        """
        x, y, z = position
        qx, qy, qz, qw = orientation
        return self._pack(stamp_ns, x, y, z, qx, qy, qz, qw)


class WrenchStampedTemplate(_StampedFloats):
    """``geometry_msgs/WrenchStamped`` in a fixed frame."""

    def __init__(self, frame_id: str) -> None:
        """Build the template."""
        super().__init__(frame_id, 6)

    def serialize(self, stamp_ns: int, force: Sequence[float],
                  torque: Sequence[float]) -> bytes:
        """
        Return the message's CDR bytes.

        :param force: fx, fy, fz in N
        :param torque: tx, ty, tz in Nm
        """
        fx, fy, fz = force
        tx, ty, tz = torque
        return self._pack(stamp_ns, fx, fy, fz, tx, ty, tz)
