# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The main demo: simulator + bridge node, PTP to the thesis's first test pose, LIN to its second.

Starts ``lwr4_fri_sim`` and the ``lwr4_fri_bridge`` node as separate processes on loopback,
drives them through the node's ROS services (``~/move_to_pose``, then ``~/move_linear``)
exactly as a user's client would, and prints target against reached pose in mm and degrees,
like Table 7 of the thesis. ROS discovery stays on this host
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, a private ``ROS_DOMAIN_ID``).
"""

from __future__ import annotations

import argparse
import os
import random
import socket
import subprocess
import sys
import time

from lwr4_fri_bridge import SIM_MODULE
from lwr4_fri_bridge.kinematics.pose import kuka_from_matrix
from lwr4_fri_bridge.ros.client_messages import format_kuka, pose_msg
from lwr4_fri_bridge.ros.conversions import matrix_from_pose
from lwr4_fri_bridge.ros.goal_status import GoalState
from lwr4_fri_bridge.ros.move_cli import MoveClient
from nav_msgs.srv import GetPlan
import rclpy

#: Goals sent again after a KRC fallback (e.g. a scheduling stall of the machine).
MAX_ATTEMPTS = 3
#: The thesis's two test poses: X, Y, Z (mm), A, B, C (deg).
THESIS_POSES = ((550.0, 120.0, 650.0, 50.0, -10.0, 100.0),
                (360.0, 630.0, 465.0, 175.0, 25.0, 150.0))


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def _ros_environment() -> dict[str, str]:
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 100)))
    return env


def start_processes(port: int, env: dict[str, str], cycle_ms: int,
                    extra_sim: list[str] | None = None,
                    extra_params: list[str] | None = None) -> list[subprocess.Popen]:
    """Start the simulator and the bridge node (loopback only)."""
    sim = subprocess.Popen([sys.executable, '-m', SIM_MODULE,
                            '--remote', f'127.0.0.1:{port}', '--cycle-ms', str(cycle_ms)]
                           + (extra_sim or []), env=env)
    params = ['-p', f'fri_port:={port}', '-p', 'bind_address:=127.0.0.1']
    for p in extra_params or []:
        params += ['-p', p]
    node = subprocess.Popen([sys.executable, '-m', 'lwr4_fri_bridge.ros.node', '--ros-args',
                             *params], env=env)
    return [sim, node]


def stop_processes(processes: list[subprocess.Popen]) -> None:
    """Interrupt, then terminate, each process; never raises."""
    for proc in reversed(processes):
        if proc.poll() is None:
            proc.send_signal(2)
    for proc in reversed(processes):
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _table(rows: list[tuple[str, tuple[float, ...], tuple[float, ...]]]) -> str:
    head = (f'{"":10s}{"":9s}{"X [mm]":>10s}{"Y [mm]":>10s}{"Z [mm]":>10s}'
            f'{"A [deg]":>10s}{"B [deg]":>10s}{"C [deg]":>10s}')
    lines = [head, '-' * len(head)]
    for name, target, reached in rows:
        diff = [r - t for r, t in zip(reached, target)]
        diff[3:] = [(d + 180.0) % 360.0 - 180.0 for d in diff[3:]]
        for label, values in (('target', target), ('reached', reached), ('error', diff)):
            lines.append(f'{name if label == "target" else "":10s}{label:9s}'
                         + ''.join(f'{v:10.3f}' for v in values))
    return '\n'.join(lines)


def run(timeout_s: float, cycle_ms: int) -> int:
    """Run the demo and return a process exit code."""
    env = _ros_environment()
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')})
    port = _free_udp_port()
    print(f'ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]}, discovery on localhost only; '
          f'FRI on 127.0.0.1:{port}, {cycle_ms} ms cycle', flush=True)
    processes = start_processes(port, env, cycle_ms)
    rclpy.init()
    client = MoveClient('/lwr4_fri_bridge')
    rows = []
    try:
        if client.tcp_pose(timeout_s) is None:
            print('error: no tcp_pose from the bridge node', file=sys.stderr)
            return 1
        for name, target, service in (('pose 1', THESIS_POSES[0], 'move_to_pose'),
                                      ('pose 2', THESIS_POSES[1], 'move_linear')):
            kind = 'PTP' if service == 'move_to_pose' else 'LIN'
            print(f'{kind} to {name}: ' + format_kuka(target), flush=True)
            started = time.monotonic()
            for attempt in range(1, MAX_ATTEMPTS + 1):
                stamp = time.time_ns()
                request = GetPlan.Request()
                request.goal = pose_msg(list(target), stamp)
                result = client.call(GetPlan, service, request, timeout_s)
                goal = client.wait_goal(stamp, 120.0)
                reason = goal.reason
                if result.plan.poses and goal.state is GoalState.SUCCEEDED:
                    break
                if 'fell back' not in reason or attempt == MAX_ATTEMPTS:
                    print(f'error: {kind} {goal.state.name.lower()}: {reason}', file=sys.stderr)
                    return 1
                # What a user sees when the link hiccups: the goal fails with the KRC's
                # reason and the next goal starts a new command-mode session by itself.
                print(f'  {reason}; the bridge recovers, sending the goal again', flush=True)
            client.spin_until(lambda: False, 0.2)
            reached = kuka_from_matrix(matrix_from_pose(client.tcp_pose().pose))
            print(f'  done in {time.monotonic() - started:.2f} s '
                  f'({len(result.plan.poses)} plan poses)', flush=True)
            rows.append((name, target, reached))
        print()
        print(_table(rows))
        return 0
    finally:
        client.destroy_node()
        rclpy.try_shutdown()
        stop_processes(processes)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--timeout-s', type=float, default=30.0, help='per-step timeout, s')
    parser.add_argument('--cycle-ms', type=int, default=2,
                        help='FRI cycle 1..100 ms (default 2, as friOpen(2) in most labs; on a '
                        'shared 2-core VM, 1 ms runs see multi-ms scheduling stalls)')
    args = parser.parse_args(argv)
    if not 1 <= args.cycle_ms <= 100:
        parser.error(f'--cycle-ms {args.cycle_ms} is outside 1..100')
    return run(args.timeout_s, args.cycle_ms)


if __name__ == '__main__':
    sys.exit(main())
