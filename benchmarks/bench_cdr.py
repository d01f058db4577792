# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Cost of one cycle's topics: state ring + CDR templates against today's pickle + rclpy path.

Each figure is the time of one call, measured call by call (``perf_counter_ns``); median
and p99 in microseconds (paced rows also the CPU time of the calling thread). Publishing is
measured with a subscriber to every topic in another process (raw subscriptions spun by an
executor), so DDS delivers every message as it would to a real listener.

* loop side: ``RingWriter.write`` of a snapshot, against ``pickle.dumps`` of it (today the
  loop process pickles every snapshot and sends it over a Unix socket);
* node side, per message: our template from a ring record, against ``serialize_message``;
  ``publish(msg)`` against ``publish(bytes)``; ``get_subscription_count``; filling the
  seven messages from a snapshot as the node does today;
* per cycle: read one record and publish all seven topics as bytes, against unpickling a
  snapshot, filling the seven messages and ``publish(msg)`` each (today's node); and ours
  with the records of N cycles published together every N ms (the first publish after a
  sleep costs several times the next ones: cold caches, the subscriber's wake-up).

Publishing is timed once per millisecond, the variants taking turns (back to back, a
reliable writer soon waits for its subscriber and the figures mean nothing); the rest
back to back.

ROS discovery stays on this host (LOCALHOST, a private domain).
The CPU wake-up limit the loop process holds (``--cpu-wake-latency-us``) is held throughout,
as in the other benchmarks: without it an idle vCPU sleeps deeply between two cycles.
Usage: ``python benchmarks/bench_cdr.py [--iterations 20000] [--cycles 3000]``
"""

from __future__ import annotations

import argparse
import os
import pickle
import random
import subprocess
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 100)))

from bench_common import (add_wake_latency_option, hold_wake_latency,  # noqa: E402
                          percentiles)
from geometry_msgs.msg import PoseStamped, WrenchStamped  # noqa: E402
from lwr4_fri_bridge.loop.messages import LoopState, MotionKind, Snapshot  # noqa: E402
from lwr4_fri_bridge.loop.ring import RingReader, RingWriter, StateRing  # noqa: E402
from lwr4_fri_bridge.ros.conversions import (fill_pose, fill_wrench,  # noqa: E402
                                             new_joint_state, time_from_ns)
from lwr4_fri_bridge.ros.cycle_topics import (CYCLE_TOPICS, CycleSerializer,  # noqa: E402
                                              POSE_STAMPED, resolve, WRENCH_STAMPED)
import rclpy  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

NODE = '/bench_cdr'
NAMES = ['lwr_a1_joint', 'lwr_a2_joint', 'lwr_e1_joint', 'lwr_a3_joint', 'lwr_a4_joint',
         'lwr_a5_joint', 'lwr_a6_joint']
FRAME = 'lwr_base_link'
TYPES = {'sensor_msgs/msg/JointState': JointState, POSE_STAMPED: PoseStamped,
         WRENCH_STAMPED: WrenchStamped}
SUBSCRIBER = """
import sys, rclpy
from rclpy.qos import QoSProfile
from geometry_msgs.msg import PoseStamped, WrenchStamped
from sensor_msgs.msg import JointState
types = {'J': JointState, 'P': PoseStamped, 'W': WrenchStamped}
rclpy.init()
node = rclpy.create_node('bench_cdr_subscriber')
for arg in sys.argv[1:]:
    kind, topic = arg.split(':', 1)
    node.create_subscription(types[kind], topic, lambda _: None, QoSProfile(depth=100),
                             raw=True)
print('ready', flush=True)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""


def make_snapshot(k: int) -> Snapshot:
    """Return a plausible snapshot (values vary with ``k``)."""
    q = tuple(0.1 * i + k * 1e-6 for i in range(7))
    rows = (1.0, 0.0, 0.0, 0.4, 0.0, 1.0, 0.0, 0.1, 0.0, 0.0, 1.0, 0.8)
    return Snapshot(
        cycle=k, stamp_ns=time.time_ns(), state=LoopState.COMMAND, fri_state=2, quality=3,
        control=1, power=127, drive_error=0, drive_warning=0, krl_phase=3, krl_reason=0,
        dt=0.001, q_msr=q, qd_est=q, tau_msr=q, tau_ext=q, ft_ext=q[:6], q_cmd=q,
        q_krc_cmd=q, krc_tcp=rows, tcp=rows, tool='tool1', answer_rate=1.0, latency=0.001,
        jitter=1e-5, miss_rate=0.0, miss_counter=0, rx_period_s=0.001, answer_time_s=4e-5,
        lost=0, duplicates=0, stale=0, rejected=0, foreign=0, timeouts=0, guard_trips=0,
        guard_rule='none', motion=MotionKind.JOINT, goal_id=1, override=1.0, fault='')


def measure(fn, iterations: int) -> dict[str, float]:
    """Time ``fn()`` call by call; return percentiles in microseconds."""
    for _ in range(min(1000, iterations)):
        fn()
    clock = time.perf_counter_ns
    samples = []
    for _ in range(iterations):
        t0 = clock()
        fn()
        samples.append((clock() - t0) * 1e-3)
    return percentiles(samples)


def measure_paced(variants: dict, cycles: int, period_s: float = 1e-3) -> dict[str, dict]:
    """
    Time each variant once per period (0: back to back), in turn, as a loop would call it.

    :param variants: name -> (prepare, fn); only ``fn()`` is timed, right after ``prepare()``
    :returns: name -> wall-clock percentiles, with those of this thread's CPU time under
        ``'cpu'`` (a wake-up of the subscriber can take the core from the publisher: wall
        time is latency, CPU time is cost), in microseconds
    """
    clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
    wall: dict[str, list[float]] = {name: [] for name in variants}
    cpu: dict[str, list[float]] = {name: [] for name in variants}
    items = list(variants.items())
    start = time.perf_counter()
    for i in range(cycles * len(items)):
        delay = start + i * period_s - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        name, (prepare, fn) = items[i % len(items)]
        prepare()
        t0, c0 = clock(), cpu_clock()
        fn()
        cpu[name].append((cpu_clock() - c0) * 1e-3)
        wall[name].append((clock() - t0) * 1e-3)
    return {name: {**percentiles(wall[name][100:]), 'cpu': percentiles(cpu[name][100:])}
            for name in variants}


def print_row(name: str, figures: dict) -> None:
    """Print median and p99 of one measurement (and of its CPU time, if measured)."""
    cpu = figures.get('cpu')
    extra = f' {cpu["median"]:8.2f} {cpu["p99"]:8.2f}' if cpu else ''
    print(f'{name:58s} {figures["median"]:8.2f} {figures["p99"]:8.2f}{extra}', flush=True)


class TodaysNode:
    """The per-cycle publishing of today's node: fill each message from a Snapshot."""

    def __init__(self, pubs: dict) -> None:
        """Keep the publishers and one reusable message per topic, as the node does."""
        self.pubs = pubs
        self.js = {k: new_joint_state(NAMES) for k in (
            'joint_states', 'commanded_joint_states', 'krc_commanded_joint_states',
            'external_joint_torques')}
        self.poses = {k: PoseStamped() for k in ('tcp_pose', 'krc_tcp_pose')}
        self.wrench = WrenchStamped()
        for msg in (*self.poses.values(), self.wrench):
            msg.header.frame_id = FRAME

    def fill(self, snap: Snapshot) -> dict:
        """Return each topic's message filled from ``snap``."""
        stamp = time_from_ns(snap.stamp_ns)
        js = self.js['joint_states']
        js.header.stamp = stamp
        js.position, js.velocity, js.effort = snap.q_msr, snap.qd_est, snap.tau_msr
        for key, field, values in (('commanded_joint_states', 'position', snap.q_cmd),
                                   ('krc_commanded_joint_states', 'position', snap.q_krc_cmd),
                                   ('external_joint_torques', 'effort', snap.tau_ext)):
            self.js[key].header.stamp = stamp
            setattr(self.js[key], field, values)
        for key, rows in (('tcp_pose', snap.tcp), ('krc_tcp_pose', snap.krc_tcp)):
            self.poses[key].header.stamp = stamp
            fill_pose(self.poses[key].pose, rows)
        self.wrench.header.stamp = stamp
        fill_wrench(self.wrench, snap.ft_ext)
        return {**self.js, **self.poses, 'external_wrench': self.wrench}

    def cycle(self, data: bytes) -> None:
        """Unpickle one snapshot and publish every topic as a message (today's node)."""
        for key, msg in self.fill(pickle.loads(data)).items():
            self.pubs[key].publish(msg)


def main() -> None:
    """Parse the options, hold the CPU wake-up limit and run."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--iterations', type=int, default=20000,
                        help='calls per back-to-back measurement')
    parser.add_argument('--cycles', type=int, default=3000,
                        help='calls per variant of the measurements paced at 1 kHz')
    add_wake_latency_option(parser)
    args = parser.parse_args()
    with hold_wake_latency(args.cpu_wake_latency_us):
        run(args.iterations, args.cycles)


def run(n: int, cycles: int) -> None:
    """Run every measurement and print the table (``n`` calls back to back, ``cycles`` paced)."""
    snap = make_snapshot(1)
    ring = StateRing()
    writer, reader = RingWriter(ring.name), RingReader(ring.name)
    print(f'{"per call, us":58s} {"median":>8s} {"p99":>8s} {"cpu med":>8s} {"cpu p99":>8s}')
    print_row('loop: RingWriter.write(snapshot)', measure(lambda: writer.write(snap), n))
    print_row('loop: pickle.dumps(snapshot) (today, before the send)',
              measure(lambda: pickle.dumps(snap, pickle.HIGHEST_PROTOCOL), n))
    data = pickle.dumps(snap, pickle.HIGHEST_PROTOCOL)
    print_row('node: pickle.loads(snapshot) (today, after the recv)',
              measure(lambda: pickle.loads(data), n))

    def read_one() -> list:
        writer.write(snap)
        return reader.read()
    read = measure_paced({'read': (lambda: writer.write(snap), reader.read)}, n, 0.0)
    print_row('node: RingReader.read() of one record', read['read'])
    record = read_one()[0]

    rclpy.init()
    node = rclpy.create_node(NODE.strip('/'))
    pubs = {t.key: node.create_publisher(TYPES[t.msgtype], t.name, QoSProfile(depth=100))
            for t in CYCLE_TOPICS}
    kinds = {'sensor_msgs/msg/JointState': 'J', POSE_STAMPED: 'P', WRENCH_STAMPED: 'W'}
    sub = subprocess.Popen([sys.executable, '-c', SUBSCRIBER] + [
        f'{kinds[t.msgtype]}:{resolve(t.name, NODE)}' for t in CYCLE_TOPICS],
        stdout=subprocess.PIPE, text=True)
    sub.stdout.readline()
    deadline = time.monotonic() + 20.0
    while (not all(p.get_subscription_count() for p in pubs.values())
           and time.monotonic() < deadline):
        time.sleep(0.05)
    serializer = CycleSerializer(NAMES, FRAME)
    today = TodaysNode(pubs)
    msgs = today.fill(snap)
    nothing = (lambda: None)
    for key in ('joint_states', 'commanded_joint_states', 'tcp_pose', 'external_wrench'):
        serialize = serializer.serializers[key]
        msg, pub = msgs[key], pubs[key]
        cdr = serialize(record)
        print(f'-- {key} ({len(cdr)} bytes)')
        print_row('  ours: CDR from the ring record', measure(lambda: serialize(record), n))
        print_row('  rclpy serialize_message(msg)', measure(lambda: serialize_message(msg), n))
        paced = measure_paced({'msg': (nothing, lambda: pub.publish(msg)),
                               'bytes': (nothing, lambda: pub.publish(cdr))}, cycles)
        print_row('  publish(msg), once per ms', paced['msg'])
        print_row('  publish(bytes), once per ms', paced['bytes'])
    pub = pubs['joint_states']
    print_row('get_subscription_count()', measure(pub.get_subscription_count, n))
    print_row('fill the 7 messages from a snapshot (today)',
              measure(lambda: today.fill(snap), n // 4))

    def ours_cycle() -> None:
        for rec in reader.read():
            for key, serialize in serializer.serializers.items():
                pubs[key].publish(serialize(rec))
    print('-- one cycle, all seven topics subscribed, once per ms, the two in turn')
    paced = measure_paced({'ours': (lambda: writer.write(snap), ours_cycle),
                           'today': (nothing, lambda: today.cycle(data))}, cycles)
    print_row('  ours: read the record, 7 x (CDR + publish(bytes))', paced['ours'])
    print_row('  today: unpickle, 7 x (fill + publish(msg))', paced['today'])
    print(f'at 1 kHz, CPU: ours {paced["ours"]["cpu"]["median"] / 10:.1f} % of a core, today '
          f'{paced["today"]["cpu"]["median"] / 10:.1f} % (node side, without its wake-up and '
          'the socket)')
    print('-- ours, the records of N cycles published together every N ms (CPU per cycle)')
    for batch in (1, 2, 5, 10):
        figures = measure_paced({'batch': (lambda b=batch: [writer.write(snap)
                                                            for _ in range(b)], ours_cycle)},
                                max(200, cycles // batch), batch * 1e-3)['batch']
        per_cycle = {'median': figures['cpu']['median'] / batch,
                     'p99': figures['cpu']['p99'] / batch}
        print_row(f'  every {batch:2d} ms: {per_cycle["median"] / 10:5.1f} % of a core',
                  per_cycle)
    sub.terminate()
    sub.wait(10)
    node.destroy_node()
    rclpy.try_shutdown()
    writer.close()
    reader.close()
    ring.close()


if __name__ == '__main__':
    main()
