# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark the closed-form LWR4+ inverse kinematics against a numerical peer.

One run, one fixed set of random reachable poses (FK of random joint vectors within the
limits, so each pose has a known family and elbow angle), one fixed seed for every solver:

- ours, per call: ``inverse_kinematics(pose, seed, elbow_angle=psi, family=f)``;
- ours, per call without a redundancy request (the seed's psi is held);
- ours, batch: ``inverse_kinematics_batch`` over all poses, time per pose;
- the peer: roboticstoolbox-python's C++ ``ik_LM`` on the same DH model (ETS and Robot
  front ends), from the same seed. It cannot be told a family or an elbow angle, so its
  match rates show how often it lands on the one asked for.

Success means: no error, pose reproduced (1e-9 m and rad for ours, the peer's own 1e-6
tolerance for the peer) and every joint within the limits. The peer is optional: install it
into the venv only (``.venv/bin/pip install roboticstoolbox-python``), never into setup.py.

Run: ``.venv/bin/python benchmarks/bench_ik.py [--poses N]``.
"""

from __future__ import annotations

import argparse
import gc
import math
import statistics
import sys
import time
from typing import Callable

from lwr4_fri_bridge.kinematics import (DH_ALPHA, DH_D, elbow_angle, forward_kinematics,
                                        inverse_kinematics, inverse_kinematics_batch,
                                        solution_family)
from lwr4_fri_bridge.robot_types import LWR4_LIMITS
import numpy as np

SEED_Q = np.array([0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0])
LOWER, UPPER = np.array(LWR4_LIMITS.lower), np.array(LWR4_LIMITS.upper)
PSI_MATCH_RAD = 1e-2


def _pose_error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    rel = a[:3, :3].T @ b[:3, :3]
    skew = 0.5 * np.linalg.norm([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0],
                                 rel[1, 0] - rel[0, 1]])
    return (float(np.linalg.norm(a[:3, 3] - b[:3, 3])),
            math.atan2(skew, (np.trace(rel) - 1.0) / 2.0))


class Tally:
    """Timings, outcome counts and pose errors of one solver."""

    def __init__(self, name: str, tol: float) -> None:
        """Start empty; ``tol`` is the pose error that still counts as success (m and rad)."""
        self.name, self.tol = name, tol
        self.times_us: list[float] = []
        self.success = self.family = self.psi = 0
        self.count = 0
        self.max_error = 0.0

    def record(self, q: np.ndarray | None, pose: np.ndarray, want_family: tuple[int, ...],
               want_psi: float) -> None:
        """Count one answer ``q`` (None: failed) for ``pose`` against what was asked for."""
        self.count += 1
        if q is None or not np.all(np.isfinite(q)):
            return
        error = max(_pose_error(forward_kinematics(q), pose))
        if error > self.tol or np.any(q < LOWER) or np.any(q > UPPER):
            return
        self.success += 1
        self.max_error = max(self.max_error, error)
        if solution_family(q) == want_family:
            self.family += 1
            if abs(math.remainder(elbow_angle(q) - want_psi, 2 * math.pi)) < PSI_MATCH_RAD:
                self.psi += 1

    def median_us(self) -> float:
        """Return the median time per pose, us."""
        return statistics.median(self.times_us)

    def row(self) -> str:
        """Return one line of the results table."""
        times = sorted(self.times_us)
        p99 = times[min(len(times) - 1, int(0.99 * len(times)))]
        n = max(self.count, 1)
        return (f'{self.name:<40} {self.median_us():9.2f} {p99:9.2f} '
                f'{100 * self.success / n:7.1f}% {100 * self.family / n:7.1f}% '
                f'{100 * self.psi / n:7.1f}% {self.max_error:9.1e}')


def _time_calls(tally: Tally, solve: Callable[[int], np.ndarray | None], poses: np.ndarray,
                wants: list[tuple[tuple[int, ...], float]]) -> None:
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
    for q, pose, (family, psi) in zip(answers, poses, wants):
        tally.record(q, pose, family, psi)


def _peer() -> tuple[list[tuple[str, Callable[[np.ndarray], object], float]], str]:
    """Return the peer's solvers (name, call, tol) on our DH table, or a reason why not."""
    try:
        import roboticstoolbox as rtb
    except ImportError as err:
        return [], (f'roboticstoolbox-python is not installed ({err}); install it into the '
                    f'venv with .venv/bin/pip install roboticstoolbox-python')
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
    # Default settings (its tol bounds the squared residual, so poses come back to about
    # 1 mm / 1 mrad), and a tight tol for a like-for-like accuracy.
    return [('rtb ETS.ik_LM (C++, default tol)', lambda pose: ets.ik_LM(pose, q0=SEED_Q), 1e-2),
            ('rtb Robot.ik_LM (C++, default tol)', lambda pose: robot.ik_LM(pose, q0=SEED_Q),
             1e-2),
            ('rtb ETS.ik_LM (C++, tol 1e-20)',
             lambda pose: ets.ik_LM(pose, q0=SEED_Q, tol=1e-20), 1e-9)], ''


def main() -> int:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--poses', type=int, default=2000, help='number of random poses')
    args = parser.parse_args()
    rng = np.random.default_rng(20260314)
    truths = rng.uniform(LOWER, UPPER, size=(args.poses, 7))
    poses = np.array([forward_kinematics(q) for q in truths])
    psis = np.array([elbow_angle(q) for q in truths])
    families = [solution_family(q) for q in truths]

    # Warm up caches and code paths.
    for i in range(min(200, args.poses)):
        inverse_kinematics(poses[i], SEED_Q, elbow_angle=psis[i], family=families[i])

    wants = list(zip(families, psis.tolist()))
    results = []
    ours = Tally('ours inverse_kinematics (psi + family)', 1e-9)
    _time_calls(ours, lambda i: inverse_kinematics(poses[i], SEED_Q, elbow_angle=psis[i],
                                                   family=families[i]), poses, wants)
    results.append(ours)
    # Seed mode: a seed near the truth, nothing requested; asked for = the seed's psi.
    near = truths + rng.normal(0.0, 0.02, truths.shape)
    seeded = Tally("ours inverse_kinematics (seed's psi)", 1e-9)
    _time_calls(seeded, lambda i: inverse_kinematics(poses[i], near[i]), poses,
                [(solution_family(q), elbow_angle(q)) for q in near])
    results.append(seeded)

    batch = Tally('ours inverse_kinematics_batch (per pose)', 1e-9)
    fam_array = np.array(families)
    for _ in range(5):
        start = time.perf_counter_ns()
        out = inverse_kinematics_batch(poses, SEED_Q, elbow_angle=psis, family=fam_array)
        batch.times_us.append((time.perf_counter_ns() - start) * 1e-3 / args.poses)
    for q, ok, pose, (family, psi) in zip(out.q, out.ok, poses, wants):
        batch.record(q if ok else None, pose, family, psi)
    results.append(batch)

    peers, why_not = _peer()
    peer_tallies = []
    for name, call, tol in peers:
        for i in range(min(100, args.poses)):
            call(poses[i])

        def solve(i: int, call: Callable[[np.ndarray], object] = call) -> np.ndarray | None:
            sol = call(poses[i])
            return np.asarray(sol.q) if sol.success else None

        tally = Tally(name, tol)
        _time_calls(tally, solve, poses, wants)
        results.append(tally)
        peer_tallies.append(tally)

    print(f'{args.poses} random reachable poses (FK of random joint vectors within limits), '
          f'fixed seed q0 = {SEED_Q.tolist()}, Python {sys.version.split()[0]}, '
          f'numpy {np.__version__}')
    print("success: solver says so, pose within the row's tolerance, joints within limits; "
          'family / fam+psi: the family (and elbow angle within '
          f'{PSI_MATCH_RAD} rad) asked for; max err: worst pose error of a success (m or rad)')
    print(f'{"solver":<40} {"median us":>9} {"p99 us":>9} {"success":>8} {"family":>8} '
          f'{"fam+psi":>8} {"max err":>9}')
    for tally in results:
        print(tally.row())
    print('(batch: median and p99 over 5 runs of the whole batch, per pose)')
    if not peer_tallies:
        print(f'peer not measured: {why_not}')
        return 0
    fastest = min((t for t in peer_tallies if t.success), key=Tally.median_us,
                  default=peer_tallies[0])
    print(f'fastest peer: {fastest.name}, median {fastest.median_us():.2f} us')
    per_call = fastest.median_us() / ours.median_us()
    per_pose = fastest.median_us() / batch.median_us()
    print(f'ratio peer median / ours per call:       {per_call:6.1f}x  (target >= 2x)')
    print(f'ratio peer median / ours batch per pose: {per_pose:6.1f}x  (target >= 10x)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
