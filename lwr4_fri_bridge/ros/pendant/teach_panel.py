# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The pendant's teach line and keys: the control mode, the node's waypoints, a demonstration.

:class:`TeachPanel` is one line: the active ``control_mode`` (as ``~/motion_status``
reports it) and whether this pendant is capturing a demonstration. :class:`TeachActions`
holds the App's actions of the keys ``h`` (hand guiding on/off), ``z`` (next control
mode), ``k``, ``u``, ``l`` (the node's waypoints: ``~/teach/record``, ``replay``,
``clear``), ``d`` (start/stop a demonstration, ``~/teach/demonstration``) and ``y``
(``~/teach/replay_demonstration``). Service calls and parameter sets run in worker threads;
the node's answer is shown on the notice line, red when refused (a mode switch the node
refuses at once, e.g. while a goal runs); a switch that fails later shows on the last
goal's line (goal ``control_mode``).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from lwr4_fri_bridge.loop.modes import ControlMode
from lwr4_fri_bridge.ros.move_cli import MoveError
from textual.widgets import Static

if TYPE_CHECKING:
    from lwr4_fri_bridge.ros.pendant.app import PendantApp

#: The control modes in the order ``z`` steps through them.
MODES = tuple(mode.value for mode in ControlMode)
#: How often the line is redrawn, s.
REFRESH_S = 0.2


def next_mode(current: str | None) -> str:
    """Return the mode after ``current`` in :data:`MODES` (position after an unknown one)."""
    if current not in MODES:
        return MODES[0]
    return MODES[(MODES.index(current) + 1) % len(MODES)]


class TeachPanel(Static):
    """The line of the control mode and the demonstration."""

    def __init__(self, app: PendantApp, **kwargs) -> None:
        """Start with no demonstration."""
        super().__init__(markup=False, **kwargs)
        self.pendant = app
        #: When this pendant started the demonstration being captured (monotonic s).
        self.capturing_since: float | None = None

    def on_mount(self) -> None:
        """Draw now and then every :data:`REFRESH_S`."""
        self.show()
        self.set_interval(REFRESH_S, self.show)

    def show(self) -> None:
        """Draw the line."""
        self.update(self.line(self.pendant.client.status().get('control_mode')))

    def line(self, mode: str | None) -> str:
        """Return the line for the active ``mode``."""
        since = self.capturing_since
        demo = 'off' if since is None else f'CAPTURING {time.monotonic() - since:.0f} s'
        return f'mode {mode or "?"} (h,z)  demo {demo} (d,y)  node waypoints k,u,l'


class TeachActions:
    """The App's actions of the teach keys (a mixin of :class:`PendantApp`)."""

    @property
    def teach_panel(self: PendantApp) -> TeachPanel:
        """Return the teach line."""
        return self.query_one('#teach', TeachPanel)

    def action_hand_guiding(self: PendantApp) -> None:
        """Hand guiding on (``control_mode`` hand_guiding), or off again (position)."""
        current = self.client.status().get('control_mode')
        self._switch_mode('position' if current == 'hand_guiding' else 'hand_guiding')

    def action_next_mode(self: PendantApp) -> None:
        """Switch to the next control mode."""
        self._switch_mode(next_mode(self.client.status().get('control_mode')))

    def _switch_mode(self: PendantApp, mode: str) -> None:
        self.jogger.release()
        self.notice(f'switching to {mode} ...')
        self.run_worker(lambda: self._set_parameter('control_mode', mode), thread=True)

    def action_teach_record(self: PendantApp) -> None:
        """Record the measured joints as the node's next waypoint."""
        self._teach_call('record')

    def action_teach_replay(self: PendantApp) -> None:
        """Replay the node's waypoints."""
        self.jogger.release()
        self._teach_call('replay')

    def action_teach_clear(self: PendantApp) -> None:
        """Forget the node's waypoints."""
        self._teach_call('clear')

    def action_replay_demonstration(self: PendantApp) -> None:
        """Replay the demonstration."""
        self.jogger.release()
        self._teach_call('replay_demonstration')

    def action_demonstration(self: PendantApp) -> None:
        """Start capturing a demonstration, or stop the one this pendant started."""
        panel = self.teach_panel
        on = panel.capturing_since is None

        def run() -> None:
            ok = self._teach_call_now('demonstration', on)
            if on and (ok or 'already' in self._last_teach_text):
                self.call_from_thread(setattr, panel, 'capturing_since', time.monotonic())
            elif not on:
                self.call_from_thread(setattr, panel, 'capturing_since', None)
        self.run_worker(run, thread=True)

    def _teach_call(self: PendantApp, what: str) -> None:
        self.run_worker(lambda: self._teach_call_now(what), thread=True)

    def _teach_call_now(self: PendantApp, what: str, on: bool | None = None) -> bool:
        """Call a teach service (worker thread); show its answer; return its success."""
        try:
            ok, text = self.client.teach(what, on)
        except MoveError as err:
            ok, text = False, str(err)
        self._last_teach_text = text
        self.notice_from_thread(f'teach/{what}: {text}', bad=not ok)
        return ok
