# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The remote (PC) side of FRI 1.0 over UDP.

:class:`FriEndpoint` binds a UDP port (default 49938), receives the KRC's measurement
datagrams and answers each one to the address it came from. It fills the command header
as the spec requires: its own counter, +1 per packet with uint16 wrap; ``reflSeqCount``
equal to the answered measurement's ``sendSeqCount``; ``packetSize`` 376; ``datagramId``
0x1005.

Receiving never raises for bad input: datagrams of the wrong size or id, garbage,
datagrams from a source other than the configured KRC address, and duplicated or stale
(out-of-order) measurements are dropped and counted in :class:`EndpointStats`. Gaps in
the KRC's counter are counted as lost measurements (a reordered one is counted when it is
skipped and again as stale when it arrives late). Once a KRC is talking, datagrams from any
other source address or port are foreign too, until that KRC has been silent for
``peer_timeout_s`` (a restarted KRC may come back from a new port). After such a silence a
counter that is not ahead of the last one is a restarted KRC on the same port, followed at
once. Socket failures raise :class:`~lwr4_fri_bridge.errors.EndpointError`.

FRI 1.0 has no authentication: anyone who knows the KRC's address, port and counter can
send a measurement in its name. A measurement whose joint positions (measured, or the KRC's
command) lie farther from the previous one's than the arm can move in the time between them
(:func:`plausible`) is dropped and counted as implausible, before its counter is taken: the
real measurement with that counter is still accepted. The first measurement of a KRC, and
the first after a silence of ``peer_timeout_s``, has nothing to be compared with.

The answer path writes only the header, the joint command and the KRL user data into one
preallocated buffer, so a cycle allocates almost nothing; where those fields sit and how
they pack comes from :mod:`~lwr4_fri_bridge.fri.protocol` (its :class:`FieldSpan` s).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import socket
import time

from lwr4_fri_bridge.errors import EndpointError, ProtocolError
from lwr4_fri_bridge.fri import protocol
from lwr4_fri_bridge.fri.protocol import MeasurementPacket, RejectReason, seq_next
from lwr4_fri_bridge.fri.sequence import SeqEvent, SequenceTracker
from lwr4_fri_bridge.robot_types import FriState, LWR4_LIMITS

DEFAULT_PORT = 49938
_RX_BUFFER_SIZE = 4096

# The fast path's codecs, bound once (the header is at offset 0 of both datagrams).
_pack_header = protocol.HEADER_STRUCT_LE.pack_into
_unpack_header = protocol.HEADER_STRUCT_LE.unpack_from
_JNT_POS_OFFSET = protocol.CMD_JNT_POS.offset
_pack_jnt_pos = protocol.CMD_JNT_POS.codec.pack_into
_STATE_OFFSET = protocol.MSR_STATE.offset
_unpack_state = protocol.MSR_STATE.codec.unpack_from
_POWER_OFFSET = protocol.MSR_POWER.offset
_unpack_power = protocol.MSR_POWER.codec.unpack_from
# The measurement's msrJntPos and its KRC command (cmdJntPos, cmdJntPosFriOffset), for the
# mirror answer on arrival (the same floats decode_measurement gives).
_MSR_JNT = protocol.field_span(protocol.MSR_FIELDS, 'data.msrJntPos')
_KRC_CMD = protocol.field_span(protocol.MSR_FIELDS, 'data.cmdJntPos', 'data.cmdJntPosFriOffset')
#: A measurement may lie this many times farther from the previous one than the joint speed
#: limits allow in the time between them (arrival jitter, the KRC's own extrapolation).
PLAUSIBLE_SPEED_MARGIN = 2.0
#: ... plus this much on every joint, rad (float32 rounding, sensor noise).
PLAUSIBLE_TOLERANCE_RAD = 1e-3
_V_MAX = LWR4_LIMITS.velocity


@dataclass
class EndpointStats:
    """Counters of everything the endpoint received and sent (monotonic)."""

    datagrams: int = 0
    accepted: int = 0
    rejected: dict[RejectReason, int] = field(
        default_factory=lambda: dict.fromkeys(RejectReason, 0))
    foreign: int = 0
    lost: int = 0
    duplicates: int = 0
    stale: int = 0
    resyncs: int = 0
    implausible: int = 0
    sent: int = 0

    @property
    def rejected_total(self) -> int:
        """Return the number of datagrams rejected by the decoder."""
        return sum(self.rejected.values())


class FriEndpoint:
    """
    UDP endpoint of the remote side: receive measurements, answer each with a command.

    :param bind_address: local address to bind, e.g. ``'0.0.0.0'`` or ``'127.0.0.1'``
    :param port: local UDP port (49938 by default; 0 picks a free one)
    :param krc_address: if given, accept measurements only from this IP address
        (everything else is dropped and counted as foreign)
    :param peer_timeout_s: after this long without a measurement from the current KRC
        source, another source may take over, s
    :raises EndpointError: the socket cannot be created or bound
    """

    def __init__(self, bind_address: str = '0.0.0.0', port: int = DEFAULT_PORT, *,
                 krc_address: str | None = None, peer_timeout_s: float = 0.5) -> None:
        """Bind the socket and prepare the reusable command buffer."""
        if not 0 <= port <= 65535:
            raise ValueError(f'port {port} is outside 0..65535')
        if not 0.0 < peer_timeout_s <= 60.0:
            raise ValueError(f'peer_timeout_s {peer_timeout_s} is outside (0, 60] s')
        self._peer_timeout_ns = int(peer_timeout_s * 1e9)
        self._krc_ip = _resolve_ip(krc_address) if krc_address else None
        try:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        except OSError as err:
            raise EndpointError(f'cannot create a UDP socket: {err}') from err
        try:
            sock.bind((bind_address, port))
        except OSError as err:
            sock.close()
            raise EndpointError(
                f'cannot bind UDP {bind_address}:{port}: {err.strerror or err}') from err
        self._sock = sock
        self._timeout: float | None = -1.0
        self._rx = bytearray(_RX_BUFFER_SIZE)
        self._rx_view = memoryview(self._rx)
        self._tx = bytearray(protocol.encode_command(protocol.CommandPacket()))
        self._own_seq = 0
        self._peer: tuple[str, int] | None = None
        self._last_msr: MeasurementPacket | None = None
        self._tracker = SequenceTracker()
        self.stats = EndpointStats()
        #: ``time.perf_counter_ns()`` when the last accepted measurement was received.
        self.last_receive_ns = 0
        #: The sequence event of the last accepted measurement.
        self.last_event = SeqEvent.FIRST
        #: True if the last accepted measurement was answered on arrival by the armed command.
        self.answered_early = False
        #: ``time.perf_counter_ns()`` right after the last answer was sent (early or not).
        self.last_answer_ns = 0
        #: True if that early answer was the mirror (:meth:`arm_mirror`), not an armed command.
        self.answered_mirror = False
        self._armed_for: int | None = None
        self._armed_mirror = False

    # -- properties ---------------------------------------------------------------
    @property
    def address(self) -> tuple[str, int]:
        """Return the bound (address, port); useful after binding port 0."""
        return self._sock.getsockname()

    @property
    def peer(self) -> tuple[str, int] | None:
        """Return the KRC's (address, port) that the next answer goes to, if known."""
        return self._peer

    @property
    def own_seq_count(self) -> int:
        """Return the ``sendSeqCount`` of the last command sent."""
        return self._own_seq

    # -- outgoing user data ------------------------------------------------------
    def set_own_seq_count(self, seq: int) -> None:
        """Set the counter so that the next command carries ``seq + 1`` (tests of the wrap)."""
        self._own_seq = seq & 0xFFFF

    def set_krl_data(self, *, ints: tuple[int, ...] | None = None,
                     reals: tuple[float, ...] | None = None, bools: int | None = None) -> None:
        """
        Set the KRL user data sent with every following command.

        :param ints: 16 values for ``$FRI_FRM_INT[1..16]``
        :param reals: 16 values for ``$FRI_FRM_REA[1..16]``
        :param bools: bitfield for ``$FRI_FRM_BOOL[1..16]`` (bit k-1 = index k)
        """
        if reals is not None:
            _check_len('reals', reals, protocol.USER_SIZE)
        if ints is not None:
            _check_len('ints', ints, protocol.USER_SIZE)
        if bools is not None and not 0 <= bools <= 0xFFFF:
            raise ValueError(f'bools bitfield {bools} does not fit 16 bits')
        for span, values in ((protocol.CMD_KRL_REAL, reals), (protocol.CMD_KRL_INT, ints),
                             (protocol.CMD_KRL_BOOL, None if bools is None else (bools,)),
                             (protocol.CMD_KRL_FILL, (0,))):
            if values is not None:
                span.codec.pack_into(self._tx, span.offset, *values)

    def set_krl_int(self, index: int, value: int) -> None:
        """Set ``$FRI_FRM_INT[index]`` (KRL index 1..16) for every following command."""
        if not 1 <= index <= protocol.USER_SIZE:
            raise ValueError(f'KRL int index {index} is outside 1..16')
        span = protocol.CMD_KRL_INT_ITEMS[index - 1]
        span.codec.pack_into(self._tx, span.offset, value)

    def set_cmd_flags(self, flags: int) -> None:
        """Set ``cmdFlags`` (change it only in monitor mode, as friremote.h requires)."""
        protocol.CMD_FLAGS.codec.pack_into(self._tx, protocol.CMD_FLAGS.offset, flags)

    def set_command_fields(self, span: protocol.FieldSpan, values: tuple[float, ...]) -> None:
        """Pack ``values`` at ``span`` of every following command (e.g. the impedance fields)."""
        span.codec.pack_into(self._tx, span.offset, *values)

    # -- the exchange ---------------------------------------------------------------
    def recv(self, timeout_s: float | None) -> MeasurementPacket | None:
        """
        Wait for the next new, valid measurement from the KRC.

        Invalid, foreign, duplicated and stale datagrams are counted and skipped while the
        timeout runs.

        :param timeout_s: seconds to wait; ``None`` waits forever
        :return: the measurement, or ``None`` on timeout
        :raises EndpointError: the socket failed
        """
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        # The socket keeps its timeout while the callers' stays the same (every cycle):
        # no settimeout, no ioctl, unless a rejected datagram used up part of it.
        remaining = None if timeout_s is None else max(0.0, timeout_s)
        while True:
            if remaining != self._timeout:
                self._sock.settimeout(remaining)
                self._timeout = remaining
            try:
                n, source = self._sock.recvfrom_into(self._rx)
            except (socket.timeout, BlockingIOError):
                return None
            except OSError as err:
                raise EndpointError(f'receiving from the KRC failed: {err}') from err
            msr = self._accept(n, source)
            if msr is not None:
                return msr
            if remaining == 0.0:
                return None
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())

    def arm_answer(self, jnt_pos: tuple[float, ...] | list[float]) -> None:
        """
        Prepare the answer to the next measurement, sent the moment it arrives.

        It goes out only if that measurement is the next in order from the same KRC, in
        command mode with the drives on; otherwise nothing is sent early and the caller
        answers as usual. Either way the arming is used up by the next measurement.

        :param jnt_pos: seven joint angles, rad, FRI order
        :raises ValueError: not seven finite values
        """
        total = sum(jnt_pos)
        if len(jnt_pos) != protocol.N_JNT or total - total != 0.0:
            raise ValueError(f'a joint command needs {protocol.N_JNT} finite values, '
                             f'got {tuple(jnt_pos)!r}')
        if self._last_msr is None:
            return
        _pack_jnt_pos(self._tx, _JNT_POS_OFFSET, *jnt_pos)
        self._armed_for = seq_next(self._last_msr.send_seq_count)
        self._armed_mirror = False

    def arm_mirror(self) -> None:
        """
        Answer the next measurement the moment it arrives with its own KRC command.

        The mirror rule (:meth:`answer_mirror`), for a measurement that must be mirrored
        (not command mode, or drives off), the next in order from the same KRC, with finite
        joint values; otherwise nothing is sent early and the caller answers as usual. The
        KRL user data are those set now. Used up by the next measurement, like
        :meth:`arm_answer` (which replaces it, and which it replaces).
        """
        if self._last_msr is None:
            return
        self._armed_for = seq_next(self._last_msr.send_seq_count)
        self._armed_mirror = True

    def disarm(self) -> None:
        """Drop a prepared answer."""
        self._armed_for = None
        self._armed_mirror = False

    def _answer_on_arrival(self, n: int, source: tuple[str, int]) -> bool:
        """Send the armed answer if this datagram is the measurement it was armed for."""
        armed_for, self._armed_for = self._armed_for, None
        mirror, self._armed_mirror = self._armed_mirror, False
        rx = self._rx
        if n != protocol.MSR_SIZE or source != self._peer:
            return False
        seq, _, size, dgram_id = _unpack_header(rx)
        if seq != armed_for or size != protocol.MSR_SIZE or dgram_id != protocol.DATAGRAM_ID_MSR:
            return False
        commanded = (_unpack_state(rx, _STATE_OFFSET)[0] == FriState.CMD
                     and _unpack_power(rx, _POWER_OFFSET)[0])
        if mirror:
            if commanded:
                return False
            c = _KRC_CMD.codec.unpack_from(rx, _KRC_CMD.offset)
            total = sum(c) + sum(_MSR_JNT.codec.unpack_from(rx, _MSR_JNT.offset))
            if total - total != 0.0:
                return False  # non-finite: the decoder rejects it, nothing is answered
            _pack_jnt_pos(self._tx, _JNT_POS_OFFSET, c[0] + c[7], c[1] + c[8], c[2] + c[9],
                          c[3] + c[10], c[4] + c[11], c[5] + c[12], c[6] + c[13])
        elif not commanded:
            return False
        own = seq_next(self._own_seq)
        _pack_header(self._tx, 0, own, seq, protocol.CMD_SIZE, protocol.DATAGRAM_ID_CMD)
        try:
            self._sock.sendto(self._tx, source)
        except OSError as err:
            raise EndpointError(f'sending to the KRC at {source} failed: {err}') from err
        self._own_seq = own
        self.stats.sent += 1
        self.last_answer_ns = time.perf_counter_ns()
        self.answered_mirror = mirror
        return True

    def _accept(self, n: int, source: tuple[str, int]) -> MeasurementPacket | None:
        now_ns = time.perf_counter_ns()
        stats = self.stats
        stats.datagrams += 1
        early = self._armed_for is not None and self._answer_on_arrival(n, source)
        if self._krc_ip is not None and source[0] != self._krc_ip:
            stats.foreign += 1
            return None
        new_peer = source != self._peer
        if new_peer and self._peer is not None and \
                now_ns - self.last_receive_ns < self._peer_timeout_ns:
            stats.foreign += 1
            return None
        try:
            msr = protocol.decode_measurement(self._rx_view[:n])
        except ProtocolError as err:
            stats.rejected[err.reason] += 1
            return None
        tracker = self._tracker
        if new_peer:
            tracker.reset()
        seq = msr.send_seq_count
        silent = now_ns - self.last_receive_ns >= self._peer_timeout_ns
        event, lost = tracker.peek(seq, after_silence=silent)
        if event is SeqEvent.DUPLICATE:
            stats.duplicates += 1
            return None
        if event is SeqEvent.STALE:
            tracker.commit(seq, event)
            stats.stale += 1
            return None
        if not (new_peer or silent or plausible(msr, self._last_msr, lost,
                                                now_ns - self.last_receive_ns)):
            stats.implausible += 1
            return None
        tracker.commit(seq, event)
        if event is SeqEvent.RESYNC:
            stats.resyncs += 1
        stats.lost += lost
        stats.accepted += 1
        self.last_receive_ns = now_ns
        self.last_event = event
        self.answered_early = early
        self._peer = source
        self._last_msr = msr
        return msr

    def answer(self, jnt_pos: tuple[float, ...] | list[float]) -> None:
        """
        Answer the last accepted measurement with a joint position command.

        The mirror that :meth:`arm_mirror` already sent as that measurement arrived is not
        sent a second time.

        :param jnt_pos: seven joint angles, rad, FRI order
        :raises ValueError: not seven finite values (nothing is sent)
        :raises EndpointError: no measurement was received yet, or sending failed
        """
        total = sum(jnt_pos)
        if len(jnt_pos) != protocol.N_JNT or total - total != 0.0:
            raise ValueError(f'a joint command needs {protocol.N_JNT} finite values, '
                             f'got {tuple(jnt_pos)!r}')
        msr = self._last_msr
        if msr is None or self._peer is None:
            raise EndpointError('no measurement received yet: nothing to answer')
        if self.answered_early and self.answered_mirror and (
                tuple(jnt_pos) == protocol.mirror_joint_position(msr)):
            return  # already sent as it arrived (arm_mirror): not twice
        seq = seq_next(self._own_seq)
        tx = self._tx
        _pack_header(tx, 0, seq, msr.send_seq_count, protocol.CMD_SIZE, protocol.DATAGRAM_ID_CMD)
        _pack_jnt_pos(tx, _JNT_POS_OFFSET, *jnt_pos)
        try:
            self._sock.sendto(tx, self._peer)
        except OSError as err:
            raise EndpointError(f'sending to the KRC at {self._peer} failed: {err}') from err
        self._own_seq = seq
        self.stats.sent += 1
        self.last_answer_ns = time.perf_counter_ns()

    def answer_mirror(self) -> tuple[float, ...]:
        """
        Answer the last measurement with the KRC's own command (the mirror rule).

        :return: the joint position sent, rad
        """
        if self._last_msr is None:
            raise EndpointError('no measurement received yet: nothing to answer')
        q = protocol.mirror_joint_position(self._last_msr)
        self.answer(q)
        return q

    def last_command_bytes(self) -> bytes:
        """Return a copy of the last command datagram as sent (for tests and logs)."""
        return bytes(self._tx)

    def close(self) -> None:
        """Close the socket; never raises."""
        try:
            self._sock.close()
        except OSError:
            pass

    def __enter__(self) -> FriEndpoint:
        """Use the endpoint as a context manager that closes the socket."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the socket."""
        self.close()


def plausible(msr: MeasurementPacket, previous: MeasurementPacket, lost: int,
              elapsed_ns: int) -> bool:
    """
    Return True if the arm can have moved from ``previous`` to ``msr``.

    Every joint's measured position, and the KRC's command (``cmdJntPos +
    cmdJntPosFriOffset``), may have moved by at most its speed limit times the time between
    the two, times :data:`PLAUSIBLE_SPEED_MARGIN`, plus :data:`PLAUSIBLE_TOLERANCE_RAD`. That
    time is ``1 + lost`` cycles of ``previous`` (its measurement sample time), but no more
    than the cycles that passed between their arrivals plus two: a counter far ahead does
    not buy a forged measurement a larger jump.

    :param msr: the new measurement
    :param previous: the last accepted measurement of the same KRC
    :param lost: measurements missing between the two (from their counters)
    :param elapsed_ns: time between their arrivals, ns
    """
    dt = previous.desired_msr_sample_time
    if not 0.001 <= dt <= 0.1:
        dt = 0.1 if dt > 0.1 else 0.001
    cycles = min(1.0 + lost, elapsed_ns * 1e-9 / dt + 2.0)
    scale = cycles * dt * PLAUSIBLE_SPEED_MARGIN
    q, cmd, offset = msr.msr_jnt_pos, msr.cmd_jnt_pos, msr.cmd_jnt_pos_fri_offset
    q0, cmd0 = previous.msr_jnt_pos, previous.cmd_jnt_pos
    offset0 = previous.cmd_jnt_pos_fri_offset
    for i in range(protocol.N_JNT):
        reach = _V_MAX[i] * scale + PLAUSIBLE_TOLERANCE_RAD
        if not (abs(q[i] - q0[i]) <= reach
                and abs(cmd[i] + offset[i] - cmd0[i] - offset0[i]) <= reach):
            return False
    return True


def _check_len(name: str, values: tuple, n: int) -> None:
    if len(values) != n:
        raise ValueError(f'{name} needs {n} values, got {len(values)}')
    if any(isinstance(v, float) and not math.isfinite(v) for v in values):
        raise ValueError(f'{name} contains a non-finite value: {values}')


def _resolve_ip(host: str) -> str:
    try:
        return socket.gethostbyname(host)
    except OSError as err:
        raise EndpointError(f'cannot resolve KRC address {host!r}: {err}') from err
