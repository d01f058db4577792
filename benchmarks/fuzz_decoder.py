# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The long fuzz run of the FRI decoders and the endpoint's accept path (a million inputs).

Phase 1, the decoders: ``--inputs`` datagrams from the seeded structure-aware mutator of
``test/fuzz_helpers.py`` over the corpus ``test/data/fuzz`` each go through
``decode_measurement`` (and the mirror of what it accepts) and ``decode_command``. Phase 2,
the endpoint: ``--endpoint-inputs`` of them over loopback UDP into a ``FriEndpoint``, from
the KRC's socket (most with a counter near the KRC's own) and from a stranger's, every
accepted one answered with the mirror; with a 1 ms peer timeout the first datagram of each
batch comes after a silence (nothing to compare it with). A crash is any exception but
``ProtocolError`` with a ``RejectReason``; each crashing input is written to ``--crash-dir``.
The endpoint's counters must add up to the datagrams it received.

With ``--engine atheris`` phase 1 runs under atheris (libFuzzer, coverage-guided, if it is
installed) from the same corpus instead of the mutator: it counts the same way.

Usage: ``python benchmarks/fuzz_decoder.py [--inputs 1000000] [--seed 1]``; prints the counts
and exits 1 if anything crashed.
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path
import random
import socket
import struct
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'test'))

from fuzz_helpers import classify, CORPUS_DIR, load_corpus, Mutator  # noqa: E402
from lwr4_fri_bridge.errors import ProtocolError  # noqa: E402
from lwr4_fri_bridge.fri import protocol as p  # noqa: E402
from lwr4_fri_bridge.fri.endpoint import FriEndpoint  # noqa: E402


class Tally:
    """Outcomes of the inputs of one phase; crashing inputs kept on disk."""

    def __init__(self, crash_dir: Path) -> None:
        """Start at zero."""
        self.outcomes: Counter = Counter()
        self.commands: Counter = Counter()
        self.crashes: list[str] = []
        self._crash_dir = crash_dir

    def decode(self, data: bytes) -> None:
        """Run both decoders on ``data`` and count what they said."""
        try:
            self.outcomes[classify(data)] += 1
            try:
                p.decode_command(data)
                self.commands['accepted'] += 1
            except ProtocolError as err:
                self.commands[err.reason.name] += 1
        except Exception as err:  # noqa: B902 - a crash is what this run looks for
            self.crash(data, err)

    def crash(self, data: bytes, err: Exception) -> None:
        """Keep a crashing input and what it raised."""
        self._crash_dir.mkdir(parents=True, exist_ok=True)
        path = self._crash_dir / f'crash-{len(self.crashes)}.bin'
        path.write_bytes(data)
        self.crashes.append(f'{path}: {type(err).__name__}: {err}')


def run_mutator(inputs: int, seed: int, tally: Tally) -> None:
    """Phase 1 with the seeded mutator."""
    mutator = Mutator(load_corpus(), seed)
    for _ in range(inputs):
        tally.decode(mutator.draw())


def run_atheris(inputs: int, tally: Tally) -> None:
    """Phase 1 under atheris, from a copy of the corpus (libFuzzer adds what it finds)."""
    import atheris  # noqa: I900 - optional; not in the package's requirements
    import shutil
    import tempfile
    corpus = Path(tempfile.mkdtemp(prefix='fri_fuzz_corpus_'))
    for path in CORPUS_DIR.glob('*.bin'):
        shutil.copy(path, corpus)
    atheris.instrument_all()  # the decoder is imported already: instrument what is loaded

    def one(data: bytes) -> None:
        tally.decode(data)
        if tally.crashes:
            raise RuntimeError(tally.crashes[-1])
    atheris.Setup([sys.argv[0], f'-atheris_runs={inputs}', '-max_len=1200', str(corpus)],
                  one)
    try:
        atheris.Fuzz()
    except SystemExit:
        pass


def run_endpoint(inputs: int, seed: int, peer_timeout_s: float, crash_dir: Path
                 ) -> tuple[dict, list[str]]:
    """Phase 2: the mutator's datagrams over UDP into an endpoint; return its counters."""
    endpoint = FriEndpoint('127.0.0.1', 0, peer_timeout_s=peer_timeout_s)
    krc, stranger = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    for s in (krc, stranger):
        s.bind(('127.0.0.1', 0))
    krc.setblocking(False)
    rng, mutator, seq = random.Random(seed), Mutator(load_corpus(), seed), 0
    crashes: list[str] = []
    tally = Tally(crash_dir)
    sent = 0
    try:
        while sent < inputs:
            batch = []
            for _ in range(min(20, inputs - sent)):
                data = bytearray(mutator.draw())
                if len(data) >= p.HEADER_SIZE and rng.random() < 0.8:
                    seq = (seq + rng.choice((1, 1, 1, 1, 2, 0, -1, -3, 30000))) & 0xFFFF
                    struct.pack_into('<H', data, 0, seq)
                (stranger if rng.random() < 0.1 else krc).sendto(data, endpoint.address)
                batch.append(bytes(data))
            sent += len(batch)
            deadline = time.monotonic() + 5.0
            while endpoint.stats.datagrams < sent and time.monotonic() < deadline:
                try:
                    if endpoint.recv(0.0) is not None:
                        endpoint.answer_mirror()
                except Exception as err:  # noqa: B902 - a crash is what this run looks for
                    tally.crash(b''.join(batch), err)
            while True:
                try:
                    krc.recv(4096)
                except BlockingIOError:
                    break
            if peer_timeout_s < 0.01:
                time.sleep(2 * peer_timeout_s)
        s = endpoint.stats
        counters = {'sent': sent, 'received': s.datagrams, 'accepted': s.accepted,
                    'answered': s.sent, 'foreign': s.foreign, 'duplicates': s.duplicates,
                    'stale': s.stale, 'implausible': s.implausible, 'lost (counter gaps)': s.lost,
                    **{f'rejected {r.name}': n for r, n in s.rejected.items()}}
        total = (s.accepted + s.foreign + s.rejected_total + s.duplicates + s.stale
                 + s.implausible)
        if total != s.datagrams:
            crashes.append(f'counters add up to {total}, not the {s.datagrams} received')
    finally:
        krc.close()
        stranger.close()
        endpoint.close()
    return counters, crashes + tally.crashes


def main() -> None:
    """Run both phases and print the counts."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--inputs', type=int, default=1_000_000, help='decoder inputs')
    parser.add_argument('--endpoint-inputs', type=int, default=100_000,
                        help='datagrams into the endpoint (split over two peer timeouts)')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--engine', choices=('mutator', 'atheris'), default='mutator')
    parser.add_argument('--crash-dir', type=Path, default=Path('fuzz_crashes'))
    args = parser.parse_args()
    tally = Tally(args.crash_dir)
    t0 = time.perf_counter()
    if args.engine == 'atheris':
        run_atheris(args.inputs, tally)
    else:
        run_mutator(args.inputs, args.seed, tally)
    seconds = time.perf_counter() - t0
    n = tally.outcomes.total() + len(tally.crashes)
    print(f'decoder ({args.engine}, seed {args.seed}): inputs {n}, {n / seconds:,.0f}/s; '
          f'accepted {tally.outcomes["accepted"]}; rejected by reason: '
          + ', '.join(f'{r.name} {tally.outcomes[r.name]}' for r in p.RejectReason)
          + f'; crashes {len(tally.crashes)}')
    print('decode_command of the same inputs: ' + ', '.join(
        f'{k} {v}' for k, v in sorted(tally.commands.items())))
    crashes = list(tally.crashes)
    for peer_timeout_s in (0.5, 0.001):
        counters, found = run_endpoint(args.endpoint_inputs // 2, args.seed, peer_timeout_s,
                                       args.crash_dir)
        crashes += found
        print(f'endpoint (peer timeout {peer_timeout_s * 1e3:g} ms): '
              + ', '.join(f'{k} {v}' for k, v in counters.items())
              + f'; crashes {len(found)}')
    for line in crashes[:20]:
        print('CRASH', line)
    print(f'crashes={len(crashes)}')
    sys.exit(1 if crashes else 0)


if __name__ == '__main__':
    main()
