# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The node's parameter table and its start-up checks, on a real rclpy node (no spinning)."""

from __future__ import annotations

from pathlib import Path
import re

from lwr4_fri_bridge.errors import ConfigError
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.motion import MotionLimits
from lwr4_fri_bridge.realtime import plan_loop_scheduling
from lwr4_fri_bridge.ros.parameters import (declare_parameters, declare_state_ring,
                                            DEFAULT_JOINT_NAMES, PARAMETERS, read_startup,
                                            RUN_TIME_PARAMETERS)
import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
import yaml

INTERFACE_DOC = Path(__file__).resolve().parent.parent / 'msg_docs' / 'ros_interface.md'
PARAMS_FILE = Path(__file__).resolve().parent.parent / 'config' / 'lwr4_fri_bridge.yaml'


@pytest.fixture()
def make_node():
    """Yield a factory of nodes with parameter overrides; destroy them after the test."""
    context = rclpy.Context()
    rclpy.init(context=context)
    nodes = []

    def make(**overrides) -> Node:
        node = Node('lwr4_fri_bridge', context=context, parameter_overrides=[
            Parameter(name.replace('__', '.'), value=value)
            for name, value in overrides.items()])
        nodes.append(node)
        declare_parameters(node)
        return node
    yield make
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown(context=context)


def test_the_table_declares_each_parameter_once_read_only_unless_run_time(make_node):
    """Every name is declared; override, tool, limits, bag folder, compliance: at run time."""
    names = [spec.name for spec in PARAMETERS]
    assert len(names) == len(set(names))
    assert RUN_TIME_PARAMETERS == {'speed_override', 'active_tool', 'max_joint_velocity',
                                   'max_joint_acceleration', 'max_joint_jerk',
                                   'max_cartesian_speed', 'record_directory', 'control_mode',
                                   'joint_stiffness', 'joint_damping', 'cartesian_stiffness',
                                   'cartesian_damping'}
    node = make_node(state_ring='not this one')
    assert not node.has_parameter('state_ring')  # the node declares it with its ring's name
    declare_state_ring(node, 'lwr4_fri_state.1.0')
    assert node.get_parameter('state_ring').value == 'lwr4_fri_state.1.0'
    for spec in PARAMETERS:
        descriptor = node.describe_parameter(spec.name)
        assert descriptor.read_only is not spec.run_time, spec.name
        assert descriptor.description == spec.description


def test_defaults_give_the_loop_its_own_defaults(make_node):
    """Without overrides the loop gets the limits, timeouts and scheduling it defaults to."""
    start = read_startup(make_node())
    assert start.joint_names == DEFAULT_JOINT_NAMES and start.decimation == 1
    assert start.loop_in_process and start.speed_override == 1.0
    assert start.loop.limits == MotionLimits.default()
    assert (start.loop.port, start.loop.bind_address, start.loop.krc_address) == (
        49938, '0.0.0.0', None)
    defaults = LoopConfig()
    for name in ('link_timeout_s', 'command_mode_timeout_s', 'jog_timeout_s', 'nice',
                 'cpu_wake_latency_us'):
        assert getattr(start.loop, name) == getattr(defaults, name), name
    assert start.scheduling == plan_loop_scheduling('auto')  # chosen for this machine
    assert start.loop.realtime_priority == start.scheduling.realtime_priority
    assert start.loop.cpu_affinity == start.scheduling.loop_cpus
    assert start.ring_slots == 4096 and start.loop.state_ring == ''
    assert start.publish_period_s == 0.005
    assert start.loop.tools['flange'] is None and start.loop.active_tool == 'flange'
    assert start.loop.tools['tool1'] == (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
                                         0.0, 0.0, 1.0, 0.1)


def test_a_further_tool_is_declared_and_read(make_node):
    """A name added to tool_names gets its tools.<name> parameter."""
    node = make_node(tool_names=['flange', 'gripper'], active_tool='gripper',
                     tools__gripper=[0.0, 0.0, 0.2, 0.0, 0.0, 0.0])
    start = read_startup(node)
    assert sorted(start.loop.tools) == ['flange', 'gripper']
    assert start.loop.tools['gripper'][11] == pytest.approx(0.2)
    assert node.describe_parameter('tools.gripper').read_only


@pytest.mark.parametrize('overrides, match', [
    ({'joint_names': ['a', 'b', 'c', 'd', 'e', 'f']}, 'joint_names needs 7 distinct'),
    ({'joint_names': ['a', 'b', 'c', 'd', 'e', 'f', 'a']}, 'joint_names needs 7 distinct'),
    ({'tool_names': ['flange', 'gripper']}, 'tools.gripper is not set'),
    ({'active_tool': 'hammer'}, 'hammer'),
    ({'state_ring_slots': 1000}, 'state_ring_slots 1000 must be a power of two'),
    ({'loop_scheduling': 'fast'}, "loop_scheduling.*'fast' is not one of"),
    ({'loop_cpu': 4095}, 'loop CPU 4095 is not one of the usable CPUs'),
])
def test_invalid_startup_values_raise_config_error_naming_them(make_node, overrides, match):
    """A bad read-only value stops the node at start with the parameter's name."""
    with pytest.raises(ConfigError, match=match):
        read_startup(make_node(**overrides))


@pytest.mark.parametrize('name, value', [
    ('joint_states_decimation', 0), ('fri_port', 70000), ('speed_override', 0.0),
    ('link_timeout_s', 20.0), ('loop_nice', -21), ('loop_realtime_priority', 100),
    ('publish_period_s', 0.0), ('state_ring_slots', 8), ('loop_cpu', -2)])
def test_values_outside_the_declared_range_stop_the_node_naming_them(make_node, name, value):
    """A start value outside the declared range is a ConfigError with name and range."""
    with pytest.raises(ConfigError, match=f'Parameter {name} out of range.? Min: '):
        make_node(**{name: value})


def _flatten(tree: dict, prefix: str = '') -> dict[str, object]:
    flat = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = value
    return flat


def test_the_shipped_params_file_sets_every_parameter_to_its_default():
    """config/lwr4_fri_bridge.yaml has every parameter the node declares, at its default."""
    in_file = _flatten(yaml.safe_load(PARAMS_FILE.read_text())['/**']['ros__parameters'])
    context = rclpy.Context()
    rclpy.init(context=context, args=['--ros-args', '--params-file', str(PARAMS_FILE)])
    node = Node('lwr4_fri_bridge', context=context)
    try:
        declare_parameters(node)  # rcl read the file: a wrong type would raise here
        every_node = {'use_sim_time', 'start_type_description_service'}
        declared = set(node.get_parameters_by_prefix('')) - every_node
        assert set(in_file) == declared
        for spec in (s for s in PARAMETERS if not s.set_by_node):
            value = node.get_parameter(spec.name).value
            assert in_file[spec.name] == spec.default, spec.name
            assert (list(value) if isinstance(spec.default, list) else value) == spec.default
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_ros_interface_md_documents_the_table():
    """The Parameters table of ros_interface.md has each name once, with its run-time flag."""
    table = INTERFACE_DOC.read_text().split('\n## Parameters\n', 1)[1].split('\n## ', 1)[0]
    rows = re.findall(r'^\| `([^`]+)` \| [^|]+ \| [^|]+ \| (yes|no) \|', table, re.MULTILINE)
    documented = dict(rows)
    assert len(documented) == len(rows)
    tools = {spec.name for spec in PARAMETERS if spec.name.startswith('tools.')}
    assert documented.pop('tools.<name>') == 'no' and tools == {'tools.tool1', 'tools.tool2'}
    assert documented == {spec.name: 'yes' if spec.run_time else 'no'
                          for spec in PARAMETERS if spec.name not in tools}
    ranges = dict(re.findall(r'^\| `([^`]+)` \| [^|]+ \| [^|]+ \| (?:yes|no) \| ([^|]*) \|',
                             table, re.MULTILINE))
    assert {name: text.strip() for name, text in ranges.items() if text.strip()} == {
        spec.name: f'{spec.limits[0]:g}..{spec.limits[1]:g}'
        for spec in PARAMETERS if spec.limits is not None}
