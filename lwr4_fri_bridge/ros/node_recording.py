# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's ``~/record`` service: one recording of the state ring at a time, in the node.

A recording is a :class:`~lwr4_fri_bridge.ros.recorder.RingRecording` (what ``lwr4_record``
runs): a thread with a reader of its own on the state ring writes every cycle's topics
into a new MCAP bag, ``<record_directory>/lwr4_<date>_<time>``; the node hands it its own
``/diagnostics`` and ``~/motion_status`` messages as it publishes them. rosbags is needed
only for this (the ``record`` extra: ``pip install 'lwr4_fri_bridge[record]'``), so it is
imported when a recording starts; without it ``~/record`` says so and the node runs on.

Not thread-safe: the node calls it from one callback group (the status timers and the
service) and from ``destroy_node`` once the executor has stopped.
"""

from __future__ import annotations

from pathlib import Path
import time

from lwr4_fri_bridge.errors import BridgeError
from lwr4_fri_bridge.ros.diagnostics import RecordingState
from rclpy.serialization import serialize_message

#: What to install when rosbags is missing.
RECORD_EXTRA = "pip install 'lwr4_fri_bridge[record]'"


def new_bag_path(directory: str | Path, now: float | None = None) -> Path:
    """Return ``directory/lwr4_YYYYmmdd_HHMMSS`` (local time), with ``_2``... if it exists."""
    stem = time.strftime('lwr4_%Y%m%d_%H%M%S', time.localtime(now))
    path = Path(directory) / stem
    k = 2
    while path.exists():
        path = Path(directory) / f'{stem}_{k}'
        k += 1
    return path


class NodeRecording:
    """
    At most one recording of the node's state ring, and what the last one wrote.

    :param ring: the state ring's name
    """

    def __init__(self, ring: str) -> None:
        """Start with no recording."""
        self._ring = ring
        self._recording = None
        self._last: RecordingState | None = None

    def start(self, directory: str) -> tuple[bool, str]:
        """
        Start recording into a new bag under ``directory``.

        :return: (success, the bag's path or why not)
        """
        if self._recording is not None:
            return False, f'already recording into {self._recording.path}'
        try:
            from lwr4_fri_bridge.ros.recorder import RingRecording
            from rosbags.rosbag2 import WriterError
        except ImportError as err:
            return False, f'recording needs rosbags: {RECORD_EXTRA} ({err})'
        path = new_bag_path(directory)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._recording = RingRecording(path, self._ring)
        except (OSError, BridgeError, WriterError) as err:
            return False, f'cannot record into {path}: {err}'
        return True, f'recording into {path}'

    def add_status(self, key: str, stamp_ns: int, msg: object) -> None:
        """Hand a ``diagnostics`` or ``motion_status`` message to the recording, if any."""
        if self._recording is not None:
            self._recording.add_status(key, stamp_ns, serialize_message(msg))

    def state(self) -> RecordingState | None:
        """Return the running recording's state, else the last one's (None: none yet)."""
        rec = self._recording
        if rec is None:
            return self._last
        return RecordingState(str(rec.path), rec.records, rec.lost, rec.error)

    def stop(self) -> tuple[bool, str]:
        """
        Finish the recording.

        :return: (success, what the bag holds and lost, or why it failed)
        """
        rec, self._recording = self._recording, None
        if rec is None:
            return False, 'not recording'
        from rosbags.rosbag2 import WriterError
        try:
            summary = rec.stop()
        except (OSError, WriterError) as err:
            error = rec.error or f'finishing {rec.path} failed: {err}'
            self._last = RecordingState(str(rec.path), rec.records, rec.lost, error, False)
            return False, error
        self._last = RecordingState(str(rec.path), summary.records, summary.lost, rec.error,
                                    False)
        if rec.error:
            return False, f'{rec.error}; {summary.text()}'
        return True, summary.text()
