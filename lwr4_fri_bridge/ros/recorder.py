# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
``lwr4_record``: a rosbag2 (MCAP) bag of every cycle, read from the node's state ring.

The per-cycle topics do not come over DDS: the recorder maps the node's shared-memory
state ring (:mod:`lwr4_fri_bridge.loop.ring`, name in the node's read-only parameter
``state_ring`` or given with ``--ring``), copies every record the loop wrote and
serializes each topic with the same templates the node publishes with
(:mod:`lwr4_fri_bridge.ros.cycle_topics`). The log time of those messages is the receipt
stamp of the measurement (their header stamp). Only the low-rate ``/diagnostics`` and
``~/motion_status`` come through ordinary (raw) subscriptions, logged at their arrival.

Records the recorder could not copy in time are counted, printed at the end and kept in
the bag's ``custom_data`` (``lwr4_fri_bridge.ring_lost``); a ring holds 4 s at 1 kHz, so
only a recorder stalled that long loses any. The bag is written with rosbags: standard
types, MCAP storage and the metadata version 8 that Jazzy's ``ros2 bag`` writes and reads.
:class:`RingRecording` is the recording itself, in a thread; the node's ``~/record``
service runs the same one (:mod:`lwr4_fri_bridge.ros.node_recording`), fed with the
node's own status messages. Usage::

    lwr4_record -o DIR [--duration-s S] [--ring NAME] [--node /lwr4_fri_bridge] [--compress]
"""

from __future__ import annotations

import argparse
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
import signal
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lwr4_fri_bridge.errors import StateRingError
from lwr4_fri_bridge.loop.ring import RingReader
from lwr4_fri_bridge.loop.ring_record import record_number
from lwr4_fri_bridge.ros.cycle_topics import CYCLE_TOPICS, CycleSerializer, STATUS_TOPICS
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import get_typestore, Stores

#: How often the recorder copies new records (the ring holds thousands).
POLL_S = 0.01
#: Parameter of the node holding its state ring's name.
RING_PARAMETER = 'state_ring'
DEFAULT_NODE = '/lwr4_fri_bridge'
#: Queue depths of the node's publishers (per-cycle topics: 100).
_DEPTH = {'diagnostics': 10, 'motion_status': 1}


def _qos(depth: int, latched: bool = False) -> Qos:
    """Return a rosbags QoS like the node publisher's (reliable; latched: transient local)."""
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE,
               QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
               zero, zero, QosLiveliness.AUTOMATIC, zero, False)


@dataclass
class RecordSummary:
    """What a recording holds and what it missed."""

    path: Path
    #: Messages per key of :data:`CYCLE_TOPICS` and :data:`STATUS_TOPICS`.
    messages: dict[str, int] = field(default_factory=dict)
    #: Ring records written into the bag; first and last record number.
    records: int = 0
    first_record: int = 0
    last_record: int = 0
    #: Ring records overwritten before the recorder copied them (of which torn in the copy).
    lost: int = 0
    torn: int = 0

    def text(self) -> str:
        """Return a one-paragraph report."""
        counts = ', '.join(f'{key} {count}' for key, count in self.messages.items())
        return (f'{self.path}: {self.records} cycles (records {self.first_record}..'
                f'{self.last_record}), {self.lost} lost ({self.torn} torn); messages: '
                f'{counts}')


class BagRecorder:
    """
    Writes ring records and raw status messages into a new rosbag2 bag (MCAP storage).

    Not thread-safe: one thread calls :meth:`write_records`, :meth:`write_status` and
    :meth:`close` (rclpy callbacks hand their messages over through a deque).

    :param path: the bag directory to create (must not exist)
    :param metadata: the ring's metadata (:func:`~lwr4_fri_bridge.ros.cycle_topics.ring_metadata`)
    :param compress: zstd-compress the MCAP chunks (less disk, more CPU)
    :raises WriterError: the directory exists or cannot be written
    """

    def __init__(self, path: Path | str, metadata: dict, *, compress: bool = False) -> None:
        """Create the bag and one connection per topic."""
        try:
            names, frame_id = metadata['joint_names'], metadata['frame_id']
            topics = metadata['topics']
        except KeyError as err:
            raise StateRingError(f'the state ring has no {err} in its metadata; it was not '
                                 'created by the lwr4_fri_bridge node') from err
        self._serializer = CycleSerializer(names, frame_id)
        self._writer = Writer(Path(path), version=8, storage_plugin=StoragePlugin.MCAP)
        if compress:
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        typestore = get_typestore(Stores.ROS2_JAZZY)
        self.summary = RecordSummary(Path(path))
        self._cycle = []
        for topic in CYCLE_TOPICS:
            conn = self._add(topics[topic.key], topic.msgtype, typestore,
                             _qos(_DEPTH.get(topic.key, 100)))
            self._cycle.append((conn, self._serializer.serializers[topic.key], topic.key))
        self._status = {t.key: self._add(topics[t.key], t.msgtype, typestore,
                                         _qos(_DEPTH[t.key], t.key == 'motion_status'))
                        for t in STATUS_TOPICS}
        self.summary.messages = {t.key: 0 for t in CYCLE_TOPICS + STATUS_TOPICS}

    def _add(self, topic: str, msgtype: str, typestore, qos: Qos):
        return self._writer.add_connection(topic, msgtype, typestore=typestore,
                                           offered_qos_profiles=[qos])

    def write_records(self, records: list[memoryview]) -> None:
        """Write every per-cycle topic of each record, logged at its receipt stamp."""
        if not records:
            return
        write, stamp_ns = self._writer.write, self._serializer.stamp_ns
        for record in records:
            stamp = stamp_ns(record)
            for conn, serialize, _ in self._cycle:
                write(conn, stamp, serialize(record))
        summary = self.summary
        if not summary.first_record:
            summary.first_record = record_number(records[0])
        summary.last_record = record_number(records[-1])
        summary.records += len(records)

    def write_status(self, key: str, stamp_ns: int, data: bytes) -> None:
        """Write one serialized ``/diagnostics`` or ``~/motion_status`` message."""
        self._writer.write(self._status[key], stamp_ns, data)
        self.summary.messages[key] += 1

    def close(self, reader: RingReader | None = None) -> RecordSummary:
        """Note the losses in the bag's custom data, finish the bag and return the summary."""
        summary = self.summary
        for _, _, key in self._cycle:
            summary.messages[key] = summary.records
        if reader is not None:
            summary.lost, summary.torn = reader.lost, reader.torn
        for key, value in (('ring_records', summary.records), ('ring_lost', summary.lost),
                           ('ring_torn', summary.torn),
                           ('first_record', summary.first_record),
                           ('last_record', summary.last_record)):
            self._writer.set_custom_data(f'lwr4_fri_bridge.{key}', str(value))
        self._writer.close()
        return summary


def ring_name_from_node(node: Node, remote: str, timeout_s: float) -> str:
    """
    Ask the bridge node for its state ring's name (its read-only parameter).

    :raises StateRingError: the node does not answer or has no such parameter
    """
    client = AsyncParameterClient(node, remote)
    if not client.wait_for_services(timeout_s):
        raise StateRingError(f'node {remote} does not answer (is it running, in this '
                             'ROS_DOMAIN_ID?); or give the ring with --ring')
    future = client.get_parameters([RING_PARAMETER])
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout_s)
    result = future.result()
    value = result.values[0].string_value if result and result.values else ''
    if not value:
        raise StateRingError(f'node {remote} has no parameter {RING_PARAMETER!r}; give the '
                             'ring with --ring')
    return value


class RingRecording:
    """
    A recording in a thread of its own: every record of a state ring into a new bag.

    Used by ``lwr4_record`` and by the node's ``~/record`` service. The thread copies the
    new records every :data:`POLL_S` and writes the status messages handed to
    :meth:`add_status`; :meth:`stop` finishes the bag. An error while writing (a full disk)
    ends the thread and is kept in :attr:`error`.

    :param path: the bag directory to create (must not exist)
    :param ring: the state ring's name
    :param compress: zstd-compress the MCAP chunks
    :raises StateRingError: no such ring, or not the node's (no metadata)
    :raises WriterError: the bag cannot be created
    """

    def __init__(self, path: Path | str, ring: str, *, compress: bool = False) -> None:
        """Attach to the ring (from its next record on), create the bag, start the thread."""
        self.path = Path(path)
        self._reader = RingReader(ring)
        try:
            self._bag = BagRecorder(self.path, self._reader.metadata, compress=compress)
        except BaseException:
            self._reader.close()
            raise
        #: The ring's metadata (topic names and the node's name).
        self.metadata: dict = self._reader.metadata
        #: Why the recording thread ended early ('' while it runs or after a clean stop).
        self.error = ''
        self._inbox: deque[tuple[str, int, bytes]] = deque()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='lwr4_record', daemon=True)
        self._thread.start()

    def add_status(self, key: str, stamp_ns: int, data: bytes) -> None:
        """Queue one serialized ``diagnostics`` or ``motion_status`` message (any thread)."""
        self._inbox.append((key, stamp_ns, data))

    @property
    def records(self) -> int:
        """Return the cycles written so far."""
        return self._bag.summary.records

    @property
    def lost(self) -> int:
        """Return the cycles lost so far (overwritten before the recorder copied them)."""
        return self._reader.lost

    def _write(self) -> None:
        self._bag.write_records(self._reader.read())
        inbox = self._inbox
        while inbox:
            self._bag.write_status(*inbox.popleft())

    def _run(self) -> None:
        try:
            while not self._stop.wait(POLL_S):
                self._write()
            self._write()
        except (OSError, WriterError) as err:
            self.error = f'writing {self.path} failed: {err}'

    def stop(self) -> RecordSummary:
        """
        Write what is left, finish the bag and return what it holds.

        :raises WriterError: the bag could not be finished
        """
        self._stop.set()
        self._thread.join()
        try:
            return self._bag.close(self._reader)
        finally:
            self._reader.close()


def _subscribe_status(node: Node, topics: dict, recording: RingRecording) -> None:
    """Raw subscriptions to /diagnostics and ~/motion_status, handed to the recording."""
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)
    for key, msgtype, qos in (('diagnostics', DiagnosticArray, 10),
                              ('motion_status', DiagnosticStatus, latched)):
        node.create_subscription(
            msgtype, topics[key],
            lambda data, key=key: recording.add_status(key, time.time_ns(), data), qos,
            raw=True)


def record(args: argparse.Namespace, node: Node, stop: threading.Event) -> RecordSummary:
    """Attach the ring, then write until ``stop`` is set or the duration has passed."""
    name = args.ring or ring_name_from_node(node, args.node, args.timeout_s)
    recording = RingRecording(args.output, name, compress=args.compress)
    _subscribe_status(node, recording.metadata['topics'], recording)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    threading.Thread(target=executor.spin, name='lwr4_record_ros', daemon=True).start()
    print(f'lwr4_record: recording ring {name} into {args.output}', flush=True)
    end = time.monotonic() + args.duration_s if args.duration_s else float('inf')
    try:
        # Sleep, not stop.wait(): the signal handler sets ``stop`` in this thread, and
        # must not find its lock held by a wait here.
        while not stop.is_set() and time.monotonic() < end:
            time.sleep(0.02)
    finally:
        executor.shutdown(timeout_sec=1.0)
        summary = recording.stop()
    if recording.error:
        raise WriterError(recording.error)
    return summary


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lwr4_record``; returns 0, or 2 when the recording cannot start."""
    parser = argparse.ArgumentParser(
        prog='lwr4_record', description='Record every FRI cycle of the lwr4_fri_bridge node '
        'into a rosbag2 bag (MCAP), from its shared-memory state ring.')
    parser.add_argument('-o', '--output', required=True, type=Path,
                        help='bag directory to create (must not exist)')
    parser.add_argument('--duration-s', type=float, default=0.0,
                        help='stop after this many seconds (default: at Ctrl-C / SIGTERM)')
    parser.add_argument('--ring', default='',
                        help="state ring name (default: the node's parameter state_ring)")
    parser.add_argument('--node', default=DEFAULT_NODE, help="the bridge node's full name")
    parser.add_argument('--timeout-s', type=float, default=5.0,
                        help="how long to wait for the node's parameter service, s")
    parser.add_argument('--compress', action='store_true',
                        help='zstd-compress the MCAP chunks')
    args = parser.parse_args(argv)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('lwr4_record')
    try:
        summary = record(args, node, stop)
    except (StateRingError, WriterError) as err:
        print(f'lwr4_record: {err}', file=sys.stderr)
        return 2
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(f'lwr4_record: {summary.text()}', flush=True)
    if summary.lost:
        print(f'lwr4_record: WARNING: {summary.lost} cycles were lost (the recorder fell more '
              'than a ring behind)', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
