# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Forward kinematics, link frames and Jacobian of the LWR4+ against independent references."""

import math

from lwr4_fri_bridge.errors import JointLimitError, KinematicsError, UnreachableError
from lwr4_fri_bridge.kinematics import (all_solutions, DEFAULT_WEIGHTS, DH_ALPHA, DH_D,
                                        elbow_angle, FAMILIES, Family, feasible_intervals,
                                        forward_kinematics, geometry, inverse_kinematics,
                                        inverse_kinematics_batch, jacobian, joint_frames,
                                        matrix_from_kuka, rotation_from_abc, solution_family,
                                        target_rows)
from lwr4_fri_bridge.kinematics.frames import (compose_frames, frame_from_matrix, IDENTITY_FRAME,
                                               inverse_frame, matrix_from_frame, normalised_frame,
                                               relative_frame, rigid_frame)
from lwr4_fri_bridge.kinematics.srs import wrap_angle
from lwr4_fri_bridge.kinematics.vectorized import (branch_arrays, flip_shoulder, flip_wrist,
                                                   geometry_of)
from lwr4_fri_bridge.robot_types import LWR4_LIMITS
import numpy as np
import pytest

LOWER = np.array(LWR4_LIMITS.lower)
UPPER = np.array(LWR4_LIMITS.upper)


def _dh(theta, d, alpha):
    """Return the textbook standard DH matrix Rz(theta) Tz(d) Rx(alpha) (a = 0)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, 0.0],
                     [st, ct * ca, -ct * sa, 0.0],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def _reference_fk(q):
    out = np.eye(4)
    for theta, d, alpha in zip(q, DH_D, DH_ALPHA):
        out = out @ _dh(theta, d, alpha)
    return out


def _random_q(rng, n):
    return rng.uniform(LOWER, UPPER, size=(n, 7))


def _tool():
    c, s = math.cos(0.3), math.sin(0.3)
    return np.array([[c, -s, 0.0, 0.02], [s, c, 0.0, -0.01], [0.0, 0.0, 1.0, 0.12],
                     [0.0, 0.0, 0.0, 1.0]])


def test_zero_pose_is_straight_up():
    """At q = 0 the flange is 1.178 m above the base with the base orientation."""
    pose = forward_kinematics(np.zeros(7))
    expected = np.eye(4)
    expected[2, 3] = 1.178
    np.testing.assert_allclose(pose, expected, atol=1e-15)


def test_forward_kinematics_matches_dh_product():
    """The unrolled chain equals the product of the seven DH matrices."""
    rng = np.random.default_rng(1)
    for q in _random_q(rng, 200):
        np.testing.assert_allclose(forward_kinematics(q), _reference_fk(q), atol=1e-14)


def test_forward_kinematics_accepts_lists_and_tools():
    """A list works like an array; a tool transform is applied on the flange side."""
    q = [0.1, -0.4, 0.3, 1.1, -0.2, 0.7, 0.5]
    tool = _tool()
    np.testing.assert_allclose(forward_kinematics(q, tool), _reference_fk(q) @ tool,
                               atol=1e-14)
    np.testing.assert_allclose(forward_kinematics(q, tool.tolist()), _reference_fk(q) @ tool,
                               atol=1e-14)


@pytest.mark.parametrize('bad', [[0.0] * 6, [0.0] * 8, [0.0] * 6 + [math.nan],
                                 [0.0] * 6 + [math.inf], 'abcdefg'])
def test_forward_kinematics_rejects_bad_joint_vectors(bad):
    """Wrong length or non-finite values raise ValueError."""
    with pytest.raises(ValueError, match='joint vector'):
        forward_kinematics(bad)


def test_forward_kinematics_rejects_non_rigid_tool():
    """A tool that is not a rigid transform raises ValueError."""
    tool = _tool()
    tool[0, 0] = 2.0
    with pytest.raises(ValueError, match='rigid'):
        forward_kinematics(np.zeros(7), tool)
    with pytest.raises(ValueError, match='4x4'):
        forward_kinematics(np.zeros(7), np.eye(3))


def test_joint_frames_are_the_partial_products():
    """joint_frames()[i] is the product of the first i DH matrices; the last is the flange."""
    rng = np.random.default_rng(2)
    for q in _random_q(rng, 50):
        frames = joint_frames(q)
        assert frames.shape == (8, 4, 4)
        partial = np.eye(4)
        np.testing.assert_allclose(frames[0], partial)
        for i in range(7):
            partial = partial @ _dh(q[i], DH_D[i], DH_ALPHA[i])
            np.testing.assert_allclose(frames[i + 1], partial, atol=1e-14)
        np.testing.assert_allclose(frames[7], forward_kinematics(q), atol=1e-15)


def test_joint_frames_zero_pose_origins():
    """At q = 0 the shoulder, elbow and wrist centres are at 0.31, 0.71 and 1.10 m."""
    heights = joint_frames(np.zeros(7))[:, 2, 3]
    np.testing.assert_allclose(heights, [0.0, 0.31, 0.31, 0.71, 0.71, 1.10, 1.10, 1.178],
                               atol=1e-15)


def _rotation_log(rot):
    """Return the rotation vector of a rotation matrix (angle < pi)."""
    angle = math.acos(max(-1.0, min(1.0, (np.trace(rot) - 1.0) / 2.0)))
    if angle < 1e-12:
        return np.zeros(3)
    axis = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    return axis * angle / (2.0 * math.sin(angle))


@pytest.mark.parametrize('with_tool', [False, True])
def test_jacobian_matches_finite_differences(with_tool):
    """Central differences of forward_kinematics agree with the geometric Jacobian."""
    rng = np.random.default_rng(3)
    tool = _tool() if with_tool else None
    step = 1e-6
    for q in _random_q(rng, 30):
        jac = jacobian(q, tool)
        assert jac.shape == (6, 7)
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = step
            plus, minus = forward_kinematics(q + dq, tool), forward_kinematics(q - dq, tool)
            linear = (plus[:3, 3] - minus[:3, 3]) / (2.0 * step)
            angular = _rotation_log(plus[:3, :3] @ minus[:3, :3].T) / (2.0 * step)
            np.testing.assert_allclose(jac[:3, i], linear, atol=1e-8)
            np.testing.assert_allclose(jac[3:, i], angular, atol=1e-8)


def test_jacobian_zero_pose():
    """At q = 0 the axes alternate z, -y, z, y, z, -y, z and the lever arms are the heights."""
    jac = jacobian(np.zeros(7))
    axes = np.array([[0, 0, 1], [0, -1, 0], [0, 0, 1], [0, 1, 0], [0, 0, 1], [0, -1, 0],
                     [0, 0, 1]], dtype=float).T
    np.testing.assert_allclose(jac[3:], axes, atol=1e-15)
    # A2, A3 and A5 swing the flange sideways by their height below it.
    np.testing.assert_allclose(jac[0, [1, 3, 5]], [-(1.178 - 0.31), 1.178 - 0.71,
                                                   -(1.178 - 1.10)], atol=1e-15)


# --- inverse kinematics -------------------------------------------------------------------


def _pose_error(a, b):
    """Return (position error m, rotation error rad) between two 4x4 poses."""
    rel = a[:3, :3].T @ b[:3, :3]
    # atan2 of the skew part and the trace resolves tiny angles (acos alone does not).
    skew = 0.5 * np.linalg.norm([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0],
                                 rel[1, 0] - rel[0, 1]])
    angle = math.atan2(skew, (np.trace(rel) - 1.0) / 2.0)
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), angle


def _assert_reproduces(q, pose, tool=None):
    pos, rot = _pose_error(forward_kinematics(q, tool), pose)
    assert pos < 1e-9 and rot < 1e-9, (pos, rot, q)


def _assert_within_limits(q):
    assert np.all(q >= LOWER) and np.all(q <= UPPER), np.degrees(q)


def _near_singular_configurations(rng, n):
    """Return joint vectors within 0.1 deg (or 1 mm) of each singularity, exact ones too."""
    tenth = math.radians(0.1)
    out = []
    for kind in range(n):
        q = rng.uniform(LOWER * 0.95, UPPER * 0.95)
        choice = kind % 8
        if choice == 0:
            q[5] = rng.uniform(-tenth, tenth)        # wrist: A5 ~ 0
        elif choice == 1:
            q[5] = 0.0
        elif choice == 2:
            q[3] = rng.uniform(-tenth, tenth)        # elbow stretched
        elif choice == 3:
            q[3] = 0.0
        elif choice == 4:
            q[1] = rng.uniform(-tenth, tenth)        # shoulder: elbow on the A1 axis
        elif choice == 5:
            q[1] = 0.0
        elif choice == 6:
            q[3] = rng.uniform(-0.1, 0.1)            # wrist centre within 1 mm of full reach
        else:
            q[1], q[3], q[5] = 0.0, 0.0, 0.0         # everything at once
        out.append(q)
    return out


def _poses_near_a1_axis(rng, n):
    """Return poses whose wrist centre is within 1 mm of the A1 axis (some exactly on it)."""
    poses = []
    while len(poses) < n:
        radius = 0.0 if len(poses) % 4 == 0 else rng.uniform(0.0, 1e-3)
        phi = rng.uniform(-math.pi, math.pi)
        height = rng.choice([-1.0, 1.0]) * rng.uniform(0.45, 0.78)
        wrist = np.array([radius * math.cos(phi), radius * math.sin(phi), 0.31 + height])
        rot = rotation_from_abc(*rng.uniform(-math.pi, math.pi, 3))
        pose = np.eye(4)
        pose[:3, :3] = rot
        pose[:3, 3] = wrist + 0.078 * rot[:, 2]
        try:
            inverse_kinematics(pose, np.zeros(7))
        except JointLimitError:
            continue
        poses.append(pose)
    return poses


def test_round_trip_10000_random_poses():
    """FK(IK(T)) == T within 1e-9 for 10,000 poses, near singularities included, in limits."""
    rng = np.random.default_rng(10)
    configs = list(_random_q(rng, 8000)) + _near_singular_configurations(rng, 1800)
    poses = [forward_kinematics(q) for q in configs] + _poses_near_a1_axis(rng, 200)
    assert len(poses) == 10000
    for i, pose in enumerate(poses):
        # Half the seeds near a true solution, half anywhere (those exercise the fallback).
        seed = configs[i] + rng.normal(0.0, 0.05, 7) if i % 2 and i < len(configs) else \
            _random_q(rng, 1)[0]
        q = inverse_kinematics(pose, seed)
        assert np.all(np.isfinite(q))
        _assert_within_limits(q)
        _assert_reproduces(q, pose)


def test_requested_family_and_elbow_angle_are_returned_exactly():
    """Asking for the family and psi of a configuration gives that configuration back."""
    rng = np.random.default_rng(11)
    for q in list(_random_q(rng, 500)) + _near_singular_configurations(rng, 80)[::2]:
        psi, family = elbow_angle(q), solution_family(q)
        got = inverse_kinematics(forward_kinematics(q), np.zeros(7), elbow_angle=psi,
                                 family=family)
        assert solution_family(got) == family or abs(q[1]) < 1e-9 or abs(q[5]) < 1e-9
        assert abs(wrap_angle(elbow_angle(got) - psi)) < 1e-9
        if min(abs(q[1]), abs(q[5])) > 1e-6:
            np.testing.assert_allclose(got, q, atol=1e-9)


def _weighted_distance(q, seed, weights=DEFAULT_WEIGHTS):
    return float(np.sum(np.array(weights) * (np.asarray(q) - seed) ** 2))


def test_default_mode_is_nearest_to_a_perturbed_seed():
    """
    2000 random reachable poses, each seeded 0.1 rad (+-, every joint) from a known solution.

    Without elbow_angle or e1 the answer must be no farther from the seed (weighted
    distance) than that known solution, for every pose, and within the limits.
    """
    rng = np.random.default_rng(1414)
    truths = _random_q(rng, 2000)
    nearer = same = 0
    for q in truths:
        seed = q + rng.choice([-0.1, 0.1], 7)
        pose = forward_kinematics(q)
        got = inverse_kinematics(pose, seed)
        _assert_within_limits(got)
        _assert_reproduces(got, pose)
        known, found = _weighted_distance(q, seed), _weighted_distance(got, seed)
        assert found <= known + 1e-9, (q, seed, got, found, known)
        nearer += found < known - 1e-9
        same += abs(found - known) <= 1e-9
    assert nearer + same == 2000


def _grid_nearest(pose, seed, limits=LWR4_LIMITS):
    """Return the least weighted distance over a 20001-point psi grid and all families."""
    g = geometry_of(geometry(target_rows(pose, None)))
    grid = np.linspace(-math.pi, math.pi, 20001)[None]
    lo, hi = np.array(limits.lower), np.array(limits.upper)
    best = math.inf
    for el in (1, -1):
        base = branch_arrays(g, np.cos(grid), np.sin(grid), el, np.full(grid.shape, seed[0]),
                             np.full(grid.shape, seed[4]))[0]
        for q in (base, flip_wrist(base), flip_shoulder(base), flip_wrist(flip_shoulder(base))):
            ok = np.all((q >= lo) & (q <= hi), axis=-1)
            if ok.any():
                cost = np.sum(np.array(DEFAULT_WEIGHTS) * (q[ok] - seed) ** 2, axis=-1)
                best = min(best, float(cost.min()))
    return best


def test_default_mode_is_nearest_for_any_seed():
    """With seeds anywhere in the range the answer beats a dense grid over psi and families."""
    rng = np.random.default_rng(15)
    for q in _random_q(rng, 120):
        pose = forward_kinematics(q)
        seed = _random_q(rng, 1)[0]
        got = inverse_kinematics(pose, seed)
        _assert_within_limits(got)
        assert _weighted_distance(got, seed) <= _grid_nearest(pose, seed) + 1e-9


def test_default_mode_keeps_a_solution_seed():
    """A seed that solves the pose comes back unchanged (distance zero)."""
    rng = np.random.default_rng(12)
    for q in _random_q(rng, 300):
        np.testing.assert_allclose(inverse_kinematics(forward_kinematics(q), q), q, atol=1e-9)


def test_result_is_the_weighted_nearest_branch():
    """Among the in-limit branches at the psi used, the result minimises the weighted cost."""
    rng = np.random.default_rng(13)
    heavy_a1 = [10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    wrist_only = [0.0, 0.0, 0.0, 0.0, 0.0, 5.0, 5.0]
    for weights in (None, heavy_a1, wrist_only):
        w = np.array(DEFAULT_WEIGHTS if weights is None else weights)
        for q in _random_q(rng, 100):
            pose = forward_kinematics(q)
            seed = _random_q(rng, 1)[0]
            psi = rng.uniform(-math.pi, math.pi)
            options = [s.q for s in all_solutions(pose, elbow_angle=psi) if s.within_limits]
            if not options:
                continue
            got = inverse_kinematics(pose, seed, elbow_angle=psi, weights=weights)
            best = min(np.sum(w * (o - seed) ** 2) for o in options)
            assert np.sum(w * (got - seed) ** 2) <= best + 1e-9


def test_all_solutions_reproduce_the_pose():
    """Every branch of all_solutions reproduces the pose; the flags match the limits."""
    rng = np.random.default_rng(14)
    for q in list(_random_q(rng, 200)) + _near_singular_configurations(rng, 40):
        pose = forward_kinematics(q)
        psi = elbow_angle(q)
        solutions = all_solutions(pose, elbow_angle=psi)
        assert len(solutions) == 8
        assert {s.family for s in solutions} == set(FAMILIES)
        for s in solutions:
            _assert_reproduces(s.q, pose)
            assert s.within_limits == bool(np.all(s.q >= LOWER) and np.all(s.q <= UPPER))
            assert abs(wrap_angle(elbow_angle(s.q) - psi)) < 1e-9 or abs(s.q[3]) < 1e-9
        family = solution_family(q)
        match = [s for s in solutions if s.family == family]
        if min(abs(q[1]), abs(q[3]), abs(q[5])) > 1e-6:
            np.testing.assert_allclose(match[0].q, q, atol=1e-9)


def test_all_solutions_in_tool_and_flange_frames():
    """With a tool, the branches reproduce the tool pose."""
    rng = np.random.default_rng(15)
    tool = _tool()
    for q in _random_q(rng, 50):
        pose = forward_kinematics(q, tool)
        for s in all_solutions(pose, tool=tool, elbow_angle=0.3):
            _assert_reproduces(s.q, pose, tool)
        got = inverse_kinematics(pose, q, tool=tool)
        np.testing.assert_allclose(got, q, atol=1e-9)


def _thesis_pose(values):
    return matrix_from_kuka(values)


@pytest.mark.parametrize('kuka', [(550.0, 120.0, 650.0, 50.0, -10.0, 100.0),
                                  (360.0, 630.0, 465.0, 175.0, 25.0, 150.0)])
def test_thesis_poses_with_e1_locked(kuka):
    """With e1 = 0 the thesis's two test poses are solved within limits, E1 exactly 0."""
    pose = _thesis_pose(kuka)
    q = inverse_kinematics(pose, np.zeros(7), e1=0.0)
    assert abs(q[2]) < 1e-12
    _assert_within_limits(q)
    _assert_reproduces(q, pose)
    solutions = all_solutions(pose, e1=0.0)
    assert 4 <= len(solutions) <= 8
    assert any(s.within_limits for s in solutions)
    assert len({s.family for s in solutions} | {(s.family, round(s.elbow_angle, 6))
                                                for s in solutions}) >= 4
    for s in solutions:
        assert abs(s.q[2]) < 1e-12
        _assert_reproduces(s.q, pose)


def test_e1_mode_holds_any_e1():
    """With e1 given, every solution has that E1 and reproduces the pose."""
    rng = np.random.default_rng(16)
    for q in _random_q(rng, 300):
        pose = forward_kinematics(q)
        for s in all_solutions(pose, e1=q[2]):
            assert abs(wrap_angle(s.q[2] - q[2])) < 1e-9
            _assert_reproduces(s.q, pose)
        got = inverse_kinematics(pose, q, e1=q[2])
        np.testing.assert_allclose(got, q, atol=1e-8)


def test_e1_zero_gives_the_vertical_arm_plane():
    """E1 = 0 puts the elbow in the vertical plane through the A1 axis: psi is 0 or pi."""
    rng = np.random.default_rng(17)
    for q in _random_q(rng, 100):
        for s in all_solutions(forward_kinematics(q), e1=0.0):
            assert min(abs(s.elbow_angle), abs(abs(s.elbow_angle) - math.pi)) < 1e-9


def _track(poses, seed, **kwargs):
    """Follow a path with each solution seeding the next; return the joint path."""
    path = []
    for pose in poses:
        seed = inverse_kinematics(pose, seed, **kwargs)
        _assert_reproduces(seed, pose)
        path.append(seed)
    return np.array(path)


@pytest.mark.parametrize('joint, hold_path_psi',
                         [(1, True), (3, False), (5, False), (5, True)])
def test_tracking_through_a_singularity_is_continuous(joint, hold_path_psi):
    """
    A path through A2 = 0, A3 = 0 or A5 = 0 gives joint steps without jumps.

    Through the shoulder singularity the elbow must pass exactly through the A1 axis, so the
    path's own psi is requested (holding the seed's psi makes the elbow pass beside the axis,
    and A1 then has to swing quickly: correct, but not this path).
    """
    rng = np.random.default_rng(18 + joint)
    for _ in range(10):
        q0 = rng.uniform(LOWER * 0.8, UPPER * 0.8)
        qs = np.repeat(q0[None], 201, axis=0)
        qs[:, joint] = np.linspace(math.radians(0.1), -math.radians(0.1), 201)
        qs[100, joint] = 0.0
        seed, path = qs[0], []
        for q in qs:
            psi = elbow_angle(q) if hold_path_psi else None
            seed = inverse_kinematics(forward_kinematics(q), seed, elbow_angle=psi)
            _assert_reproduces(seed, forward_kinematics(q))
            path.append(seed)
        assert np.abs(np.diff(path, axis=0)).max() < 1e-2
        if hold_path_psi:
            np.testing.assert_allclose(path, qs, atol=1e-6)


def test_tracking_past_the_a1_axis_is_continuous():
    """A wrist-centre path 0.5 mm (and 0 mm) past the A1 axis keeps A1 from jumping."""
    rng = np.random.default_rng(19)
    for miss in (5e-4, 0.0, 2e-3, 0.03):
        rot = rotation_from_abc(*rng.uniform(-1.0, 1.0, 3))
        seed = None
        poses = []
        for x in np.linspace(-0.01, 0.01, 201):
            pose = np.eye(4)
            pose[:3, :3] = rot
            pose[:3, 3] = np.array([x, miss, 0.31 + 0.6]) + 0.078 * rot[:, 2]
            poses.append(pose)
        seed = inverse_kinematics(poses[0], np.array([0.3, 0.5, 0.0, -1.2, 0.0, 0.6, 0.0]))
        path = _track(poses, seed)
        assert np.abs(np.diff(path, axis=0)).max() < 0.05, miss


def test_feasible_intervals_match_a_grid():
    """The closed-form feasible psi intervals agree with evaluating the branches on a grid."""
    rng = np.random.default_rng(21)
    grid = np.linspace(-math.pi, math.pi, 721)
    for q in _random_q(rng, 40):
        pose = forward_kinematics(q)
        g = geometry(target_rows(pose, None))
        for family in FAMILIES:
            intervals = feasible_intervals(g, family, LWR4_LIMITS)
            for psi in grid:
                inside = any(lo <= psi <= hi for lo, hi in intervals)
                edge = min((min(abs(psi - lo), abs(psi - hi)) for lo, hi in intervals),
                           default=1.0)
                branch = [s for s in all_solutions(pose, elbow_angle=psi)
                          if s.family == family][0]
                if edge > 1e-9:
                    assert inside == branch.within_limits, (family, psi, intervals)


def test_unreachable_pose_says_how_far():
    """A pose beyond reach raises UnreachableError with the distance in metres."""
    pose = np.eye(4)
    pose[:3, 3] = (0.9, 0.0, 0.31 + 0.078)
    with pytest.raises(UnreachableError, match=r'0\.900 m from the shoulder; reach is 0\.790 m') \
            as info:
        inverse_kinematics(pose, np.zeros(7))
    assert info.value.distance_m == pytest.approx(0.11)
    with pytest.raises(UnreachableError):
        all_solutions(pose)


def test_too_near_pose_names_a3():
    """A wrist centre nearer than A3's limit allows raises JointLimitError for A3."""
    pose = np.eye(4)
    pose[:3, 3] = (0.2, 0.0, 0.31 + 0.078)
    with pytest.raises(JointLimitError, match='A3 would need') as info:
        inverse_kinematics(pose, np.zeros(7))
    assert info.value.joint == 3
    assert info.value.excess_rad > 0.0


def test_out_of_limit_elbow_angle_names_joint_and_options():
    """A psi at which no branch fits raises JointLimitError with joint, excess and options."""
    rng = np.random.default_rng(22)
    for q in _random_q(rng, 200):
        pose = forward_kinematics(q)
        for psi in np.linspace(-math.pi, math.pi, 13):
            if any(s.within_limits for s in all_solutions(pose, elbow_angle=psi)):
                continue
            with pytest.raises(JointLimitError, match='elbow angles that work') as info:
                inverse_kinematics(pose, q, elbow_angle=psi)
            assert 0 <= info.value.joint < 7
            assert info.value.excess_rad > 0.0
            assert 'beyond its limit' in str(info.value)
            return
    pytest.fail('no out-of-limit elbow angle found')


def test_impossible_e1_raises_kinematics_error():
    """An E1 that no psi produces raises KinematicsError."""
    pose = np.eye(4)
    pose[:3, 3] = (0.0, 0.0, 0.31 + 0.6 + 0.078)  # wrist centre on the A1 axis
    with pytest.raises(KinematicsError, match='no elbow angle gives E1'):
        inverse_kinematics(pose, np.zeros(7), e1=0.5)
    q = inverse_kinematics(pose, np.zeros(7), e1=0.0)
    assert abs(q[2]) < 1e-12


def test_bad_arguments_raise_value_error():
    """Both redundancy values, bad weights, a malformed pose or seed raise ValueError."""
    pose = forward_kinematics(np.full(7, 0.2))
    with pytest.raises(ValueError, match='not both'):
        inverse_kinematics(pose, np.zeros(7), elbow_angle=0.0, e1=0.0)
    with pytest.raises(ValueError, match='weights'):
        inverse_kinematics(pose, np.zeros(7), weights=[1.0] * 6)
    with pytest.raises(ValueError, match='pose'):
        inverse_kinematics(np.eye(3), np.zeros(7))
    with pytest.raises(ValueError, match='joint vector'):
        inverse_kinematics(pose, np.zeros(6))
    with pytest.raises(ValueError, match='finite'):
        inverse_kinematics(pose, np.zeros(7), elbow_angle=math.nan)


def test_elbow_angle_reference():
    """Elbow angle 0 is the elbow up in the vertical plane through the wrist centre."""
    q = np.array([0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0])
    frames = joint_frames(q)
    assert frames[3, 1, 3] == pytest.approx(0.0, abs=1e-15)   # elbow in the x-z plane
    solutions = all_solutions(forward_kinematics(q), elbow_angle=0.0)
    elbow_heights = []
    for s in solutions:
        f = joint_frames(s.q)
        elbow_heights.append(f[3, 2, 3])
        assert f[3, 1, 3] == pytest.approx(0.0, abs=1e-12)
    low = all_solutions(forward_kinematics(q), elbow_angle=math.pi)
    assert min(elbow_heights) > max(joint_frames(s.q)[3, 2, 3] for s in low)
    assert abs(elbow_angle(q)) in (pytest.approx(0.0, abs=1e-12), pytest.approx(math.pi))


def test_batch_matches_single_calls():
    """inverse_kinematics_batch returns what inverse_kinematics returns, pose by pose."""
    rng = np.random.default_rng(23)
    configs = list(_random_q(rng, 300)) + _near_singular_configurations(rng, 40)
    poses = np.array([forward_kinematics(q, _tool()) for q in configs])
    seeds = _random_q(rng, len(configs))
    psi = rng.uniform(-math.pi, math.pi, len(configs))
    for kwargs in ({}, {'elbow_angle': psi}, {'e1': 0.0}, {'family': Family(1, -1, 1)}):
        result = inverse_kinematics_batch(poses, seeds, tool=_tool(), **kwargs)
        for i, pose in enumerate(poses):
            single = {k: (v[i] if k == 'elbow_angle' else v) for k, v in kwargs.items()}
            try:
                expected = inverse_kinematics(pose, seeds[i], tool=_tool(), **single)
            except KinematicsError:
                assert not result.ok[i]
                assert np.all(np.isnan(result.q[i]))
                continue
            assert result.ok[i]
            np.testing.assert_allclose(result.q[i], expected, atol=1e-9)


def test_batch_reports_unreachable_rows():
    """Unreachable poses in a batch come back as ok False and NaN, the others solved."""
    far = np.eye(4)
    far[:3, 3] = (2.0, 0.0, 0.0)
    near = forward_kinematics(np.full(7, 0.3))
    result = inverse_kinematics_batch(np.array([far, near]), np.zeros(7))
    assert result.ok.tolist() == [False, True]
    assert np.all(np.isnan(result.q[0]))
    _assert_reproduces(result.q[1], near)


def test_batch_accepts_one_family_per_pose():
    """A (N, 3) family array asks each pose for its own family; psi and family come back."""
    rng = np.random.default_rng(24)
    configs = _random_q(rng, 200)
    poses = np.array([forward_kinematics(q) for q in configs])
    families = np.array([solution_family(q) for q in configs])
    psis = np.array([elbow_angle(q) for q in configs])
    result = inverse_kinematics_batch(poses, np.zeros(7), elbow_angle=psis, family=families)
    assert result.ok.all()
    np.testing.assert_allclose(result.q, configs, atol=1e-9)
    with pytest.raises(ValueError, match='family'):
        inverse_kinematics_batch(poses, np.zeros(7), family=np.zeros((200, 3)))


# -- 12-float frames ------------------------------------------------------------------------


def test_frame_converters_round_trip():
    """A matrix to Frame12 and back is exact; the frame holds the top three rows row-major."""
    rng = np.random.default_rng(7)
    for q in _random_q(rng, 20):
        pose = forward_kinematics(q)
        frame = frame_from_matrix(pose)
        assert len(frame) == 12 and all(type(v) is float for v in frame)
        assert frame == tuple(pose[:3].ravel())
        assert np.array_equal(np.array(matrix_from_frame(frame)), pose)
        assert frame_from_matrix(matrix_from_frame(frame)) == frame
    assert frame_from_matrix(np.eye(4)) == IDENTITY_FRAME


def test_compose_inverse_and_relative_frames_are_the_matrix_products():
    """compose_frames(a, b) is A @ B, inverse_frame(a) inv(A), relative_frame(a, b) inv(A) @ B."""
    rng = np.random.default_rng(8)
    for qa, qb in zip(_random_q(rng, 10), _random_q(rng, 10)):
        a, b = forward_kinematics(qa), forward_kinematics(qb)
        fa, fb = frame_from_matrix(a), frame_from_matrix(b)
        np.testing.assert_allclose(matrix_from_frame(compose_frames(fa, fb)), a @ b,
                                   atol=1e-12)
        np.testing.assert_allclose(matrix_from_frame(inverse_frame(fa)), np.linalg.inv(a),
                                   atol=1e-12)
        np.testing.assert_allclose(matrix_from_frame(relative_frame(fa, fb)),
                                   np.linalg.inv(a) @ b, atol=1e-12)
        assert compose_frames(fa, IDENTITY_FRAME) == pytest.approx(fa, abs=1e-15)


def test_rigid_frame_is_strict_and_normalised_frame_repairs_rounding():
    """A transform off by 1e-7 fails the strict check and is re-orthonormalised by the other."""
    pose = matrix_from_kuka((500.0, 100.0, 600.0, 30.0, -20.0, 100.0))
    assert rigid_frame(pose, 'goal') == frame_from_matrix(pose)
    rounded = pose.copy()
    rounded[0, 0] += 1e-7
    with pytest.raises(ValueError, match='goal must be a finite rigid transform'):
        rigid_frame(rounded, 'goal')
    repaired = np.array(matrix_from_frame(normalised_frame(rounded, 'goal')))
    np.testing.assert_allclose(repaired[:3, :3].T @ repaired[:3, :3], np.eye(3), atol=1e-15)
    np.testing.assert_allclose(repaired, pose, atol=1e-7)
    with pytest.raises(ValueError, match='goal must be a 4x4 transform'):
        rigid_frame(pose[:3], 'goal')
    with pytest.raises(ValueError, match='goal must be a 4x4 transform'):
        normalised_frame(pose[:3], 'goal')
    sheared = pose.copy()
    sheared[0, 1] += 0.1
    with pytest.raises(ValueError, match='orthonormal'):
        normalised_frame(sheared, 'goal')
