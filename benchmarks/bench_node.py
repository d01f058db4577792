# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The control loop with the ROS 2 node publishing everything at 1 kHz, against the loop alone.

Three runs of ``--seconds`` each at 1 ms, joint moves back and forth all the time:

* ``echo floor``: the bare UDP echo;
* ``loop alone``: the control loop in its own process, no ROS;
* ``node + subscriber``: the ``lwr4_fri_bridge`` node (its loop process inside) publishing
  all seven per-cycle topics, with a subscriber in this process listening to every one
  and sending the joint goals through ``~/joint_command``.

Printed: answer latency as the simulator measures it, missed answers, CPU use (the node's
figure includes its loop process and this subscriber), and messages received per second.
ROS discovery stays on this host (LOCALHOST, a private domain).

Usage: ``python benchmarks/bench_node.py --seconds 30``
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import random
import socket
import subprocess
import sys
import tempfile
import time

from bench_common import (add_loop_scheduling_options, add_wake_latency_option, CpuMeter,
                          echo_floor, HEADER, hold_wake_latency, ratios, read_summary, row,
                          start_simulator)
from lwr4_fri_bridge.loop.client import LoopClient
from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.loop.messages import LoopState

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 100)))

POSES = tuple(tuple(math.radians(v) for v in q) for q in (
    (0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0), (40.0, 10.0, -20.0, -80.0, 30.0, 40.0, 20.0)))
TOPICS = ('joint_states', 'lwr4_fri_bridge/commanded_joint_states',
          'lwr4_fri_bridge/krc_commanded_joint_states', 'lwr4_fri_bridge/tcp_pose',
          'lwr4_fri_bridge/krc_tcp_pose', 'lwr4_fri_bridge/external_wrench',
          'lwr4_fri_bridge/external_joint_torques')


def loop_alone(seconds: float, summary: Path, sched: tuple[int, int], wake_us: int) -> dict:
    """Run the loop in its own process with joint moves back and forth, no ROS."""
    client = LoopClient.in_process(LoopConfig(
        bind_address='127.0.0.1', port=0, realtime_priority=sched[0], nice=sched[1],
        cpu_wake_latency_us=wake_us))
    sim = start_simulator(client.address[1], seconds, summary)
    until = time.monotonic() + seconds - 1.0
    client.wait_for(lambda s: s.state is LoopState.MONITOR, 10.0)
    cpu = CpuMeter(client.pid)
    k = 0
    while time.monotonic() < until:
        client.move_joints(POSES[k % 2]).wait(max(0.0, until - time.monotonic()))
        k += 1
    result = read_summary(sim, summary)
    result['cpu_percent'] = cpu.percent()
    client.close()
    return result


def _children(pid: int) -> list[int]:
    kids = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                if int((entry / 'stat').read_text().rsplit(')', 1)[1].split()[1]) == pid:
                    kids.append(int(entry.name))
            except (OSError, ValueError, IndexError):
                pass
    return kids


def node_with_subscriber(seconds: float, summary: Path, sched: tuple[int, int],
                         wake_us: int) -> tuple[dict, float]:
    """Run the node publishing everything, subscribe to every topic, send goals via ROS."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from sensor_msgs.msg import JointState

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(('127.0.0.1', 0))
        port = probe.getsockname()[1]
    node_proc = subprocess.Popen([sys.executable, '-m', 'lwr4_fri_bridge.ros.node', '--ros-args',
                                  '-p', f'fri_port:={port}', '-p', 'bind_address:=127.0.0.1',
                                  '-p', f'loop_cpu_wake_latency_us:={wake_us}',
                                  '-p', f'loop_realtime_priority:={sched[0]}',
                                  '-p', f'loop_nice:={sched[1]}'])
    rclpy.init()
    node = rclpy.create_node('bench_subscriber')
    received = [0]
    status: dict[str, str] = {}

    def count(_msg) -> None:
        received[0] += 1
    types = (JointState, JointState, JointState, PoseStamped, PoseStamped, WrenchStamped,
             JointState)
    for topic, msg_type in zip(TOPICS, types):
        node.create_subscription(msg_type, '/' + topic, count, QoSProfile(depth=100))
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(DiagnosticStatus, '/lwr4_fri_bridge/motion_status',
                             lambda m: status.update({kv.key: kv.value for kv in m.values}),
                             latched)
    goals = node.create_publisher(JointState, '/lwr4_fri_bridge/joint_command', 10)
    deadline = time.monotonic() + 30.0
    while goals.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    sim = start_simulator(port, seconds, summary)
    time.sleep(1.0)
    cpu = CpuMeter(node_proc.pid, *_children(node_proc.pid), os.getpid())
    received[0] = 0
    start = time.monotonic()
    until = start + seconds - 2.5
    k = 0
    while time.monotonic() < until:
        stamp = time.time_ns()
        msg = JointState(position=list(POSES[k % 2]))
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        goals.publish(msg)
        while time.monotonic() < until and not (
                status.get('last_goal_stamp_ns') == str(stamp)
                and status.get('last_outcome') in ('SUCCEEDED', 'FAILED', 'CANCELLED')):
            rclpy.spin_once(node, timeout_sec=0.01)
        k += 1
    rate = received[0] / (time.monotonic() - start)
    cpu_percent = cpu.percent()
    result = read_summary(sim, summary)
    result['cpu_percent'] = cpu_percent
    node.destroy_node()
    rclpy.try_shutdown()
    node_proc.send_signal(2)
    node_proc.wait(timeout=20)
    return result, rate


def main() -> None:
    """Run the three segments and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--seconds', type=float, default=30.0, help='length of each run, s')
    add_loop_scheduling_options(parser)
    add_wake_latency_option(parser)
    args = parser.parse_args()
    print(f'machine: {os.cpu_count()} cores, python {sys.version.split()[0]}; '
          f'{args.seconds:.0f} s per run at 1 ms; loop: real-time priority {args.rt_priority}, '
          f'nice {args.nice}')
    wake_us = args.cpu_wake_latency_us
    with hold_wake_latency(wake_us), tempfile.TemporaryDirectory() as tmp:
        floor = echo_floor(args.seconds, Path(tmp) / 'echo.json')
        sched = (args.rt_priority, args.nice)
        alone = loop_alone(args.seconds, Path(tmp) / 'alone.json', sched, wake_us)
        node, rate = node_with_subscriber(args.seconds, Path(tmp) / 'node.json', sched,
                                          wake_us)
    print('answer latency as the simulator measures it (us):')
    print(HEADER)
    print(row('echo floor', floor))
    print(row('loop alone (process, no ROS)', alone))
    print(row('node + subscriber on 7 topics', node))
    print(ratios('loop alone', alone, floor))
    print(ratios('node + subscriber', node, floor))
    print(f'subscriber received {rate:.0f} messages/s over the 7 per-cycle topics '
          f'({rate / 7:.0f} per topic); node CPU includes its loop process and the subscriber')


if __name__ == '__main__':
    main()
