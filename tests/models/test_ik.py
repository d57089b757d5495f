"""IK: targets made from known poses are reached; presets; orthonormal r6; penetration term; GeoMatch's start."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from gmpp_data.errors import GmppError
from gmpp_data.geometry.rotation import matrix_from_rot6d
from gmpp_data.hands import load_hand
from gmpp_models.generation import IKConfig, geomatch_start, kabsch, rotation_between, solve_ik


from gmpp_data.hands.poses import random_poses as known_poses


def test_kabsch_recovers_a_rigid_motion():
    rng = np.random.default_rng(0)
    source = rng.normal(size=(6, 3))
    rotation = Rotation.random(random_state=1).as_matrix()
    rotation_hat, translation_hat = kabsch(source, source @ rotation.T + [0.1, -0.2, 0.3])
    np.testing.assert_allclose(rotation_hat, rotation, atol=1e-12)
    np.testing.assert_allclose(translation_hat, [0.1, -0.2, 0.3], atol=1e-12)


@pytest.mark.parametrize("name", ["barrett", "shadowhand", "allegro"])
def test_gmpp_preset_reaches_targets_from_known_poses(name, assets):
    hand = load_hand(name, assets)
    q = known_poses(hand, 12, seed=2)
    keypoints = hand.keypoint_positions(q)
    result = solve_ik(hand, keypoints, np.zeros_like(keypoints), IKConfig(preset="gmpp", normal_offset=0.0))
    assert (result.rms < 0.002).mean() >= 11 / 12, result.rms  # the benchmark measures the rate on 200 grasps
    np.testing.assert_allclose(np.linalg.norm(hand.keypoint_positions(result.q) - keypoints, axis=-1).max(-1), result.max_error, atol=1e-9)
    # orthonormal r6: decoding changes nothing, columns are unit and orthogonal
    r6 = result.q[:, 3:9]
    np.testing.assert_allclose(np.linalg.norm(r6[:, :3], axis=1), 1, atol=1e-9)
    np.testing.assert_allclose((r6[:, :3] * r6[:, 3:]).sum(1), 0, atol=1e-9)
    np.testing.assert_allclose(
        matrix_from_rot6d(torch.as_tensor(r6))[:, :, :2].reshape(-1, 6),
        np.concatenate([r6[:, :3], r6[:, 3:]], 1).reshape(-1, 2, 3).transpose(0, 2, 1).reshape(-1, 6),
        atol=1e-9,
    )
    assert np.all(result.q[:, 9:] >= hand.joint_limits[:, 0] - 1e-12) and np.all(result.q[:, 9:] <= hand.joint_limits[:, 1] + 1e-12)


def test_geomatch_preset_is_one_start_with_the_normal_offset(assets):
    hand = load_hand("ezgripper", assets)
    q = known_poses(hand, 8, seed=3)
    keypoints = hand.keypoint_positions(q)
    normals = np.tile([0.0, 0.0, 1.0], keypoints.shape[:2] + (1,))
    result = solve_ik(hand, keypoints - 0.005 * normals, normals, IKConfig(preset="geomatch"))  # targets = keypoints
    assert result.preset == "geomatch" and np.isnan(result.penetration).all()
    assert np.median(result.rms) < 1e-4


def test_penetration_term_pushes_the_hand_out():
    from gmpp_data.objects import load_object
    from gmpp_data.objects.sdf import object_sdf

    hand, ball = load_hand("proc_pinch2"), load_object("primitive+ball")
    sdf = object_sdf(ball)
    # targets on the ball's surface, reached by a pose that would put fingers inside: compare with/without the term
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(4, 6, 3))
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    contacts = 0.035 * directions
    fast = dict(preset="gmpp", initial_poses=1, iterations=15, surface_points=64)
    plain = solve_ik(hand, contacts, directions, IKConfig(penetration_weight=0.0, **fast), sdf=sdf)
    pushed = solve_ik(hand, contacts, directions, IKConfig(penetration_weight=30.0, **fast), sdf=sdf)
    assert pushed.penetration.mean() < plain.penetration.mean()


def test_bad_targets_and_preset():
    hand = load_hand("proc_pinch2")
    with pytest.raises(GmppError, match="IK targets must be"):
        solve_ik(hand, np.zeros((2, 5, 3)), np.zeros((2, 5, 3)))
    with pytest.raises(GmppError, match="unknown IK preset"):
        IKConfig(preset="scipy")


@pytest.mark.parametrize("name", ["proc_tri3", "franka_hand"])
def test_analytic_jacobian_equals_finite_differences(name):
    """Revolute (proc_tri3) and prismatic (franka_hand) joints, the root and the penetration rows."""
    from gmpp_data.objects import load_object
    from gmpp_data.objects.sdf import object_sdf
    from gmpp_models.generation.ik import _Problem

    hand = load_hand(name)
    q = known_poses(hand, 3, seed=5)
    q[:, :3] = 0.02  # hand over the ball: some surface points inside
    base = torch.as_tensor(np.stack([np.stack([r[3:6], r[6:9], np.cross(r[3:6], r[6:9])], 1) for r in q]))[:, None]
    x = torch.as_tensor(np.concatenate([q[:, :3], np.zeros((3, 3)), q[:, 9:]], 1))[:, None]
    targets = torch.as_tensor(hand.keypoint_positions(q) + 0.01)
    from gmpp_data.hands import rest_pose_cloud

    cloud = rest_pose_cloud(hand, count=64)
    frames = np.linalg.inv(hand.link_transforms(cloud.rest_q)[0][cloud.link_index])
    local = np.einsum("pij,pj->pi", frames[:, :3, :3], cloud.points.astype(np.float64)) + frames[:, :3, 3]
    problem = _Problem(
        hand,
        targets,
        torch.rand(3, len(hand.keypoints), dtype=torch.float64) + 0.5,
        object_sdf(load_object("primitive+ball")),
        (torch.as_tensor(cloud.link_index.astype(np.int64)), torch.as_tensor(local)),
        2.0,
    )
    residual, jacobian = problem.residuals(x, base, jacobian=True)
    step = 1e-6
    numeric = torch.stack(
        [(problem.residuals(x + step * e, base) - problem.residuals(x - step * e, base)) / (2 * step) for e in torch.eye(x.shape[-1], dtype=torch.float64)],
        dim=-1,
    )
    keypoint_rows = 3 * len(hand.keypoints)
    np.testing.assert_allclose(jacobian[..., :keypoint_rows, :], numeric[..., :keypoint_rows, :], atol=1e-6)
    inside = residual[..., keypoint_rows:] > 1e-4  # away from the relu kink
    assert inside.any()
    np.testing.assert_allclose(jacobian[..., keypoint_rows:, :][inside], numeric[..., keypoint_rows:, :][inside], atol=5e-2)


def _can_cloud(count: int = 512) -> np.ndarray:
    """A primitive object's surface cloud, moved off the origin so that o - m is no special direction."""
    import trimesh

    from gmpp_data.objects import load_object

    points, _ = trimesh.sample.sample_surface(load_object("primitive+can").mesh, count, seed=0)
    return np.asarray(points) + [0.01, -0.02, 0.015]


def test_geomatch_start_is_the_heuristic_computed_by_hand():
    """h, o, m, the Rodrigues rotation and t = o - R h, written out here as GeoMatch's formula."""
    from gmpp_data.hands import rest_pose_cloud

    hand, cloud = load_hand("proc_tri3"), _can_cloud()
    points = rest_pose_cloud(hand, count=1000, seed=0).points.astype(np.float64)
    centroid = points.mean(0)
    h = points[np.argmin(((points - centroid) ** 2).sum(1))]
    o = cloud[np.argmin(((cloud - centroid) ** 2).sum(1))]
    a, b = h - centroid, o - cloud.mean(0)
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v, c = np.cross(a, b), a @ b
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    expected = np.eye(3) + vx + vx @ vx * (1 - c) / (v @ v)
    rotation, translation = geomatch_start(hand, cloud)
    np.testing.assert_allclose(rotation, expected, atol=1e-12)
    np.testing.assert_allclose(translation, o - expected @ h, atol=1e-12)
    np.testing.assert_allclose(rotation @ h + translation, o, atol=1e-12)  # h lands on o


@pytest.mark.parametrize("v", [[0.0, 0.0, 2.0], [0.0, 0.0, -3.0], [1e-12, 0.0, -1.0], [0.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
def test_rotation_between_is_proper_when_parallel_antiparallel_or_zero(v):
    u, v = np.array([0.0, 0.0, 0.5]), np.array(v)
    rotation = rotation_between(u, v)
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(rotation), 1.0)
    if np.linalg.norm(v) > 0:
        np.testing.assert_allclose(rotation @ (u / np.linalg.norm(u)), v / np.linalg.norm(v), atol=1e-9)
    else:
        np.testing.assert_allclose(rotation, np.eye(3))


def test_geomatch_preset_starts_every_grasp_from_the_heuristic_pose():
    """One LM step: grasp 0's targets are the heuristic pose's keypoints (reached at once), grasp 1's those of
    another rigid pose at rest (the Kabsch start would reach them at once, the heuristic one cannot); without
    the object cloud the preset falls back to the Kabsch start and reaches both."""
    hand, cloud = load_hand("proc_tri3"), _can_cloud()
    rotation, translation = geomatch_start(hand, cloud)
    heuristic = hand.rest_q().copy()
    heuristic[:3], heuristic[3:6], heuristic[6:9] = translation, rotation[:, 0], rotation[:, 1]
    other = hand.rest_q().copy()
    turned = Rotation.from_rotvec([0.0, 2.0, 0.5]).as_matrix() @ rotation
    other[:3], other[3:6], other[6:9] = [0.05, 0.1, -0.05], turned[:, 0], turned[:, 1]
    targets = hand.keypoint_positions(np.stack([heuristic, other]))
    config = IKConfig(preset="geomatch", iterations=1, normal_offset=0.0)
    result = solve_ik(hand, targets, np.zeros_like(targets), config, object_points=cloud)
    np.testing.assert_allclose(result.q[0], heuristic, atol=1e-9)
    assert result.rms[0] < 1e-9 and result.rms[1] > 0.01, result.rms
    fallback = solve_ik(hand, targets, np.zeros_like(targets), config)
    assert (fallback.rms < 1e-9).all(), fallback.rms


def test_geomatch_start_does_not_depend_on_the_prediction():
    """Different target sets on one object get the same start; the gmpp preset's Kabsch start follows them."""
    from gmpp_models.generation.ik import _initial_poses

    hand, cloud = load_hand("proc_tri3"), _can_cloud()
    rng = np.random.default_rng(0)
    targets = cloud[rng.integers(0, len(cloud), (3, len(hand.keypoints)))]
    weights = np.ones(targets.shape[:2])
    start = geomatch_start(hand, cloud)
    x, base = _initial_poses(hand, targets, weights, 1, rng, start=start)
    np.testing.assert_allclose(base[:, 0], np.broadcast_to(start[0], (3, 3, 3)), atol=0)
    np.testing.assert_allclose(x[:, 0, :3], np.broadcast_to(start[1], (3, 3)), atol=0)
    np.testing.assert_allclose(x[:, 0, 6:], np.broadcast_to(hand.rest_joints(), (3, hand.dof)), atol=0)
    _, kabsch_base = _initial_poses(hand, targets, weights, 1, rng)
    assert not np.allclose(kabsch_base[0, 0], kabsch_base[1, 0])
