# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Teach by demonstration on the ROS side: record, clear and replay waypoints.

Services (``std_srvs/Trigger``): ``~/teach/record`` records the measured joints as the next
waypoint (hand guide the arm there first, ``control_mode`` ``hand_guiding``);
``~/teach/clear`` forgets them; ``~/teach/replay`` replays them as a joint trajectory from
where the arm is (:func:`~lwr4_fri_bridge.loop.teach.timed_waypoints`), in the current mode
(position or either impedance mode; hand guiding refuses it). The replay is the goal
``teach/replay`` on ``~/motion_status``; the response says whether it was accepted.
A continuous demonstration has services of its own
(:class:`~lwr4_fri_bridge.ros.demonstration.DemonstrationPort`, created here).
"""

from __future__ import annotations

import math
import time
from typing import Callable

from lwr4_fri_bridge.loop.client import LoopClient
from lwr4_fri_bridge.loop.handles import MotionHandle
from lwr4_fri_bridge.loop.teach import TeachBook, timed_waypoints
from lwr4_fri_bridge.ros.demonstration import DemonstrationPort
from rclpy.node import Node
from std_srvs.srv import Trigger

Guarded = Callable[[str, int, Callable[[], MotionHandle]], MotionHandle | None]


class TeachPort:
    """
    The teach services of the node.

    :param node: the bridge node
    :param client: the control loop
    :param guarded: the node's ``_guarded`` (tracks the replay goal or refuses it)
    :param group: the callback group of the services
    :param ring: the state ring's name (a demonstration is captured from it)
    """

    def __init__(self, node: Node, client: LoopClient, guarded: Guarded, group,
                 ring: str) -> None:
        """Create the services."""
        self._client = client
        self._guarded = guarded
        self.book = TeachBook()
        for name, callback in (('~/teach/record', self._record), ('~/teach/clear', self._clear),
                               ('~/teach/replay', self._replay)):
            node.create_service(Trigger, name, callback, callback_group=group)
        self.demonstration = DemonstrationPort(node, client, guarded, group, ring)

    def close(self) -> None:
        """Stop capturing a demonstration; never raises."""
        self.demonstration.close()

    def _record(self, request: Trigger.Request, response: Trigger.Response):
        snap = self._client.latest()
        if snap is None:
            response.success, response.message = False, 'no measurement from the KRC yet'
            return response
        n = self.book.record(snap.q_msr)
        response.success = True
        response.message = f'waypoint {n}: ' + ' '.join(
            f'{math.degrees(v):.3f}' for v in snap.q_msr) + ' deg'
        return response

    def _clear(self, request: Trigger.Request, response: Trigger.Response):
        response.success = True
        response.message = f'{self.book.clear()} waypoints cleared'
        return response

    def _replay(self, request: Trigger.Request, response: Trigger.Response):
        points = self.book.waypoints
        snap = self._client.latest()
        if not points or snap is None:
            response.success = False
            response.message = ('no waypoints recorded (~/teach/record)' if not points
                                else 'no measurement from the KRC yet')
            return response
        timed = timed_waypoints(self._client.start_position(), points,
                                self._client.limits.velocity)
        handle = self._guarded('teach/replay', time.time_ns(),
                               lambda: self._client.move_trajectory(timed))
        response.success = handle is not None
        response.message = (f'replaying {len(points)} waypoints in {timed[-1][1]:.1f} s'
                            if handle is not None else 'refused (see ~/motion_status)')
        return response
