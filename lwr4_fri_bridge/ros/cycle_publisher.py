# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The one path from the loop's cycles to the per-cycle topics: a publisher thread on the ring.

:class:`CyclePublisher` runs in a thread of its own (not in the executor): every
``period_s`` (:data:`PUBLISH_PERIOD_S` by default) it copies the records the loop wrote
since its last look from the state ring (:class:`~lwr4_fri_bridge.loop.ring.RingReader`),
and publishes each record's topics back to back as CDR bytes from the templates of
:class:`~lwr4_fri_bridge.ros.cycle_topics.CycleSerializer` (``publish(bytes)``: no message
object, no rclpy serialization). Every cycle is published, with its own receipt stamp;
they leave in bursts of ``period_s`` worth of cycles, because on a VM a thread's wake-up
and the first publish after it cost more than the next publishes (measured: the thread
used 13.2 % of a core at 1 ms and 8.8 % at 5 ms for seven topics at 1 kHz). Only topics
with a subscriber are serialized and published; when none has one the thread wakes only
to look at the subscriber counts and passes the records over (:meth:`RingReader.skip`),
so a node nobody listens to does nothing per cycle. Subscriber counts are looked up every
:data:`COUNT_EVERY_S`, not per cycle.

Nothing is lost silently: records the loop overwrote before this thread copied them
(:attr:`CyclePublisher.lost`, of which :attr:`~CyclePublisher.torn` spoilt in the copy)
and publishes that failed (:attr:`~CyclePublisher.failures`) are counted and shown in
``/diagnostics`` (:func:`~lwr4_fri_bridge.ros.diagnostics.publishing_status`).
"""

from __future__ import annotations

from dataclasses import dataclass
import threading
import time
from typing import Callable, Mapping

from lwr4_fri_bridge.loop.ring import RingReader
from lwr4_fri_bridge.loop.ring_record import record_number
from lwr4_fri_bridge.ros.cycle_topics import CYCLE_TOPICS, CycleSerializer, Serializer
from rclpy._rclpy_pybind11 import InvalidHandle, RCLError
from rclpy.publisher import Publisher

#: How long the thread sleeps between two looks at the ring by default, s.
PUBLISH_PERIOD_S = 0.005
#: How often the subscriber counts are looked up, s.
COUNT_EVERY_S = 0.05


@dataclass(frozen=True)
class PublishCounts:
    """
    What the publisher thread has done since it started.

    :param records: ring records copied
    :param skipped: records passed over because no topic had a subscriber
    :param lost: records the loop overwrote before they were copied (never published)
    :param torn: of ``lost``, records spoilt while being copied
    :param failures: publishes that raised (the message did not go out)
    :param last_failure: the text of the last such error
    :param published: messages published, per topic key of :data:`CYCLE_TOPICS`
    :param subscribed: the topic keys that had a subscriber at the last look
    :param decimation: every how many records are published
    """

    records: int
    skipped: int
    lost: int
    torn: int
    failures: int
    last_failure: str
    published: Mapping[str, int]
    subscribed: tuple[str, ...]
    decimation: int


class CyclePublisher:
    """
    The thread that publishes every cycle's topics from the state ring.

    :param ring: the state ring's name
    :param publishers: the node's publisher of each per-cycle topic, by key of
        :data:`CYCLE_TOPICS`
    :param serializer: the templates (joint names, frame of poses and wrenches)
    :param decimation: publish the records whose number is a multiple of this (>= 1)
    :param period_s: how long the thread sleeps between two looks at the ring, s (the
        ring must hold more than that: it holds seconds)
    :param running: returns False once the node's context is shut down (the thread ends)
    :raises StateRingError: the ring cannot be opened
    """

    def __init__(self, ring: str, publishers: Mapping[str, Publisher],
                 serializer: CycleSerializer, decimation: int = 1, *,
                 period_s: float = PUBLISH_PERIOD_S,
                 running: Callable[[], bool] = lambda: True) -> None:
        """Attach to the ring (from its next record on); :meth:`start` starts the thread."""
        if decimation < 1:
            raise ValueError(f'decimation {decimation} must be 1 or more')
        if not 0.0 < period_s <= COUNT_EVERY_S:
            raise ValueError(f'publish period {period_s} s is outside (0, {COUNT_EVERY_S}] s')
        self._period_s = period_s
        self._reader = RingReader(ring)
        self._topics: list[tuple[str, Publisher, Serializer]] = [
            (t.key, publishers[t.key], serializer.serializers[t.key]) for t in CYCLE_TOPICS]
        self._counts = [0] * len(self._topics)
        self._decimation = decimation
        self._running = running
        self._go = True
        self._skipped = 0
        self._failures = 0
        self._last_failure = ''
        self._subscribed: tuple[str, ...] = ()
        self._thread = threading.Thread(target=self._run, name='lwr4_cycle_publisher',
                                        daemon=True)

    def start(self) -> None:
        """Start publishing."""
        self._thread.start()

    def counts(self) -> PublishCounts:
        """Return the counters now (any thread)."""
        reader = self._reader
        return PublishCounts(
            records=reader.delivered, skipped=self._skipped, lost=reader.lost,
            torn=reader.torn, failures=self._failures, last_failure=self._last_failure,
            published={key: n for (key, _, _), n in zip(self._topics, self._counts)},
            subscribed=self._subscribed, decimation=self._decimation)

    def close(self) -> None:
        """Stop the thread (before the publishers are destroyed) and unmap; never raises."""
        self._go = False
        if self._thread.is_alive():
            self._thread.join(2.0)
        self._reader.close()

    def _active(self) -> list[tuple[int, Publisher, Serializer]]:
        """Return (index, publisher, serializer) of the topics that have a subscriber."""
        active = [(i, pub, serialize) for i, (_, pub, serialize) in enumerate(self._topics)
                  if pub.get_subscription_count()]
        self._subscribed = tuple(self._topics[i][0] for i, _, _ in active)
        return active

    def _run(self) -> None:
        reader, counts, decimation = self._reader, self._counts, self._decimation
        sleep, clock, period = time.sleep, time.monotonic, self._period_s
        next_count = 0.0
        active: list[tuple[int, Publisher, Serializer]] = []
        while self._go:
            now = clock()
            try:
                if now >= next_count - 0.5 * period:
                    active = self._active()
                    next_count = now + COUNT_EVERY_S
                if not active:
                    self._skipped += reader.skip()
                for record in reader.read() if active else ():
                    if decimation > 1 and record_number(record) % decimation:
                        continue
                    for i, pub, serialize in active:
                        try:
                            pub.publish(serialize(record))
                            counts[i] += 1
                        except (RCLError, InvalidHandle) as err:
                            self._fail(err)
            except (RCLError, InvalidHandle) as err:  # counting subscribers failed
                self._fail(err)
            if not self._running():
                return  # the node is shutting down: failures now are no news
            # Nobody subscribed: nothing to do until the next look at the counts.
            sleep(period if active else max(period, next_count - clock()))

    def _fail(self, err: Exception) -> None:
        if self._running():
            self._failures += 1
            self._last_failure = str(err)
