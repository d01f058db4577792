# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark the closed-form LWR4+ inverse kinematics against a numerical peer, same seeds.

One run, one fixed set of random reachable poses (FK of random joint vectors within the
limits, so each pose has a known solution with a known family and elbow angle) and one seed
per pose, 0.1 rad from that known solution in every joint (+-, random), given to every
solver:

- ours, default call ``inverse_kinematics(pose, seed)``: the solution nearest the seed over
  every elbow angle and family;
- ours with the known elbow angle given (``elbow_angle=psi``), and with psi and family;
- ours, batch (``inverse_kinematics_batch``) in those modes, time per pose;
- the peer: roboticstoolbox-python's C++ ``ik_LM`` on the same DH model (ETS and Robot
  front ends, default tolerance, and a tight tolerance for our accuracy), from the same seed.

Ours runs on the compiled kernel (:mod:`lwr4_fri_bridge.kinematics.fast`) when it is built
(``python setup.py build_ext --inplace`` for a source tree) and on the Python path otherwise;
the header says which. The single calls are also timed on the Python path (the kernel switched
off) in the same run, for the speed-up.

Success: no error, pose reproduced (1e-9 m and rad for ours and the tight peer, 1e-2 for the
peer's default tolerance) and every joint within the limits. "nearest": the answer is no
farther from the seed (weighted distance of :mod:`lwr4_fri_bridge.kinematics.nearest`) than
the known solution. The peer is optional and never a dependency of the package: install it
into a separate environment (``python -m venv /tmp/rtb && /tmp/rtb/bin/pip install
roboticstoolbox-python``) and run this file with that interpreter and ``PYTHONPATH`` at the
package. Timings are wall-clock medians of single calls (gc off); run on an idle machine.

Run: ``PYTHONPATH=. python benchmarks/bench_ik.py [--poses N]``.
"""

from __future__ import annotations

import argparse
import gc
import math
import statistics
import sys
import time
from typing import Callable

from lwr4_fri_bridge.kinematics import (DEFAULT_WEIGHTS, DH_ALPHA, DH_D, elbow_angle, Family,
                                        forward_kinematics, inverse_kinematics,
                                        inverse_kinematics_batch, solution_family)
from lwr4_fri_bridge.kinematics import fast
from lwr4_fri_bridge.robot_types import LWR4_LIMITS
import numpy as np

LOWER, UPPER = np.array(LWR4_LIMITS.lower), np.array(LWR4_LIMITS.upper)
WEIGHTS = np.array(DEFAULT_WEIGHTS)


def _pose_error(a: np.ndarray, b: np.ndarray) -> float:
    rel = a[:3, :3].T @ b[:3, :3]
    skew = 0.5 * np.linalg.norm([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0],
                                 rel[1, 0] - rel[0, 1]])
    return max(float(np.linalg.norm(a[:3, 3] - b[:3, 3])),
               math.atan2(skew, (np.trace(rel) - 1.0) / 2.0))


class Tally:
    """Timings, outcome counts and pose errors of one solver."""

    def __init__(self, name: str, tol: float) -> None:
        """Start empty; ``tol`` is the pose error that still counts as success (m and rad)."""
        self.name, self.tol = name, tol
        self.times_us: list[float] = []
        self.success = self.nearest = self.count = 0
        self.max_error = 0.0

    def record(self, q: np.ndarray | None, pose: np.ndarray, seed: np.ndarray,
               known: np.ndarray) -> None:
        """Count one answer ``q`` (None: failed) for ``pose`` from ``seed``."""
        self.count += 1
        if q is None or not np.all(np.isfinite(q)):
            return
        error = _pose_error(forward_kinematics(q), pose)
        if error > self.tol or np.any(q < LOWER) or np.any(q > UPPER):
            return
        self.success += 1
        self.max_error = max(self.max_error, error)
        if np.sum(WEIGHTS * (q - seed) ** 2) <= np.sum(WEIGHTS * (known - seed) ** 2) + 1e-9:
            self.nearest += 1

    def median_us(self) -> float:
        """Return the median time per pose, us."""
        return statistics.median(self.times_us)

    def row(self) -> str:
        """Return one line of the results table."""
        times = sorted(self.times_us)
        p99 = times[min(len(times) - 1, int(0.99 * len(times)))]
        n = max(self.count, 1)
        return (f'{self.name:<44} {self.median_us():9.2f} {p99:9.2f} '
                f'{100 * self.success / n:7.1f}% {100 * self.nearest / n:7.1f}% '
                f'{self.max_error:9.1e}')


def _time_calls(tally: Tally, solve: Callable[[int], np.ndarray | None], poses: np.ndarray,
                seeds: np.ndarray, truths: np.ndarray) -> None:
    answers = []
    gc.disable()
    try:
        for i in range(len(poses)):
            start = time.perf_counter_ns()
            try:
                q = solve(i)
            except Exception:  # noqa: B902 - a failure is a result here
                q = None
            tally.times_us.append((time.perf_counter_ns() - start) * 1e-3)
            answers.append(q)
    finally:
        gc.enable()
    for q, pose, seed, known in zip(answers, poses, seeds, truths):
        tally.record(q, pose, seed, known)


def _time_batch(tally: Tally, solve: Callable[[], object], poses: np.ndarray,
                seeds: np.ndarray, truths: np.ndarray, runs: int) -> None:
    for _ in range(runs):
        start = time.perf_counter_ns()
        out = solve()
        tally.times_us.append((time.perf_counter_ns() - start) * 1e-3 / len(poses))
    for q, ok, pose, seed, known in zip(out.q, out.ok, poses, seeds, truths):
        tally.record(q if ok else None, pose, seed, known)


def _peer() -> tuple[list[tuple[str, Callable[[np.ndarray, np.ndarray], object], float]], str]:
    """Return the peer's solvers (name, call(pose, seed), tol) on our DH table, or why not."""
    try:
        import roboticstoolbox as rtb
    except ImportError as err:
        return [], (f'roboticstoolbox-python is not installed ({err}); see the module '
                    f'docstring for a separate environment')
    ets = rtb.ETS()
    for d, alpha, lo, hi in zip(DH_D, DH_ALPHA, LOWER, UPPER):
        ets = ets * rtb.ET.Rz(qlim=[lo, hi])
        if d:
            ets = ets * rtb.ET.tz(d)
        if alpha:
            ets = ets * rtb.ET.Rx(alpha)
    robot = rtb.Robot(ets)
    check = np.array([0.1, -0.4, 0.3, 1.1, -0.2, 0.7, 0.5])
    if not np.allclose(ets.fkine(check).A, forward_kinematics(check), atol=1e-12):
        return [], 'the peer model does not match our forward kinematics'
    # Default settings (its tol bounds the squared residual: poses to about 1 mm / 1 mrad),
    # and a tight tol for our accuracy.
    return [('rtb ETS.ik_LM (C++, default tol)', lambda p, s: ets.ik_LM(p, q0=s), 1e-2),
            ('rtb Robot.ik_LM (C++, default tol)', lambda p, s: robot.ik_LM(p, q0=s), 1e-2),
            ('rtb ETS.ik_LM (C++, tol 1e-20)', lambda p, s: ets.ik_LM(p, q0=s, tol=1e-20),
             1e-9)], ''


def main() -> int:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--poses', type=int, default=2000, help='number of random poses')
    args = parser.parse_args()
    rng = np.random.default_rng(20260314)
    truths = rng.uniform(LOWER, UPPER, size=(args.poses, 7))
    seeds = truths + rng.choice([-0.1, 0.1], truths.shape)
    poses = np.array([forward_kinematics(q) for q in truths])
    psis = np.array([elbow_angle(q) for q in truths])
    families = np.array([solution_family(q) for q in truths])
    data = (poses, seeds, truths)

    for i in range(min(200, args.poses)):  # warm up caches and code paths
        inverse_kinematics(poses[i], seeds[i])
        inverse_kinematics(poses[i], seeds[i], elbow_angle=psis[i])

    ours = Tally('ours default (nearest, no psi, no family)', 1e-9)
    _time_calls(ours, lambda i: inverse_kinematics(poses[i], seeds[i]), *data)
    psi_only = Tally('ours elbow angle given', 1e-9)
    _time_calls(psi_only, lambda i: inverse_kinematics(poses[i], seeds[i],
                                                       elbow_angle=psis[i]), *data)
    psi_family = Tally('ours elbow angle and family given', 1e-9)
    _time_calls(psi_family, lambda i: inverse_kinematics(
        poses[i], seeds[i], elbow_angle=psis[i], family=Family(*families[i].tolist())), *data)
    batch_psi = Tally('ours batch, elbow angle given (per pose)', 1e-9)
    _time_batch(batch_psi, lambda: inverse_kinematics_batch(poses, seeds, elbow_angle=psis),
                *data, runs=5)
    batch_family = Tally('ours batch, psi and family (per pose)', 1e-9)
    _time_batch(batch_family, lambda: inverse_kinematics_batch(
        poses, seeds, elbow_angle=psis, family=families), *data, runs=5)
    batch_default = Tally('ours batch, default (per pose)', 1e-9)
    _time_batch(batch_default, lambda: inverse_kinematics_batch(poses, seeds), *data, runs=3)
    results = [ours, psi_only, psi_family, batch_psi, batch_family, batch_default]
    kernel, fast.KERNEL = fast.KERNEL, None
    try:  # the same single calls on the Python path
        if kernel is not None:
            py_default = Tally('ours default, Python path', 1e-9)
            _time_calls(py_default, lambda i: inverse_kinematics(poses[i], seeds[i]), *data)
            py_psi = Tally('ours elbow angle given, Python path', 1e-9)
            _time_calls(py_psi, lambda i: inverse_kinematics(poses[i], seeds[i],
                                                             elbow_angle=psis[i]), *data)
            results += [py_default, py_psi]
    finally:
        fast.KERNEL = kernel

    peers, why_not = _peer()
    peer_tallies = []
    for name, call, tol in peers:
        for i in range(min(100, args.poses)):
            call(poses[i], seeds[i])

        def solve(i: int, call: Callable[[np.ndarray, np.ndarray], object] = call
                  ) -> np.ndarray | None:
            sol = call(poses[i], seeds[i])
            return np.asarray(sol.q) if sol.success else None

        tally = Tally(name, tol)
        _time_calls(tally, solve, *data)
        results.append(tally)
        peer_tallies.append(tally)

    print(f'{args.poses} random reachable poses (FK of random joint vectors within limits), '
          f'seeds 0.1 rad from the known solution in every joint, Python '
          f'{sys.version.split()[0]}, numpy {np.__version__}')
    print('ours: ' + ('compiled kernel ' + str(getattr(kernel, '__file__', '?'))
                      if kernel is not None else 'Python path (the kernel is not built)'))
    print("success: solver says so, pose within the row's tolerance, joints within limits; "
          'nearest: no farther from the seed than the known solution (weighted); max err: '
          'worst pose error of a success (m or rad)')
    print(f'{"solver":<44} {"median us":>9} {"p99 us":>9} {"success":>8} {"nearest":>8} '
          f'{"max err":>9}')
    for tally in results:
        print(tally.row())
    print('(batch: median over the runs of the whole batch, per pose: a mean over the poses, '
          "beside the single calls' medians)")
    print(f'batch per pose / single call: default '
          f'{batch_default.median_us() / ours.median_us():5.3f}, elbow angle given '
          f'{batch_psi.median_us() / psi_only.median_us():5.3f}, psi and family '
          f'{batch_family.median_us() / psi_family.median_us():5.3f} (target <= 0.1)')
    if not peer_tallies:
        print(f'peer not measured: {why_not}')
        return 0
    print('ratios, our median / the peer median (targets: default <= 0.5, elbow angle given '
          '<= 0.25, batch per pose <= 0.1):')
    for peer in peer_tallies:
        print(f'  vs {peer.name:<36} default {ours.median_us() / peer.median_us():5.2f}  '
              f'psi {psi_only.median_us() / peer.median_us():5.2f}  '
              f'psi+family {psi_family.median_us() / peer.median_us():5.2f}  '
              f'batch psi {batch_psi.median_us() / peer.median_us():5.3f}  '
              f'batch psi+family {batch_family.median_us() / peer.median_us():5.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
