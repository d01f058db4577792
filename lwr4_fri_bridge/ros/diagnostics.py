# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's status messages, as pure functions of a :class:`Snapshot`, the goals, the counts.

:func:`link_status` is the ``<node>: FRI link`` entry of ``/diagnostics``,
:func:`publishing_status` its ``<node>: publishing`` entry (what the per-cycle publisher
and a recording did, and what they lost), :func:`motion_status` the ``~/motion_status``
message (see ``msg_docs/ros_interface.md`` for every key). ``<node>`` is the node's name
with its namespace (``left/lwr4_fri_bridge``), so that two arms side by side are told
apart on the one ``/diagnostics`` topic.

The loop sends a snapshot for each measurement and none while the KRC is silent, so a
snapshot older than :data:`STALE_AFTER_S` means the link is lost: both messages then say
what the loop does then (waiting, idle), not what it did at the last measurement. Nothing
here spins, publishes or reads a clock (the caller passes ``now_ns``): the same inputs give
equal messages, which is how the node sees that the motion status has not changed.
"""

from __future__ import annotations

from typing import NamedTuple

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from lwr4_fri_bridge.loop.messages import LoopState, MotionKind, Snapshot
from lwr4_fri_bridge.robot_types import enum_name, FriQuality, FriState
from lwr4_fri_bridge.ros.compliance import mode_values
from lwr4_fri_bridge.ros.cycle_publisher import PublishCounts
from lwr4_fri_bridge.ros.goal_status import GoalReport

HARDWARE_ID = 'lwr4'
#: The node's name in the default namespace; each status is named ``<node>: <what>``.
DEFAULT_NODE = 'lwr4_fri_bridge'
#: A snapshot older than this means the KRC has gone silent, s. The loop's own link timeout
#: is shorter; this allows for the node lagging the loop in a scheduling stall, so that
#: the status does not flap on a busy machine.
STALE_AFTER_S = 1.0


def link_status(snap: Snapshot | None, *, now_ns: int,
                node: str = DEFAULT_NODE) -> DiagnosticStatus:
    """
    Return the FRI link's diagnostic status for the latest snapshot (None: none yet).

    ERROR without measurements (none yet, or none for :data:`STALE_AFTER_S`) or with a
    drive error, WARN after a KRC fallback or with quality below OK, else OK; the values
    are the link's counters and statistics at the last measurement.

    :param now_ns: wall-clock time now, ns since the epoch (the clock of ``stamp_ns``)
    :param node: the node's name with its namespace, no leading slash
    """
    status = DiagnosticStatus(name=f'{node}: FRI link', hardware_id=HARDWARE_ID)
    if snap is None:
        status.level = DiagnosticStatus.ERROR
        status.message = 'no measurement from the KRC yet'
        return status
    silent_s = _silent_s(snap, now_ns)
    if silent_s:
        snap = snap._replace(state=LoopState.WAITING, motion=MotionKind.IDLE)
        status.level = DiagnosticStatus.ERROR
        status.message = f'waiting: no measurement for {silent_s:.1f} s'
    else:
        status.level, status.message = _link_level(snap)
    status.values = [KeyValue(key=k, value=str(v)) for k, v in _link_values(snap)]
    return status


class RecordingState(NamedTuple):
    """A recording of the node's (``~/record``): its bag, cycles written and lost, error."""

    path: str
    records: int
    lost: int
    error: str = ''
    running: bool = True


def publishing_status(counts: PublishCounts, recording: RecordingState | None = None, *,
                      node: str = DEFAULT_NODE) -> DiagnosticStatus:
    """
    Return the ``<node>: publishing`` diagnostic status: every loss counted, none hidden.

    WARN once any cycle was lost between the loop and the publisher, a publish failed, or
    the recording lost cycles or ended with an error; else OK.

    :param counts: the per-cycle publisher's counters
    :param recording: the running or last recording of ``~/record`` (None: none yet)
    :param node: the node's name with its namespace, no leading slash
    """
    status = DiagnosticStatus(name=f'{node}: publishing', hardware_id=HARDWARE_ID)
    problems = []
    if counts.lost:
        problems.append(f'{counts.lost} cycles lost between the loop and the publisher')
    if counts.failures:
        problems.append(f'{counts.failures} publishes failed ({counts.last_failure})')
    if recording is not None and (recording.lost or recording.error):
        problems.append(f'recording {recording.path}: {recording.lost} cycles lost'
                        + (f', {recording.error}' if recording.error else ''))
    if problems:
        status.level, status.message = DiagnosticStatus.WARN, '; '.join(problems)
    elif counts.subscribed:
        status.level = DiagnosticStatus.OK
        status.message = f'every cycle published on {len(counts.subscribed)} topics'
    else:
        status.level, status.message = DiagnosticStatus.OK, 'no subscriber: nothing published'
    values = [('cycles read', counts.records), ('cycles with no subscriber', counts.skipped),
              ('cycles lost in the hand-off', counts.lost), ('of which torn', counts.torn),
              ('publish failures', counts.failures),
              ('last publish failure', counts.last_failure),
              ('decimation', counts.decimation),
              ('subscribed topics', ' '.join(counts.subscribed))]
    values += [(f'published {key}', n) for key, n in counts.published.items()]
    if recording is not None:
        values += [('recording', recording.path if recording.running else ''),
                   ('last recording', recording.path), ('recorded cycles', recording.records),
                   ('recording lost cycles', recording.lost),
                   ('recording error', recording.error)]
    status.values = [KeyValue(key=k, value=str(v)) for k, v in values]
    return status


def motion_status(snap: Snapshot | None, active: GoalReport | None,
                  last: GoalReport | None, *, now_ns: int,
                  node: str = DEFAULT_NODE) -> DiagnosticStatus:
    """
    Return the ``~/motion_status`` message: what the arm does and how the last goal ended.

    :param snap: the latest snapshot, None before the first measurement
    :param active: the newest goal in flight, None if none
    :param last: the newest goal that ended, None if none has
    :param now_ns: wall-clock time now, ns since the epoch (the clock of ``stamp_ns``)
    :param node: the node's name with its namespace, no leading slash
    """
    state = seen_state(snap, now_ns)
    motion = MotionKind.IDLE if state is LoopState.WAITING else snap.motion
    msg = DiagnosticStatus(name=f'{node}: motion', hardware_id=HARDWARE_ID)
    failed = last is not None and last.state.failed
    msg.level = DiagnosticStatus.WARN if failed else DiagnosticStatus.OK
    doing = motion.name.lower()
    if active is not None and active.reason and active.reason != doing:
        doing += f' ({active.reason})'  # e.g. why a jog held at a limit does not move
    msg.message = (f'{state.name.lower()}, {doing}; last goal: '
                   + (last.summary() if last else 'none'))
    values = {'state': state.name, 'motion': motion.name,
              'active_goal': active.what if active else '',
              'active_goal_stamp_ns': str(active.stamp_ns) if active else '0',
              'active_reason': active.reason if active else '',
              **GoalReport.last_values(last),
              'fault': snap.fault if snap else '', **mode_values(snap)}
    msg.values = [KeyValue(key=k, value=v) for k, v in values.items()]
    return msg


def seen_state(snap: Snapshot | None, now_ns: int) -> LoopState:
    """Return the loop's state as the node sees it: WAITING before or while the KRC is silent."""
    if snap is None or _silent_s(snap, now_ns):
        return LoopState.WAITING
    return snap.state


def _silent_s(snap: Snapshot, now_ns: int) -> float:
    """Return how long the KRC has been silent if longer than STALE_AFTER_S, else 0.0, s."""
    age_s = (now_ns - snap.stamp_ns) * 1e-9
    return age_s if age_s > STALE_AFTER_S else 0.0


def _link_level(snap: Snapshot) -> tuple[bytes, str]:
    quality = enum_name(FriQuality, snap.quality)
    state = snap.state.name.lower()
    if snap.drive_error:
        return (DiagnosticStatus.ERROR,
                f'{state}, quality {quality}, drive error 0x{snap.drive_error:02x}')
    if snap.state is LoopState.WAITING:
        return DiagnosticStatus.ERROR, f'{state}: no measurements'
    if snap.state is LoopState.FAULTED or snap.quality < FriQuality.OK:
        return DiagnosticStatus.WARN, f'{state}, quality {quality}' + (
            f': {snap.fault}' if snap.fault else '')
    return DiagnosticStatus.OK, f'{state}, quality {quality}'


def _link_values(snap: Snapshot) -> list[tuple[str, object]]:
    return [
        ('loop state', snap.state.name), ('FRI state', enum_name(FriState, snap.fri_state)),
        ('quality', snap.quality), ('KRL phase', snap.krl_phase),
        ('KRL fallback reason', snap.krl_reason),
        ('KRC answer rate', f'{snap.answer_rate:.4f}'),
        ('KRC latency [ms]', f'{snap.latency * 1e3:.3f}'),
        ('KRC jitter [ms]', f'{snap.jitter * 1e3:.3f}'),
        ('KRC miss rate', f'{snap.miss_rate:.4f}'), ('KRC miss counter', snap.miss_counter),
        ('receive period [ms]', f'{snap.rx_period_s * 1e3:.3f}'),
        ('answer time [us]', f'{snap.answer_time_s * 1e6:.1f}'),
        ('cycle [ms]', f'{snap.dt * 1e3:.1f}'),
        ('lost measurements', snap.lost), ('duplicated', snap.duplicates),
        ('out of order', snap.stale), ('rejected datagrams', snap.rejected),
        ('foreign datagrams', snap.foreign), ('link timeouts', snap.timeouts),
        ('guard trips', snap.guard_trips), ('last guard rule', snap.guard_rule),
        ('drive power', f'0x{snap.power:02x}'), ('drive errors', f'0x{snap.drive_error:02x}'),
        ('drive warnings', f'0x{snap.drive_warning:02x}'),
        ('speed override', f'{snap.override:.2f}'), ('tool', snap.tool),
        ('fault', snap.fault), *mode_values(snap).items(),
    ]
