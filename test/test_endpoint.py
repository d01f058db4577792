# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The remote-side endpoint back to back with a hand-driven KRC socket over loopback UDP."""

import socket
import time

from lwr4_fri_bridge.errors import EndpointError
from lwr4_fri_bridge.fri import protocol as p
from lwr4_fri_bridge.fri.endpoint import FriEndpoint, SeqEvent, SequenceTracker
from lwr4_fri_bridge.fri.protocol import MeasurementPacket, RejectReason
import pytest

TIMEOUT_S = 1.0


class FakeKrc:
    """A bare UDP socket that sends measurements and reads the answers."""

    def __init__(self, endpoint: FriEndpoint, host: str = '127.0.0.1') -> None:
        """Bind an ephemeral port on ``host``."""
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, 0))
        self.sock.settimeout(TIMEOUT_S)
        self.target = endpoint.address

    def send(self, seq: int, **fields) -> None:
        """Send one measurement with the given counter."""
        packet = MeasurementPacket(send_seq_count=seq, **fields)
        self.sock.sendto(p.encode_measurement(packet), self.target)

    def raw(self, data: bytes) -> None:
        """Send arbitrary bytes to the endpoint."""
        self.sock.sendto(data, self.target)

    def answer(self) -> p.CommandPacket:
        """Receive and decode one command."""
        return p.decode_command(self.sock.recv(4096))

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()


@pytest.fixture
def endpoint():
    """Provide an endpoint on an ephemeral loopback port."""
    ep = FriEndpoint('127.0.0.1', 0)
    yield ep
    ep.close()


@pytest.fixture
def krc(endpoint):
    """Provide a fake KRC aimed at the endpoint."""
    k = FakeKrc(endpoint)
    yield k
    k.close()


def _exchange(endpoint, krc, seq, q=(0.0,) * 7):
    krc.send(seq)
    msr = endpoint.recv(TIMEOUT_S)
    assert msr is not None and msr.send_seq_count == seq
    endpoint.answer(q)
    return krc.answer()


def test_header_follows_the_spec(endpoint, krc):
    """Own counter +1 per packet, reflSeqCount = answered sendSeqCount, size, id, fill 0."""
    first = _exchange(endpoint, krc, 100, (0.5,) * 7)
    second = _exchange(endpoint, krc, 101)
    assert second.send_seq_count == (first.send_seq_count + 1) & 0xFFFF
    assert (first.refl_seq_count, second.refl_seq_count) == (100, 101)
    for cmd in (first, second):
        assert cmd.packet_size == 376 and cmd.datagram_id == 0x1005 and cmd.krl_fill == 0
        assert cmd.cmd_flags == p.CMD_JNTPOS
    assert first.jnt_pos == (0.5,) * 7


def test_own_counter_wraps(endpoint, krc):
    """After 65535 the endpoint's counter continues at 0."""
    endpoint.set_own_seq_count(65534)
    seqs = [_exchange(endpoint, krc, s).send_seq_count for s in (1, 2, 3)]
    assert seqs == [65535, 0, 1]


def test_krc_counter_wrap_is_in_order(endpoint, krc):
    """65535 followed by 0 is the next measurement, not a gap."""
    _exchange(endpoint, krc, 65535)
    _exchange(endpoint, krc, 0)
    assert endpoint.last_event is SeqEvent.IN_ORDER
    assert endpoint.stats.lost == 0


def test_answers_go_to_the_measurement_source():
    """Each answer goes back to the address and port the measurement came from."""
    endpoint = FriEndpoint('127.0.0.1', 0, peer_timeout_s=0.05)
    a, b = FakeKrc(endpoint), FakeKrc(endpoint)
    try:
        a.send(1)
        assert endpoint.recv(TIMEOUT_S) is not None
        endpoint.answer((0.0,) * 7)
        assert a.answer().refl_seq_count == 1
        time.sleep(0.1)
        b.send(2)
        assert endpoint.recv(TIMEOUT_S) is not None
        endpoint.answer((0.0,) * 7)
        assert b.answer().refl_seq_count == 2
        assert endpoint.peer == b.sock.getsockname()
    finally:
        endpoint.close()
        a.close()
        b.close()


def test_lost_duplicate_and_stale_measurements_are_counted(endpoint, krc):
    """Gaps count as lost; duplicates and late old packets are dropped, not answered."""
    _exchange(endpoint, krc, 10)
    _exchange(endpoint, krc, 13)
    assert endpoint.last_event is SeqEvent.GAP and endpoint.stats.lost == 2
    krc.send(13)
    krc.send(12)
    krc.send(14)
    msr = endpoint.recv(TIMEOUT_S)
    assert msr.send_seq_count == 14
    assert endpoint.stats.duplicates == 1 and endpoint.stats.stale == 1
    endpoint.answer((0.0,) * 7)
    assert krc.answer().refl_seq_count == 14
    krc.sock.settimeout(0.05)
    with pytest.raises(socket.timeout):
        krc.answer()


def test_garbage_is_rejected_and_the_exchange_goes_on(endpoint, krc):
    """Wrong size, wrong id and NaN datagrams are counted by reason and skipped."""
    _exchange(endpoint, krc, 1)
    krc.raw(b'\x00' * 20)
    krc.raw(p.encode_command(p.CommandPacket()))
    wrong_id = bytearray(p.encode_measurement(MeasurementPacket(send_seq_count=2)))
    wrong_id[6:8] = b'\x00\x00'
    krc.raw(bytes(wrong_id))
    krc.send(2, msr_jnt_pos=(float('nan'),) * 7)
    cmd = _exchange(endpoint, krc, 3)
    assert cmd.refl_seq_count == 3
    rejected = endpoint.stats.rejected
    assert rejected[RejectReason.WRONG_SIZE] == 2
    assert rejected[RejectReason.WRONG_ID] == 1
    assert rejected[RejectReason.NON_FINITE] == 1
    assert endpoint.stats.accepted == 2 and endpoint.stats.lost == 1


def test_foreign_sources_are_dropped_when_a_krc_address_is_set():
    """With krc_address set, a measurement from another host is dropped and counted."""
    ep = FriEndpoint('127.0.0.1', 0, krc_address='127.0.0.2')
    good, foreign = FakeKrc(ep, '127.0.0.2'), FakeKrc(ep, '127.0.0.3')
    try:
        foreign.send(1)
        good.send(2)
        msr = ep.recv(TIMEOUT_S)
        assert msr.send_seq_count == 2
        assert ep.stats.foreign == 1
        ep.answer((0.0,) * 7)
        assert good.answer().refl_seq_count == 2
    finally:
        ep.close()
        good.close()
        foreign.close()


def test_recv_times_out_with_none(endpoint):
    """No datagram within the timeout returns None, roughly on time."""
    start = time.monotonic()
    assert endpoint.recv(0.05) is None
    assert 0.04 <= time.monotonic() - start < 1.0


def test_krl_user_data_is_sent(endpoint, krc):
    """KRL ints, reals and bools set on the endpoint travel in every following command."""
    endpoint.set_krl_int(1, 1)
    endpoint.set_krl_data(reals=tuple(float(i) for i in range(16)), bools=0b101)
    cmd = _exchange(endpoint, krc, 1)
    assert cmd.krl_int[0] == 1 and cmd.krl_real[15] == 15.0 and cmd.krl_bool == 0b101
    with pytest.raises(ValueError, match='outside 1..16'):
        endpoint.set_krl_int(17, 0)
    with pytest.raises(ValueError, match='16 values'):
        endpoint.set_krl_data(ints=(0,) * 3)


def test_answer_mirror_sends_the_krc_command(endpoint, krc):
    """answer_mirror sends cmdJntPos + cmdJntPosFriOffset."""
    krc.send(1, cmd_jnt_pos=(0.5,) * 7, cmd_jnt_pos_fri_offset=(0.25,) * 7)
    endpoint.recv(TIMEOUT_S)
    assert endpoint.answer_mirror() == (0.75,) * 7
    assert krc.answer().jnt_pos == (0.75,) * 7


def test_errors_are_specific():
    """Answering before any measurement, or binding a taken port, raises EndpointError."""
    ep = FriEndpoint('127.0.0.1', 0)
    try:
        with pytest.raises(EndpointError, match='no measurement received yet'):
            ep.answer((0.0,) * 7)
        with pytest.raises(EndpointError, match='cannot bind UDP 127.0.0.1:'):
            FriEndpoint('127.0.0.1', ep.address[1])
    finally:
        ep.close()
    with pytest.raises(ValueError, match='port 70000'):
        FriEndpoint('127.0.0.1', 70000)


def test_sequence_tracker_resynchronises_after_a_restart():
    """After eight stale counters in a row the tracker follows the KRC's new counter."""
    tracker = SequenceTracker()
    assert tracker.classify(20000) == (SeqEvent.FIRST, 0)
    events = [tracker.classify(s)[0] for s in range(1, 9)]
    assert events[:7] == [SeqEvent.STALE] * 7 and events[7] is SeqEvent.RESYNC
    assert tracker.classify(9) == (SeqEvent.IN_ORDER, 0)


def test_a_second_source_cannot_take_over_a_live_krc(endpoint, krc):
    """While the KRC talks, a measurement from another port is foreign and changes nothing."""
    _exchange(endpoint, krc, 10)
    intruder = FakeKrc(endpoint)
    try:
        intruder.send(1000)
        cmd = _exchange(endpoint, krc, 11)
        assert cmd.refl_seq_count == 11 and endpoint.last_event is SeqEvent.IN_ORDER
        assert endpoint.stats.foreign == 1 and endpoint.stats.stale == 0
        assert endpoint.peer == krc.sock.getsockname()
    finally:
        intruder.close()


def test_a_new_source_takes_over_after_the_peer_timeout():
    """A KRC that restarts from a new port is followed once the old one has been silent."""
    ep = FriEndpoint('127.0.0.1', 0, peer_timeout_s=0.05)
    old, new = FakeKrc(ep), FakeKrc(ep)
    try:
        _exchange(ep, old, 500)
        time.sleep(0.1)
        cmd = _exchange(ep, new, 3)
        assert cmd.refl_seq_count == 3 and ep.last_event is SeqEvent.FIRST
        assert ep.peer == new.sock.getsockname()
    finally:
        ep.close()
        old.close()
        new.close()


def test_answer_refuses_bad_joint_vectors(endpoint, krc):
    """Six values or a NaN raise ValueError and nothing is sent."""
    krc.send(1)
    endpoint.recv(TIMEOUT_S)
    for bad in ((0.0,) * 6, (0.0,) * 6 + (float('nan'),), (float('inf'),) * 7):
        with pytest.raises(ValueError, match='7 finite values'):
            endpoint.answer(bad)
    assert endpoint.stats.sent == 0


def test_an_armed_answer_goes_out_on_arrival_only_for_the_next_command_mode_measurement(
        endpoint, krc):
    """arm_answer: sent on arrival for seq+1 in CMD with drives on; else left to the caller."""
    cmd_state = {'state': 2, 'power': p.POWER_ALL_ON}
    _exchange(endpoint, krc, 10)
    endpoint.arm_answer((0.25,) * 7)
    krc.send(11, **cmd_state)
    assert endpoint.recv(TIMEOUT_S).send_seq_count == 11 and endpoint.answered_early
    early = krc.answer()
    assert early.refl_seq_count == 11 and early.jnt_pos == (0.25,) * 7
    for seq, fields in ((13, cmd_state), (14, {'state': 1, 'power': p.POWER_ALL_ON}),
                        (15, {'state': 2, 'power': 0})):
        endpoint.arm_answer((0.5,) * 7)
        krc.send(seq, **fields)
        assert endpoint.recv(TIMEOUT_S).send_seq_count == seq
        assert not endpoint.answered_early
        endpoint.answer((0.0,) * 7)
        assert krc.answer().jnt_pos == (0.0,) * 7
    assert endpoint.stats.sent == 5


def test_an_armed_mirror_goes_out_on_arrival_with_the_bytes_answer_mirror_sends(endpoint, krc):
    """arm_mirror: seq+1 outside command mode (or drives off) is mirrored as it arrives."""
    cmd = (0.001, -0.002, 0.0003, -0.0004, 0.0005, -0.0006, 0.0007)  # plausible after zeros
    offset = (0.0001, 0.0002, -0.0003, 0.0004, 0.0005, -0.0006, 0.0)
    endpoint.set_krl_int(1, 7)
    _exchange(endpoint, krc, 20)
    for seq, fields in ((21, {'state': 1}), (22, {'state': 2, 'power': 0})):
        endpoint.arm_mirror()
        krc.send(seq, cmd_jnt_pos=cmd, cmd_jnt_pos_fri_offset=offset, **fields)
        assert endpoint.recv(TIMEOUT_S).send_seq_count == seq
        assert endpoint.answered_early and endpoint.answered_mirror
        assert krc.sock.recv(4096) == endpoint.last_command_bytes()
    # The bytes of the mirror answer, which the caller's answer then does not send again.
    wire = p.decode_measurement(p.encode_measurement(
        MeasurementPacket(cmd_jnt_pos=cmd, cmd_jnt_pos_fri_offset=offset)))
    assert endpoint.last_command_bytes() == p.encode_command(p.CommandPacket(
        send_seq_count=endpoint.own_seq_count, refl_seq_count=22,
        krl_int=(7,) + (0,) * 15, jnt_pos=p.mirror_joint_position(wire)))
    assert endpoint.answer_mirror() == p.mirror_joint_position(wire)
    assert endpoint.stats.sent == 3
    # Not mirrored early: command mode with drives on, a gap, non-finite joints.
    for seq, fields in ((23, {'state': 2, 'power': p.POWER_ALL_ON}), (25, {'state': 1})):
        endpoint.arm_mirror()
        krc.send(seq, **fields)
        assert endpoint.recv(TIMEOUT_S).send_seq_count == seq
        assert not endpoint.answered_early
        endpoint.answer((0.0,) * 7)
        krc.answer()
    endpoint.arm_mirror()
    krc.send(26, state=1, cmd_jnt_pos=(float('nan'),) * 7)
    assert endpoint.recv(0.2) is None and endpoint.stats.sent == 5


def test_a_measurement_that_jumps_farther_than_the_arm_can_move_is_dropped():
    """A jump of the measured or commanded joints is implausible; the real packet is taken."""
    # A jump of 3 rad is plausible only after 0.77 s at the A1 speed limit.
    endpoint = FriEndpoint('127.0.0.1', 0, peer_timeout_s=5.0)
    krc = FakeKrc(endpoint)
    fields = {'desired_msr_sample_time': 0.001}
    try:
        _exchange(endpoint, krc, 10)
        jumped = (3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        krc.send(11, msr_jnt_pos=jumped, **fields)
        krc.send(1000, cmd_jnt_pos_fri_offset=jumped, **fields)  # far ahead: no larger jump
        krc.send(11, **fields)
        msr = endpoint.recv(TIMEOUT_S)
        assert msr.send_seq_count == 11 and endpoint.last_event is SeqEvent.IN_ORDER
        assert endpoint.stats.implausible == 2 and endpoint.stats.lost == 0
        step = (0.003, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # 1.5 cycles at the A1 speed limit
        krc.send(12, msr_jnt_pos=step, cmd_jnt_pos=step, **fields)
        assert endpoint.recv(TIMEOUT_S).send_seq_count == 12
    finally:
        endpoint.close()
        krc.close()


def test_a_krc_restarted_on_the_same_port_is_followed_after_a_silence():
    """After peer_timeout_s of silence a counter behind the last one is a restart, not stale."""
    ep = FriEndpoint('127.0.0.1', 0, peer_timeout_s=0.05)
    krc = FakeKrc(ep)
    try:
        _exchange(ep, krc, 500)
        time.sleep(0.1)
        cmd = _exchange(ep, krc, 1, (0.5,) * 7)
        assert cmd.refl_seq_count == 1 and ep.last_event is SeqEvent.RESYNC
        assert ep.stats.stale == 0
    finally:
        ep.close()
        krc.close()


def test_a_krc_command_a_float32_cannot_mirror_is_dropped_not_raised(endpoint, krc):
    """
    Found by fuzzing: cmdJntPos + offset beyond float32 made answer_mirror raise.

    A first measurement has nothing to be compared with; with 3e38 in both the KRC's
    command and its FRI offset the mirrored sum cannot be packed (OverflowError).
    """
    huge = (3e38,) * 7
    krc.send(1, cmd_jnt_pos=huge, cmd_jnt_pos_fri_offset=huge)
    assert endpoint.recv(0.2) is None
    assert endpoint.stats.rejected[RejectReason.OUT_OF_RANGE] == 1
    with pytest.raises(EndpointError, match='no measurement received yet'):
        endpoint.answer_mirror()
    _exchange(endpoint, krc, 2)
