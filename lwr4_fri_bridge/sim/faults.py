# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Fault injection for the KRC simulator: configuration, seeded decisions, network emulation.

Network faults (``drop_msr``, ``drop_cmd``, ``delay_ms``, ``jitter_ms``, ``duplicate``,
``reorder``) act only inside the window ``[faults_from_s, faults_until_s)`` of simulator
time, so a test can watch the link degrade and recover. Each kind draws from its own
``random.Random`` seeded with ``(seed, kind)``: enabling one fault never changes the
random sequence of another, and a run is reproducible from its seed.

KRC faults are deterministic in time: the drives are off in ``[drives_off_at_s,
drives_on_at_s)`` and ``monitor_at_s`` forces one fallback to monitor mode (the KRC core
fires it at the first cycle at or after that time in which the program is in command mode).

Everything here is pure: times are passed in, nothing touches a socket or a clock.
"""

from __future__ import annotations

from dataclasses import dataclass
import heapq
import math
import random


@dataclass(frozen=True)
class FaultConfig:
    """
    What to inject, and when.

    :param drop_msr: fraction of measurements the network loses, 0..1
    :param drop_cmd: fraction of commands (answers) the network loses, 0..1
    :param delay_ms: extra delay of every measurement on its way to the remote, ms
    :param jitter_ms: uniform jitter added to that delay, +-ms (never below zero delay)
    :param duplicate: fraction of measurements delivered twice, 0..1
    :param reorder: fraction of measurements delivered after their successor, 0..1
    :param monitor_at_s: force one fallback to monitor mode at this time, s
    :param drives_off_at_s: switch the drives off at this time, s
    :param drives_on_at_s: switch them on again at this time, s
    :param faults_from_s: network faults start at this time, s
    :param faults_until_s: network faults end at this time, s (None: never)
    :param seed: seed of the random decisions
    """

    drop_msr: float = 0.0
    drop_cmd: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    monitor_at_s: float | None = None
    drives_off_at_s: float | None = None
    drives_on_at_s: float | None = None
    faults_from_s: float = 0.0
    faults_until_s: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        """Check ranges; raise ValueError naming the offending option."""
        for name in ('drop_msr', 'drop_cmd', 'duplicate', 'reorder'):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f'{_opt(name)} {value} is outside 0..1')
        for name in ('delay_ms', 'jitter_ms', 'faults_from_s'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{_opt(name)} {value} must be a finite value >= 0')
        for name in ('monitor_at_s', 'drives_off_at_s', 'drives_on_at_s', 'faults_until_s'):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{_opt(name)} {value} must be a finite time >= 0')
        if self.drives_on_at_s is not None:
            if self.drives_off_at_s is None:
                raise ValueError('--drives-on-at needs --drives-off-at')
            if not self.drives_on_at_s > self.drives_off_at_s:
                raise ValueError(f'--drives-on-at {self.drives_on_at_s} must be later than '
                                 f'--drives-off-at {self.drives_off_at_s}')
        if self.faults_until_s is not None and not self.faults_until_s > self.faults_from_s:
            raise ValueError(f'--faults-until {self.faults_until_s} must be later than '
                             f'--faults-from {self.faults_from_s}')


def _opt(name: str) -> str:
    """Return the command-line spelling of a field name."""
    for suffix in ('_s', '_ms'):
        if name.endswith(suffix) and name not in ('delay_ms', 'jitter_ms'):
            name = name[:-len(suffix)]
    return '--' + name.replace('_', '-')


class FaultInjector:
    """
    Seeded fault decisions, one call per event.

    :param config: what to inject
    """

    def __init__(self, config: FaultConfig) -> None:
        """Seed one random stream per fault kind."""
        self.config = config
        self._rng = {kind: random.Random(f'{config.seed}/{kind}')
                     for kind in ('drop_msr', 'drop_cmd', 'delay', 'duplicate', 'reorder')}

    @property
    def network_faults(self) -> bool:
        """Return True if any fault acts on the measurements' way to the remote."""
        c = self.config
        return (c.drop_msr > 0.0 or c.delay_ms > 0.0 or c.jitter_ms > 0.0
                or c.duplicate > 0.0 or c.reorder > 0.0)

    def network_active(self, time_s: float) -> bool:
        """Return True inside the network-fault window."""
        c = self.config
        return time_s >= c.faults_from_s and (c.faults_until_s is None
                                              or time_s < c.faults_until_s)

    def _chance(self, kind: str, fraction: float, time_s: float) -> bool:
        if fraction <= 0.0 or not self.network_active(time_s):
            return False
        return self._rng[kind].random() < fraction

    def drop_measurement(self, time_s: float) -> bool:
        """Return True if the measurement sent now is lost."""
        return self._chance('drop_msr', self.config.drop_msr, time_s)

    def drop_command(self, time_s: float) -> bool:
        """Return True if the command received now is lost."""
        return self._chance('drop_cmd', self.config.drop_cmd, time_s)

    def duplicate(self, time_s: float) -> bool:
        """Return True if the measurement sent now is delivered twice."""
        return self._chance('duplicate', self.config.duplicate, time_s)

    def reorder(self, time_s: float) -> bool:
        """Return True if the measurement sent now is delivered after the next one."""
        return self._chance('reorder', self.config.reorder, time_s)

    def delay_s(self, time_s: float) -> float:
        """Return the network delay of the measurement sent now, s (0 without faults)."""
        c = self.config
        if (c.delay_ms <= 0.0 and c.jitter_ms <= 0.0) or not self.network_active(time_s):
            return 0.0
        jitter = self._rng['delay'].uniform(-c.jitter_ms, c.jitter_ms) if c.jitter_ms else 0.0
        return max(0.0, c.delay_ms + jitter) * 1e-3

    def drives_on(self, time_s: float) -> bool:
        """Return the drive power at this time."""
        c = self.config
        if c.drives_off_at_s is None or time_s < c.drives_off_at_s:
            return True
        return c.drives_on_at_s is not None and time_s >= c.drives_on_at_s


class NetworkEmulator:
    """
    The KRC -> remote path: loss, delay, jitter, duplicates and reordering.

    :meth:`submit` a datagram when the KRC sends it; :meth:`pop_due` returns what the
    network delivers by a given time, in delivery order.

    :param injector: the fault decisions
    """

    def __init__(self, injector: FaultInjector) -> None:
        """Start with nothing in flight."""
        self._faults = injector
        #: True when no measurement fault is configured: the network delivers each datagram
        #: at once, in order, so a sender may skip :meth:`submit` and send it directly.
        self.transparent = not injector.network_faults
        self._heap: list[tuple[int, int, bytes]] = []
        self._order = 0
        self._held: bytes | None = None
        self.dropped = 0
        self.duplicated = 0
        self.reordered = 0
        self.delayed = 0

    def _push(self, due_ns: int, data: bytes) -> None:
        self._order += 1
        heapq.heappush(self._heap, (due_ns, self._order, data))

    def submit(self, now_ns: int, time_s: float, data: bytes) -> None:
        """
        Hand one measurement datagram to the network.

        :param now_ns: the send time, ns (the caller's clock)
        :param time_s: simulator time, s (selects the fault window)
        :param data: the datagram
        """
        faults = self._faults
        held, self._held = self._held, None
        held_due_ns = now_ns
        if faults.drop_measurement(time_s):
            self.dropped += 1
        else:
            delay_s = faults.delay_s(time_s)
            if delay_s > 0.0:
                self.delayed += 1
            due_ns = now_ns + int(delay_s * 1e9)
            if faults.reorder(time_s) and held is None:
                self._held = data
                self.reordered += 1
            else:
                self._push(due_ns, data)
                held_due_ns = due_ns
            if faults.duplicate(time_s):
                self.duplicated += 1
                self._push(due_ns, data)
        if held is not None:
            # The held-back predecessor goes out right after this one.
            self._push(held_due_ns, held)

    def next_due_ns(self) -> int | None:
        """Return when the next datagram is due, ns, or None if nothing is in flight."""
        return self._heap[0][0] if self._heap else None

    def pop_due(self, now_ns: int) -> list[bytes]:
        """
        Return the datagrams due by ``now_ns``, in delivery order.

        :param now_ns: the current time, ns
        """
        out = []
        heap = self._heap
        while heap and heap[0][0] <= now_ns:
            out.append(heapq.heappop(heap)[2])
        return out

    def flush(self) -> list[bytes]:
        """Return everything still in flight or held back (at shutdown), in order."""
        out = [item[2] for item in sorted(self._heap)]
        self._heap.clear()
        if self._held is not None:
            out.append(self._held)
            self._held = None
        return out
