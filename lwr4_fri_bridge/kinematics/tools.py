# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Named tool frames and the world offset of the robot base, from configuration.

The configuration is the ROS 2 parameters file ``config/lwr4_fri_bridge.yaml`` (other
parameters in it are ignored here)::

    /**:
      ros__parameters:
        base_frame: lwr_base_link
        world_offset: [x, y, z, a, b, c]   # pose of the robot base in the world frame
        active_tool: flange
        tool_names: [flange, tool1, tool2]
        tools:
          tool1: [x, y, z, a, b, c]        # pose of the tool centre point in the flange frame
          tool2: [x, y, z, a, b, c]

Units are SI: metres and radians, KUKA angle order (``R = Rz(a) Ry(b) Rx(c)``). ``flange`` is
the bare flange (identity) and needs no entry. Write every number with a decimal point: ROS 2
refuses arrays that mix integers and floats, so the YAML loader refuses them too.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import math
from pathlib import Path
from types import MappingProxyType
from typing import Any

from lwr4_fri_bridge.errors import ConfigError
from lwr4_fri_bridge.kinematics.pose import matrix_from_xyzabc
from lwr4_fri_bridge.robot_types import FloatArray
import numpy as np
import yaml

#: Name of the bare flange (identity tool).
FLANGE = 'flange'
#: Default TF frame of the robot base.
DEFAULT_BASE_FRAME = 'lwr_base_link'

XyzAbc = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class ToolConfig:
    """
    Tool frames and world offset (metres, radians).

    :param base_frame: TF frame name of the robot base
    :param world_offset: pose of the robot base in the world frame, (x, y, z, a, b, c)
    :param tools: tool name -> pose of the tool centre point in the flange frame
    :param active_tool: name of the tool in use (``flange`` or a key of ``tools``)
    """

    base_frame: str = DEFAULT_BASE_FRAME
    world_offset: XyzAbc = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    tools: Mapping[str, XyzAbc] = field(default_factory=dict)
    active_tool: str = FLANGE

    def __post_init__(self) -> None:
        """Freeze the tool table and check names and values."""
        object.__setattr__(self, 'tools', MappingProxyType(dict(self.tools)))
        if not isinstance(self.base_frame, str) or not self.base_frame:
            raise ConfigError(f'base_frame must be a non-empty string, got {self.base_frame!r}')
        object.__setattr__(self, 'world_offset', _xyzabc(self.world_offset, 'world_offset'))
        for name, values in self.tools.items():
            if name == FLANGE:
                raise ConfigError(f"tools: '{FLANGE}' is the bare flange and takes no entry")
            _xyzabc(values, f'tools.{name}')
        if self.active_tool not in self.tool_names:
            raise ConfigError(f'active_tool {self.active_tool!r} is not one of '
                              f'{list(self.tool_names)}')

    @property
    def tool_names(self) -> tuple[str, ...]:
        """Return every selectable tool name, the flange first."""
        return (FLANGE,) + tuple(self.tools)

    def tool_transform(self, name: str | None = None) -> FloatArray:
        """
        Return the 4x4 transform flange -> tool centre point (identity for the flange).

        :param name: tool name; None for the active tool
        :raises ConfigError: if there is no tool of that name
        """
        name = self.active_tool if name is None else name
        if name == FLANGE:
            return np.eye(4)
        if name not in self.tools:
            raise ConfigError(f'no tool named {name!r}; known tools: {list(self.tool_names)}')
        return matrix_from_xyzabc(self.tools[name])

    def world_from_base(self) -> FloatArray:
        """Return the 4x4 pose of the robot base in the world frame."""
        return matrix_from_xyzabc(self.world_offset)

    def to_world(self, pose_in_base: FloatArray) -> FloatArray:
        """Return a 4x4 pose given in the base frame in world coordinates."""
        return self.world_from_base() @ np.asarray(pose_in_base, dtype=np.float64)

    def to_base(self, pose_in_world: FloatArray) -> FloatArray:
        """Return a 4x4 pose given in the world frame in base coordinates."""
        world_base = self.world_from_base()
        base_world = np.eye(4)
        base_world[:3, :3] = world_base[:3, :3].T
        base_world[:3, 3] = -world_base[:3, :3].T @ world_base[:3, 3]
        return base_world @ np.asarray(pose_in_world, dtype=np.float64)


def _xyzabc(values: Any, name: str, *, floats_only: bool = False) -> XyzAbc:
    """Return six finite numbers, or raise ConfigError naming the parameter."""
    if not isinstance(values, (list, tuple)) or len(values) != 6:
        raise ConfigError(f'{name} must be a list of 6 numbers [x, y, z, a, b, c] (m, rad), '
                          f'got {values!r}')
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f'{name} must hold numbers, got {v!r} in {values!r}')
        if floats_only and not isinstance(v, float):
            raise ConfigError(f'{name}: write {v} as {float(v)!r}; ROS 2 refuses arrays that '
                              f'mix integers and floats')
        if not math.isfinite(v):
            raise ConfigError(f'{name} must be finite, got {values!r}')
    return tuple(float(v) for v in values)  # type: ignore[return-value]


def tool_config_from_params(params: Mapping[str, Any], *, floats_only: bool = False,
                            source: str = 'parameters') -> ToolConfig:
    """
    Return the tool configuration from a ``ros__parameters`` mapping.

    Keys other than ``base_frame``, ``world_offset``, ``active_tool``, ``tool_names`` and
    ``tools`` are ignored (they belong to the node).

    :param params: the parameters
    :param floats_only: refuse integers in number lists (as ROS 2 would)
    :param source: where the parameters come from, for messages
    :raises ConfigError: if a value is missing or invalid
    """
    if not isinstance(params, Mapping):
        raise ConfigError(f'{source}: ros__parameters must be a mapping, got {params!r}')
    tools_raw = params.get('tools', {}) or {}
    if not isinstance(tools_raw, Mapping):
        raise ConfigError(f'{source}: tools must map names to [x, y, z, a, b, c], '
                          f'got {tools_raw!r}')
    tools = {str(k): _xyzabc(v, f'{source}: tools.{k}', floats_only=floats_only)
             for k, v in tools_raw.items()}
    names = params.get('tool_names', [FLANGE] + list(tools))
    if not isinstance(names, (list, tuple)) or not all(isinstance(n, str) for n in names):
        raise ConfigError(f'{source}: tool_names must be a list of strings, got {names!r}')
    if FLANGE not in names:
        raise ConfigError(f"{source}: tool_names must include '{FLANGE}', got {names!r}")
    missing = [n for n in names if n != FLANGE and n not in tools]
    if missing:
        raise ConfigError(f'{source}: tool_names lists {missing} but tools has no entry for '
                          f'them')
    unlisted = [n for n in tools if n not in names]
    if unlisted:
        raise ConfigError(f'{source}: tools {unlisted} are missing from tool_names {names!r}')
    offset = _xyzabc(params.get('world_offset', [0.0] * 6), f'{source}: world_offset',
                     floats_only=floats_only)
    try:
        return ToolConfig(base_frame=params.get('base_frame', DEFAULT_BASE_FRAME),
                          world_offset=offset, tools=tools,
                          active_tool=params.get('active_tool', FLANGE))
    except ConfigError as err:
        raise ConfigError(f'{source}: {err}') from err


def load_tool_config(path: str | Path, node_name: str | None = None) -> ToolConfig:
    """
    Return the tool configuration read from a ROS 2 parameters YAML file.

    The parameters are taken from the section ``/**`` or, if given, the node's own section
    (``node_name``, with or without a leading slash), whichever exists (the node's first).

    :param path: the YAML file
    :param node_name: node whose section to read
    :raises ConfigError: if the file cannot be read or parsed, or a value is invalid
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except OSError as err:
        raise ConfigError(f'cannot read tool configuration {path}: {err}') from err
    except yaml.YAMLError as err:
        raise ConfigError(f'{path} is not valid YAML: {err}') from err
    if not isinstance(data, Mapping):
        raise ConfigError(f'{path}: expected a mapping of node names to ros__parameters')
    keys = ['/**']
    if node_name:
        keys = [node_name, '/' + node_name.lstrip('/'), node_name.lstrip('/')] + keys
    for key in keys:
        section = data.get(key)
        if isinstance(section, Mapping) and 'ros__parameters' in section:
            return tool_config_from_params(section['ros__parameters'], floats_only=True,
                                           source=f'{path} [{key}]')
    raise ConfigError(f'{path}: no ros__parameters under any of {keys}')
