"""Rest pose, gripper point clouds and keypoints, checked against independent computations."""

import xml.etree.ElementTree as ET
from importlib import resources

import numpy as np
import pytest
import trimesh
import yaml
from scipy.spatial import cKDTree

from conftest import REAL_HANDS
from gmpp_data.errors import GmppError
from gmpp_data.hands import load_hand, rest_pose_cloud
from gmpp_data.hands.config import builtin_config

ALL_HANDS = REAL_HANDS + ("pr2_gripper", "franka_hand")


def _hand(name, assets):
    return load_hand(name, assets if name in REAL_HANDS else None)


@pytest.fixture(scope="module")
def clouds(assets):
    return {name: rest_pose_cloud(_hand(name, assets), count=1000, seed=0) for name in ALL_HANDS}


def urdf_limits(path, names):
    """Limits read straight from the URDF XML, for the joints `names`."""
    limits = {}
    for joint in ET.parse(path).getroot().iter("joint"):
        limit = joint.find("limit")
        if limit is not None and joint.get("type") in ("revolute", "prismatic"):
            limits[joint.get("name")] = (float(limit.get("lower")), float(limit.get("upper")))
    return np.array([limits[n] for n in names])


@pytest.mark.parametrize("name", REAL_HANDS)
def test_rest_pose_rules(name, assets):
    hand = load_hand(name, assets)
    limits = urdf_limits(hand.urdf_path, hand.joint_names)
    np.testing.assert_allclose(hand.rest_joints("mid"), (limits[:, 0] + limits[:, 1]) / 2)
    np.testing.assert_allclose(hand.rest_joints("quarter"), limits[:, 0] + 0.25 * (limits[:, 1] - limits[:, 0]))
    q = hand.rest_q()
    np.testing.assert_array_equal(q[:9], [0, 0, 0, 1, 0, 0, 0, 1, 0])


@pytest.mark.parametrize("name", ALL_HANDS)
def test_every_hand_gives_exactly_1000_points_on_its_link_surfaces(name, clouds, assets):
    hand, cloud = _hand(name, assets), clouds[name]
    assert cloud.points.shape == (1000, 3) and cloud.normals.shape == (1000, 3) and cloud.link_index.shape == (1000,)
    posed = hand.posed_link_meshes(hand.rest_q())
    for index in np.unique(cloud.link_index):
        link = hand.link_names[index]
        assert link not in hand.config.exclude_links
        on_link = cloud.points[cloud.link_index == index].astype(np.float64)
        _, distance, _ = trimesh.proximity.closest_point(posed[link], on_link)
        assert distance.max() < 1e-5, f"{name}: points labelled {link} are {distance.max():.2e} m off its surface"
    np.testing.assert_allclose(np.linalg.norm(cloud.normals, axis=1), 1, atol=1e-5)


def test_excluded_links_are_left_out(clouds, assets):
    shadow = load_hand("shadowhand", assets)
    assert shadow.link_index("forearm") not in set(clouds["shadowhand"].link_index.tolist())
    ez = load_hand("ezgripper", assets)
    assert ez.link_index("base_link") not in set(clouds["ezgripper"].link_index.tolist())


def test_cloud_is_evenly_spread(clouds):
    """FPS spacing: the smallest nearest-neighbour distance is far above that of 1000 random surface points."""
    points = clouds["shadowhand"].points.astype(np.float64)
    nearest = cKDTree(points).query(points, k=2)[0][:, 1]
    rng = np.random.default_rng(0)
    random = points[rng.choice(len(points), 1000)] + rng.normal(0, 1e-9, (1000, 3))
    assert nearest.min() > 5 * cKDTree(random).query(random, k=2)[0][:, 1].min()


def test_same_seed_same_arrays_different_seed_different(assets):
    hand = load_hand("barrett", assets)
    a, b, c = (rest_pose_cloud(hand, seed=s) for s in (3, 3, 4))
    for field in ("points", "normals", "link_index", "keypoint_index"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert not np.array_equal(a.points, c.points)


@pytest.mark.parametrize("name", ALL_HANDS)
def test_six_keypoints_on_the_configured_links(name, clouds, assets):
    hand = _hand(name, assets)
    assert hand.config.source == builtin_config(name).source == f"builtin:{name}"
    configured = yaml.safe_load((resources.files("gmpp_data.hands") / "configs" / f"{name}.yaml").read_text())["keypoints"]
    assert [k.link for k in hand.keypoints] == [k["link"] for k in configured]
    assert len(hand.keypoints) == 6
    # every keypoint lies on its link's surface
    for keypoint in hand.keypoints:
        _, distance, _ = trimesh.proximity.closest_point(hand.link_meshes[keypoint.link], [keypoint.xyz])
        assert distance[0] < 1e-4
    # keypoint -> nearest cloud point, recomputed with a k-d tree
    rest_keypoints = hand.keypoint_positions(hand.rest_q())[0]
    _, nearest = cKDTree(clouds[name].points.astype(np.float64)).query(rest_keypoints)
    np.testing.assert_array_equal(clouds[name].keypoint_index, nearest)


def test_keypoints_follow_their_links_under_fk(assets):
    """Posed keypoints equal the link frame applied to the link-local point, computed here with numpy."""
    hand = load_hand("shadowhand", assets)
    rng = np.random.default_rng(2)
    q = hand.rest_q()[None].repeat(4, 0)
    q[:, 9:] = rng.uniform(hand.joint_limits[:, 0], hand.joint_limits[:, 1], (4, hand.dof))
    q[:, :3] = rng.normal(0, 0.1, (4, 3))
    frames = hand.link_transforms(q)
    for i, keypoint in enumerate(hand.keypoints):
        frame = frames[:, hand.link_index(keypoint.link)]
        expected = (frame[:, :3, :3] @ np.array(keypoint.xyz)) + frame[:, :3, 3]
        np.testing.assert_allclose(hand.keypoint_positions(q)[:, i], expected, atol=1e-12)


def test_per_link_parity_mode(assets):
    barrett = load_hand("barrett", assets)
    cloud = rest_pose_cloud(barrett, mode="per_link", per_link=128)  # 10 links x 128 >= 1000
    assert cloud.points.shape == (1000, 3)
    with pytest.raises(GmppError, match="per_link sampling gives 640 points < 1000"):
        rest_pose_cloud(load_hand("ezgripper", assets), mode="per_link", per_link=128)  # 5 sampled links


def test_shadow_mesh_frame_fix_is_applied(assets):
    """The Y-up .obj meshes turned +90 deg about x: the distal phalanx extends along its link's +z."""
    shadow = load_hand("shadowhand", assets)
    extents = shadow.link_meshes["ffdistal"].extents
    assert np.argmax(extents) == 2
