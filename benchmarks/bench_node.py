# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The node under ROS load at the FRI rate, against the echo floor alone and under load.

Runs of ``--seconds`` each (the issue asks for 60), in one go, 1 ms unless said:

* ``echo``, ``echo-cmd``: the bare UDP echo, in monitor mode and holding still in command
  mode (its fallbacks are those of a remote as fast as a bare echo);
* ``echo-load``, ``echo-cmd-load``: the same beside a ROS load, a process that publishes and
  takes back 7 JointState-sized topics at 1 kHz (``ros_peers.py load``): the fair baseline
  for the node with subscribers on its seven per-cycle topics;
* ``alone``: the control loop in its own process, no ROS, joint moves back and forth;
* ``quiet``: the node in monitor mode, nothing subscribed (nothing may be done per cycle);
* ``one``: the node with a subscriber on ``joint_states``, joint goals back and forth
  through ``~/joint_command`` (command mode);
* ``all``, ``all-2ms``: a subscriber on every per-cycle topic, goals, at 1 and 2 ms;
* ``record``: as ``all`` with ``lwr4_record --node`` beside it for ``--record-seconds``
  (the issue asks for 600); the bag is read back and every message counted.

The subscriber (``ros_peers.py subscriber``) is a process of its own taking raw messages
without an executor. Every answered cycle is in the node's state ring, which this process
reads too: "received" is the share of the ring's records (receipt stamps) in the middle of
the run that arrived on each topic. CPU is % of one core: the node's figure is both its
processes (node + loop), the others are given apart. Printed per run: the simulator's
answer latency, missed answers, fallbacks, its own overruns and cycle cost.

Usage: ``python benchmarks/bench_node.py --seconds 60 [--runs echo,all] [--record-seconds 600]``
"""

from __future__ import annotations

import argparse
from contextlib import contextmanager
from dataclasses import dataclass, field
import json
import math
import os
from pathlib import Path
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time
from typing import Iterator

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# Above the range the tests pick from (1..100): a test's node must not answer for ours.
os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(101, 232)))

from bench_common import (add_wake_latency_option, CpuMeter, echo_floor,  # noqa: E402
                          fallbacks, HEADER, hold_wake_latency, place_simulator, ratios,
                          read_summary, RingTap, row, SIMULATOR_NICE, start_simulator)
from lwr4_fri_bridge.loop.client import LoopClient  # noqa: E402
from lwr4_fri_bridge.loop.config import LoopConfig  # noqa: E402
from lwr4_fri_bridge.loop.messages import LoopState  # noqa: E402
from lwr4_fri_bridge.realtime import (LoopScheduling, pin_to_cpus,  # noqa: E402
                                      plan_loop_scheduling, raise_priority)
from lwr4_fri_bridge.ros.cycle_publisher import PUBLISH_PERIOD_S  # noqa: E402
from lwr4_fri_bridge.ros.cycle_topics import CYCLE_TOPICS, resolve  # noqa: E402

POSES = tuple(tuple(math.radians(v) for v in q) for q in (
    (0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0), (40.0, 10.0, -20.0, -80.0, 30.0, 40.0, 20.0)))
NODE = '/lwr4_fri_bridge'
PEERS = str(Path(__file__).resolve().parent / 'ros_peers.py')
RUNS = ('echo', 'echo-cmd', 'echo-load', 'echo-cmd-load', 'alone', 'quiet', 'one', 'all',
        'all-2ms', 'record')
LABELS = {'echo': 'echo floor', 'echo-cmd': 'echo floor, command mode',
          'echo-load': 'echo floor, ROS load', 'echo-cmd-load': 'echo, command mode, ROS load',
          'alone': 'loop alone (process, no ROS)', 'quiet': 'node, nobody subscribed',
          'one': 'node + joint_states subscriber', 'all': 'node + subscriber on all 7',
          'all-2ms': 'node + all 7, 2 ms cycle', 'record': 'node + all 7 + lwr4_record'}


@dataclass
class Run:
    """What one run measured."""

    name: str
    summary: dict
    received: dict[str, float] = field(default_factory=dict)
    extra: dict[str, object] = field(default_factory=dict)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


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


def _start_peer(*args: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, PEERS, *args], stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert line.strip() == 'ready', f'ros_peers {args[0]} did not start: {line!r}'
    return proc


def _stop(proc: subprocess.Popen, timeout_s: float = 60.0) -> None:
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=timeout_s)


@contextmanager
def scheduled_as(plan: LoopScheduling) -> Iterator[str]:
    """
    Run this thread as the loop process would run (CPU, priority), then as before.

    The echo floor is then measured at the priority the loop gets: a floor at normal
    priority beside a loop at nice -20 or SCHED_FIFO would flatter the loop.
    """
    affinity = os.sched_getaffinity(0)
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    nice = os.getpriority(os.PRIO_PROCESS, 0)
    try:
        yield f'{pin_to_cpus(plan.loop_cpus)}, {raise_priority(plan.realtime_priority, plan.nice)}'
    finally:
        os.sched_setscheduler(0, policy, param)
        os.setpriority(os.PRIO_PROCESS, 0, nice)
        os.sched_setaffinity(0, affinity)


def echo_runs(seconds: float, tmp: Path, names: list[str],
              plan: LoopScheduling) -> dict[str, Run]:
    """Run the echo floors, idle and under the ROS load; return them by run key."""
    out = {}
    for name in names:
        load = None
        if name.endswith('-load'):
            load = _start_peer('load', str(tmp / 'load.json'))
            load_cpu = CpuMeter(load.pid)
        with scheduled_as(plan) as how:
            summary = echo_floor(seconds, tmp / f'{name}.json', command_mode='-cmd' in name)
        print(f'{LABELS[name]}: the echo ran on {how}', flush=True)
        run = Run(LABELS[name], summary)
        if load is not None:
            run.extra['load CPU %'] = round(load_cpu.percent(), 1)
            _stop(load)
            sent = json.loads((tmp / 'load.json').read_text())
            run.extra['load msgs/s'] = round(7 * sent['sent_per_topic'] / seconds)
        out[name] = run
    return out


def loop_alone(seconds: float, tmp: Path, args: argparse.Namespace) -> Run:
    """Run the loop in its own process with joint moves back and forth, no ROS."""
    plan = plan_loop_scheduling(args.loop_scheduling, realtime_priority=args.rt_priority,
                                nice=args.nice)
    client = LoopClient.in_process(LoopConfig(
        bind_address='127.0.0.1', port=0, realtime_priority=plan.realtime_priority,
        nice=plan.nice, cpu_affinity=plan.loop_cpus,
        cpu_wake_latency_us=args.cpu_wake_latency_us))
    sim = start_simulator(client.address[1], seconds, tmp / 'alone.json')
    until = time.monotonic() + seconds - 1.0
    client.wait_for(lambda s: s.state is LoopState.MONITOR, 10.0)
    cpu = CpuMeter(client.pid)
    k = 0
    while time.monotonic() < until:
        client.move_joints(POSES[k % 2]).wait(max(0.0, until - time.monotonic()))
        k += 1
    summary = read_summary(sim, tmp / 'alone.json')
    summary['cpu_percent'] = cpu.percent()
    client.close()
    return Run(LABELS['alone'], summary)


class Bench:
    """This process's ROS side: goals to the node, its motion status and diagnostics."""

    def __init__(self) -> None:
        """Create the bench's node (subscribes to motion_status and /diagnostics)."""
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from sensor_msgs.msg import JointState
        rclpy.init()
        self.rclpy, self.JointState = rclpy, JointState
        self.node = rclpy.create_node('bench_node_driver')
        self.status: dict[str, str] = {}
        self.publishing: dict[str, str] = {}
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(
            DiagnosticStatus, f'{NODE}/motion_status',
            lambda m: self.status.update({kv.key: kv.value for kv in m.values}), latched)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        self.goals = self.node.create_publisher(JointState, f'{NODE}/joint_command', 10)

    def _on_diagnostics(self, array) -> None:
        for status in array.status:
            if status.name.endswith('lwr4_fri_bridge: publishing'):
                self.publishing = {kv.key: kv.value for kv in status.values}

    def spin(self, seconds: float) -> None:
        """Spin for a while."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.01)

    def drive(self, until: float) -> int:
        """Send joint goals back and forth until ``until`` (monotonic); return goals sent."""
        k = 0
        while time.monotonic() < until:
            stamp = time.time_ns()
            msg = self.JointState(position=list(POSES[k % 2]))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            self.goals.publish(msg)
            while time.monotonic() < until and not (
                    self.status.get('last_goal_stamp_ns') == str(stamp)
                    and self.status.get('last_outcome') in ('SUCCEEDED', 'FAILED',
                                                            'CANCELLED')):
                self.rclpy.spin_once(self.node, timeout_sec=0.01)
            k += 1
        return k

    def close(self) -> None:
        """Shut the bench's ROS side down."""
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def _topic_specs(keys: list[str]) -> list[str]:
    topics = {t.key: t for t in CYCLE_TOPICS}
    return [f'{resolve(topics[k].name, NODE)}={topics[k].msgtype}' for k in keys]


def node_run(bench: Bench, name: str, seconds: float, tmp: Path, args: argparse.Namespace,
             *, topics: list[str], goals: bool, cycle_ms: int = 1,
             record: bool = False) -> Run:
    """Run the node (loop process inside) with a subscriber on ``topics``; see the module."""
    from lwr4_fri_bridge.ros.recorder import ring_name_from_node
    port = _free_port()
    params = {'fri_port': port, 'bind_address': '127.0.0.1',
              'loop_cpu_wake_latency_us': args.cpu_wake_latency_us,
              'loop_scheduling': args.loop_scheduling, 'loop_nice': args.nice,
              'loop_realtime_priority': args.rt_priority,
              'publish_period_s': args.publish_period_s}
    node_proc = subprocess.Popen([sys.executable, '-m', 'lwr4_fri_bridge.ros.node', '--ros-args',
                                  *(a for k, v in params.items() for a in ('-p', f'{k}:={v}'))])
    tap = subscriber = recorder = None
    try:
        deadline = time.monotonic() + 30.0
        while bench.goals.get_subscription_count() == 0 and time.monotonic() < deadline:
            bench.spin(0.05)
        ring = ring_name_from_node(bench.node, NODE, 10.0)
        tap = RingTap(ring, 'stamp_ns')
        if topics:
            subscriber = _start_peer('subscriber', str(tmp / f'{name}.sub.json'),
                                     *_topic_specs(topics))
        bag = tmp / f'{name}.bag'
        if record:
            recorder = subprocess.Popen(
                [sys.executable, '-m', 'lwr4_fri_bridge.ros.recorder', '-o', str(bag),
                 '--node', NODE], stdout=subprocess.PIPE, text=True)
            assert 'recording ring' in recorder.stdout.readline()
        sim_start = time.time_ns()
        sim = start_simulator(port, seconds, tmp / f'{name}.json', cycle_ms)
        bench.spin(1.0)
        loop_pids = _children(node_proc.pid)
        cpu = CpuMeter(node_proc.pid, *loop_pids)
        parts = {'node process': CpuMeter(node_proc.pid), 'loop process': CpuMeter(*loop_pids)}
        others = (('subscriber', subscriber), ('recorder', recorder))
        peers = {what: CpuMeter(p.pid) for what, p in others if p}
        until = time.monotonic() + seconds - 2.5
        sent = bench.drive(until) if goals else 0
        if not goals:
            bench.spin(max(0.0, until - time.monotonic()))
        node_cpu = cpu.percent()
        extra = {f'{what} CPU %': round(meter.percent(), 1)
                 for what, meter in {**parts, **peers}.items()}
        run = Run(LABELS[name], read_summary(sim, tmp / f'{name}.json'), extra=extra)
        run.summary['cpu_percent'] = node_cpu
        run.extra['goals'] = sent
        bench.spin(1.5)  # the last /diagnostics of the run
        for key in ('cycles read', 'cycles lost in the hand-off', 'publish failures',
                    *(f'published {k}' for k in topics)):
            run.extra[key] = bench.publishing.get(key)
        stamps = tap.close()
        tap = None
        window = {s for s in stamps if sim_start + 1.5e9 <= s <= sim_start + (seconds - 1) * 1e9}
        run.extra['answered cycles in window'] = len(window)
        if subscriber is not None:
            _stop(subscriber)
            subscriber = None
            got = json.loads((tmp / f'{name}.sub.json').read_text())
            for key, spec in zip(topics, _topic_specs(topics)):
                received = window & set(got[spec.split('=')[0]])
                run.received[key] = 100.0 * len(received) / max(1, len(window))
        if recorder is not None:
            _stop(recorder, 300.0)
            run.extra.update(_count_bag(bag, stamps))
            recorder = None
        return run
    finally:
        for proc in (subscriber, recorder):
            if proc is not None and proc.poll() is None:
                proc.kill()
        if tap is not None:
            tap.close()
        node_proc.send_signal(signal.SIGINT)
        node_proc.wait(timeout=30)


def _count_bag(bag: Path, stamps: list[int]) -> dict[str, object]:
    """Count every per-cycle message of the bag against the cycles the loop answered."""
    from rosbags.rosbag2 import Reader
    in_bag: dict[str, set[int]] = {}
    with Reader(bag) as reader:
        for conn, log_ns, _ in reader.messages():
            in_bag.setdefault(conn.topic, set()).add(log_ns)
    cycle_topics = [resolve(t.name, NODE) for t in CYCLE_TOPICS]
    first = min(min(in_bag[t]) for t in cycle_topics)
    last = max(max(in_bag[t]) for t in cycle_topics)
    answered = {s for s in stamps if first <= s <= last}
    lost = {t: len(answered - in_bag[t]) for t in cycle_topics}
    size = sum(f.stat().st_size for f in bag.iterdir())
    return {'bag cycles': len(answered), 'bag messages lost (max over topics)':
            max(lost.values()), 'bag MB': round(size / 1e6, 1),
            'bag /diagnostics msgs': len(in_bag.get('/diagnostics', ()))}


def print_results(runs: dict[str, Run], seconds: float, record_seconds: float) -> None:
    """Print the table, the node's extra figures and the ratios the issue asks for."""
    print('answer latency as the simulator measures it (us); cpu% of one core (node: its '
          f'two processes); {seconds:.0f} s per run ({record_seconds:.0f} s with the recorder)')
    print(HEADER)
    for run in runs.values():
        print(row(run.name, run.summary))
    for run in runs.values():
        parts = [f'{k} {v}' for k, v in run.extra.items()]
        if run.received:
            low = min(run.received, key=run.received.get)
            parts.append(f'received: lowest {run.received[low]:.3f} % ({low}), all: ' + ', '.join(
                f'{k} {v:.3f}' for k, v in run.received.items()))
        if parts:
            print(f'{run.name}: ' + '; '.join(parts))
    pairs = (('quiet', 'echo'), ('one', 'echo-cmd'), ('all', 'echo-cmd-load'),
             ('all', 'echo-cmd'), ('all-2ms', 'echo-cmd-load'), ('record', 'echo-cmd-load'),
             ('echo-load', 'echo'), ('alone', 'echo-cmd'), ('one', 'alone'), ('all', 'alone'))
    print('ratios (missed answers per 10k cycles, fallbacks per minute: runs differ in length):')
    for a, b in pairs:
        if a in runs and b in runs:
            ra, rb = runs[a].summary, runs[b].summary
            ma, mb = (10_000 * r['missed'] / r['cycles_sent'] for r in (ra, rb))
            fa, fb = (60.0 * fallbacks(r) / r['duration_s'] for r in (ra, rb))
            print(ratios(f'{a} / {b}', ra, rb).replace(' / echo floor', '')
                  + f'; missed {ma:.1f} vs {mb:.1f} (x{ma / mb if mb else float("inf"):.2f}); '
                  f'fallbacks/min {fa:.1f} vs {fb:.1f}')


def main() -> None:
    """Run the chosen runs and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--seconds', type=float, default=60.0, help='length of each run, s')
    parser.add_argument('--record-seconds', type=float, default=600.0,
                        help='length of the run with the recorder, s')
    parser.add_argument('--runs', default=','.join(RUNS),
                        help=f'comma-separated subset of {",".join(RUNS)}')
    parser.add_argument('--loop-scheduling', default='auto',
                        choices=('auto', 'isolated', 'shared'))
    parser.add_argument('--rt-priority', type=int, default=-1,
                        help='SCHED_FIFO priority of the loop process (0: none, -1: by mode)')
    parser.add_argument('--nice', type=int, default=LoopConfig.nice,
                        help='nice value of the loop process without SCHED_FIFO')
    parser.add_argument('--publish-period-s', type=float, default=PUBLISH_PERIOD_S,
                        help="the node's publish_period_s")
    parser.add_argument('--sim-on-loop-cpu', action='store_true',
                        help="run the simulator on the loop's CPU above its priority "
                        '(bench_common.place_simulator; default: anywhere at nice -10)')
    add_wake_latency_option(parser)
    args = parser.parse_args()
    chosen = [r for r in args.runs.split(',') if r]
    unknown = set(chosen) - set(RUNS)
    if unknown:
        parser.error(f'unknown runs {sorted(unknown)}')
    print(f'machine: {os.cpu_count()} cores, python {sys.version.split()[0]}; loop '
          f'scheduling {args.loop_scheduling}, real-time priority {args.rt_priority}, nice '
          f'{args.nice}; publish period {args.publish_period_s * 1e3:g} ms; runs: '
          f'{", ".join(chosen)}', flush=True)
    runs: dict[str, Run] = {}
    with hold_wake_latency(args.cpu_wake_latency_us), tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        plan = plan_loop_scheduling(args.loop_scheduling, realtime_priority=args.rt_priority,
                                    nice=args.nice)
        where = (place_simulator(plan) if args.sim_on_loop_cpu
                 else f'simulator on any CPU at nice {SIMULATOR_NICE}')
        print(f'loop scheduling: {plan.describe()}; the echo floors run the same way; '
              f'{where}', flush=True)
        runs.update(echo_runs(args.seconds, tmp, [r for r in chosen if r.startswith('echo')],
                              plan))
        if 'alone' in chosen:
            runs['alone'] = loop_alone(args.seconds, tmp, args)
        every = [t.key for t in CYCLE_TOPICS]
        node_runs = {'quiet': {'topics': [], 'goals': False},
                     'one': {'topics': ['joint_states'], 'goals': True},
                     'all': {'topics': every, 'goals': True},
                     'all-2ms': {'topics': every, 'goals': True, 'cycle_ms': 2},
                     'record': {'topics': every, 'goals': True, 'record': True}}
        if any(r in chosen for r in node_runs):
            bench = Bench()
            try:
                for key, options in node_runs.items():
                    if key in chosen:
                        length = args.record_seconds if key == 'record' else args.seconds
                        runs[key] = node_run(bench, key, length, tmp, args, **options)
            finally:
                bench.close()
    print_results(runs, args.seconds, args.record_seconds)


if __name__ == '__main__':
    main()
