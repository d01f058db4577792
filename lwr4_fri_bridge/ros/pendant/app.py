# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The pendant's terminal UI (textual): the live view, jog keys, goal entry, waypoints, teach.

Nothing moves without a held jog key or an explicit Go (Enter in the goal entry, a
waypoint replay); space and Esc stop everything. The App only reads keys and draws: the
ROS side is a :class:`~lwr4_fri_bridge.ros.pendant.client.PendantClient`, the jog's timing
a :class:`~lwr4_fri_bridge.ros.pendant.jogger.Jogger`, the text pure functions of
``view``. Service calls run in worker threads, never in the UI's.
"""

from __future__ import annotations

from dataclasses import replace
import threading
import time
from typing import Hashable

from lwr4_fri_bridge.robot_types import JOINT_NAMES_FRI, LWR4_LIMITS
from lwr4_fri_bridge.ros.move_cli import MoveError
from lwr4_fri_bridge.ros.pendant import goals, keys, view
from lwr4_fri_bridge.ros.pendant.arm_view import arm_views
from lwr4_fri_bridge.ros.pendant.client import MAX_ANGULAR_SPEED, PendantClient
from lwr4_fri_bridge.ros.pendant.jog_hold import JogHold, key_time, Press
from lwr4_fri_bridge.ros.pendant.jogger import Jogger
from lwr4_fri_bridge.ros.pendant.teach_panel import TeachActions, TeachPanel
from lwr4_fri_bridge.ros.pendant.waypoint_panel import WaypointPanel
from rich.text import Text
from textual import events
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import Input, Static

#: Twist index (vx vy vz wx wy wz) of each Cartesian axis X Y Z A B C (A about z, C about x).
TWIST_INDEX = (0, 1, 2, 5, 4, 3)
#: View refresh period, s.
REFRESH_S = 0.1


class PendantApp(TeachActions, App):
    """
    The teach pendant.

    :param client: the ROS client of the bridge node (its setup read)
    :param jog_fraction: jog speed as a fraction of the node's limits (times the override)
    :param hold: the key-hold rule of continuous jogs
    :param waypoint_file: the file ``s`` and ``o`` offer first
    """

    AUTO_FOCUS = None  # jog keys reach the pendant, never a hidden goal entry
    BINDINGS = [Binding('ctrl+c', 'quit', 'quit', priority=True),
                Binding('ctrl+q', 'quit', 'quit', priority=True)]
    CSS = """
    Screen { layout: vertical; }
    #top { height: 2; }
    #middle { height: 2fr; min-height: 9; }
    #joints { width: 41; }
    #right { width: 1fr; }
    #arm { height: 1fr; }
    #panel { height: 2; color: $accent; }
    #message { height: auto; max-height: 3; }
    #notice, #teach { height: 1; }
    #goal { display: none; border: none; height: 1; padding: 0 1; }
    #goal.open { display: block; }
    #waypoints { height: 1fr; min-height: 3; }
    #keys { height: 1; color: $text-muted; }
    """

    def __init__(self, client: PendantClient, jog_fraction: float = 0.1,
                 hold: JogHold | None = None,
                 waypoint_file: str = 'lwr4_waypoints.yaml') -> None:
        """Set up the jog; the widgets come in :meth:`compose`."""
        super().__init__()
        self.client = client
        self.jog_fraction = jog_fraction
        self.panel = 'joint'          # or 'cartesian'
        self.step_mode = False
        self.step_index = goals.STEP_SIZES.index(1.0)
        self.tool_frame = False       # Cartesian jog in the tool frame
        self.cartesian_goal = goals.CartesianGoal(values=(0.0,) * 6, frame='base')
        self.goal_kind = 'joint'      # what the entry holds: joint, cartesian, or ENTRY_KINDS
        self.waypoint_file = waypoint_file
        self.jogger = Jogger(self._send_jog, hold)
        self._step_hold = JogHold(first_hold_s=self.jogger.hold.first_hold_s, learn=False)
        self._step_target: tuple[int, list[float]] | None = None  # (stamp, joints)
        # The override asked for last (None: the node's); the lock sends the newest, one by one.
        self._override_wanted: float | None = None
        self._override_lock = threading.Lock()

    # -- layout ------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        """Build the screen: status, joints + pose/arm, panel, messages, goal entry, keys."""
        yield Static(id='top', markup=False)
        with Horizontal(id='middle'):
            yield Static(id='joints', markup=False)
            with Vertical(id='right'):
                yield Static(id='pose', markup=False)
                yield Static(id='arm', markup=False)
        yield Static(id='panel', markup=False)
        yield Static(id='message', markup=False)
        yield Static(id='notice', markup=False)
        yield TeachPanel(self, id='teach')
        yield Input(id='goal')
        yield WaypointPanel(self, id='waypoints')
        yield Static('space/Esc stop  j/c panel  t step  g goal  a waypoint  ctrl+c quit',
                     id='keys', markup=False)

    def on_mount(self) -> None:
        """Start refreshing the view."""
        self.refresh_view()
        self.set_interval(REFRESH_S, self.refresh_view)

    def on_unmount(self) -> None:
        """End the jog (one zero command) and its thread."""
        self.jogger.close()

    # -- the view ----------------------------------------------------------------------------
    def refresh_view(self) -> None:
        """Redraw everything from the client's latest data."""
        if not self.is_running or not self.screen.is_mounted:
            return
        live = self.client.live()
        top = (f'{view.link_line(live)}\n'
               f'{view.motion_line(live.status)}   {view.settings_line(live)}')
        self.query_one('#top', Static).update(top)
        self.query_one('#joints', Static).update('\n'.join(
            ['joints (deg)          limits'] + view.joint_lines(live.joints, LWR4_LIMITS.lower,
                                                                LWR4_LIMITS.upper, 14)))
        self.query_one('#pose', Static).update('\n'.join(
            view.pose_lines('base', live.tcp_base) + view.pose_lines('world', live.tcp_world)))
        arm = self.query_one('#arm', Static)
        if live.joints is not None and arm.size.height >= 3 and arm.size.width >= 20:
            arm.update(arm_views(live.joints, arm.size.width, arm.size.height))
        self.query_one('#panel', Static).update(self.panel_text())
        text, bad = view.outcome_line(live.status)
        self.query_one('#message', Static).update(
            Text(text, style='bold red' if bad else 'green'))

    def panel_text(self) -> str:
        """Return the two panel lines: what the jog keys do now, and the goal options."""
        step = goals.STEP_SIZES[self.step_index]
        if self.panel == 'joint':
            how = f'step {step:g} deg' if self.step_mode else 'continuous (hold the key)'
            first = f'JOINT jog {how}; speed {100 * self.jog_fraction:.0f} % x override'
        else:
            unit = f'step {step:g} mm/deg' if self.step_mode else 'continuous (hold the key)'
            frame = 'tool' if self.tool_frame else 'base'
            first = f'CARTESIAN jog in {frame}, {unit}; speed {100 * self.jog_fraction:.0f} %'
        g = self.cartesian_goal
        second = (f'goal: {self.panel} entry (g); Cartesian goals in {g.frame}, '
                  f'{"LIN" if g.linear else "PTP"}')
        return f'{first}\n{second}'

    def notice(self, text: str, bad: bool = False) -> None:
        """Show a line of the pendant's own (a refusal in red where the user looks)."""
        self.query_one('#notice', Static).update(Text(text, style='bold red' if bad else ''))

    def notice_from_thread(self, text: str, bad: bool = False) -> None:
        """:meth:`notice` from a worker thread."""
        self.call_from_thread(self.notice, text, bad)

    # -- keys --------------------------------------------------------------------------------
    def on_key(self, event: events.Key) -> None:
        """Jog keys and command keys; in the entry only Esc (stop) and Enter act."""
        entry = self.query_one('#goal', Input)
        if entry.has_class('open') and event.key not in ('escape', 'ctrl+c', 'ctrl+q'):
            if not entry.has_focus:  # typed before the focus moved: the entry's all the same
                if event.key == 'enter':
                    self.on_input_submitted(Input.Submitted(entry, entry.value))
                elif event.character and event.character.isprintable():
                    entry.insert_text_at_cursor(event.character)
                event.stop()
                event.prevent_default()
            return
        if self.key_event(event.key, event.character, event.time):
            event.stop()
            event.prevent_default()

    def key_event(self, key: str, character: str | None, stamp: float | None = None) -> bool:
        """Act on one key event (``stamp``: textual's, monotonic s); True if the pendant's."""
        table = keys.JOINT_KEYS if self.panel == 'joint' else keys.CARTESIAN_KEYS
        char = character if character and character.isprintable() else key
        if char in table and key not in ('space',):
            self.jog_key(*table[char], stamp)
            return True
        action = keys.command_for(key) or (keys.command_for(char) if char else None)
        if action is None:
            return False
        getattr(self, f'action_{action}')()
        return True

    def jog_key(self, axis: int, sign: int, stamp: float | None = None) -> None:
        """Act on a jog key event: continuous (held by auto-repeat) or one step."""
        command: Hashable = (self.panel, axis, sign, self.tool_frame)
        if not self.step_mode:
            self.jogger.key(command, stamp)
            return
        if self._step_hold.press(command, key_time(stamp, time.monotonic())) is not Press.NEW:
            return  # auto-repeat: one step per press
        step = sign * goals.STEP_SIZES[self.step_index]
        if self.panel == 'joint':
            self._joint_step(axis, step)
        else:
            self.run_worker(lambda: self._cartesian_step(axis, step), thread=True)

    def _send_jog(self, command: Hashable, moving: bool) -> None:
        panel, axis, sign, tool_frame = command
        if panel == 'joint':
            v = [0.0] * 7
            if moving:
                v[axis] = sign * self.jog_fraction * self.client.params['max_joint_velocity'][axis]
            self.client.jog_joint(v)
        else:
            t = [0.0] * 6
            if moving:
                top = (float(self.client.params['max_cartesian_speed']) if axis < 3
                       else MAX_ANGULAR_SPEED)
                t[TWIST_INDEX[axis]] = sign * self.jog_fraction * top
            self.client.jog_twist(t, tool_frame)

    def _joint_step(self, axis: int, step_deg: float) -> None:
        joints = self.client.joints()
        if joints is None:
            self.notice('no joint_states from the node yet', bad=True)
            return
        status = self.client.status()
        base = list(joints)
        if (self._step_target is not None
                and status.get('active_goal_stamp_ns') == str(self._step_target[0])):
            base = self._step_target[1]  # steps add up while the last one still runs
        target = goals.joint_step_target(base, axis, step_deg)
        stamp = self.client.move_joints(target)
        self._step_target = (stamp, target)
        self.notice(f'step {JOINT_NAMES_FRI[axis]} {step_deg:+g} deg')

    def _cartesian_step(self, axis: int, step: float) -> None:
        joints = self.client.joints()
        if joints is None:
            self.notice_from_thread('no joint_states from the node yet', bad=True)
            return
        target = goals.cartesian_step_target(self.client.tcp_base(joints), axis, step,
                                             self.tool_frame)
        self._send_pose(goals.CartesianGoal(target, 'base', linear=True),
                        f'step {keys.CARTESIAN_AXES[axis]} {step:+g}')

    # -- actions -----------------------------------------------------------------------------
    def action_stop(self) -> None:
        """Stop everything: end the jog, close the goal entry, ``~/stop``."""
        self.jogger.release()
        self.waypoints.cancel_replay()
        goal = self.query_one('#goal', Input)
        if goal.has_class('open'):
            goal.remove_class('open')
            self.set_focus(None)
        self.notice('stopping ...')
        self.client.stop_async(lambda text: self.notice_from_thread(text))

    def action_quit(self) -> None:
        """End the jog and leave (the caller stops what the pendant started)."""
        self.jogger.release()
        self.exit()

    def action_joint_panel(self) -> None:
        """Jog keys move joints."""
        self.jogger.release()
        self.panel = 'joint'

    def action_cartesian_panel(self) -> None:
        """Jog keys move the TCP."""
        self.jogger.release()
        self.panel = 'cartesian'

    def action_toggle_step(self) -> None:
        """Continuous jog <-> jog by step."""
        self.jogger.release()
        self.step_mode = not self.step_mode

    def action_step_down(self) -> None:
        """Smaller step."""
        self.step_index = max(0, self.step_index - 1)

    def action_step_up(self) -> None:
        """Larger step."""
        self.step_index = min(len(goals.STEP_SIZES) - 1, self.step_index + 1)

    def action_toggle_jog_frame(self) -> None:
        """Cartesian jog in base <-> tool frame."""
        self.jogger.release()
        self.tool_frame = not self.tool_frame

    def action_cycle_goal_frame(self) -> None:
        """Cartesian goal frame: world -> base -> tool."""
        frames = goals.GOAL_FRAMES
        nxt = frames[(frames.index(self.cartesian_goal.frame) + 1) % len(frames)]
        self.cartesian_goal = replace(self.cartesian_goal, frame=nxt)

    def action_toggle_motion(self) -> None:
        """Cartesian goals PTP <-> LIN."""
        self.cartesian_goal = replace(self.cartesian_goal, linear=not self.cartesian_goal.linear)

    def action_speed_down(self) -> None:
        """Speed override -10 %."""
        self._change_override(-0.1)

    def action_speed_up(self) -> None:
        """Speed override +10 %."""
        self._change_override(0.1)

    def _change_override(self, delta: float) -> None:
        """Step from the value asked for last until the node reports it, then from the node's."""
        reported = self.client.override()
        wanted = self._override_wanted
        if wanted is None or (reported is not None and abs(reported - wanted) < 1e-9):
            wanted = reported or 1.0
        self._override_wanted = min(1.0, max(0.01, round(wanted + delta, 2)))
        self.run_worker(self._send_override, thread=True)

    def _send_override(self) -> None:
        """Set the node's override to the newest value asked for (worker thread)."""
        with self._override_lock:
            value = self._override_wanted
            if value is not None and not self._set_parameter('speed_override', value):
                self._override_wanted = None

    def action_next_tool(self) -> None:
        """Make the next tool of the node's ``tool_names`` active."""
        self.jogger.release()
        names = list(self.client.params.get('tool_names') or ['flange'])
        tool = self.client.tool()
        nxt = names[(names.index(tool) + 1) % len(names)] if tool in names else names[0]
        self.run_worker(lambda: self._set_parameter('active_tool', nxt), thread=True)

    def _set_parameter(self, name: str, value) -> bool:
        try:
            self.client.set_parameter(name, value)
        except MoveError as err:
            self.notice_from_thread(str(err), bad=True)
            return False
        self.notice_from_thread(f'{name} = {value}')
        return True

    @property
    def waypoints(self) -> WaypointPanel:
        """Return the waypoint panel."""
        return self.query_one('#waypoints', WaypointPanel)

    def action_record_waypoint(self) -> None:
        """Record the current pose as a waypoint."""
        self.waypoints.record()

    def action_waypoint_up(self) -> None:
        """Select the waypoint above."""
        self.waypoints.move_cursor(-1)

    def action_waypoint_down(self) -> None:
        """Select the waypoint below."""
        self.waypoints.move_cursor(1)

    def action_delete_waypoint(self) -> None:
        """Delete the selected waypoint."""
        self.waypoints.delete()

    def action_replay(self) -> None:
        """Replay the waypoints, PTP or LIN (``m``)."""
        self.jogger.release()
        self.waypoints.replay(self.cartesian_goal.linear)

    def action_rename_waypoint(self) -> None:
        """Rename the selected waypoint: the entry holds its name."""
        name = self.waypoints.selected_name()
        if name is not None:
            self.open_entry('rename', name, 'new name of the waypoint, Enter = rename')

    def action_save_waypoints(self) -> None:
        """Save the waypoints: the entry holds the file."""
        self.open_entry('save', self.waypoint_file, 'YAML file to save to, Enter = save')

    def action_load_waypoints(self) -> None:
        """Load waypoints: the entry holds the file."""
        self.open_entry('load', self.waypoint_file, 'YAML file to load, Enter = load')

    def open_entry(self, kind: str, value: str, placeholder: str) -> None:
        """Open the entry for ``kind`` (a goal, a name, a file) with ``value`` in it."""
        self.jogger.release()
        entry = self.query_one('#goal', Input)
        self.goal_kind = kind
        entry.value, entry.placeholder = value, placeholder
        entry.add_class('open')
        entry.focus()

    def _entry_done(self, kind: str, text: str) -> bool:
        """Act on a submitted name or file; return False if ``kind`` is a goal."""
        if kind == 'rename':
            self.waypoints.rename(text)
        elif kind in ('save', 'load'):
            self.waypoint_file = text.strip()
            getattr(self.waypoints, kind)(self.waypoint_file)
        else:
            return False
        return True

    # -- goal entry --------------------------------------------------------------------------
    def action_goal_entry(self) -> None:
        """Open the goal entry filled with the current joints or pose; Enter is Go."""
        live = self.client.live()
        if self.panel == 'joint':
            self.open_entry('joint', goals.joint_entry_text(live.joints) if live.joints else '',
                            'A1 A2 E1 A3 A4 A5 A6 (deg) [speed%], Enter = Go, Esc = stop')
        else:
            frame = self.cartesian_goal.frame
            pose = {'world': live.tcp_world, 'base': live.tcp_base}.get(frame, (0.0,) * 6)
            self.open_entry('cartesian', goals.pose_entry_text(pose) if pose else '',
                            'X Y Z (mm) A B C (deg) [world|base|tool] [ptp|lin] [speed%], '
                            'Enter = Go')

    def on_input_submitted(self, event: Input.Submitted) -> None:
        """Go: send the goal in the entry."""
        if event.input.id != 'goal':
            return
        text = event.value
        try:
            if self._entry_done(self.goal_kind, text):
                pass
            elif self.goal_kind == 'joint':
                joints, speed = goals.parse_joint_goal(text)
                self.run_worker(lambda: self._send_joints(joints, speed), thread=True)
            else:
                goal = goals.parse_cartesian_goal(text, self.cartesian_goal)
                self.cartesian_goal = replace(goal, values=(0.0,) * 6)
                self.run_worker(lambda: self._send_pose(goal, 'goal'), thread=True)
        except goals.GoalEntryError as err:
            self.notice(f'not sent: {err}', bad=True)
            return
        event.input.remove_class('open')
        self.set_focus(None)

    def _send_joints(self, joints, speed: float | None) -> None:
        if speed is not None and not self._set_parameter('speed_override', speed / 100.0):
            return
        self.client.move_joints(joints)
        self.notice_from_thread('joint goal sent: ' + goals.joint_entry_text(joints))

    def _send_pose(self, goal: goals.CartesianGoal, what: str) -> bool:
        """Send a Cartesian goal (from a worker thread); return whether the node took it."""
        if goal.speed_percent is not None and not self._set_parameter(
                'speed_override', goal.speed_percent / 100.0):
            return False
        try:
            _, taken = self.client.move_pose(goal.values, goal.frame, goal.linear)
        except MoveError as err:
            self.notice_from_thread(f'{what} not sent: {err}', bad=True)
            return False
        kind = 'LIN' if goal.linear else 'PTP'
        if taken:
            self.notice_from_thread(f'{what} {kind} sent in {goal.frame}: '
                                    + goals.pose_entry_text(goal.values))
        else:
            self.notice_from_thread(f'{what} {kind} refused (reason below)', bad=True)
        return taken
