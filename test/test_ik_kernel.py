# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The compiled inverse kinematics kernel gives the Python reference's answers and refusals.

The kernel is built here from ``setup.py`` (into a temporary directory, with the interpreter
running the tests) and compared with :func:`lwr4_fri_bridge.kinematics.solve.solve_reference`
on thousands of random poses and seeds: same solution, family and elbow angle to 1e-12, and
None wherever the reference raises. The public API is then run with this kernel installed
(``fast.KERNEL``), with the same nearest-solution test as ``test_kinematics``.
"""

import importlib.util
import math
from pathlib import Path
import subprocess
import sys
import threading

from lwr4_fri_bridge.errors import JointLimitError, KinematicsError, UnreachableError
from lwr4_fri_bridge.kinematics import chain, fast
from lwr4_fri_bridge.kinematics import (DEFAULT_WEIGHTS, Family, forward_kinematics,
                                        inverse_kinematics, inverse_kinematics_batch,
                                        rotation_from_abc, solution_family)
from lwr4_fri_bridge.kinematics.solve import best_solution, solve_reference
from lwr4_fri_bridge.robot_types import JointLimits, LWR4_LIMITS
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
LOWER, UPPER = np.array(LWR4_LIMITS.lower), np.array(LWR4_LIMITS.upper)
TOOL = np.array([[0.0, -1.0, 0.0, 0.03], [1.0, 0.0, 0.0, -0.02], [0.0, 0.0, 1.0, 0.15],
                 [0.0, 0.0, 0.0, 1.0]])


@pytest.fixture(scope='module')
def kernel(tmp_path_factory):
    """Build the extension from setup.py and load it (not from the source tree)."""
    out = tmp_path_factory.mktemp('ik_kernel')
    result = subprocess.run(
        [sys.executable, 'setup.py', '-q', 'build_ext', '--build-lib', str(out),
         '--build-temp', str(out / 'tmp')],
        cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    path = next(out.rglob('_ik_kernel*.so'))
    spec = importlib.util.spec_from_file_location('lwr4_fri_bridge.kinematics._ik_kernel', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def with_kernel(kernel, monkeypatch):
    """Let the public API use the freshly built kernel."""
    monkeypatch.setattr(fast, 'KERNEL', kernel)
    return kernel


def _configurations(rng, n):
    """Random joint vectors within the limits, every tenth one at or near a singularity."""
    qs = rng.uniform(LOWER, UPPER, size=(n, 7))
    for i in range(0, n, 10):
        kind = (i // 10) % 5
        if kind == 0:
            qs[i, 5] = 0.0                              # wrist singular
        elif kind == 1:
            qs[i, 1] = rng.uniform(-1e-6, 1e-6)         # elbow near the A1 axis
        elif kind == 2:
            qs[i, 3] = 0.0                              # stretched
        elif kind == 3:
            qs[i, 1], qs[i, 5] = 0.0, rng.uniform(-1e-4, 1e-4)
        else:
            qs[i, 3] = rng.uniform(-0.02, 0.02)         # near full reach
    return qs


def _seeds(rng, qs):
    """Half 0.1 rad from the known solution (every joint, +-), half anywhere in range."""
    seeds = qs + rng.choice([-0.1, 0.1], qs.shape)
    far = rng.uniform(LOWER, UPPER, size=qs.shape)
    seeds[1::2] = far[1::2]
    return seeds


def _compare(kernel, pose, seed, tool=None, psi=None, family=None, weights=None,
             limits=LWR4_LIMITS):
    """Assert that the kernel and the reference agree on one call; return the outcome."""
    try:
        ref = solve_reference(pose, seed, tool=tool, elbow_angle=psi, family=family,
                              weights=weights, limits=limits)
    except KinematicsError:
        ref = None
    w = DEFAULT_WEIGHTS if weights is None else weights
    got = kernel.solve(pose, tool, seed, w, limits.lower, limits.upper, family, psi)
    if ref is None:
        assert got is None, (pose, seed, psi, family, got)
        return 'refused'
    assert got is not None, (pose, seed, psi, family)
    cost, q, sh, el, wr, got_psi = got
    np.testing.assert_allclose(q, ref[1], rtol=0.0, atol=1e-12)
    assert Family(sh, el, wr) == ref[2]
    assert abs(got_psi - ref[3]) <= 1e-12
    assert abs(cost - ref[0]) <= 1e-12
    return 'same' if q == ref[1] else 'close'


def test_kernel_constants_hypot_and_square_are_cpythons(kernel):
    """The arm's lengths are chain.py's; its hypot and x ** 2 are CPython's bit for bit."""
    assert (kernel.D_BS, kernel.D_SE, kernel.D_EW, kernel.D_WF) == (
        chain.D_BS, chain.D_SE, chain.D_EW, chain.D_WF)
    rng = np.random.default_rng(140)
    scales = 10.0 ** rng.integers(-320, 300, size=(20000, 2))
    values = rng.normal(size=(20000, 2)) * scales
    values[:100, 0] = 0.0
    for x, y in values.tolist():
        assert kernel.hypot(x, y) == math.hypot(x, y), (x, y)
    # x ** 2 is pow(|x|, 2.0), which differs from x * x in about 1 of 1000 squares.
    squares = (rng.uniform(-4.0, 4.0, 200000) * 10.0 ** rng.integers(-160, 150, 200000)).tolist()
    squares += [0.0, -0.0, 1.0, -3.0, 0.5, 1e-200, 2.0 ** 500, -(2.0 ** -540), 5e-324]
    assert sum(x ** 2 != x * x for x in squares) > 50  # the case the kernel must get right
    for x in squares:
        assert kernel.square(x) == x ** 2, x


def _poses_near_a1_axis(rng, n):
    """Poses whose wrist centre is within 6 cm of the A1 axis (every fourth one on it)."""
    poses = []
    for i in range(n):
        radius = 0.0 if i % 4 == 0 else rng.uniform(0.0, 0.06)
        phi = rng.uniform(-math.pi, math.pi)
        height = rng.choice([-1.0, 1.0]) * rng.uniform(0.45, 0.78)
        rot = rotation_from_abc(*rng.uniform(-math.pi, math.pi, 3))
        pose = np.eye(4)
        pose[:3, :3] = rot
        pose[:3, 3] = (radius * math.cos(phi), radius * math.sin(phi), 0.31 + height)
        pose[:3, 3] += 0.078 * rot[:, 2]
        poses.append(pose)
    return poses


def test_nearest_search_matches_the_reference(kernel):
    """Default mode (nearest over psi and families), 3000 poses: the reference's answers."""
    rng = np.random.default_rng(141)
    qs = _configurations(rng, 3000)
    outcomes = [_compare(kernel, forward_kinematics(q), seed)
                for q, seed in zip(qs, _seeds(rng, qs))]
    assert outcomes.count('refused') == 0
    assert outcomes.count('same') >= 0.99 * len(outcomes)
    # Near the A1 axis the search starts from the seed's blended elbow angle.
    near_axis = [_compare(kernel, pose, seed) for pose, seed in
                 zip(_poses_near_a1_axis(rng, 400), rng.uniform(LOWER, UPPER, (400, 7)))]
    assert near_axis.count('refused') < len(near_axis)
    assert near_axis.count('same') + near_axis.count('refused') >= 0.99 * len(near_axis)


def test_elbow_angle_and_family_modes_match_the_reference(kernel):
    """Given psi (random: some out of limits), with and without a family: same, or refused."""
    rng = np.random.default_rng(142)
    qs = _configurations(rng, 2000)
    outcomes = []
    for q, seed in zip(qs, _seeds(rng, qs)):
        pose = forward_kinematics(q)
        psi = float(rng.uniform(-math.pi, math.pi))
        outcomes.append(_compare(kernel, pose, seed, psi=psi))
        family = Family(*(int(v) for v in rng.choice([-1, 1], 3)))
        outcomes.append(_compare(kernel, pose, seed, psi=psi, family=family))
        outcomes.append(_compare(kernel, pose, seed, family=solution_family(q)))
    assert outcomes.count('refused') > 100  # out-of-limit psi and families are exercised
    assert outcomes.count('same') + outcomes.count('refused') >= 0.99 * len(outcomes)


def test_tool_weights_and_limits_match_the_reference(kernel):
    """A tool, other weights and narrower limits go through the kernel with the same answers."""
    rng = np.random.default_rng(143)
    narrow = JointLimits(tuple(0.8 * LOWER), tuple(0.8 * UPPER), LWR4_LIMITS.velocity,
                         LWR4_LIMITS.torque)
    heavy_a1 = (10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    wrist_only = (0.0, 0.0, 0.0, 0.0, 0.0, 5.0, 5.0)
    qs = _configurations(rng, 600)
    outcomes = []
    for i, (q, seed) in enumerate(zip(qs, _seeds(rng, qs))):
        pose = forward_kinematics(q, TOOL)
        weights = (None, heavy_a1, wrist_only)[i % 3]
        outcomes.append(_compare(kernel, pose, seed, tool=TOOL, weights=weights))
        outcomes.append(_compare(kernel, pose, seed, tool=TOOL.tolist(), limits=narrow))
    assert outcomes.count('refused') > 10
    assert outcomes.count('same') + outcomes.count('refused') >= 0.99 * len(outcomes)


def test_kernel_leaves_unusual_inputs_to_the_python_path(kernel):
    """Unreachable, non-rigid, non-finite or odd-typed inputs: None (the reference decides)."""
    q = np.array([0.3, -0.5, 0.2, 1.0, -0.4, 0.6, 0.1])
    pose, seed, lo, hi = forward_kinematics(q), q + 0.05, LWR4_LIMITS.lower, LWR4_LIMITS.upper
    assert kernel.solve(pose, None, seed, DEFAULT_WEIGHTS, lo, hi, None, None) is not None
    far = np.eye(4)
    far[:3, 3] = (2.0, 0.0, 0.0)
    sheared = pose.copy()
    sheared[0, 1] += 1e-6
    bad_seed = seed.copy()
    bad_seed[2] = math.nan
    for args in ((far, None, seed, DEFAULT_WEIGHTS, lo, hi, None, None),
                 (sheared, None, seed, DEFAULT_WEIGHTS, lo, hi, None, None),
                 (pose, sheared, seed, DEFAULT_WEIGHTS, lo, hi, None, None),
                 (pose, None, bad_seed, DEFAULT_WEIGHTS, lo, hi, None, None),
                 (pose.astype(np.float32), None, seed, DEFAULT_WEIGHTS, lo, hi, None, None),
                 (pose.tolist()[:3], None, seed, DEFAULT_WEIGHTS, lo, hi, None, None),
                 (pose, None, seed[:6], DEFAULT_WEIGHTS, lo, hi, None, None),
                 (pose, None, seed, (-1.0,) + DEFAULT_WEIGHTS[1:], lo, hi, None, None),
                 (pose, None, seed, DEFAULT_WEIGHTS, lo, hi, (1, 2, 1), None),
                 (pose, None, seed, DEFAULT_WEIGHTS, lo, hi, None, math.inf),
                 (pose, None, seed, DEFAULT_WEIGHTS, lo, hi, None, 1)):
        assert kernel.solve(*args) is None
    # Other forms of the same numbers give the same answer.
    want = kernel.solve(pose, None, seed, DEFAULT_WEIGHTS, lo, hi, None, None)
    for form in (pose.tolist(), tuple(map(tuple, pose.tolist())), np.asfortranarray(pose),
                 [list(row) for row in pose]):
        assert kernel.solve(form, None, seed.tolist(), DEFAULT_WEIGHTS, lo, hi, None,
                            None) == want


def test_public_api_with_the_kernel_is_nearest(with_kernel):
    """test_kinematics' nearest test through the public API on the kernel: 2000 of 2000."""
    rng = np.random.default_rng(1414)
    truths = rng.uniform(LOWER, UPPER, size=(2000, 7))
    weights = np.array(DEFAULT_WEIGHTS)
    for q in truths:
        seed = q + rng.choice([-0.1, 0.1], 7)
        pose = forward_kinematics(q)
        got = inverse_kinematics(pose, seed)
        assert np.all(got >= LOWER) and np.all(got <= UPPER)
        np.testing.assert_allclose(forward_kinematics(got), pose, atol=1e-9)
        known = np.sum(weights * (q - seed) ** 2)
        assert np.sum(weights * (got - seed) ** 2) <= known + 1e-9


def test_public_api_errors_are_unchanged_with_the_kernel(with_kernel, monkeypatch):
    """Refusals raise the same errors, with the same text, with and without the kernel."""
    q = np.array([0.3, -0.5, 0.2, 1.0, -0.4, 0.6, 0.1])
    pose, seed = forward_kinematics(q), q + 0.05
    far = np.eye(4)
    far[:3, 3] = (2.0, 0.0, 0.0)
    sheared = pose.copy()
    sheared[0, 1] += 1e-6
    refused = []  # elbow angles at which the family (-1, -1, -1) breaks a limit
    for psi in np.linspace(-math.pi, math.pi, 73).tolist():
        try:
            solve_reference(pose, seed, elbow_angle=psi, family=Family(-1, -1, -1))
        except JointLimitError:
            refused.append(psi)
    assert refused
    calls = [(far, {}), (sheared, {}), (pose, {'elbow_angle': math.nan}),
             (pose, {'elbow_angle': refused[0], 'family': Family(-1, -1, -1)}),
             (pose, {'weights': [-1.0] * 7}), (pose, {'e1': 0.0, 'elbow_angle': 0.1})]
    texts = []
    for kernel in (with_kernel, None):
        monkeypatch.setattr(fast, 'KERNEL', kernel)
        row = []
        for target, kwargs in calls:
            with pytest.raises((KinematicsError, ValueError)) as err:
                inverse_kinematics(target, seed, **kwargs)
            row.append((type(err.value), str(err.value)))
        texts.append(row)
    assert texts[0] == texts[1]
    assert texts[0][0][0] is UnreachableError and texts[0][3][0] is JointLimitError


def test_best_solution_and_batch_agree_with_the_kernel(with_kernel, monkeypatch):
    """best_solution and the batch give the same answers with and without the kernel."""
    rng = np.random.default_rng(144)
    qs = _configurations(rng, 200)
    poses = np.array([forward_kinematics(q) for q in qs])
    seeds = _seeds(rng, qs)
    results = []
    for kernel in (with_kernel, None):
        monkeypatch.setattr(fast, 'KERNEL', kernel)
        best = [best_solution(p, s) for p, s in zip(poses, seeds)]
        batch = inverse_kinematics_batch(poses, seeds)
        results.append((best, batch))
    (best_k, batch_k), (best_p, batch_p) = results
    for a, b in zip(best_k, best_p):
        np.testing.assert_allclose(a.q, b.q, rtol=0.0, atol=1e-12)
        assert (a.family, a.within_limits) == (b.family, b.within_limits)
        assert abs(a.elbow_angle - b.elbow_angle) <= 1e-12
    assert np.array_equal(batch_k.ok, batch_p.ok)
    np.testing.assert_allclose(batch_k.q, batch_p.q, rtol=0.0, atol=1e-12)


def test_batch_releases_the_gil_and_single_calls_beside_it_agree(with_kernel):
    """A batch (GIL released, its own lists) beside single calls in this thread: both right."""
    rng = np.random.default_rng(145)
    qs = _configurations(rng, 600)
    poses = np.array([forward_kinematics(q) for q in qs])
    seeds = _seeds(rng, qs)
    want_batch = inverse_kinematics_batch(poses, seeds)
    want_single = [inverse_kinematics(p, s) for p, s in zip(poses[:200], seeds[:200])]
    got = []
    worker = threading.Thread(target=lambda: got.extend(
        inverse_kinematics_batch(poses, seeds) for _ in range(3)))
    worker.start()
    singles = [[inverse_kinematics(p, s) for p, s in zip(poses[:200], seeds[:200])]
               for _ in range(3)]
    worker.join(timeout=300)
    assert not worker.is_alive() and len(got) == 3
    for batch in got:
        assert np.array_equal(batch.ok, want_batch.ok)
        np.testing.assert_array_equal(batch.q, want_batch.q)
    for run in singles:
        np.testing.assert_array_equal(np.array(run), np.array(want_single))
