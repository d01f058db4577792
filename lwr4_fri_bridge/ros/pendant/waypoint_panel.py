# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The pendant's waypoint list on screen, and the replay of it as a PTP or LIN sequence.

A replay sends one goal at a time and waits for ``~/motion_status`` to report it reached
before the next; a goal that fails or is refused ends the replay with its reason, and a
stop (space, Esc) ends it at once.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

from lwr4_fri_bridge.errors import ConfigError
from lwr4_fri_bridge.ros.goal_status import GoalState
from lwr4_fri_bridge.ros.move_cli import MoveError
from lwr4_fri_bridge.ros.pendant.waypoints import Waypoints
from textual.widgets import Static

if TYPE_CHECKING:
    from lwr4_fri_bridge.ros.pendant.app import PendantApp

#: How long one goal of a replay may take, s.
GOAL_TIMEOUT_S = 120.0


class WaypointPanel(Static):
    """The list with a cursor (up/down); record, rename, delete, save, load, replay."""

    def __init__(self, app: PendantApp, **kwargs) -> None:
        """Start with an empty list."""
        super().__init__(markup=False, **kwargs)
        self.pendant = app
        self.points = Waypoints()
        self.cursor = 0
        self._cancel = threading.Event()
        self.replaying = False

    def on_mount(self) -> None:
        """Draw the empty list."""
        self.show()

    def on_resize(self) -> None:
        """Redraw for the new height."""
        self.show()

    def show(self) -> None:
        """Draw the list, the cursor's line marked ``>``, scrolled to keep it in view."""
        if not self.points.points:
            self.update('waypoints: none (a records the current pose)')
            return
        rows = max(1, self.size.height - 1)
        first = min(max(0, self.cursor - rows + 1), max(0, len(self.points) - rows))
        lines = [f'waypoints ({len(self.points)}): up/down select, v replay, i rename, '
                 'x delete, s save, o load']
        for i, point in enumerate(self.points.points[first:first + rows], first):
            lines.append(('>' if i == self.cursor else ' ') + point.line())
        self.update('\n'.join(lines))

    def record(self) -> None:
        """Record the current joints and TCP (base) of the active tool."""
        live = self.pendant.client.live()
        if live.joints is None or live.tcp_base is None:
            self.pendant.notice('no joint_states from the node yet: nothing recorded', bad=True)
            return
        point = self.points.record(live.joints, live.tcp_base, live.tool)
        self.cursor = len(self.points) - 1
        self.pendant.notice(f'recorded {point.name}')
        self.show()

    def move_cursor(self, delta: int) -> None:
        """Select the waypoint ``delta`` rows away."""
        if self.points.points:
            self.cursor = min(len(self.points) - 1, max(0, self.cursor + delta))
            self.show()

    def selected_name(self) -> str | None:
        """Return the selected waypoint's name, None if the list is empty."""
        return self.points.points[self.cursor].name if self.points.points else None

    def rename(self, name: str) -> None:
        """Rename the selected waypoint."""
        try:
            self.points.rename(self.cursor, name)
        except (ValueError, IndexError) as err:
            self.pendant.notice(f'not renamed: {err}', bad=True)
        self.show()

    def delete(self) -> None:
        """Delete the selected waypoint."""
        if self.points.points:
            point = self.points.delete(self.cursor)
            self.cursor = max(0, min(self.cursor, len(self.points) - 1))
            self.pendant.notice(f'deleted {point.name}')
            self.show()

    def save(self, path: str) -> None:
        """Write the list to a YAML file."""
        try:
            self.points.save(path)
        except OSError as err:
            self.pendant.notice(f'not saved: {err}', bad=True)
            return
        self.pendant.notice(f'saved {len(self.points)} waypoints to {path}')

    def load(self, path: str) -> None:
        """Replace the list with a YAML file's."""
        try:
            self.points = Waypoints.load(path)
        except ConfigError as err:
            self.pendant.notice(str(err), bad=True)
            return
        self.cursor = 0
        self.pendant.notice(f'loaded {len(self.points)} waypoints from {path}')
        self.show()

    def cancel_replay(self) -> None:
        """End a running replay (the stop itself is the caller's)."""
        self._cancel.set()

    def replay(self, linear: bool) -> None:
        """Replay the whole list in order, PTP (to the joints) or LIN (to the poses)."""
        if self.replaying or not self.points.points:
            return
        self._cancel.clear()
        self.replaying = True
        points = list(self.points.points)
        self.pendant.run_worker(lambda: self._replay(points, linear), thread=True)

    def _replay(self, points, linear: bool) -> None:
        say = self.pendant.notice_from_thread
        client = self.pendant.client
        kind = 'LIN' if linear else 'PTP'
        try:
            for i, point in enumerate(points, 1):
                if self._cancel.is_set():
                    say('replay stopped')
                    return
                if linear and point.tool != client.tool():
                    say(f'replay {kind} stopped at {point.name}: recorded with tool '
                        f'{point.tool}, the active tool is {client.tool()}', bad=True)
                    return
                say(f'replay {kind} {i}/{len(points)}: {point.name}')
                if linear:
                    stamp, _ = client.move_pose(point.pose, 'base', True)
                else:
                    stamp = client.move_joints(point.joints)
                report = client.wait_goal(stamp, GOAL_TIMEOUT_S, self._cancel.is_set)
                if report is None:
                    say('replay stopped' if self._cancel.is_set() else
                        f'replay {kind}: {point.name} did not end in time', bad=True)
                    return
                if report.state is not GoalState.SUCCEEDED:
                    say(f'replay {kind} stopped at {point.name}: {report.summary()}', bad=True)
                    return
            say(f'replay {kind} done: {len(points)} waypoints reached')
        except MoveError as err:
            say(f'replay {kind} stopped: {err}', bad=True)
        finally:
            self.replaying = False
