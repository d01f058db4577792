# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Fuzzing of the FRI datagram decoder: the seed corpus and a seeded, structure-aware mutator.

The corpus (``test/data/fuzz/*.bin``) holds a few datagrams as a KRC and a remote send them
and as they go wrong: valid measurements and commands, truncated and over-long ones, wrong
ids and ``packetSize`` fields, NaN, infinite and out-of-range joints, enum values no KRC
sends. :func:`write_corpus` writes it again from :func:`seed_datagrams` (the files are
what the fuzz test reads, so that a seed found later can be added as a file).

:class:`Mutator` turns corpus entries into new inputs with mutations that know the layout:
a field element set to a special or random raw value, the header rewritten, the datagram cut
or extended, bits flipped, two entries spliced, or plain random bytes. It is seeded: the
same seed gives the same inputs. The benchmark ``benchmarks/fuzz_decoder.py`` drives it over
a million inputs; the suite's ``test/test_fuzz.py`` drives the decoder with hypothesis.
"""

from __future__ import annotations

import math
from pathlib import Path
import random
import struct

from lwr4_fri_bridge.errors import ProtocolError
from lwr4_fri_bridge.fri import handshake, protocol as p
from lwr4_fri_bridge.robot_types import FriControl, FriQuality, FriState

CORPUS_DIR = Path(__file__).resolve().parent / 'data' / 'fuzz'
#: Joint angles of the seeds, rad (the simulator's start pose, FRI order).
REST = tuple(math.radians(v) for v in (0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0))
#: Raw float32 bit patterns worth trying in any float field.
SPECIAL_FLOAT_BITS = tuple(struct.unpack('<I', struct.pack('<f', v))[0] for v in (
    math.nan, math.inf, -math.inf, 0.0, -0.0, 3.4e38, -3.4e38, 1e-45, 1.0, -1.0,
    p.MAX_JOINT_VALUE_RAD, -p.MAX_JOINT_VALUE_RAD, 6.2832, 3.0, 1e9)) + (
    0x7FC00001, 0xFFFFFFFF, 0x7F7FFFFF, 0x00000001)
#: (offset, code) of every leaf element of each datagram, for field-aware mutations.
_ELEMENTS = {
    size: tuple((offset + k * struct.calcsize(f.code), f.code)
                for f, (offset, _) in zip(table, p.field_offsets(table).values())
                for k in range(f.count))
    for size, table in ((p.MSR_SIZE, p.MSR_FIELDS), (p.CMD_SIZE, p.CMD_FIELDS))}


def _measurement(**fields: object) -> p.MeasurementPacket:
    """Return a measurement as the simulator sends it at rest in monitor mode."""
    krl = [0] * p.USER_SIZE
    krl[handshake.PHASE_INDEX - 1] = int(handshake.KrlPhase.OPENED_MONITOR)
    base: dict[str, object] = {
        'send_seq_count': 1, 'timestamp': 1.0, 'state': FriState.MON,
        'quality': FriQuality.PERFECT, 'desired_msr_sample_time': 0.001,
        'desired_cmd_sample_time': 0.001, 'answer_rate': 1.0, 'power': p.POWER_ALL_ON,
        'control': FriControl.JNT_IMP, 'krl_int': tuple(krl), 'msr_jnt_pos': REST,
        'cmd_jnt_pos': REST,
        'msr_cart_pos': (1.0, 0.0, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.8)}
    return p.MeasurementPacket(**{**base, **fields})


def seed_datagrams() -> dict[str, bytes]:
    """Return the seed corpus by file name (see the module)."""
    msr = p.encode_measurement(_measurement())
    cmd_mode = p.encode_measurement(_measurement(send_seq_count=2, state=FriState.CMD))
    command = p.encode_command(p.CommandPacket(send_seq_count=1, refl_seq_count=1,
                                               jnt_pos=REST))
    nan = (math.nan,) + REST[1:]
    wrong_id = bytearray(msr)
    struct.pack_into('<H', wrong_id, 6, p.DATAGRAM_ID_CMD)
    wrong_size = bytearray(msr)
    struct.pack_into('<H', wrong_size, 4, p.CMD_SIZE)
    return {
        'msr_valid_monitor.bin': msr,
        'msr_valid_command_mode.bin': cmd_mode,
        'cmd_valid.bin': command,
        'msr_truncated_915.bin': msr[:-1],
        'msr_header_only.bin': msr[:p.HEADER_SIZE],
        'msr_one_byte_too_many.bin': msr + b'\0',
        'msr_wrong_datagram_id.bin': bytes(wrong_id),
        'msr_wrong_packet_size.bin': bytes(wrong_size),
        'msr_nan_joint.bin': p.encode_measurement(_measurement(msr_jnt_pos=nan)),
        'msr_inf_offset.bin': p.encode_measurement(_measurement(
            cmd_jnt_pos_fri_offset=(0.0,) * 6 + (math.inf,))),
        'msr_beyond_one_turn.bin': p.encode_measurement(_measurement(
            cmd_jnt_pos=(7.0,) + REST[1:])),
        'msr_float32_overflow_mirror.bin': p.encode_measurement(_measurement(
            cmd_jnt_pos=(3e38,) * 7, cmd_jnt_pos_fri_offset=(3e38,) * 7)),
        'msr_unknown_enums.bin': p.encode_measurement(_measurement(state=7, quality=9,
                                                                   control=99)),
        'empty.bin': b'',
    }


def write_corpus(directory: Path = CORPUS_DIR) -> list[Path]:
    """Write :func:`seed_datagrams` into ``directory``; return the files."""
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for name, data in seed_datagrams().items():
        path = directory / name
        path.write_bytes(data)
        out.append(path)
    return out


def load_corpus(directory: Path = CORPUS_DIR) -> list[bytes]:
    """Return the corpus files' contents, in name order."""
    return [path.read_bytes() for path in sorted(directory.glob('*.bin'))]


def classify(data: bytes | bytearray | memoryview) -> str:
    """
    Decode ``data`` as a measurement: ``'accepted'`` or the rejection's reason name.

    Anything but :class:`ProtocolError` (with a :class:`RejectReason`) propagates: a crash.
    """
    try:
        msr = p.decode_measurement(data)
    except ProtocolError as err:
        if not isinstance(err.reason, p.RejectReason):
            raise
        return err.reason.name
    p.mirror_joint_position(msr)
    return 'accepted'


def patch_element(data: bytearray, index: int, raw: int) -> None:
    """Overwrite leaf element ``index`` (wrapped) of a right-sized datagram with ``raw`` bits."""
    elements = _ELEMENTS[len(data)]
    offset, code = elements[index % len(elements)]
    if code == 'f':
        struct.pack_into('<I', data, offset, raw & 0xFFFFFFFF)
    else:
        size = struct.calcsize(code)
        data[offset:offset + size] = (raw & ((1 << 8 * size) - 1)).to_bytes(size, 'little')


class Mutator:
    """
    Seeded, structure-aware mutations of a corpus (see the module).

    :param corpus: the seed inputs (at least one)
    :param seed: the random seed; the same seed gives the same inputs
    """

    def __init__(self, corpus: list[bytes], seed: int = 0) -> None:
        """Keep the corpus and seed the generator."""
        if not corpus:
            raise ValueError('the corpus is empty')
        self._corpus = corpus
        self._rng = random.Random(seed)
        # Weighted: most mutations keep the size, so that most inputs reach the fields.
        self._ops = (self._set_field,) * 5 + (self._flip,) * 2 + (
            self._set_header, self._splice, self._cut, self._extend, self._random)

    def draw(self) -> bytes:
        """Return the next input: a corpus entry with one to three mutations."""
        rng = self._rng
        data = bytearray(rng.choice(self._corpus))
        for _ in range(rng.randint(1, 3)):
            data = rng.choice(self._ops)(data)
        return bytes(data)

    def _set_field(self, data: bytearray) -> bytearray:
        if len(data) not in _ELEMENTS:
            return self._cut(data)
        rng = self._rng
        pick = rng.random()
        if pick < 0.4:
            raw = rng.choice(SPECIAL_FLOAT_BITS)
        elif pick < 0.7:  # an angle: in range, but maybe a jump the arm cannot make
            raw = struct.unpack('<I', struct.pack('<f', rng.uniform(-3.2, 3.2)))[0]
        else:
            raw = rng.getrandbits(32)
        patch_element(data, rng.randrange(len(_ELEMENTS[len(data)])), raw)
        return data

    def _set_header(self, data: bytearray) -> bytearray:
        if len(data) < p.HEADER_SIZE:
            return data
        rng = self._rng
        which = rng.randrange(4)
        value = rng.choice((0, 1, 0xFFFF, p.MSR_SIZE, p.CMD_SIZE, p.DATAGRAM_ID_MSR,
                            p.DATAGRAM_ID_CMD, rng.getrandbits(16)))
        struct.pack_into('<H', data, 2 * which, value)
        return data

    def _cut(self, data: bytearray) -> bytearray:
        return data[:self._rng.randint(0, len(data))]

    def _extend(self, data: bytearray) -> bytearray:
        return data + self._rng.randbytes(self._rng.randint(1, 64))

    def _flip(self, data: bytearray) -> bytearray:
        if data:
            for _ in range(self._rng.randint(1, 8)):
                data[self._rng.randrange(len(data))] ^= 1 << self._rng.randrange(8)
        return data

    def _splice(self, data: bytearray) -> bytearray:
        other = self._rng.choice(self._corpus)
        cut = self._rng.randint(0, min(len(data), len(other)))
        return data[:cut] + other[cut:]

    def _random(self, data: bytearray) -> bytearray:
        size = self._rng.choice((0, 1, p.HEADER_SIZE, p.CMD_SIZE, p.MSR_SIZE,
                                 self._rng.randint(0, 2048)))
        return bytearray(self._rng.randbytes(size))
