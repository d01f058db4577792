# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
A demonstration from a recorder bag: the measured joints of ``lwr4_record``'s bag, for replay.

:func:`read_joint_samples` reads one ``sensor_msgs/JointState`` topic of a rosbag2 bag
with rosbags (the ``record`` extra), by default the measured ``joint_states`` (the one
topic of that type whose name ends in ``/joint_states``), optionally a time window
relative to its first message. Sample times are the messages' header stamps (the receipt
stamps of the measurements); positions are in the message's order, which is the node's
``joint_names`` order (FRI order), and the names come back with them.
``lwr4_move replay-demonstration`` turns them into a trajectory with
:func:`~lwr4_fri_bridge.loop.demonstration.demonstration_trajectory` (10 Hz knots,
whatever the bag's rate) and sends it to the node's ``~/joint_trajectory``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from lwr4_fri_bridge.errors import BridgeError
from lwr4_fri_bridge.robot_types import N_JOINTS
import numpy as np

JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'


class BagError(BridgeError):
    """A bag cannot be read as a demonstration (the text says why)."""


@dataclass(frozen=True)
class JointSamples:
    """
    Timed joint samples of one topic.

    :param topic: the topic read
    :param names: the joint names of its messages
    :param times: header stamps, s since the first sample of the topic
    :param positions: joint positions, rad (n x 7, the messages' order)
    """

    topic: str
    names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray


def read_joint_samples(bag: str | Path, topic: str | None = None, start_s: float = 0.0,
                       end_s: float | None = None) -> JointSamples:
    """
    Return the samples of a JointState topic of a bag, in ``[start_s, end_s]``.

    :param bag: the bag's directory
    :param topic: the topic (None: the one JointState topic ending in ``/joint_states``)
    :param start_s: the window's start, s after the topic's first message
    :param end_s: the window's end, s after it (None: to the last message)
    :raises BagError: no bag, no such topic, messages without 7 positions, fewer than 2
        samples in the window, or stamps that do not increase
    """
    try:
        from rosbags.rosbag2 import Reader, ReaderError
        from rosbags.typesys import get_typestore, Stores
    except ImportError as err:
        raise BagError(f"reading a bag needs rosbags: pip install 'lwr4_fri_bridge[record]' "
                       f'({err})') from None
    typestore = get_typestore(Stores.ROS2_JAZZY)
    stamps, rows, names = [], [], None
    try:
        with Reader(Path(bag)) as reader:
            joint_topics = sorted(c.topic for c in reader.connections
                                  if c.msgtype == JOINT_STATE_TYPE)
            if topic is None:
                measured = [t for t in joint_topics if t.rsplit('/', 1)[-1] == 'joint_states']
                if len(measured) != 1:
                    raise BagError(f'{bag}: give --topic, one of the JointState topics '
                                   f'{joint_topics}')
                topic = measured[0]
            connections = [c for c in reader.connections
                           if c.topic == topic and c.msgtype == JOINT_STATE_TYPE]
            if not connections:
                raise BagError(f'{bag} has no JointState topic {topic!r}; its JointState '
                               f'topics: {joint_topics}')
            for conn, _, data in reader.messages(connections=connections):
                msg = typestore.deserialize_cdr(data, conn.msgtype)
                if len(msg.position) != N_JOINTS:
                    raise BagError(f'{topic}: a message has {len(msg.position)} positions, '
                                   f'not {N_JOINTS}')
                names = names or tuple(msg.name)
                stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
                rows.append(np.asarray(msg.position, dtype=float))
    except (ReaderError, OSError) as err:
        raise BagError(f'cannot read the bag {bag}: {err}') from None
    if not stamps:
        raise BagError(f'{topic} in {bag} holds no message')
    times = np.asarray(stamps) - stamps[0]
    positions = np.vstack(rows)
    end = times[-1] if end_s is None else end_s
    keep = (times >= start_s) & (times <= end)
    if int(keep.sum()) < 2:
        raise BagError(f'{topic} has {int(keep.sum())} samples between {start_s:g} s and '
                       f'{end:g} s (of {times[-1]:.3f} s); a replay needs at least 2')
    times, positions = times[keep], positions[keep]
    if np.any(np.diff(times) <= 0.0):
        k = int(np.argmax(np.diff(times) <= 0.0))
        raise BagError(f'{topic}: header stamps do not increase at sample {k + 1} '
                       f'({times[k + 1]:.6f} s after {times[k]:.6f} s)')
    return JointSamples(topic, names or (), times - times[0], positions)
