# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The parameters of the ``lwr4_fri_bridge`` node: the table, its declaration and validation.

:data:`PARAMETERS` is the one list of names, defaults, descriptions and whether a value may
change at run time (``msg_docs/ros_interface.md`` documents the same table). Values are
checked once, here, as they enter: at start-up the read-only ones (:func:`read_startup`),
at run time the changes (:func:`apply_changes`, which hands them to the loop client, whose
checks give the reasons). Units: m, rad, s, unless the description says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Mapping, Sequence

from lwr4_fri_bridge.errors import BridgeError, ConfigError
from lwr4_fri_bridge.kinematics.frames import Frame12, frame_from_matrix, IDENTITY_FRAME
from lwr4_fri_bridge.kinematics.tools import FLANGE, tool_config_from_params, ToolConfig
from lwr4_fri_bridge.loop.client import LoopClient
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.ring import DEFAULT_SLOTS
from lwr4_fri_bridge.motion import MotionLimits
from lwr4_fri_bridge.realtime import LoopScheduling, plan_loop_scheduling, SCHEDULING_MODES
from lwr4_fri_bridge.robot_types import N_JOINTS
from lwr4_fri_bridge.ros import compliance
from lwr4_fri_bridge.ros.compliance import COMPLIANCE_PARAMETERS, CompliancePort
from lwr4_fri_bridge.ros.cycle_publisher import COUNT_EVERY_S, PUBLISH_PERIOD_S
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import InvalidParameterValueException, ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

DEFAULT_JOINT_NAMES = ('lwr_a1_joint', 'lwr_a2_joint', 'lwr_e1_joint', 'lwr_a3_joint',
                       'lwr_a4_joint', 'lwr_a5_joint', 'lwr_a6_joint')
#: The joint limit parameters, all changeable at run time.
LIMIT_PARAMETERS = ('max_joint_velocity', 'max_joint_acceleration', 'max_joint_jerk',
                    'max_cartesian_speed')


@dataclass(frozen=True)
class ParameterSpec:
    """
    One parameter of the node.

    :param name: parameter name
    :param default: default value (its type is the parameter's type)
    :param description: what it means, with units
    :param run_time: whether it may change while the node runs (else read-only)
    :param limits: lowest and highest value of an integer or floating-point parameter,
        both allowed (None: no range); declared, so ROS refuses values outside it and
        ``ros2 param describe`` shows it
    :param set_by_node: the node gives the value at start (:func:`declare_state_ring`);
        an override is ignored
    """

    name: str
    default: object
    description: str
    run_time: bool = False
    limits: tuple[float, float] | None = None
    set_by_node: bool = False

    def descriptor(self) -> ParameterDescriptor:
        """Return the ROS descriptor: description, read-only unless run-time, the range."""
        descriptor = ParameterDescriptor(description=self.description,
                                         read_only=not self.run_time)
        if self.limits is not None:
            low, high = self.limits
            if isinstance(self.default, int):
                descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high),
                                                         step=1)]
            else:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(low), to_value=float(high), step=0.0)]
        return descriptor


def _table() -> tuple[ParameterSpec, ...]:
    d = MotionLimits.default()
    return (
        ParameterSpec('fri_port', 49938, 'local UDP port of FRI', limits=(1, 65535)),
        ParameterSpec('bind_address', '0.0.0.0', 'local address of the FRI socket'),
        ParameterSpec('krc_address', '', 'accept measurements only from this IP; empty: any'),
        ParameterSpec('joint_names', list(DEFAULT_JOINT_NAMES),
                      'joint names, FRI order A1 A2 E1 A3 A4 A5 A6'),
        ParameterSpec('base_frame', 'lwr_base_link', 'frame of poses and paths'),
        ParameterSpec('world_offset', [0.0] * 6,
                      'pose of the base in the world [x y z a b c], m/rad'),
        ParameterSpec('tool_names', [FLANGE, 'tool1', 'tool2'],
                      'selectable tools; flange is the bare flange'),
        ParameterSpec('tools.tool1', [0.0, 0.0, 0.1, 0.0, 0.0, 0.0],
                      'TCP of tool1 in the flange [x y z a b c], m/rad'),
        ParameterSpec('tools.tool2', [0.0, 0.05, 0.12, 0.0, 0.0, 0.7853981633974483],
                      'TCP of tool2 in the flange [x y z a b c], m/rad'),
        ParameterSpec('active_tool', FLANGE, 'the tool in use', run_time=True),
        ParameterSpec('joint_states_decimation', 1,
                      'publish the per-cycle topics every N cycles (N >= 1)', limits=(1, 1000)),
        ParameterSpec('publish_period_s', PUBLISH_PERIOD_S,
                      'the per-cycle topics leave in bursts this often, s',
                      limits=(0.001, COUNT_EVERY_S)),
        ParameterSpec('speed_override', 1.0, 'speed override 0.01..1.0 for every motion',
                      run_time=True, limits=(0.01, 1.0)),
        ParameterSpec('max_joint_velocity', list(d.velocity),
                      'joint speed limits, rad/s (<= datasheet)', run_time=True),
        ParameterSpec('max_joint_acceleration', list(d.acceleration),
                      'joint acceleration limits, rad/s^2', run_time=True),
        ParameterSpec('max_joint_jerk', list(d.jerk), 'joint jerk limits, rad/s^3',
                      run_time=True),
        ParameterSpec('max_cartesian_speed', d.linear_velocity,
                      'LIN and jog linear speed limit, m/s', run_time=True,
                      limits=(0.001, 2.0)),
        ParameterSpec('jog_timeout_s', 0.1, 'jog dead-man time, s', limits=(0.01, 2.0)),
        ParameterSpec('link_timeout_s', 0.1, 'no measurement for this long: link lost, s',
                      limits=(0.001, 10.0)),
        ParameterSpec('command_mode_timeout_s', 5.0, 'a goal waits this long for command mode, s',
                      limits=(0.01, 600.0)),
        ParameterSpec('loop_in_process', True, 'run the 1 kHz loop in its own process'),
        ParameterSpec('loop_scheduling', 'auto',
                      'where the loop process runs: auto (isolated from 2 CPUs on, else '
                      'shared), isolated (a CPU of its own at SCHED_FIFO), shared'),
        ParameterSpec('loop_cpu', -1, "the loop process's CPU; -1: by loop_scheduling",
                      limits=(-1, 4095)),
        ParameterSpec('loop_realtime_priority', -1,
                      'SCHED_FIFO priority of the loop process, 0 none, -1: by '
                      'loop_scheduling', limits=(-1, 99)),
        ParameterSpec('loop_nice', LoopConfig.nice,
                      'nice value of the loop process without SCHED_FIFO', limits=(-20, 19)),
        ParameterSpec('loop_cpu_wake_latency_us', LoopConfig.cpu_wake_latency_us,
                      'CPU wake-up limit the loop process holds, us '
                      '(0: idle CPUs poll, -1: leave alone)', limits=(-1, 100_000)),
        ParameterSpec('state_ring_slots', DEFAULT_SLOTS,
                      'cycles the state ring holds (a power of two; 4096 = 4 s at 1 kHz)',
                      limits=(16, 65536)),
        ParameterSpec('state_ring', '', "the state ring's name, for lwr4_record (set by "
                      'the node)', set_by_node=True),
        ParameterSpec('record_directory', 'lwr4_bags',
                      'where ~/record creates its bags (relative: to the working directory)',
                      run_time=True),
        *(ParameterSpec(name, default, text, run_time=True)
          for name, default, text in COMPLIANCE_PARAMETERS),
    )


#: Every parameter the node declares at start; ``tools.<name>`` of further tools are declared
#: when ``tool_names`` names them (see :func:`read_tools`).
PARAMETERS = _table()
#: The names that may change at run time.
RUN_TIME_PARAMETERS = frozenset(spec.name for spec in PARAMETERS if spec.run_time)


@dataclass(frozen=True)
class StartupValues:
    """
    The read-only parameters, checked, as the node needs them at start.

    :param joint_names: seven distinct names, FRI order
    :param tools: base frame, world offset and tools
    :param decimation: publish the per-cycle topics every this many cycles (>= 1)
    :param loop: the control loop's configuration
    :param loop_in_process: run the loop in a child process (else a thread)
    :param speed_override: the override to start with, 0.01..1.0
    :param scheduling: where the loop process runs and at what priority (its values are
        in ``loop`` as well); with the loop in a thread, the node's threads stay anywhere
    :param ring_slots: records the state ring holds (a power of two)
    :param publish_period_s: how often the per-cycle publisher looks at the ring, s
    """

    joint_names: tuple[str, ...]
    tools: ToolConfig
    decimation: int
    loop: LoopConfig
    loop_in_process: bool
    speed_override: float
    scheduling: LoopScheduling
    ring_slots: int
    publish_period_s: float


def declare_parameters(node: Node) -> None:
    """
    Declare every parameter of :data:`PARAMETERS` on ``node`` (overrides apply).

    :raises ConfigError: an override is outside the parameter's declared range
    """
    for spec in PARAMETERS:
        if spec.set_by_node:
            continue
        try:
            node.declare_parameter(spec.name, spec.default, spec.descriptor())
        except InvalidParameterValueException as err:
            # rclpy's text is 'Invalid parameter value (v) for parameter. Reason: <why>: <name>'
            why = str(err).split('Reason: ', 1)[-1].rsplit(f': {spec.name}', 1)[0]
            raise ConfigError(why) from None


def declare_state_ring(node: Node, name: str) -> None:
    """Declare the read-only ``state_ring`` parameter with the ring's name (no override)."""
    spec = next(s for s in PARAMETERS if s.name == 'state_ring')
    node.declare_parameter(spec.name, name, spec.descriptor(), ignore_override=True)


def read_startup(node: Node) -> StartupValues:
    """
    Read and check the parameters the node starts with.

    :raises ConfigError: a value is invalid (the message names the parameter)
    :raises ValueError: a loop setting is out of range (from :class:`LoopConfig`)
    """
    p = node.get_parameter
    joint_names = tuple(p('joint_names').value)
    if len(joint_names) != N_JOINTS or len(set(joint_names)) != N_JOINTS:
        raise ConfigError(f'joint_names needs {N_JOINTS} distinct names, got {list(joint_names)}')
    decimation = int(p('joint_states_decimation').value)  # its declared range: >= 1
    tools = read_tools(node)
    ring_slots = int(p('state_ring_slots').value)
    if ring_slots < 16 or ring_slots & (ring_slots - 1):
        raise ConfigError(f'state_ring_slots {ring_slots} must be a power of two >= 16')
    publish_period_s = float(p('publish_period_s').value)  # its declared range
    in_process = bool(p('loop_in_process').value)
    try:
        scheduling = plan_loop_scheduling(
            str(p('loop_scheduling').value) if in_process else 'shared',
            realtime_priority=int(p('loop_realtime_priority').value),
            nice=int(p('loop_nice').value), loop_cpu=int(p('loop_cpu').value))
    except ValueError as err:
        raise ConfigError(f'loop_scheduling, loop_cpu or loop_realtime_priority: {err} '
                          f'(modes: {", ".join(SCHEDULING_MODES)})') from err
    loop = LoopConfig(
        bind_address=p('bind_address').value, port=int(p('fri_port').value),
        krc_address=p('krc_address').value or None,
        link_timeout_s=float(p('link_timeout_s').value),
        command_mode_timeout_s=float(p('command_mode_timeout_s').value),
        limits=limits_from(lambda name: p(name).value),
        tools={name: _rows(tools.tool_transform(name)) for name in tools.tool_names},
        active_tool=tools.active_tool,
        jog_timeout_s=float(p('jog_timeout_s').value),
        realtime_priority=scheduling.realtime_priority, nice=scheduling.nice,
        cpu_affinity=scheduling.loop_cpus,
        cpu_wake_latency_us=int(p('loop_cpu_wake_latency_us').value))
    return StartupValues(joint_names, tools, decimation, loop, in_process,
                         float(p('speed_override').value), scheduling, ring_slots,
                         publish_period_s)


def read_tools(node: Node) -> ToolConfig:
    """
    Read the frames and tools; declare ``tools.<name>`` for tools beyond the table's.

    :raises ConfigError: a tool without its ``tools.<name>``, or an invalid value
    """
    p = node.get_parameter
    names = list(p('tool_names').value)
    params = {'base_frame': p('base_frame').value,
              'world_offset': list(p('world_offset').value),
              'tool_names': names, 'active_tool': p('active_tool').value, 'tools': {}}
    for name in names:
        if name == FLANGE:
            continue
        key = f'tools.{name}'
        if not node.has_parameter(key):
            node.declare_parameter(key, Parameter.Type.DOUBLE_ARRAY, ParameterDescriptor(
                description=f'TCP of {name} in the flange [x y z a b c], m/rad',
                read_only=True))
        try:
            params['tools'][name] = list(p(key).value)
        except ParameterUninitializedException:
            raise ConfigError(f'tool_names has {name!r} but {key} is not set: give the TCP '
                              f'in the flange as [x y z a b c], m/rad') from None
    return tool_config_from_params(params)


def limits_from(value: Callable[[str], object]) -> MotionLimits:
    """Return the motion limits of the :data:`LIMIT_PARAMETERS` values ``value(name)``."""
    return replace(MotionLimits.default(),
                   velocity=tuple(value('max_joint_velocity')),
                   acceleration=tuple(value('max_joint_acceleration')),
                   jerk=tuple(value('max_joint_jerk')),
                   linear_velocity=float(value('max_cartesian_speed')))


def apply_changes(client: LoopClient, params: Sequence[Parameter],
                  current: Callable[[str], object],
                  port: CompliancePort | None = None) -> SetParametersResult:
    """
    Hand run-time changes to the loop; a bad value is rejected with the reason.

    Limits are checked as one set (the new values with the unchanged ones), so a change of
    several limits at once is taken or refused whole.

    :param client: the loop the values go to
    :param params: the parameters about to be set
    :param current: the value of a parameter now, by name
    :param port: where the compliance parameters go (:mod:`~lwr4_fri_bridge.ros.compliance`)
    """
    limit_changes: dict[str, object] = {}
    modes = {p.name: p.value for p in params if p.name in compliance.NAMES}
    if modes and port is not None:
        reason = port.apply(modes, current)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
    for param in params:
        name = param.name
        try:
            if name == 'speed_override':
                client.set_override(float(param.value))
            elif name == 'active_tool':
                client.set_tool(str(param.value))
            elif name in LIMIT_PARAMETERS:
                limit_changes[name] = param.value
        except (BridgeError, ValueError, TypeError) as err:
            return SetParametersResult(successful=False, reason=f'{name}: {err}')
    if limit_changes:
        values: Mapping[str, object] = limit_changes
        try:
            client.set_limits(limits_from(lambda name: values.get(name, current(name))))
        except (BridgeError, ValueError, TypeError) as err:
            return SetParametersResult(successful=False, reason=str(err))
    return SetParametersResult(successful=True)


def _rows(matrix) -> Frame12 | None:
    """Return the 12-float ``[R|p]`` frame of a tool transform, None for the identity."""
    frame = frame_from_matrix(matrix)
    return None if frame == IDENTITY_FRAME else frame
