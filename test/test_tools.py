# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Tool frames and the world offset from the ROS 2 parameters file and from dicts."""

import math
from pathlib import Path

from lwr4_fri_bridge.errors import ConfigError
from lwr4_fri_bridge.kinematics import forward_kinematics, inverse_kinematics
from lwr4_fri_bridge.kinematics.pose import matrix_from_xyzabc
from lwr4_fri_bridge.kinematics.tools import load_tool_config, tool_config_from_params, ToolConfig
import numpy as np
import pytest

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'lwr4_fri_bridge.yaml'


def _params(**overrides):
    params = {'base_frame': 'lwr_base_link', 'world_offset': [0.1, 0.0, 0.5, 0.0, 0.0, 0.2],
              'active_tool': 'tool1', 'tool_names': ['flange', 'tool1', 'tool2'],
              'tools': {'tool1': [0.0, 0.0, 0.1, 0.0, 0.0, 0.0],
                        'tool2': [0.0, 0.05, 0.12, 0.0, 0.0, 0.5]}}
    params.update(overrides)
    return params


def test_shipped_configuration_loads():
    """config/lwr4_fri_bridge.yaml has the flange and two named tools."""
    config = load_tool_config(CONFIG)
    assert config.tool_names == ('flange', 'tool1', 'tool2')
    assert config.active_tool == 'flange'
    assert config.base_frame == 'lwr_base_link'
    np.testing.assert_allclose(config.tool_transform('flange'), np.eye(4))
    assert config.tool_transform('tool1')[2, 3] > 0.0


def test_node_section_is_preferred(tmp_path):
    """A node's own section wins over /** when its name is given."""
    path = tmp_path / 'params.yaml'
    path.write_text('/**:\n  ros__parameters:\n    active_tool: flange\n'
                    'bridge:\n  ros__parameters:\n    base_frame: other\n'
                    '    tool_names: [flange]\n')
    assert load_tool_config(path).base_frame == 'lwr_base_link'
    assert load_tool_config(path, 'bridge').base_frame == 'other'


def test_tool_and_world_transforms():
    """Tool transforms follow the xyzabc values; world <-> base round trips."""
    config = tool_config_from_params(_params())
    np.testing.assert_allclose(config.tool_transform(),
                               matrix_from_xyzabc((0.0, 0.0, 0.1, 0.0, 0.0, 0.0)))
    pose = forward_kinematics(np.full(7, 0.3), config.tool_transform('tool2'))
    world = config.to_world(pose)
    np.testing.assert_allclose(world[:3, 3], config.world_from_base()[:3, :3] @ pose[:3, 3]
                               + [0.1, 0.0, 0.5])
    np.testing.assert_allclose(config.to_base(world), pose, atol=1e-15)
    q = inverse_kinematics(config.to_base(world), np.full(7, 0.3),
                           tool=config.tool_transform('tool2'))
    np.testing.assert_allclose(q, np.full(7, 0.3), atol=1e-9)


@pytest.mark.parametrize('overrides, match', [
    ({'active_tool': 'drill'}, "active_tool 'drill'"),
    ({'tool_names': ['flange', 'tool1', 'tool2', 'tool3']}, r"\['tool3'\]"),
    ({'tool_names': ['flange', 'tool1']}, r"tools \['tool2'\] are missing"),
    ({'tool_names': ['tool1', 'tool2']}, "must include 'flange'"),
    ({'world_offset': [0.0, 0.0, 0.0]}, 'world_offset must be a list of 6'),
    ({'world_offset': [0.0, 0.0, 0.0, 0.0, 0.0, math.nan]}, 'finite'),
    ({'tools': {'tool1': [0.0] * 6, 'tool2': 'x'}}, 'tools.tool2'),
    ({'tools': {'flange': [0.0] * 6, 'tool1': [0.0] * 6, 'tool2': [0.0] * 6},
      'tool_names': ['flange', 'tool1', 'tool2']}, 'takes no entry'),
    ({'base_frame': ''}, 'base_frame'),
])
def test_invalid_parameters_raise_config_error(overrides, match):
    """Each invalid value raises ConfigError naming it."""
    with pytest.raises(ConfigError, match=match):
        tool_config_from_params(_params(**overrides))


def test_yaml_errors_are_config_errors(tmp_path):
    """A missing file, bad YAML, no parameters or integer lists raise ConfigError."""
    with pytest.raises(ConfigError, match='cannot read'):
        load_tool_config(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**: [unclosed\n')
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_tool_config(bad)
    bad.write_text('other:\n  x: 1\n')
    with pytest.raises(ConfigError, match='no ros__parameters'):
        load_tool_config(bad)
    bad.write_text('/**:\n  ros__parameters:\n    world_offset: [0, 0.0, 0.0, 0.0, 0.0, 0.0]\n')
    with pytest.raises(ConfigError, match='write 0 as 0.0'):
        load_tool_config(bad)


def test_tool_config_is_read_only():
    """The tool table cannot be changed after loading."""
    config = ToolConfig(tools={'tool1': (0.0, 0.0, 0.1, 0.0, 0.0, 0.0)})
    with pytest.raises(TypeError):
        config.tools['tool2'] = (0.0,) * 6
    with pytest.raises(ConfigError, match='no tool named'):
        config.tool_transform('tool2')
