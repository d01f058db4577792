# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Bounded, deterministic fuzzing of the FRI decoder, the endpoint and the control loop.

The decoder is driven by hypothesis (derandomized, no example database): corpus entries with
field patches, cuts and tails, and plain bytes. The endpoint and the loop get the seeded
:class:`~fuzz_helpers.Mutator`'s datagrams over real loopback UDP, from the KRC and from a
stranger. Nothing may raise but the documented :class:`ProtocolError`, and every datagram
is counted exactly once. The ROS input validators are fuzzed in ``test_fuzz_ros.py``; the
long run (a million inputs) is ``benchmarks/fuzz_decoder.py``.
"""

from __future__ import annotations

from collections import Counter
import random
import socket
import struct
import time

from fuzz_helpers import (classify, CORPUS_DIR, load_corpus, Mutator, patch_element,
                          seed_datagrams, SPECIAL_FLOAT_BITS)
from hypothesis import given, HealthCheck, settings, strategies as st
from lwr4_fri_bridge.fri import protocol as p
from lwr4_fri_bridge.fri.endpoint import FriEndpoint
from lwr4_fri_bridge.loop.client import LoopClient
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.messages import LoopState
import pytest

CORPUS = load_corpus()
OUTCOMES = {'accepted', *(reason.name for reason in p.RejectReason)}
FUZZ = settings(max_examples=3000, derandomize=True, database=None, deadline=None,
                suppress_health_check=list(HealthCheck))


def test_the_corpus_files_are_the_seed_set_and_cover_every_outcome():
    """test/data/fuzz holds the seeds; between them they reach every decoder outcome."""
    seeds = seed_datagrams()
    assert {path.name for path in CORPUS_DIR.glob('*.bin')} == set(seeds)
    assert sorted(CORPUS) == sorted(seeds.values())
    assert {classify(data) for data in CORPUS} == OUTCOMES


_RAW = st.one_of(st.sampled_from(SPECIAL_FLOAT_BITS), st.integers(0, 2 ** 32 - 1))
_DATAGRAMS = st.one_of(
    st.builds(lambda seed, patches, cut, tail: (seed, patches, cut, tail),
              st.sampled_from(CORPUS), st.lists(st.tuples(st.integers(0, 400), _RAW),
                                                max_size=4),
              st.none() | st.integers(0, p.MSR_SIZE), st.binary(max_size=8)),
    st.binary(max_size=1200).map(lambda data: (data, [], None, b'')))


def _build(spec: tuple) -> bytes:
    seed, patches, cut, tail = spec
    data = bytearray(seed)
    if len(data) in (p.MSR_SIZE, p.CMD_SIZE):
        for index, raw in patches:
            patch_element(data, index, raw)
    if cut is not None and tail:
        data = data[:cut] + tail
    return bytes(data)


def test_decoders_raise_nothing_but_protocol_errors_with_a_reason():
    """3000 inputs: each is accepted or refused with a RejectReason, by both decoders."""
    outcomes: Counter = Counter()
    commands: Counter = Counter()

    @FUZZ
    @given(_DATAGRAMS)
    def decode(spec: tuple) -> None:
        data = _build(spec)
        outcome = classify(data)
        assert outcome in OUTCOMES
        outcomes[outcome] += 1
        try:
            p.decode_command(data)
            commands['accepted'] += 1
        except p.ProtocolError as err:
            commands[err.reason.name] += 1

    decode()
    assert outcomes.total() == commands.total() >= 3000
    assert set(outcomes) == OUTCOMES, outcomes
    assert {'accepted', 'WRONG_SIZE', 'WRONG_ID', 'WRONG_PACKET_SIZE'} <= set(commands)


class _Krc:
    """The KRC's socket and a stranger's, sending the mutator's datagrams to a remote."""

    def __init__(self, target: tuple[str, int], seed: int) -> None:
        """Bind both sockets on loopback."""
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for s in (self.sock, self.stranger):
            s.bind(('127.0.0.1', 0))
        self.sock.setblocking(False)
        self.target = target
        self.rng = random.Random(seed)
        self.mutator = Mutator(CORPUS, seed)
        self.seq = 0

    def send(self) -> None:
        """Send one input: most measurements carry a counter near the KRC's own."""
        data = bytearray(self.mutator.draw())
        rng = self.rng
        if len(data) >= p.HEADER_SIZE and rng.random() < 0.8:
            self.seq = (self.seq + rng.choice((1, 1, 1, 1, 2, 0, -1, -3, 30000))) & 0xFFFF
            struct.pack_into('<H', data, 0, self.seq)
        (self.stranger if rng.random() < 0.1 else self.sock).sendto(data, self.target)

    def drain(self) -> int:
        """Read and count the answers that came back."""
        n = 0
        while True:
            try:
                self.sock.recv(4096)
            except BlockingIOError:
                return n
            n += 1

    def close(self) -> None:
        """Close both sockets."""
        self.sock.close()
        self.stranger.close()


@pytest.mark.parametrize('peer_timeout_s', [0.5, 0.001])
def test_the_endpoint_counts_every_fuzzed_datagram_once_and_answers_what_it_accepts(
        peer_timeout_s):
    """
    2000 datagrams: accepted + every kind of drop == received; mirroring never raises.

    With a peer timeout of 1 ms, the first datagram of each batch comes after a silence:
    it has no measurement to be compared with, nor has a new source.
    """
    endpoint = FriEndpoint('127.0.0.1', 0, peer_timeout_s=peer_timeout_s)
    krc = _Krc(endpoint.address, seed=12)
    answered = 0
    try:
        # The KRC speaks first: the stranger's datagrams are then foreign while it talks.
        krc.sock.sendto(seed_datagrams()['msr_valid_monitor.bin'], endpoint.address)
        assert endpoint.recv(5.0) is not None
        for batch in range(100):
            for _ in range(20):
                krc.send()
            deadline = time.monotonic() + 5.0  # loopback delivers at once; this is a guard
            while (endpoint.stats.datagrams < 1 + 20 * (batch + 1)
                   and time.monotonic() < deadline):
                if endpoint.recv(0.0) is not None:  # takes one datagram at a time, no wait
                    endpoint.answer_mirror()
            answered += krc.drain()
            time.sleep(2 * peer_timeout_s if peer_timeout_s < 0.01 else 0.0)
        s = endpoint.stats
    finally:
        krc.close()
        endpoint.close()
    assert s.datagrams == 2001, 'datagrams were lost on loopback'
    assert s.datagrams == (s.accepted + s.foreign + s.rejected_total + s.duplicates + s.stale
                           + s.implausible), s
    assert s.sent == s.accepted - 1 >= answered
    assert min(s.accepted, s.foreign, s.duplicates, s.stale, s.implausible) > 0, s
    assert all(s.rejected.values()), s.rejected


def test_the_control_loop_survives_fuzzed_measurements_and_answers_a_good_one_after():
    """A loop fed 1500 fuzzed datagrams, each third after a hostile first one, keeps going."""
    client = LoopClient.in_thread(LoopConfig(bind_address='127.0.0.1', port=0,
                                             link_timeout_s=1.0))
    krc = _Krc(client.address, seed=7)
    seeds = seed_datagrams()
    try:
        for hostile in ('msr_float32_overflow_mirror.bin', 'msr_unknown_enums.bin',
                        'msr_valid_command_mode.bin'):
            time.sleep(0.6)  # a silence: the next datagram has nothing to be compared with
            krc.sock.sendto(seeds[hostile], client.address)
            for _ in range(25):
                for _ in range(20):
                    krc.send()
                time.sleep(0.03)
                krc.drain()
        assert client.loop_alive
        good = seeds['msr_valid_monitor.bin']
        krc.sock.setblocking(True)
        krc.sock.settimeout(5.0)
        time.sleep(0.6)  # silent for longer than the peer timeout: the KRC may start over
        for k in range(1, 40):
            krc.sock.sendto(p.encode_measurement(p.decode_measurement(good)._replace(
                send_seq_count=k)), client.address)
            answer = p.decode_command(krc.sock.recv(4096))
            assert answer.refl_seq_count == k
        snap = client.latest()
    finally:
        krc.close()
        client.close()
    # Fuzzed command-mode measurements make fallbacks (the fault says so), never a bug.
    assert 'internal error' not in snap.fault, snap.fault
    assert snap.state is LoopState.MONITOR and snap.rejected > 0
