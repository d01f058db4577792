# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Per-cycle cost of every motion type and of the command guard (Python, one core).

Each case is stepped at dt = 1 ms for a few seconds of motion, as the control loop would,
and the wall time of each call is recorded with ``time.perf_counter_ns``. Printed per case:
median, p99 and max in microseconds, and what the case does per cycle. Cases that re-plan
(a target change, a reference corner, an override change) have those cycles in their tail,
which is the number to compare with the loop's budget.

Usage: ``python benchmarks/bench_motion.py [--repeat 3]`` (the best of the repeats is shown,
to leave out other load on the machine).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import gc
import math
import statistics
import time

from lwr4_fri_bridge.kinematics import forward_kinematics
from lwr4_fri_bridge.motion import (CartesianJog, CommandGuard, JointJog, JointMotion,
                                    JointStream, LinearMotion, LinearPath, MotionLimits,
                                    StopMotion)

DT = 0.001
LIMITS = MotionLimits.default()
Q0 = [0.1, 0.6, 0.2, -1.3, 0.3, 0.9, 0.1]
GOAL = [1.0, -0.5, 0.8, 0.5, 1.5, -0.5, 2.0]


def _time(step: Callable[[int], object], cycles: int) -> list[float]:
    """Return the duration of each call ``step(k)``, microseconds."""
    out = []
    clock = time.perf_counter_ns
    gc.disable()  # the loop would run without collections in the cycle too
    try:
        for k in range(cycles):
            t0 = clock()
            step(k)
            out.append((clock() - t0) * 1e-3)
    finally:
        gc.enable()
    return out


def case_joint_move() -> tuple[str, Callable[[int], object], int]:
    m = JointMotion(LIMITS, DT, Q0, GOAL)
    return 'JointMotion: sample the plan (set_target every 500 ms)', (
        lambda k: (k % 500 == 250 and m.set_target(GOAL if k % 1000 < 500 else Q0),
                   m.step())), 3000


def case_joint_override() -> tuple[str, Callable[[int], object], int]:
    m = JointMotion(LIMITS, DT, Q0, GOAL)
    return 'JointMotion: override 100/40 % every 200 ms', (
        lambda k: (k % 200 == 100 and m.set_override(0.4 if k % 400 < 200 else 1.0),
                   m.step())), 3000


def case_stream() -> tuple[str, Callable[[int], object], int]:
    m = JointStream(LIMITS, DT, Q0)

    def step(k: int) -> object:
        if k % 10 == 0:
            t = k * DT
            m.set_target([Q0[i] + 0.2 * math.sin(1.5 * t + i) - 0.2 * math.sin(i)
                          for i in range(7)])
        return m.step()
    return 'JointStream: targets at 100 Hz (set_target + step)', step, 4000


def case_stop() -> tuple[str, Callable[[int], object], int]:
    first = JointMotion(LIMITS, DT, Q0, GOAL)
    for _ in range(400):
        first.step()
    m = StopMotion(LIMITS, DT, first.setpoint)
    return 'StopMotion: sample the stop', lambda k: m.step(), 600


def case_joint_jog() -> tuple[str, Callable[[int], object], int]:
    m = JointJog(LIMITS, DT, Q0)
    return 'JointJog: command every 20 ms (dead-man refresh)', (
        lambda k: (k % 20 == 0 and m.command([0.3, -0.2, 0.2, 0.3, 0.1, -0.2, 0.5]),
                   m.step())), 2000


def case_lin() -> tuple[str, Callable[[int], object], int]:
    goal = forward_kinematics(Q0)
    goal[:3, 3] += (0.15, -0.25, 0.1)
    m = LinearMotion(LinearPath.plan(LIMITS, Q0, goal), DT)
    return 'LinearMotion: 1-D Ruckig + slerp + IK every cycle', lambda k: m.step(), 1300


def case_cartesian_jog() -> tuple[str, Callable[[int], object], int]:
    m = CartesianJog(LIMITS, DT, Q0)
    return 'CartesianJog: twist + IK + inner guard every cycle', (
        lambda k: (k % 20 == 0 and m.command([0.1, 0.0, 0.05, 0.0, 0.0, 0.2]),
                   m.step())), 1500


def case_guard() -> tuple[str, Callable[[int], object], int]:
    m = JointMotion(LIMITS, DT, Q0, GOAL)
    commands = [list(m.step().q) for _ in range(1600)]
    g = CommandGuard(LIMITS, DT)
    g.reset(Q0)
    return 'CommandGuard.check: a valid stream (no trip)', lambda k: g.check(commands[k]), 1600


def case_guard_near_limit() -> tuple[str, Callable[[int], object], int]:
    m = JointMotion(LIMITS, DT, Q0, [u - 1e-6 for u in LIMITS.upper])
    commands = [list(m.step().q) for _ in range(2000)]
    g = CommandGuard(LIMITS, DT)
    g.reset(Q0)
    return 'CommandGuard.check: into the range ends (stop distances)', (
        lambda k: g.check(commands[k])), 2000


CASES = [case_joint_move, case_joint_override, case_stream, case_stop, case_joint_jog,
         case_lin, case_cartesian_jog, case_guard, case_guard_near_limit]


def main() -> None:
    """Run every case ``--repeat`` times and print the best median/p99/max of each."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=3, help='runs per case (best shown)')
    args = parser.parse_args()
    print(f'{"case":58s} {"median":>8s} {"p99":>8s} {"max":>8s}   (us per cycle, dt = 1 ms)')
    for make in CASES:
        best: tuple[float, float, float] | None = None
        name = ''
        for _ in range(max(1, args.repeat)):
            name, step, cycles = make()
            times = sorted(_time(step, cycles))
            row = (statistics.median(times), times[int(0.99 * (len(times) - 1))], times[-1])
            if best is None or row[1] < best[1]:
                best = row
        assert best is not None
        print(f'{name:58s} {best[0]:8.1f} {best[1]:8.1f} {best[2]:8.1f}')


if __name__ == '__main__':
    main()
