# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The per-cycle state ring: the loop writes every cycle, any number of processes read.

One file in ``/dev/shm`` (RAM; the temporary directory where there is none), mapped by
every party: the loop process writes one fixed-size record per cycle with
``struct.pack_into`` into preallocated slots, takes no lock, allocates no buffer and never
looks at its readers; each reader (the node's publisher, ``lwr4_record``) copies every record
written since its last read and counts the ones it lost. Nothing a reader does can delay
the writer.

File layout (little-endian)::

    0     header: magic 'LWR4RNG1', version, slot size, slot count (a power of two),
          layout id (CRC-32 of the field table), writer pid, metadata length   (u32 each)
    64    head: number of the newest complete record (u64; records count from 1)
    128   metadata: JSON written once by the creator (joint names, frame, topic names)
    4096  slots: record ``n`` lives in slot ``n % slots``

Slot: ``seq`` (u64), ``crc`` (u32, CRC-32 of the record), 4 spare bytes, then the record
(:mod:`~lwr4_fri_bridge.loop.ring_record`: its number and every field of a
:class:`~lwr4_fri_bridge.loop.messages.Snapshot`). ``seq`` is a sequence lock: ``2n - 1``
while record ``n`` is being written, ``2n`` once it is complete. A reader that finds
``seq != 2n`` before its copy, a different ``seq`` after it, or a record whose CRC or number
does not match, drops the record and counts it lost (``torn`` when the copy itself was
spoilt). The CRC also makes the check independent of the order in which a weakly ordered
CPU makes the stores visible.
"""

from __future__ import annotations

import json
import mmap
import os
import re
import struct
import tempfile
import zlib

from lwr4_fri_bridge.errors import StateRingError
from lwr4_fri_bridge.loop.messages import Snapshot
from lwr4_fri_bridge.loop.ring_record import (decode, encode_texts, LAYOUT_ID, pack_numbers,
                                              RECORD_SIZE, TEXT_OFFSET)

MAGIC = b'LWR4RNG1'
VERSION = 1
#: File names of rings start with this; the creator's pid and a counter follow.
NAME_PREFIX = 'lwr4_fri_state.'
#: Slots of a new ring: 4.1 s of records at 1 kHz (5.5 MB).
DEFAULT_SLOTS = 4096

_SLOT_HEAD = 16
#: Bytes of one slot (payload plus sequence lock and CRC, rounded up to 64).
SLOT_SIZE = -(-(_SLOT_HEAD + RECORD_SIZE) // 64) * 64

_HEADER = struct.Struct('<8sIIIIII')
_PID_OFFSET = 24
_HEAD_OFFSET = 64
_META_OFFSET = 128
_SLOTS_OFFSET = 4096
_U64 = struct.Struct('<Q')
_U32 = struct.Struct('<I')
_NAME = re.compile(r'[A-Za-z0-9_.-]{1,200}')
# Outcomes of copying one record.
_OK, _NOT_YET, _OVERWRITTEN, _TORN = range(4)


def ring_directory() -> str:
    """Return the directory of ring files: ``/dev/shm``, else the temporary directory."""
    return '/dev/shm' if os.path.isdir('/dev/shm') else tempfile.gettempdir()


def ring_path(name: str) -> str:
    """
    Return the file of the ring called ``name``.

    :raises StateRingError: the name is not a plain file name
    """
    if not _NAME.fullmatch(name) or name in ('.', '..'):
        raise StateRingError(f'bad state ring name {name!r}: letters, digits, "_.-" only')
    return os.path.join(ring_directory(), name)


class StateRing:
    """
    A new ring file, owned by its creator, who removes it on :meth:`close`.

    :param slots: number of slots, a power of two >= 2 (at 1 kHz, seconds of history x 1000)
    :param metadata: JSON-serialisable facts for readers (written once, at most 3.9 kB)
    :raises StateRingError: bad size, metadata too long, or the file cannot be created
    """

    def __init__(self, slots: int = DEFAULT_SLOTS, metadata: dict | None = None) -> None:
        """Create, size and initialise the file; stale rings of dead creators are removed."""
        if slots < 2 or slots & (slots - 1):
            raise StateRingError(f'state ring slots must be a power of two >= 2, got {slots}')
        meta = json.dumps(metadata or {}).encode()
        if len(meta) > _SLOTS_OFFSET - _META_OFFSET:
            raise StateRingError(f'state ring metadata too long ({len(meta)} bytes)')
        _remove_stale()
        size = _SLOTS_OFFSET + slots * SLOT_SIZE
        for attempt in range(1000):
            self.name = f'{NAME_PREFIX}{os.getpid()}.{attempt}'
            self.path = ring_path(self.name)
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
                break
            except FileExistsError:
                continue
            except OSError as err:
                raise StateRingError(f'cannot create state ring {self.path}: {err}') from err
        else:
            raise StateRingError(f'no free state ring name in {ring_directory()}')
        try:
            os.ftruncate(fd, size)
            if hasattr(os, 'posix_fallocate'):  # the writer never waits for a page of RAM
                os.posix_fallocate(fd, 0, size)
            header = _HEADER.pack(MAGIC, VERSION, SLOT_SIZE, slots, LAYOUT_ID, 0, len(meta))
            os.pwrite(fd, header, 0)
            os.pwrite(fd, meta, _META_OFFSET)
        except OSError as err:
            os.close(fd)
            os.unlink(self.path)
            raise StateRingError(f'cannot size state ring {self.path}: {err}') from err
        os.close(fd)
        self.slots = slots

    def close(self) -> None:
        """Remove the file (mapped readers and the writer keep their mapping); never raises."""
        try:
            os.unlink(self.path)
        except OSError:
            pass

    def __enter__(self) -> StateRing:
        """Use as a context manager that removes the ring on exit."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Remove the ring."""
        self.close()


class _Mapping:
    """An attached ring file: header checked, file mapped (read-only for readers)."""

    def __init__(self, name: str, writable: bool) -> None:
        path = ring_path(name)
        try:
            fd = os.open(path, os.O_RDWR if writable else os.O_RDONLY)
        except OSError as err:
            raise StateRingError(f'cannot open state ring {path}: {err}; is the node '
                                 'running, and is this its ring name?') from err
        try:
            size = os.fstat(fd).st_size
            header = os.pread(fd, _HEADER.size, 0)
            if len(header) < _HEADER.size:
                raise StateRingError(f'{path} is not a state ring (too short)')
            magic, version, slot_size, slots, layout, pid, meta_len = _HEADER.unpack(header)
            if magic != MAGIC:
                raise StateRingError(f'{path} is not a state ring')
            if (version, slot_size, layout) != (VERSION, SLOT_SIZE, LAYOUT_ID):
                raise StateRingError(f'{path} was written by another version of '
                                     'lwr4_fri_bridge (record layout differs)')
            if size != _SLOTS_OFFSET + slots * slot_size:
                raise StateRingError(f'{path} has {size} bytes, expected '
                                     f'{_SLOTS_OFFSET + slots * slot_size}')
            self.metadata = json.loads(os.pread(fd, meta_len, _META_OFFSET) or b'{}')
            prot = mmap.PROT_READ | (mmap.PROT_WRITE if writable else 0)
            # The writer maps every page now, not at its first write in a cycle.
            flags = mmap.MAP_SHARED | (getattr(mmap, 'MAP_POPULATE', 0) if writable else 0)
            self.mm = mmap.mmap(fd, size, flags, prot)
        finally:
            os.close(fd)
        self.path = path
        self.slots = slots
        self.view = memoryview(self.mm)

    def head(self) -> int:
        return _U64.unpack_from(self.mm, _HEAD_OFFSET)[0]

    def writer_pid(self) -> int:
        return _U32.unpack_from(self.mm, _PID_OFFSET)[0]

    def close(self, views: list[memoryview]) -> None:
        for view in views:
            view.release()
        self.view.release()
        self.mm.close()


def slot_offset(n: int, slots: int) -> int:
    """Return the byte offset in the ring file of the slot that holds record ``n``."""
    return _SLOTS_OFFSET + (n % slots) * SLOT_SIZE


class RingWriter:
    """
    The one writer of a ring (the loop): :meth:`write` one snapshot per cycle.

    Record numbers continue from the ring's head, so a restarted loop process goes on
    where the last one stopped.

    :param name: the ring's name (:attr:`StateRing.name`)
    :raises StateRingError: no such ring, another layout, or another live writer
    """

    def __init__(self, name: str) -> None:
        """Attach read-write and claim the ring for this process."""
        self._map = _Mapping(name, writable=True)
        other = self._map.writer_pid()
        if other and other != os.getpid() and _alive(other):
            self._map.close([])
            raise StateRingError(f'state ring {name} already has a writer (pid {other})')
        _U32.pack_into(self._map.mm, _PID_OFFSET, os.getpid())
        self.slots = self._map.slots
        self._mask = self.slots - 1
        self._next = self._map.head() + 1
        view = self._map.view
        bases = [slot_offset(i, self.slots) + _SLOT_HEAD for i in range(self.slots)]
        self._payloads = [view[base:base + RECORD_SIZE] for base in bases]
        self._texts = [view[base + TEXT_OFFSET:base + RECORD_SIZE] for base in bases]
        self._text_key: tuple[str, str, str] | None = None
        self._text_block = b''
        self._text_gen = 0
        self._slot_text_gen = [-1] * self.slots

    @property
    def written(self) -> int:
        """Return the number of the newest record in the ring (0: none yet)."""
        return self._next - 1

    def write(self, snap: Snapshot) -> None:
        """Append one snapshot as the next record (no lock, no wait, no new buffer)."""
        n = self._next
        slot = n & self._mask
        mm = self._map.mm
        base = _SLOTS_OFFSET + slot * SLOT_SIZE
        _U64.pack_into(mm, base, 2 * n - 1)
        pack_numbers(mm, base + _SLOT_HEAD, n, snap)
        key = self._text_key
        if key is None or (key[0] is not snap.tool or key[1] is not snap.guard_rule
                           or key[2] is not snap.fault):
            self._set_texts(snap.tool, snap.guard_rule, snap.fault)
        if self._slot_text_gen[slot] != self._text_gen:
            self._texts[slot][:] = self._text_block
            self._slot_text_gen[slot] = self._text_gen
        _U32.pack_into(mm, base + 8, zlib.crc32(self._payloads[slot]))
        _U64.pack_into(mm, base, 2 * n)
        _U64.pack_into(mm, _HEAD_OFFSET, n)
        self._next = n + 1

    def _set_texts(self, tool: str, guard_rule: str, fault: str) -> None:
        block = encode_texts(tool, guard_rule, fault)
        self._text_key = (tool, guard_rule, fault)
        if block != self._text_block:
            self._text_block = block
            self._text_gen += 1

    def close(self) -> None:
        """Give up the writer's claim and unmap; never raises."""
        try:
            if self._map.writer_pid() == os.getpid():
                _U32.pack_into(self._map.mm, _PID_OFFSET, 0)
            self._map.close(self._payloads + self._texts)
        except (BufferError, ValueError):
            pass


class RingReader:
    """
    One reader of a ring: :meth:`read` returns every record written since the last call.

    Records the writer overwrote before this reader copied them are counted in
    :attr:`lost` (those spoilt while being copied also in :attr:`torn`); :attr:`delivered`
    counts the rest. A reader that falls more than a ring's length behind loses the oldest.

    :param name: the ring's name
    :param from_oldest: start with the oldest record still in the ring, not the next new one
    :raises StateRingError: no such ring or another layout
    """

    def __init__(self, name: str, *, from_oldest: bool = False) -> None:
        """Attach read-only."""
        self._map = _Mapping(name, writable=False)
        self.name = name
        self.metadata: dict = self._map.metadata
        self.slots = self._map.slots
        self._mask = self.slots - 1
        head = self._map.head()
        self._next = max(1, head - self.slots + 1) if from_oldest else head + 1
        self._buffer = bytearray(self.slots * RECORD_SIZE)
        whole = memoryview(self._buffer)
        self._records = [whole[i * RECORD_SIZE:(i + 1) * RECORD_SIZE]
                         for i in range(self.slots)]
        self._whole = whole
        self.lost = 0
        self.torn = 0
        self.delivered = 0

    @property
    def head(self) -> int:
        """Return the number of the newest complete record in the ring (0: none yet)."""
        return self._map.head()

    def writer_pid(self) -> int:
        """Return the pid of the process that claimed the ring for writing (0: none)."""
        return self._map.writer_pid()

    def read(self) -> list[memoryview]:
        """
        Copy the records written since the last call, oldest first.

        :returns: each record (``ring_record.decode`` makes it a Snapshot; fields lie at
            ``ring_record.OFFSETS``); the views stay valid until the next :meth:`read`
        """
        head = self._map.head()
        n = self._next
        if head < n:
            return []
        oldest = head - self.slots + 1
        if n < oldest:
            self.lost += oldest - n
            n = oldest
        records = self._records
        k = 0
        while n <= head:
            status = self._copy(n, records[k])
            if status == _OK:
                k += 1
            elif status == _NOT_YET:
                break  # not visible here yet: try again next time
            else:
                self.lost += 1
                self.torn += status == _TORN
            n += 1
        self._next = n
        self.delivered += k
        return records[:k]

    def skip(self) -> int:
        """
        Pass over every record written so far without copying it (nobody wants them).

        :returns: how many were passed over; they do not count as lost
        """
        head = self._map.head()
        skipped = max(0, head + 1 - self._next)
        self._next = max(self._next, head + 1)
        return skipped

    def latest(self) -> Snapshot | None:
        """
        Return the newest complete record as a Snapshot (None: none yet, or torn 3 times).

        Safe to call from several threads at once, and beside :meth:`read` (it copies
        into a buffer of its own each call and changes no counter).
        """
        record = memoryview(bytearray(RECORD_SIZE))
        for _ in range(3):
            n = self._map.head()
            if n == 0:
                return None
            if self._copy(n, record) == _OK:
                return decode(record)
        return None

    def _copy(self, n: int, record: memoryview) -> int:
        """Copy record ``n`` into ``record`` under the sequence lock; return the outcome."""
        mm = self._map.mm
        base = _SLOTS_OFFSET + (n & self._mask) * SLOT_SIZE
        seq = _U64.unpack_from(mm, base)[0]
        if seq != 2 * n:
            return _NOT_YET if seq < 2 * n else _OVERWRITTEN
        record[:] = self._map.view[base + _SLOT_HEAD:base + _SLOT_HEAD + RECORD_SIZE]
        crc = _U32.unpack_from(mm, base + 8)[0]
        if (_U64.unpack_from(mm, base)[0] != seq or zlib.crc32(record) != crc
                or _U64.unpack_from(record, 0)[0] != n):
            return _TORN
        return _OK

    def close(self) -> None:
        """Unmap the ring; never raises."""
        try:
            self._map.close([])
        except (BufferError, ValueError):
            pass


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale() -> None:
    """Remove ring files whose creator (pid in the name) no longer runs; never raises."""
    directory = ring_directory()
    try:
        names = os.listdir(directory)
    except OSError:
        return
    for name in names:
        if not name.startswith(NAME_PREFIX):
            continue
        pid = name[len(NAME_PREFIX):].split('.')[0]
        if pid.isdigit() and not _alive(int(pid)):
            try:
                os.unlink(os.path.join(directory, name))
            except OSError:
                pass
