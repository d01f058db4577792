# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The pendant's key map: which key jogs what, and the command keys.

Jog keys are the thesis's (1/2 A1, 3/4 A2, e/r E1, 5/6 A3, 7/8 A4, 9/0 A5, q/w A6); in the
Cartesian panel the same keys jog X, Y, Z, A, B, C (e/r unused). The first key of each
pair moves in the minus direction. Keys are textual key names (``space``, ``escape``, ...)
or the printed character.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Joint jog keys: key -> (joint index in FRI order, direction).
JOINT_KEYS: dict[str, tuple[int, int]] = {
    '1': (0, -1), '2': (0, 1),     # A1
    '3': (1, -1), '4': (1, 1),     # A2
    'e': (2, -1), 'r': (2, 1),     # E1
    '5': (3, -1), '6': (3, 1),     # A3
    '7': (4, -1), '8': (4, 1),     # A4
    '9': (5, -1), '0': (5, 1),     # A5
    'q': (6, -1), 'w': (6, 1),     # A6
}
#: Cartesian axes in twist order: x, y, z (linear), then A, B, C as KUKA names them.
CARTESIAN_AXES = ('X', 'Y', 'Z', 'A', 'B', 'C')
#: Cartesian jog keys: key -> (axis index into CARTESIAN_AXES, direction).
CARTESIAN_KEYS: dict[str, tuple[int, int]] = {
    '1': (0, -1), '2': (0, 1),     # X
    '3': (1, -1), '4': (1, 1),     # Y
    '5': (2, -1), '6': (2, 1),     # Z
    '7': (3, -1), '8': (3, 1),     # A (about z)
    '9': (4, -1), '0': (4, 1),     # B (about y)
    'q': (5, -1), 'w': (5, 1),     # C (about x)
}


@dataclass(frozen=True)
class Command:
    """A command key: its key, the action's name and what it does, for the key map."""

    key: str
    action: str
    text: str


#: Command keys (anywhere but in the goal entry, where only Esc and Enter act).
COMMANDS = (
    Command('space', 'stop', 'stop everything (~/stop)'),
    Command('escape', 'stop', 'stop everything (~/stop); in the goal entry also close it'),
    Command('j', 'joint_panel', 'joint panel: jog keys move joints'),
    Command('c', 'cartesian_panel', 'Cartesian panel: jog keys move X Y Z A B C'),
    Command('t', 'toggle_step', 'continuous jog <-> jog by step'),
    Command('[', 'step_down', 'smaller step (deg or mm)'),
    Command(']', 'step_up', 'larger step (deg or mm)'),
    Command('b', 'toggle_jog_frame', 'Cartesian jog in base <-> tool frame'),
    Command('g', 'goal_entry', 'goal entry, filled with the current values; Enter = Go'),
    Command('p', 'goal_entry', 'the same (the thesis: p sends all)'),
    Command('f', 'cycle_goal_frame', 'Cartesian goal frame: world -> base -> tool'),
    Command('m', 'toggle_motion', 'Cartesian goal PTP <-> LIN'),
    Command('-', 'speed_down', 'speed override -10 % (node parameter speed_override)'),
    Command('+', 'speed_up', 'speed override +10 %'),
    Command('n', 'next_tool', 'next tool (node parameter active_tool)'),
    Command('a', 'record_waypoint', 'record the current pose as a waypoint'),
    Command('up', 'waypoint_up', 'select the waypoint above'),
    Command('down', 'waypoint_down', 'select the waypoint below'),
    Command('i', 'rename_waypoint', 'rename the selected waypoint (in the entry)'),
    Command('x', 'delete_waypoint', 'delete the selected waypoint'),
    Command('v', 'replay', 'replay all waypoints in order, PTP or LIN as m chose'),
    Command('s', 'save_waypoints', 'save the waypoints to a YAML file (path in the entry)'),
    Command('o', 'load_waypoints', 'load waypoints from a YAML file (path in the entry)'),
    Command('h', 'hand_guiding', 'hand guiding on <-> off (control_mode hand_guiding, '
            'position)'),
    Command('z', 'next_mode', 'next control_mode: position, joint_impedance, '
            'cartesian_impedance, hand_guiding'),
    Command('k', 'teach_record', "record the measured joints as the node's waypoint "
            '(~/teach/record)'),
    Command('u', 'teach_replay', "replay the node's waypoints (~/teach/replay)"),
    Command('l', 'teach_clear', "forget the node's waypoints (~/teach/clear)"),
    Command('d', 'demonstration', 'start <-> stop a continuous demonstration '
            '(~/teach/demonstration)'),
    Command('y', 'replay_demonstration', 'replay the demonstration '
            '(~/teach/replay_demonstration)'),
    Command('ctrl+c', 'quit', 'stop what the pendant started and quit (also ctrl+q)'),
)
#: Textual's names of keys whose character is punctuation, for the command keys above.
KEY_ALIASES = {'left_square_bracket': '[', 'right_square_bracket': ']', 'minus': '-',
               'plus': '+', 'equals_sign': '+', 'ctrl+q': 'ctrl+c'}


def command_for(key: str) -> str | None:
    """Return the action of a command key (textual's key name or its character), or None."""
    key = KEY_ALIASES.get(key, key)
    for command in COMMANDS:
        if command.key == key:
            return command.action
    return None


def key_map_text() -> str:
    """Return the key map as lines of text (``--keys``, the README)."""
    lines = ['jog (joint panel): 1/2 A1  3/4 A2  e/r E1  5/6 A3  7/8 A4  9/0 A5  q/w A6',
             'jog (Cartesian):   1/2 X   3/4 Y   5/6 Z   7/8 A   9/0 B   q/w C',
             '                   first key of a pair: minus; hold for continuous jog']
    lines += [f'{c.key:<8} {c.text}' for c in COMMANDS]
    return '\n'.join(lines)
