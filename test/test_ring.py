# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The shared-memory state ring: layout, a writer process, readers, losses and torn records."""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys
import time

from lwr4_fri_bridge.errors import StateRingError
from lwr4_fri_bridge.loop.messages import LoopState, MotionKind, Snapshot
from lwr4_fri_bridge.loop.ring import (NAME_PREFIX, ring_directory, ring_path, RingReader,
                                       RingWriter, slot_offset, StateRing)
from lwr4_fri_bridge.loop.ring_record import (decode, FIELDS, OFFSETS, record_number,
                                              TEXT_FIELDS)
from lwr4_fri_bridge.robot_types import FriQuality, FriState
import pytest
from ring_helpers import synthetic_snapshot, WriterProcess


@pytest.fixture
def ring():
    with StateRing(slots=16, metadata={'who': 'test'}) as made:
        yield made


def _numbers(records) -> list[int]:
    return [record_number(r) for r in records]


def _check(records) -> None:
    for record in records:
        assert decode(record) == synthetic_snapshot(record_number(record))


def _read_until(reader: RingReader, total: int, pause_s: float) -> list[int]:
    """Read (and check) until ``total`` records were delivered or lost; return their numbers."""
    got: list[int] = []
    deadline = time.monotonic() + 120
    while len(got) + reader.lost < total:
        assert time.monotonic() < deadline, f'{len(got)} read, {reader.lost} lost'
        records = reader.read()
        _check(records)
        got += _numbers(records)
        time.sleep(pause_s)
    return got


def test_layout_holds_every_snapshot_field():
    """Adding a Snapshot field without a place in the ring fails here."""
    assert {name for name, _, _ in FIELDS} - {'record'} == set(Snapshot._fields)
    assert OFFSETS['record'] == 0 and OFFSETS['stamp_ns'] == 16


def test_enums_come_back_as_members_and_unknown_wire_values_as_numbers(ring):
    writer, reader = RingWriter(ring.name), RingReader(ring.name)
    for n in (1, 3, 4):  # fri_state 1, 3 (undefined), 0; quality 1, 3, 4 (undefined)
        writer.write(synthetic_snapshot(n))
    snaps = [decode(r) for r in reader.read()]
    assert [type(s.fri_state) for s in snaps] == [FriState, int, FriState]
    assert [type(s.quality) for s in snaps] == [FriQuality, FriQuality, int]
    assert all(type(s.state) is LoopState and type(s.motion) is MotionKind for s in snaps)
    writer.close()
    reader.close()


def test_round_trip_in_one_process_and_metadata(ring):
    writer, reader = RingWriter(ring.name), RingReader(ring.name)
    assert reader.metadata == {'who': 'test'} and reader.head == 0 and reader.read() == []
    assert reader.latest() is None
    for n in range(1, 6):
        writer.write(synthetic_snapshot(n))
    records = reader.read()
    assert _numbers(records) == [1, 2, 3, 4, 5]
    _check(records)
    assert reader.latest() == synthetic_snapshot(5)
    assert (reader.delivered, reader.lost, reader.torn) == (5, 0, 0)
    assert reader.writer_pid() == os.getpid()
    writer.close()
    assert reader.writer_pid() == 0
    reader.close()


def test_a_reader_can_pass_over_what_nobody_wants(ring):
    writer, reader = RingWriter(ring.name), RingReader(ring.name)
    for n in range(1, 41):
        writer.write(synthetic_snapshot(n))
    assert reader.skip() == 40 and reader.skip() == 0
    writer.write(synthetic_snapshot(41))
    assert _numbers(reader.read()) == [41] and (reader.lost, reader.delivered) == (0, 1)
    writer.close()
    reader.close()


def test_long_texts_are_cut_at_a_character_boundary(ring):
    writer, reader = RingWriter(ring.name), RingReader(ring.name)
    fault = 'é' * 300  # 600 bytes of UTF-8
    writer.write(synthetic_snapshot(1, tool='t' * 100, fault=fault))
    writer.write(synthetic_snapshot(2, tool='flange', fault=''))
    first, second = (decode(r) for r in reader.read())
    size = dict(TEXT_FIELDS)
    assert first.tool == 't' * (size['tool'] - 3) + '...'
    assert first.fault.endswith('...') and set(first.fault[:-3]) == {'é'}
    assert len(first.fault.encode()) <= size['fault']
    assert second.tool == 'flange' and second.fault == ''
    writer.close()
    reader.close()


def test_a_writer_process_at_1khz_reaches_a_reader_in_another_process():
    with StateRing() as made:
        reader = RingReader(made.name)
        writer = WriterProcess(made.name)
        writer.proc.stdin.write('write 2000 0.001\n')
        writer.proc.stdin.flush()
        got = _read_until(reader, 2000, 0.005)
        assert writer.proc.stdout.readline().split() == ['ok', '2000']
        writer.close()
        reader.close()
    assert got == list(range(1, 2001)) and reader.lost == 0


def test_what_a_slow_reader_missed_is_counted(ring):
    reader = RingReader(ring.name)
    writer = WriterProcess(ring.name)
    try:
        assert writer.command('write 10 0.001') == 10
        records = reader.read()
        assert _numbers(records) == list(range(1, 11))
        _check(records)
        assert writer.command('write 200 0.001') == 210
        assert _numbers(reader.read()) == list(range(195, 211))
        assert (reader.lost, reader.delivered) == (210 - 10 - 16, 26)
    finally:
        writer.close()
    reader.close()


def test_wraparound_many_times_without_loss_when_read_in_time(ring):
    reader = RingReader(ring.name)
    writer = WriterProcess(ring.name)
    got = []
    try:
        for _ in range(20):  # 20 x 10 records through 16 slots
            writer.command('write 10 0')
            records = reader.read()
            _check(records)
            got += _numbers(records)
    finally:
        writer.close()
    assert got == list(range(1, 201)) and reader.lost == 0


def test_a_reader_more_than_a_ring_behind_counts_what_it_lost(ring):
    writer = WriterProcess(ring.name)
    try:
        writer.command('write 5 0')
        late = RingReader(ring.name, from_oldest=True)
        fresh = RingReader(ring.name)
        assert writer.command('write 40 0') == 45
        records = late.read()
        assert _numbers(records) == list(range(30, 46)) and late.lost == 29
        assert _numbers(fresh.read()) == list(range(30, 46)) and fresh.lost == 24
        assert late.read() == [] and late.lost == 29
    finally:
        writer.close()
    late.close()
    fresh.close()


def test_a_record_being_overwritten_is_never_returned(ring):
    reader = RingReader(ring.name)
    writer = WriterProcess(ring.name)
    try:
        writer.command('write 16 0')
        # Record 17 goes into record 1's slot; the writer stops half-way through it.
        assert writer.command('begin') == 16
        records = reader.read()
        assert _numbers(records) == list(range(2, 17)) and reader.lost == 1
        assert reader.torn == 0
        _check(records)
        assert reader.latest() == synthetic_snapshot(16)
        assert writer.command('finish') == 17
        assert _numbers(reader.read()) == [17]
    finally:
        writer.close()
    reader.close()


def test_a_spoilt_copy_is_dropped_and_counted_torn(ring):
    writer, reader = RingWriter(ring.name), RingReader(ring.name)
    for n in range(1, 4):
        writer.write(synthetic_snapshot(n))
    with open(ring.path, 'r+b') as file:  # a copy that differs from what was committed
        offset = slot_offset(2, ring.slots) + 16 + OFFSETS['q_msr']
        file.seek(offset)
        file.write(b'\x01')
    records = reader.read()
    assert _numbers(records) == [1, 3] and (reader.lost, reader.torn) == (1, 1)
    writer.close()
    reader.close()


def test_every_record_a_racing_reader_returns_is_whole():
    """A writer at full speed laps a 4-slot ring; what the reader returns is never mixed."""
    with StateRing(slots=4) as small:
        reader = RingReader(small.name)
        writer = WriterProcess(small.name)
        proc = writer.proc
        proc.stdin.write('write 30000 0\n')
        proc.stdin.flush()
        got = _read_until(reader, 30000, 0.0)
        assert proc.stdout.readline().split() == ['ok', '30000']
        writer.close()
        reader.close()
    assert got == sorted(set(got))
    assert len(got) + reader.lost == 30000


def test_one_writer_only_and_a_new_writer_continues_the_numbering(ring):
    writer = WriterProcess(ring.name)
    try:
        writer.command('write 3 0')
        with pytest.raises(StateRingError, match='already has a writer'):
            RingWriter(ring.name)
    finally:
        writer.close()
    second = RingWriter(ring.name)
    second.write(synthetic_snapshot(4))
    assert second.written == 4
    second.close()


def test_attach_errors_say_what_is_wrong(tmp_path):
    with pytest.raises(StateRingError, match='bad state ring name'):
        RingReader('../etc/passwd')
    with pytest.raises(StateRingError, match='is the node running'):
        RingReader(NAME_PREFIX + 'nobody')
    with pytest.raises(StateRingError, match='power of two'):
        StateRing(slots=12)
    bogus = NAME_PREFIX + f'{os.getpid()}.bogus'
    Path(ring_path(bogus)).write_bytes(b'x' * 8192)
    try:
        with pytest.raises(StateRingError, match='not a state ring'):
            RingReader(bogus)
    finally:
        os.unlink(ring_path(bogus))


def test_rings_of_dead_creators_are_removed():
    dead = subprocess.run([sys.executable, '-c', 'import os; print(os.getpid())'],
                          capture_output=True, text=True, check=True)
    stale = Path(ring_directory(), f'{NAME_PREFIX}{dead.stdout.strip()}.0')
    stale.write_bytes(b'')
    with StateRing(slots=2) as made:
        assert not stale.exists() and Path(made.path).exists()
    assert not Path(made.path).exists()
