# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Waypoints: poses recorded on the pendant, listed, renamed, deleted, saved and loaded.

Each waypoint keeps the joints (rad, FRI order) and the TCP of the tool that was active,
KUKA X Y Z (mm) A B C (deg) in the base, so it replays either PTP (to the joints, the same
arm configuration) or LIN (a straight line to the pose). The YAML file holds degrees and
millimetres, for people to read and edit::

    waypoints:
    - name: P2
      joints_deg: [-25.0, 39.999999, 0.0, -54.999999, -5.0, 70.0, -10.0]
      pose_base: [-600.759091, 287.187131, 507.362694, 167.02614, -13.799994, 172.293762]
      tool: flange

No ROS, no UI.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Sequence

from lwr4_fri_bridge.errors import ConfigError
from lwr4_fri_bridge.robot_types import N_JOINTS
import yaml


@dataclass(frozen=True)
class Waypoint:
    """
    One recorded pose.

    :param name: shown in the list, unique within it
    :param joints: joint positions, FRI order, rad
    :param pose: TCP of ``tool`` in the base, KUKA X Y Z (mm) A B C (deg)
    :param tool: the tool that was active when it was recorded
    """

    name: str
    joints: tuple[float, ...]
    pose: tuple[float, ...]
    tool: str = 'flange'

    def line(self) -> str:
        """Return one line for the list: name, pose, tool."""
        x, y, z, a, b, c = self.pose
        return (f'{self.name:<8} X{x:+8.1f} Y{y:+8.1f} Z{z:+8.1f}  A{a:+7.1f} B{b:+7.1f} '
                f'C{c:+7.1f}  {self.tool}')


class Waypoints:
    """An ordered list of waypoints with unique names."""

    def __init__(self, points: Sequence[Waypoint] = ()) -> None:
        """Start with ``points``."""
        self.points: list[Waypoint] = list(points)

    def __len__(self) -> int:
        """Return how many there are."""
        return len(self.points)

    def record(self, joints: Sequence[float], pose: Sequence[float], tool: str) -> Waypoint:
        """Append a waypoint named ``P<n>`` (the first free n); return it."""
        names = {p.name for p in self.points}
        n = 1
        while f'P{n}' in names:
            n += 1
        point = Waypoint(f'P{n}', tuple(float(v) for v in joints),
                         tuple(float(v) for v in pose), tool)
        self.points.append(point)
        return point

    def rename(self, index: int, name: str) -> None:
        """
        Rename the waypoint at ``index``.

        :raises ValueError: an empty name or one another waypoint has
        """
        name = name.strip()
        if not name or any(c.isspace() for c in name):
            raise ValueError(f'a waypoint name is one word, got {name!r}')
        if any(p.name == name for i, p in enumerate(self.points) if i != index):
            raise ValueError(f'there is already a waypoint {name!r}')
        old = self.points[index]
        self.points[index] = Waypoint(name, old.joints, old.pose, old.tool)

    def delete(self, index: int) -> Waypoint:
        """Remove and return the waypoint at ``index``."""
        return self.points.pop(index)

    def save(self, path: str | Path) -> None:
        """Write the list to a YAML file (degrees, millimetres)."""
        data = {'waypoints': [
            {'name': p.name, 'joints_deg': [round(math.degrees(v), 6) for v in p.joints],
             'pose_base': [round(v, 6) for v in p.pose], 'tool': p.tool}
            for p in self.points]}
        Path(path).write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None),
                              encoding='utf-8')

    @classmethod
    def load(cls, path: str | Path) -> Waypoints:
        """
        Read a list written by :meth:`save` (or by hand).

        :raises ConfigError: the file cannot be read, or an entry is malformed (named)
        """
        try:
            data = yaml.safe_load(Path(path).read_text(encoding='utf-8')) or {}
        except (OSError, yaml.YAMLError) as err:
            raise ConfigError(f'waypoints file {path}: {" ".join(str(err).split())}') from None
        entries = data.get('waypoints') if isinstance(data, dict) else None
        if not isinstance(entries, list):
            raise ConfigError(f'waypoints file {path}: needs a list under "waypoints"')
        out = cls()
        for i, entry in enumerate(entries):
            where = f'waypoints file {path}, entry {i + 1}'
            try:
                joints = [math.radians(float(v)) for v in entry['joints_deg']]
                pose = [float(v) for v in entry['pose_base']]
                name, tool = str(entry['name']), str(entry.get('tool', 'flange'))
            except (KeyError, TypeError, ValueError) as err:
                raise ConfigError(f'{where}: needs name, joints_deg (7 numbers) and '
                                  f'pose_base (6 numbers): {err}') from None
            if len(joints) != N_JOINTS or len(pose) != 6:
                raise ConfigError(f'{where}: joints_deg needs {N_JOINTS} numbers and '
                                  f'pose_base 6, got {len(joints)} and {len(pose)}')
            if any(p.name == name for p in out.points):
                raise ConfigError(f'{where}: the name {name!r} is there twice')
            out.points.append(Waypoint(name, tuple(joints), tuple(pose), tool))
        return out
