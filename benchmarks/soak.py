# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Soak: the node for ``--minutes`` at 1 ms under random goal storms from three client nodes.

In one run, in this order:

1. the echo floor (``bench_common.echo_floor``, command mode) for ``--echo-seconds``, on the
   CPU and at the priority the node's loop process gets (``loop_scheduling`` auto): the
   missed answers and fallbacks of a remote as fast as a bare UDP echo on this machine now;
2. the node (its loop process inside) at the simulator (1 ms, ``--record`` of every command
   and cycle), ``lwr4_record --node`` beside it, and three client processes (``soak.py
   client``), each its own ROS node sending a random storm: joint goals, PTP goals, LINs
   (``~/move_linear``), joint and Cartesian jogs (at 50 Hz, then let go), streamed targets
   and trajectories, a pause of 0.1-1.5 s between two, all inside a safe box of joints.

Printed: the RSS of every process (node, loop, simulator, recorder, clients) every
``--sample-s`` and its growth over the run; missed answers and fallbacks against the echo
floor (per 10k cycles, per minute); the goals each client sent by kind and how each stamped
one ended on ``~/motion_status`` (or that no end was seen: a status message overwritten by
another client's within 50 ms); the bag's cycles and losses; and the limit checks of the
whole simulator record, as ``test_control_loop.assert_within_limits`` judges the in-time
answers (each judged by the measurement it answers).

Usage: ``python benchmarks/soak.py [--minutes 30] [--echo-seconds 60]`` (not a test).
"""

from __future__ import annotations

import argparse
from collections import Counter
import json
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH.parent / 'test'))

from bench_common import echo_floor, fallbacks, RingTap, start_simulator  # noqa: E402
from bench_node import _children, _count_bag, _free_port, NODE, scheduled_as  # noqa: E402
from lwr4_fri_bridge.motion import stream_violations  # noqa: E402
from lwr4_fri_bridge.realtime import plan_loop_scheduling  # noqa: E402
from lwr4_fri_bridge.sim.krc import CommandStatus  # noqa: E402
import numpy as np  # noqa: E402
from test_control_loop import _runs, LIMITS  # noqa: E402

#: The joints every goal stays within, rad, FRI order (far from limits and singularities).
SAFE_BOX = ((-0.8, 0.8), (0.2, 0.8), (-0.5, 0.5), (-1.6, -0.6), (-0.5, 0.5), (0.3, 1.0),
            (-0.5, 0.5))
KINDS = ('joint', 'ptp', 'lin', 'jog_joint', 'jog_twist', 'stream', 'trajectory')
DONE = ('SUCCEEDED', 'FAILED', 'CANCELLED', 'REFUSED')


# -- a client node -----------------------------------------------------------------------
def client(index: int, seconds: float, seed: int, out: str) -> None:
    """Send a random goal storm for ``seconds``; write what was sent and how it ended."""
    import rclpy
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from lwr4_fri_bridge.kinematics import forward_kinematics
    from lwr4_fri_bridge.kinematics.pose import quaternion_from_matrix
    from nav_msgs.srv import GetPlan
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from diagnostic_msgs.msg import DiagnosticStatus
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    rclpy.init()
    node = rclpy.create_node(f'soak_client_{index}')
    rng = random.Random(seed)
    ends: dict[int, str] = {}

    def on_status(msg) -> None:
        v = {kv.key: kv.value for kv in msg.values}
        stamp = int(v.get('last_goal_stamp_ns', '0') or 0)
        if stamp in ends and v.get('last_outcome') in DONE:
            ends[stamp] = v['last_outcome']
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(DiagnosticStatus, f'{NODE}/motion_status', on_status, latched)
    pubs = {'joint': node.create_publisher(JointState, f'{NODE}/joint_command', 10),
            'ptp': node.create_publisher(PoseStamped, f'{NODE}/cartesian_goal', 10),
            'jog_joint': node.create_publisher(JointState, f'{NODE}/jog/joint', 10),
            'jog_twist': node.create_publisher(TwistStamped, f'{NODE}/jog/twist', 10),
            'stream': node.create_publisher(Float64MultiArray, f'{NODE}/commands', 10),
            'trajectory': node.create_publisher(JointTrajectory, f'{NODE}/joint_trajectory',
                                                10)}
    lin = node.create_client(GetPlan, f'{NODE}/move_linear')
    lin.wait_for_service(timeout_sec=30.0)
    sent: Counter = Counter()
    lin_refused = 0

    def spin(s: float) -> None:
        end = time.monotonic() + s
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.005)

    def joints() -> list[float]:
        return [rng.uniform(lo, hi) for lo, hi in SAFE_BOX]

    def stamped(msg, stamp: int) -> None:
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        ends[stamp] = ''

    def pose(q: list[float]) -> PoseStamped:
        m = forward_kinematics(q)
        msg = PoseStamped()
        p, o = msg.pose.position, msg.pose.orientation
        p.x, p.y, p.z = (float(v) for v in m[:3, 3])
        o.x, o.y, o.z, o.w = (float(v) for v in quaternion_from_matrix(m))
        return msg

    print('ready', flush=True)
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        kind = rng.choice(KINDS)
        sent[kind] += 1
        stamp = time.time_ns()
        if kind == 'joint':
            msg = JointState(position=joints())
            stamped(msg, stamp)
            pubs[kind].publish(msg)
        elif kind == 'ptp':
            msg = pose(joints())
            stamped(msg, stamp)
            pubs[kind].publish(msg)
        elif kind == 'lin':
            goal = pose(joints())
            stamped(goal, stamp)
            future = lin.call_async(GetPlan.Request(goal=goal))
            end = time.monotonic() + 10.0
            while not future.done() and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.01)
            lin_refused += bool(future.done() and not future.result().plan.poses)
        elif kind in ('jog_joint', 'jog_twist', 'stream'):
            axis, speed = rng.randrange(6), rng.uniform(-0.2, 0.2)
            target = joints()
            for _ in range(rng.randint(10, 50)):  # 0.2-1 s at 50 Hz, then let go
                if kind == 'jog_joint':
                    v = [0.0] * 7
                    v[axis] = speed
                    pubs[kind].publish(JointState(velocity=v))
                elif kind == 'jog_twist':
                    msg = TwistStamped()
                    setattr(msg.twist.linear, 'xyz'[axis % 3], 0.25 * speed)
                    pubs[kind].publish(msg)
                else:
                    pubs[kind].publish(Float64MultiArray(data=target))
                spin(0.02)
        else:
            msg = JointTrajectory()
            for k in range(rng.randint(1, 3)):
                pt = JointTrajectoryPoint(positions=joints())
                pt.time_from_start.sec = 3 * (k + 1)
                msg.points.append(pt)
            stamped(msg, stamp)
            pubs[kind].publish(msg)
        spin(rng.uniform(0.1, 1.5))
    spin(3.0)  # the last goals' ends
    outcome = Counter(v or 'no end seen' for v in ends.values())
    with open(out, 'w', encoding='utf-8') as f:
        json.dump({'sent': sent, 'outcomes': outcome, 'lin_refused_by_service': lin_refused},
                  f)
    node.destroy_node()
    rclpy.try_shutdown()


# -- the run ------------------------------------------------------------------------------
def rss_mb(pid: int) -> float:
    """Return the resident set size of a process, MB (0 if it is gone)."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


class RssSampler:
    """Sample the RSS of named processes every ``period_s`` in a thread; print each row."""

    def __init__(self, pids: dict[str, int], period_s: float) -> None:
        """Start sampling now."""
        self.pids, self.rows, self._t0 = pids, [], time.monotonic()
        self._stop = threading.Event()
        print('RSS, MB: t_s ' + ' '.join(f'{name:>10s}' for name in pids), flush=True)
        self._thread = threading.Thread(target=self._run, args=(period_s,), daemon=True)
        self._thread.start()

    def _run(self, period_s: float) -> None:
        while True:
            row = [rss_mb(pid) for pid in self.pids.values()]
            self.rows.append(row)
            print(f'RSS, MB: {time.monotonic() - self._t0:5.0f} '
                  + ' '.join(f'{v:10.1f}' for v in row), flush=True)
            if self._stop.wait(period_s):
                return

    def close(self) -> str:
        """Stop; return each process's RSS at the first sample, the last and its peak."""
        self._stop.set()
        self._thread.join()
        rows = np.array([r for r in self.rows if all(r)] or self.rows)
        return '; '.join(f'{name} {rows[0, i]:.1f} -> {rows[-1, i]:.1f} '
                         f'(max {rows[:, i].max():.1f})' for i, name in enumerate(self.pids))


def start_recorder(bag: Path, timeout_s: float = 60.0) -> tuple[subprocess.Popen, str]:
    """Start ``lwr4_record --node`` once the node answers with its ring; return it and the ring."""
    deadline = time.monotonic() + timeout_s
    while True:
        proc = subprocess.Popen([sys.executable, '-m', 'lwr4_fri_bridge.ros.recorder', '-o',
                                 str(bag), '--node', NODE], stdout=subprocess.PIPE, text=True)
        line = proc.stdout.readline()
        if 'recording ring' in line:
            return proc, line.split('recording ring', 1)[1].split()[0]
        proc.wait(timeout=30.0)  # the node is not up yet: it has no state_ring parameter
        if time.monotonic() > deadline:
            raise RuntimeError(f'lwr4_record did not start: {line!r}')
        time.sleep(1.0)


def limit_checks(rec: dict, dt: float) -> dict:
    """Judge the whole record's in-time answers as assert_within_limits does; count what fails."""
    in_time = rec['cmd_status'] == CommandStatus.IN_TIME
    rec = {k: (v[in_time] if k.startswith('cmd_') else v) for k, v in rec.items()}
    runs = _runs(rec)
    problems = [p for run in runs for p in stream_violations(run, dt, LIMITS, quantised=True)]
    refl = rec['cmd_refl_seq'].astype(np.int64)
    cycles = np.maximum(1, np.diff(refl) & 0xFFFF)[:, None]
    steps = np.abs(np.diff(rec['cmd_jnt_pos'].astype(np.float64), axis=0)) / cycles
    ratio = steps / (np.array(LIMITS.velocity) * dt)
    return {'commands judged': int(len(refl)), 'in runs': sum(len(r) for r in runs),
            'runs': len(runs), 'violations': len(problems), 'first': problems[:3],
            'largest step / (v_max dt)': round(float(ratio.max()), 4) if len(ratio) else 0.0}


def main() -> None:
    """Run the echo floor, then the soak; print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    if len(sys.argv) > 1 and sys.argv[1] == 'client':
        client(int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]), sys.argv[5])
        return
    parser.add_argument('--minutes', type=float, default=30.0)
    parser.add_argument('--echo-seconds', type=float, default=60.0)
    parser.add_argument('--sample-s', type=float, default=30.0, help='RSS sampling period, s')
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args()
    seconds = 60.0 * args.minutes
    print(f'machine: {os.cpu_count()} cores; soak {args.minutes:g} min at 1 ms, echo floor '
          f'{args.echo_seconds:g} s', flush=True)
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        plan = plan_loop_scheduling('auto')  # the node's default: the floor runs the same way
        with scheduled_as(plan) as how:
            floor = echo_floor(args.echo_seconds, tmp / 'echo.json', command_mode=True)
        print(f'echo floor ran on {how}', flush=True)
        port = _free_port()
        node = subprocess.Popen([sys.executable, '-m', 'lwr4_fri_bridge.ros.node', '--ros-args',
                                 '-p', f'fri_port:={port}', '-p', 'bind_address:=127.0.0.1'])
        procs: list[subprocess.Popen] = [node]
        try:
            recorder, ring = start_recorder(tmp / 'bag')
            procs.append(recorder)
            tap = RingTap(ring, 'stamp_ns')
            sim = start_simulator(port, seconds + 10.0, tmp / 'soak.json',
                                  extra=('--record', str(tmp / 'soak.npz')))
            procs.append(sim)
            time.sleep(3.0)
            clients = []
            for k in range(3):
                proc = subprocess.Popen([sys.executable, __file__, 'client', str(k),
                                         str(seconds), str(args.seed + k),
                                         str(tmp / f'client{k}.json')],
                                        stdout=subprocess.PIPE, text=True)
                procs.append(proc)
                assert proc.stdout.readline().strip() == 'ready', f'client {k} did not start'
                clients.append(proc)
            pids = {'node': node.pid, 'loop': _children(node.pid)[0] if _children(node.pid)
                    else 0, 'simulator': sim.pid, 'recorder': recorder.pid,
                    **{f'client{k}': p.pid for k, p in enumerate(clients)}}
            sampler = RssSampler(pids, args.sample_s)
            for proc in clients:
                proc.wait(timeout=seconds + 120.0)
            rss = sampler.close()
            sim.wait(timeout=seconds + 60.0)
            stamps = tap.close()
            recorder.send_signal(signal.SIGINT)
            recorder.wait(timeout=300.0)
            bag = _count_bag(tmp / 'bag', stamps)
        finally:
            for proc in procs:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
                    try:
                        proc.wait(timeout=30.0)
                    except subprocess.TimeoutExpired:
                        proc.kill()
        soak = json.loads((tmp / 'soak.json').read_text())
        with np.load(tmp / 'soak.npz') as data:
            limits = limit_checks({k: data[k] for k in data.files}, 1e-3)
        results = [json.loads((tmp / f'client{k}.json').read_text()) for k in range(3)]
    print(f'RSS over the run, MB: {rss}')
    for what, s in (('echo floor (command mode)', floor), ('soak', soak)):
        print(f'{what}: {s["cycles_sent"]} cycles, missed {s["missed"]} '
              f'({10_000 * s["missed"] / max(1, s["cycles_sent"]):.2f} per 10k), fallbacks '
              f'{fallbacks(s)} ({60.0 * fallbacks(s) / s["duration_s"]:.2f}/min), latency p99 '
              f'{s["latency_us"]["p99"]:.0f} us, sessions {s.get("sessions")}')
    reasons = Counter(t['reason'] for t in soak['transitions'] if t['phase'] == 'FAULT')
    print(f"soak fallbacks by the KRC's reason: {dict(reasons)}; limit violations the KRC "
          f'saw: {len(soak["limit_violations"])}')
    sent, ends = Counter(), Counter()
    for k, r in enumerate(results):
        sent.update(r['sent'])
        ends.update(r['outcomes'])
        print(f'client{k}: sent {dict(r["sent"])}; stamped goals ended {dict(r["outcomes"])}; '
              f'LINs refused by the service {r["lin_refused_by_service"]}')
    print(f'all clients: sent {sum(sent.values())} {dict(sent)}; stamped goals by outcome '
          f'{dict(ends)}')
    print(f'bag: {bag}')
    print(f'limit checks on the whole simulator record: {limits}')


if __name__ == '__main__':
    main()
