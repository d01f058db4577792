# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Continuous teach by demonstration on the ROS side: capture the hand-guided joints, replay.

Services: ``~/teach/demonstration`` (``std_srvs/SetBool``) true starts capturing the
measured joints (forgetting the last demonstration), false stops; ``~/teach/replay_demonstration``
(``std_srvs/Trigger``) replays the captured demonstration with its recorded timing as the
goal ``teach/replay_demonstration`` on ``~/motion_status`` (first a rest-to-rest approach to
its first sample if the arm is elsewhere), in position or either impedance mode
(:func:`~lwr4_fri_bridge.loop.demonstration.demonstration_trajectory`). The whole trajectory
is checked before anything moves; a refusal's reason is the response's message and the
goal's reason.

While capturing, a thread of its own (not the executor) reads every record of the state
ring with a reader of its own (as ``~/record`` does), every :data:`READ_PERIOD_S`, and hands
the measured joints and the loop's time (cycle count times the FRI cycle, the KRC's clock)
to a :class:`~lwr4_fri_bridge.loop.demonstration.Demonstration`, which keeps at most one
sample per 10 ms, at most 10 minutes. Nothing is read when no demonstration is captured.
"""

from __future__ import annotations

import struct
import threading
import time

from lwr4_fri_bridge.errors import BridgeError
from lwr4_fri_bridge.loop.client import LoopClient
from lwr4_fri_bridge.loop.demonstration import (Demonstration, demonstration_trajectory,
                                                MAX_SAMPLES, SAMPLE_PERIOD_S)
from lwr4_fri_bridge.loop.modes import ControlMode, MODE_NUMBERS
from lwr4_fri_bridge.loop.ring import RingReader
from lwr4_fri_bridge.loop.ring_record import OFFSETS
from rclpy.node import Node
from std_srvs.srv import SetBool, Trigger

#: How often the capture thread reads the state ring, s (it holds seconds of records).
READ_PERIOD_S = 0.02
#: The name of the replay goal on ``~/motion_status``.
REPLAY_GOAL = 'teach/replay_demonstration'
_CYCLE = struct.Struct('<q')
_DT = struct.Struct('<d')
_Q = struct.Struct('<7d')
_HAND_GUIDING = MODE_NUMBERS[ControlMode.HAND_GUIDING]


class DemonstrationCapture:
    """
    The thread that feeds the measured joints of every ring record to a demonstration.

    :param ring: the state ring's name
    :param demonstration: where the samples go
    """

    def __init__(self, ring: str, demonstration: Demonstration) -> None:
        """Capture nothing yet."""
        self._ring = ring
        self._demo = demonstration
        self._thread: threading.Thread | None = None
        self._go = False
        self.lost = 0  # records the reader lost in the last capture

    def start(self) -> None:
        """
        Start a new demonstration and the thread (from the next record on).

        :raises StateRingError: the ring cannot be read
        """
        self.stop()
        reader = RingReader(self._ring)
        self._demo.start()
        self._go = True
        self._thread = threading.Thread(target=self._run, args=(reader,),
                                        name='lwr4_demonstration', daemon=True)
        self._thread.start()

    @property
    def running(self) -> bool:
        """Say whether a capture was started and not stopped (it may have filled up)."""
        return self._thread is not None

    def stop(self) -> int:
        """Stop the thread and the demonstration; return its sample count. Never raises."""
        self._go = False
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(2.0)
        return self._demo.stop()

    def _run(self, reader: RingReader) -> None:
        demo, add = self._demo, self._demo.add
        at_cycle, at_dt, at_q = OFFSETS['cycle'], OFFSETS['dt'], OFFSETS['q_msr']
        try:
            while self._go and demo.capturing:
                for record in reader.read():
                    cycle = _CYCLE.unpack_from(record, at_cycle)[0]
                    add(cycle * _DT.unpack_from(record, at_dt)[0], _Q.unpack_from(record, at_q))
                self.lost = reader.lost
                time.sleep(READ_PERIOD_S)
        finally:
            reader.close()


class DemonstrationPort:
    """
    The demonstration services of the node.

    :param node: the bridge node
    :param client: the control loop
    :param guarded: the node's ``_guarded`` (tracks the replay goal or refuses it)
    :param group: the callback group of the services
    :param ring: the state ring's name
    """

    def __init__(self, node: Node, client: LoopClient, guarded, group, ring: str) -> None:
        """Create the services."""
        self._client = client
        self._guarded = guarded
        self.demonstration = Demonstration()
        self._capture = DemonstrationCapture(ring, self.demonstration)
        node.create_service(SetBool, '~/teach/demonstration', self._toggle,
                            callback_group=group)
        node.create_service(Trigger, '~/teach/replay_demonstration', self._replay,
                            callback_group=group)

    def close(self) -> None:
        """Stop capturing; never raises."""
        self._capture.stop()

    def _toggle(self, request: SetBool.Request, response: SetBool.Response):
        demo = self.demonstration
        if request.data:
            if demo.capturing:
                response.success = False
                response.message = (f'a demonstration is being captured already '
                                    f'({demo.count} samples); stop it first')
                return response
            try:
                self._capture.start()
            except BridgeError as err:
                response.success, response.message = False, f'cannot capture: {err}'
                return response
            response.success = True
            response.message = (f'capturing the measured joints at up to '
                                f'{1.0 / SAMPLE_PERIOD_S:.0f} Hz (at most '
                                f'{MAX_SAMPLES * SAMPLE_PERIOD_S:.0f} s)')
            return response
        was_capturing = self._capture.running
        n = self._capture.stop()
        response.success = was_capturing or demo.full
        full = f'; full after {MAX_SAMPLES} samples' if demo.full else ''
        response.message = (f'demonstration: {n} samples, {demo.duration_s():.2f} s{full}'
                            if response.success else 'not capturing')
        return response

    def _replay(self, request: Trigger.Request, response: Trigger.Response):
        response.success = False
        snap = self._client.latest()
        demo = self.demonstration
        if demo.capturing:
            response.message = ('a demonstration is being captured; stop it first '
                                '(~/teach/demonstration false)')
        elif demo.count < 2:
            response.message = ('no demonstration captured (~/teach/demonstration true, '
                                'hand guide the arm, ~/teach/demonstration false)')
        elif snap is None:
            response.message = 'no measurement from the KRC yet'
        elif snap.control_mode == _HAND_GUIDING:
            response.message = ('refused in hand_guiding: set control_mode to position or an '
                                'impedance mode first')
        if response.message:
            return response
        reason: list[str] = []
        start = self._client.start_position()

        def action():
            try:
                times, positions = demo.samples()
                plan = demonstration_trajectory(times, positions, start,
                                                self._client.limits)
                handle = self._client.move_trajectory(plan.points, plan.velocities,
                                                      plan.accelerations)
            except (BridgeError, ValueError) as err:
                reason.append(str(err))
                raise
            reason.append(f'replaying {plan.samples} samples in {plan.duration_s:.2f} s '
                          f'({len(plan.points)} knots' + (
                              f', approach {plan.approach_s:.2f} s)' if plan.approach_s
                              else ')'))
            return handle
        handle = self._guarded(REPLAY_GOAL, time.time_ns(), action)
        response.success = handle is not None
        response.message = reason[-1] if reason else 'refused (see ~/motion_status)'
        return response
