"""Mimic joints as coupled coordinates and continuous joints with a configurable range, on URDFs written here:
a four-bar parallel gripper (one actuator), a mimic chain with offsets, a three-finger hand with continuous
joints. References: yourdfpy's FK (it applies <mimic> itself), hand-computed limits, torch autograd, pybullet."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pybullet as p
import pytest
import torch
import yaml
import yourdfpy
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from cli.main import app
from gmpp_data.errors import ConfigError, URDFError
from gmpp_data.geometry.rotation import rot6d_from_matrix
from gmpp_data.hands import HandConfig, load_hand
from gmpp_data.morphology import morphology_graph

runner = CliRunner()


# ------------------------------------------------------------------------------------------ URDF writers


def _link(name: str, size=None, xyz=(0, 0, 0), cylinder=None) -> str:
    if size is None and cylinder is None:
        return f'<link name="{name}"/>'
    shape = f'<box size="{size[0]} {size[1]} {size[2]}"/>' if size is not None else f'<cylinder radius="{cylinder[0]}" length="{cylinder[1]}"/>'
    origin = f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="0 0 0"/>'
    body = f"{origin}<geometry>{shape}</geometry>"
    return (
        f'<link name="{name}"><visual>{body}</visual><collision>{body}</collision><inertial><mass value="0.05"/>'
        f'<inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>'
    )


def _joint(name, parent, child, xyz, limits=None, mimic=None, axis=(0, -1, 0), kind="revolute", rpy=(0, 0, 0)) -> str:
    limit = '<limit effort="5" velocity="2"/>' if limits is None else f'<limit lower="{limits[0]}" upper="{limits[1]}" effort="5" velocity="2"/>'
    tag = "" if mimic is None else f'<mimic joint="{mimic[0]}" multiplier="{mimic[1]}" offset="{mimic[2]}"/>'
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>'
        f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>{limit if kind != "fixed" else ""}{tag}</joint>'
    )


def _robot(name: str, parts: list[str]) -> str:
    return f'<?xml version="1.0"?>\n<robot name="{name}">\n' + "\n".join(parts) + "\n</robot>\n"


# Jaws close along x. Per side: an outer bar on the actuated (or mirrored) knuckle, a parallel inner bar beside it
# (y = 0.028, clear of a 4 cm object), and a pad on the outer bar's tip that counter-rotates, staying parallel to
# the palm: the tree part of a four-bar linkage. Increasing left_outer closes both jaws.
FOLLOWERS = {  # name -> (multiplier, offset) on left_outer
    "left_inner": (1.0, 0.0),
    "left_tip": (-1.0, 0.0),
    "right_outer": (-1.0, 0.0),
    "right_inner": (-1.0, 0.0),
    "right_tip": (1.0, 0.0),
}
MIRROR = (("left_outer", "right_outer"), ("left_inner", "right_inner"), ("left_tip", "right_tip"))


def four_bar_gripper_urdf() -> str:
    bar, pad = (0.008, 0.01, 0.05), (0.006, 0.02, 0.03)
    parts = [_link("palm", (0.11, 0.03, 0.02), (0, 0, -0.01))]
    for side, sign in (("left", 1), ("right", -1)):
        parts += [
            _link(f"{side}_outer_bar", bar, (0, 0, 0.025)),
            _link(f"{side}_inner_bar", bar, (0, 0, 0.025)),
            _link(f"{side}_pad", pad, (-sign * 0.006, 0, 0.015)),
        ]
    parts += [
        _joint("left_outer", "palm", "left_outer_bar", (0.045, 0, 0), (0.0, 0.7)),
        _joint("left_inner", "palm", "left_inner_bar", (0.04, 0.028, 0), (0.0, 0.7), ("left_outer", 1, 0)),
        _joint("left_tip", "left_outer_bar", "left_pad", (0, 0, 0.05), (-0.7, 0.0), ("left_outer", -1, 0)),
        _joint("right_outer", "palm", "right_outer_bar", (-0.045, 0, 0), (-0.7, 0.0), ("left_outer", -1, 0)),
        # narrower than the others: left_outer may not exceed 0.65 (-1 x 0.65 = -0.65, its lower limit)
        _joint("right_inner", "palm", "right_inner_bar", (-0.04, 0.028, 0), (-0.65, 0.05), ("left_outer", -1, 0)),
        _joint("right_tip", "right_outer_bar", "right_pad", (0, 0, 0.05), (0.0, 0.7), ("left_outer", 1, 0)),
    ]
    return _robot("four_bar", parts)


def chain_urdf(flattened: bool = False) -> str:
    """j2 = 2 j1 + 0.1, j3 = -0.5 j2 + 0.2 (= -j1 + 0.15: the `flattened` form names j1 directly)."""
    j3 = ("j1", -1.0, 0.15) if flattened else ("j2", -0.5, 0.2)
    parts = [
        _link("base", (0.04, 0.04, 0.02)),
        _link("l1", (0.01, 0.01, 0.04), (0, 0, 0.02)),
        _link("l2", (0.01, 0.01, 0.04), (0, 0, 0.02)),
        _link("l3", (0.01, 0.01, 0.04), (0, 0, 0.02)),
        _joint("j1", "base", "l1", (0, 0, 0.01), (-1.0, 1.0), axis=(1, 0, 0)),
        _joint("j2", "l1", "l2", (0, 0, 0.04), (-1.0, 1.0), ("j1", 2.0, 0.1), axis=(0, 1, 0)),
        _joint("j3", "l2", "l3", (0, 0, 0.04), (-0.3, 0.5), j3, axis=(1, 0, 0)),
    ]
    return _robot("chain", parts)


CONTINUOUS = ("f0_roll", "f1_roll", "f2_roll")


def three_finger_urdf() -> str:
    """Three fingers at 120 deg: a continuous roll joint (about the finger's own axis) and a revolute flex each;
    a fixed camera mount."""
    parts = [_link("palm", cylinder=(0.04, 0.02)), _link("camera", (0.01, 0.01, 0.01)), _joint("camera_mount", "palm", "camera", (0, 0, -0.02), kind="fixed")]
    for i in range(3):
        angle = 2 * math.pi * i / 3
        x, y = 0.03 * math.cos(angle), 0.03 * math.sin(angle)
        parts += [
            _link(f"f{i}_base", cylinder=(0.008, 0.02), xyz=(0, 0, 0.01)),
            _link(f"f{i}_distal", (0.012, 0.012, 0.04), (0, 0, 0.02)),
            _joint(f"f{i}_roll", "palm", f"f{i}_base", (x, y, 0.01), axis=(0, 0, 1), kind="continuous", rpy=(0, 0, angle)),
            _joint(f"f{i}_flex", f"f{i}_base", f"f{i}_distal", (0, 0, 0.02), (0.0, 1.2), axis=(0, 1, 0)),
        ]
    return _robot("tri_continuous", parts)


@pytest.fixture
def four_bar(tmp_path):
    path = tmp_path / "four_bar.urdf"
    path.write_text(four_bar_gripper_urdf())
    return path


def _poses(hand, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    joints = rng.uniform(hand.joint_limits[:, 0], hand.joint_limits[:, 1], (count, hand.dof))
    r6 = rot6d_from_matrix(torch.as_tensor(Rotation.random(count, random_state=seed).as_matrix())).numpy()
    return np.concatenate([rng.uniform(-0.1, 0.1, (count, 3)), r6, joints], axis=1)


def _yourdfpy_frames(path, hand, q: np.ndarray) -> np.ndarray:
    """(B, L, 4, 4) frames from yourdfpy reading the *original* file and applying <mimic> itself."""
    robot = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    assert robot.actuated_joint_names == hand.joint_names
    frames = np.zeros((len(q), len(hand.link_names), 4, 4))
    for b, pose in enumerate(q):
        robot.update_cfg(dict(zip(hand.joint_names, pose[9:].tolist())))
        root = np.eye(4)
        root[:3, :3] = np.stack([pose[3:6], pose[6:9], np.cross(pose[3:6], pose[6:9])], axis=1)
        root[:3, 3] = pose[:3]
        for i, link in enumerate(hand.link_names):
            frames[b, i] = root @ robot.get_transform(link, hand.root_link)
    return frames


# ------------------------------------------------------------------------------------------ the hand


def test_four_bar_gripper_is_one_independent_dof(four_bar):
    hand = load_hand(str(four_bar))
    assert hand.dof == 1 and hand.q_dim == 10 and hand.joint_names == ["left_outer"]
    assert {m.name: (m.master, m.multiplier, m.offset) for m in hand.mimic_joints} == {name: ("left_outer", *pair) for name, pair in FOLLOWERS.items()}
    # own [0, 0.7]; right_inner = -x must stay in [-0.65, 0.05] -> x in [-0.05, 0.65]; the others allow [0, 0.7]
    np.testing.assert_allclose(hand.joint_limits, [[0.0, 0.65]])
    assert hand.joints[0].limits_source == "urdf+mimic"
    np.testing.assert_allclose(hand.rest_q(), [0, 0, 0, 1, 0, 0, 0, 1, 0, 0.325])
    full = hand.full_joints(np.array([[0.3], [0.6]]))
    names = [j.name for j in hand.all_joints]
    for name, (multiplier, offset) in FOLLOWERS.items():
        np.testing.assert_allclose(full[:, names.index(name)], multiplier * np.array([0.3, 0.6]) + offset)
    with pytest.raises(Exception, match="needs q of length 10"):
        hand.check_q(np.zeros(15))


def test_four_bar_fk_matches_yourdfpy(four_bar):
    hand = load_hand(str(four_bar))
    q = _poses(hand, 8, seed=0)
    ours = hand.link_transforms(q)
    theirs = _yourdfpy_frames(four_bar, hand, q)
    assert np.abs(ours[..., :3, 3] - theirs[..., :3, 3]).max() < 1e-5
    assert np.abs(ours[..., :3, :3] - theirs[..., :3, :3]).max() < 1e-5
    # the jaws mirror each other about the palm's x = 0 plane at every q
    pads = ours[:, [hand.link_index("left_pad"), hand.link_index("right_pad")]]
    local = np.linalg.inv(ours[:, :1]) @ pads  # in the palm frame
    np.testing.assert_allclose(local[:, 0, :3, 3] * [-1, 1, 1], local[:, 1, :3, 3], atol=1e-6)


def test_coupled_fk_is_differentiable(four_bar):
    hand = load_hand(str(four_bar))
    kinematics = hand._kinematics64
    q = torch.as_tensor(_poses(hand, 3, seed=1), dtype=torch.float64).requires_grad_(True)
    value = kinematics.link_transforms(q)[..., :3, 3].pow(2).sum()
    (gradient,) = torch.autograd.grad(value, q)
    step = 1e-6
    with torch.no_grad():
        for b in range(3):
            up, down = q.clone(), q.clone()
            up[b, 9] += step
            down[b, 9] -= step
            numeric = (kinematics.link_transforms(up)[..., :3, 3].pow(2).sum() - kinematics.link_transforms(down)[..., :3, 3].pow(2).sum()) / (2 * step)
            assert abs(float(gradient[b, 9]) - float(numeric)) < 1e-6


def test_mimic_chain_resolves_to_the_root_master(tmp_path):
    chained, flat = tmp_path / "chain.urdf", tmp_path / "flat.urdf"
    chained.write_text(chain_urdf())
    flat.write_text(chain_urdf(flattened=True))
    hand = load_hand(str(chained))
    assert hand.joint_names == ["j1"]
    j3 = next(m for m in hand.mimic_joints if m.name == "j3")
    assert (j3.master, j3.declared) == ("j1", "j2") and j3.multiplier == pytest.approx(-1.0) and j3.offset == pytest.approx(0.15)
    # j1 in [-1, 1]; j2 = 2 j1 + 0.1 in [-1, 1] -> j1 in [-0.55, 0.45]; j3 = -j1 + 0.15 in [-0.3, 0.5] -> [-0.35, 0.45]
    np.testing.assert_allclose(hand.joint_limits, [[-0.35, 0.45]])
    q = _poses(hand, 6, seed=2)
    theirs = _yourdfpy_frames(flat, hand, q)  # yourdfpy does not resolve chains: the hand-flattened file
    assert np.abs(hand.link_transforms(q)[..., :3, 3] - theirs[..., :3, 3]).max() < 1e-5
    reached = {j.name: (j.lower, j.upper) for j in hand.all_joints}
    assert reached["j2"] == pytest.approx((-0.6, 1.0)) and reached["j3"] == pytest.approx((-0.3, 0.5))


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: t.replace('<mimic joint="j1" multiplier="2.0"', '<mimic joint="j3" multiplier="2.0"'), "cycle: j2 -> j3 -> j2"),
        (lambda t: t.replace('<limit lower="-0.3" upper="0.5"', '<limit lower="0.9" upper="1.0"'), "no value keeps its mimic joints"),
        (lambda t: t.replace('multiplier="2.0"', 'multiplier="nan"'), "not finite"),
    ],
)
def test_bad_mimic_is_a_one_line_error(tmp_path, edit, message):
    path = tmp_path / "bad.urdf"
    path.write_text(edit(chain_urdf()))
    with pytest.raises(URDFError, match=message) as error:
        load_hand(str(path))
    assert "\n" not in str(error.value) and str(path) in str(error.value)


def test_morphology_graph_keeps_every_link_and_says_what_mimic_joints_reach(four_bar):
    hand = load_hand(str(four_bar))
    graph = morphology_graph(hand)
    assert graph.num_nodes == 7 == len(hand.link_names) and graph.node_mask.sum() == 7
    assert int((np.triu(graph.adjacency, 1) > 0).sum()) == 6  # every joint is an edge
    features = dict(zip(graph.link_names, graph.node_features[:7]))
    names = list(graph.feature_names)
    limits = lambda link: tuple(features[link][[names.index("limit_lower"), names.index("limit_upper")]])  # noqa: E731
    axis = lambda link: features[link][[names.index(f"axis_{c}") for c in "xyz"]]  # noqa: E731
    assert limits("left_outer_bar") == pytest.approx((0.0, 0.65))  # the master's usable range
    assert limits("left_pad") == pytest.approx((-0.65, 0.0))  # -1 x [0, 0.65]
    assert limits("right_inner_bar") == pytest.approx((-0.65, 0.0))  # not its URDF [-0.65, 0.05]
    assert limits("right_pad") == pytest.approx((0.0, 0.65))
    np.testing.assert_allclose(axis("right_pad"), [0, -1, 0])
    np.testing.assert_allclose(features["right_inner_bar"][:3], [-0.04, 0.028, 0.0], atol=1e-7)  # its own origin


def test_mimic_independent_keeps_every_joint_a_coordinate(four_bar):
    hand = load_hand(str(four_bar), None, HandConfig(name="four_bar_free", mimic="independent"))
    assert hand.dof == 6 and not hand.mimic_joints and "<mimic" not in hand.urdf_text
    np.testing.assert_allclose(hand.joint_limits[hand.joint_names.index("right_inner")], [-0.65, 0.05])
    coupled = load_hand(str(four_bar))
    assert coupled.urdf_text.count("<mimic") == 5  # written back (yourdfpy's writer drops them)


def test_shipped_multidex_hands_keep_their_layout(assets):
    """EZGripper and Barrett declare <mimic> joints; MultiDex lists them as coordinates (GenDexGrasp's FK ignored
    the tags), so their q keeps 4 and 8 joints."""
    assert load_hand("ezgripper", assets).dof == 4 and load_hand("barrett", assets).dof == 8
    assert load_hand("franka_hand").dof == 2


def test_dict_valued_config_is_hashable(four_bar):
    """load_hand caches on the configuration; a mapping value (drive_effort, joint_limits) must not break it."""
    config = HandConfig(name="four_bar_e", drive_effort={"left_outer": 2.0}, joint_limits={"left_outer": [0.0, 0.5]})
    hand = load_hand(str(four_bar), None, config)
    assert hand.joints[0].effort == 2.0 and hand.joint_limits.tolist() == [[0.0, 0.5]]


# ------------------------------------------------------------------------------------------ controllers, IK


def test_gendexgrasp_step_on_a_coupled_hand_equals_torch_adam(four_bar):
    """The analytic chain rule over the mimic joints equals autograd through the coupled FK."""
    from gmpp_data.simulation import load_protocol
    from gmpp_data.simulation.controller import adam_step_delta, hand_surface_samples

    hand = load_hand(str(four_bar))
    protocol = load_protocol("gendexgrasp")
    controller, rule = protocol.controller, protocol.controller.rule(hand.name)
    rng = np.random.default_rng(0)
    local_points, local_normals, link_of = hand_surface_samples(hand, controller, rule, rng)
    q = np.concatenate([[0, 0, -0.065], [1, 0, 0, 0, 1, 0], [0.3]])
    transforms = hand.link_transforms(q)[0]
    points = np.einsum("pij,pj->pi", transforms[link_of, :3, :3], local_points) + transforms[link_of, :3, 3]
    object_points = points[::7] + 0.002  # many hand points within the 5 mm contact threshold
    delta, contacts = adam_step_delta(hand, q, local_points, local_normals, link_of, object_points, controller, rule)
    assert contacts > 0
    kinematics = hand._kinematics64
    angles = torch.tensor(q[9:], requires_grad=True)
    world = kinematics.link_transforms(torch.cat([torch.as_tensor(q[:9]), angles])[None])[0]
    per_point = world[torch.as_tensor(link_of)]
    posed = (per_point[:, :3, :3] @ torch.as_tensor(local_points)[..., None]).squeeze(-1) + per_point[:, :3, 3]
    normals = (per_point[:, :3, :3] @ torch.as_tensor(local_normals)[..., None]).squeeze(-1)
    if controller.normal_mode == "gdg_bug":
        in_hand = kinematics.link_transforms(
            torch.cat([torch.zeros(3, dtype=torch.float64), torch.tensor([1.0, 0, 0, 0, 1, 0], dtype=torch.float64), angles])[None]
        )[0][torch.as_tensor(link_of)]
        normals = (world[0, :3, :3] @ ((in_hand[:, :3, :3] @ torch.as_tensor(local_normals)[..., None]).squeeze(-1) + in_hand[:, :3, 3])[..., None]).squeeze(-1)
    with torch.no_grad():
        mask = (torch.cdist(posed, torch.as_tensor(object_points)).min(dim=1).values < controller.contact_threshold).double()[:, None]
        normals = normals / normals.norm(dim=1, keepdim=True)
    loss = (posed - (posed + 0.2 * mask * normals).detach()).norm(dim=1).sum()
    optimizer = torch.optim.Adam([angles], lr=controller.step)
    loss.backward()
    optimizer.step()
    np.testing.assert_allclose(delta, (angles.detach().numpy() - q[9:]), atol=1e-9)


def test_ik_reaches_the_keypoints_of_a_coupled_pose(four_bar):
    from gmpp_models.generation.ik import IKConfig, solve_ik

    hand = load_hand(str(four_bar))
    q = np.concatenate([[0.01, -0.02, 0.03], [1, 0, 0, 0, 1, 0], [0.4]])
    targets = hand.keypoint_positions(q)
    result = solve_ik(hand, targets, np.zeros_like(targets), IKConfig(preset="geomatch", iterations=60))
    assert result.q.shape == (1, 10)
    assert result.max_error.max() < 1e-3


# ------------------------------------------------------------------------------------------ pybullet


def _scene_follower_error(scene, hand) -> tuple[float, float]:
    """(largest |follower - (multiplier x master + offset)| over the mimic joints, the master's value)."""
    index = scene.joint_index
    master = p.getJointState(scene.hand_body, index["left_outer"], physicsClientId=scene.client)[0]
    error = max(
        abs(p.getJointState(scene.hand_body, index[m.name], physicsClientId=scene.client)[0] - (m.multiplier * master + m.offset)) for m in hand.mimic_joints
    )
    return error, master


def test_scene_frames_match_fk_with_followers_set_from_the_master(four_bar):
    import dataclasses

    from gmpp_data.simulation import BulletScene, build_hand_urdf, load_protocol

    hand = load_hand(str(four_bar))
    protocol = load_protocol("dro")
    for root in ("movable", "fixed"):
        files = build_hand_urdf(hand, dataclasses.replace(protocol.hand, collision="none"), root)
        with BulletScene() as scene:
            scene.load(protocol, hand, files)
            for q in _poses(hand, 4, seed=3):
                scene.set_hand_state(q)
                assert np.abs(scene.link_frames()[:, :3, 3] - hand.link_transforms(q)[0][:, :3, 3]).max() < 1e-4


@pytest.mark.parametrize("protocol_name", ["gendexgrasp", "dro"])
def test_simulated_closing_keeps_every_mimic_joint_on_its_master(four_bar, protocol_name):
    """Free closing: the followers end within 1 mrad of multiplier x master + offset (5 mrad while moving). Squeezing a 4 cm box
    through `simulate_grasp` (the protocol's controller, then the push windows): within 0.05 rad (Bullet's
    iterative gear residual, docs/hands.md), where an uncoupled follower would be off by the master's travel."""
    from gmpp_data.objects import load_object
    from gmpp_data.simulation import BulletScene, build_hand_urdf, build_object_urdf, load_protocol, simulate_grasp

    hand = load_hand(str(four_bar))
    protocol = load_protocol(protocol_name)
    files = build_hand_urdf(hand, protocol.hand)
    q = np.concatenate([[0, 0, 0.2], [1, 0, 0, 0, 1, 0], [0.05]])  # far above the object
    with BulletScene() as scene:
        scene.load(protocol, hand, files)
        scene.set_hand_state(q)
        assert _scene_follower_error(scene, hand)[0] < 1e-9
        scene.drive(np.concatenate([scene.root_values(q), [0.6]]))
        worst = 0.0
        for _ in range(protocol.steps(1.5)):
            scene.step()
            worst = max(worst, _scene_follower_error(scene, hand)[0])
        error, master = _scene_follower_error(scene, hand)
    assert master > 0.4 and error < 1e-3 and worst < 5e-3, (master, error, worst)

    box = load_object("primitive+box_small")
    grasp = np.concatenate([[0, 0, -0.065], [1, 0, 0, 0, 1, 0], [0.3]])  # pads 2 mm off the faces
    with BulletScene() as scene:
        record = simulate_grasp(scene, protocol, grasp, hand, files, box, build_object_urdf(box, protocol.object), rng=np.random.default_rng(0))
        error, master = _scene_follower_error(scene, hand)
        touching = {
            name
            for name in ("left_pad", "right_pad")
            if p.getContactPoints(scene.hand_body, scene.object_body, scene.link_index[name], physicsClientId=scene.client)
        }
    assert record["controller"]["target"] != record["controller"]["start"]
    assert touching == {"left_pad", "right_pad"}, touching
    assert error < 0.05, (error, master)


# ------------------------------------------------------------------------------------------ synthesis


@pytest.mark.slow
def test_synthesis_of_the_four_bar_gripper_gives_q_of_width_10(four_bar, tmp_path):
    from gmpp_data.multidex import read_multidex
    from gmpp_data.synthesis import SynthesisConfig
    from gmpp_data.synthesis.pipeline import synthesize

    summary = synthesize(
        str(four_bar), ["primitive+box_small"], 2, tmp_path / "out", config=SynthesisConfig(restarts=8, iterations=150), protocol=None, max_batches=2
    )
    grasps = read_multidex(tmp_path / "out" / "four_bar" / "four_bar.pt", q_dims={"four_bar": 10})
    q = np.stack(grasps.q)
    assert summary["kept"] == len(q) >= 1 and q.shape[1] == 10
    hand = load_hand(str(four_bar))
    assert np.all((q[:, 9] >= -1e-6) & (q[:, 9] <= 0.65 + 1e-6))  # projected onto the usable range
    full = hand.full_joints(q[:, 9:])
    names = [j.name for j in hand.all_joints]
    for left, right in MIRROR:  # the jaws move together: each right joint is minus its left twin
        np.testing.assert_allclose(full[:, names.index(right)], -full[:, names.index(left)], atol=1e-9)
    frames = hand.link_transforms(np.concatenate([np.zeros((len(q), 3)), np.tile([1, 0, 0, 0, 1, 0], (len(q), 1)), q[:, 9:]], axis=1))
    left, right = frames[:, hand.link_index("left_pad"), :3, 3], frames[:, hand.link_index("right_pad"), :3, 3]
    np.testing.assert_allclose(left * [-1, 1, 1], right, atol=1e-6)


# ------------------------------------------------------------------------------------------ continuous joints


@pytest.fixture
def three_finger(tmp_path):
    path = tmp_path / "tri_continuous.urdf"
    path.write_text(three_finger_urdf())
    return path


def _load_warnings(*args):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        hand = load_hand(*args)
    return hand, [str(w.message) for w in caught if issubclass(w.category, UserWarning)]


def test_continuous_joints_default_range_and_warning(three_finger):
    hand, messages = _load_warnings(str(three_finger))
    assert len(messages) == 1 and all(name in messages[0] for name in CONTINUOUS) and "[-pi, pi]" in messages[0]
    assert "f0_flex" not in messages[0]
    for name in CONTINUOUS:
        j = hand.joint_names.index(name)
        np.testing.assert_allclose(hand.joint_limits[j], [-math.pi, math.pi])
        assert hand.rest_joints()[j] == pytest.approx(0.0)


def test_joint_limits_override_from_a_yaml_file(three_finger, tmp_path):
    config = tmp_path / "tri.yaml"
    config.write_text(yaml.safe_dump({"name": "tri_continuous", "joint_limits": {"f0_roll": [-1.0, 1.0], "f1_flex": [0.1, 0.9]}}))
    hand, messages = _load_warnings(str(three_finger), None, config)
    limits = dict(zip(hand.joint_names, hand.joint_limits.tolist()))
    assert limits["f0_roll"] == [-1.0, 1.0] and limits["f1_flex"] == [0.1, 0.9] and limits["f2_roll"] == pytest.approx([-math.pi, math.pi])
    assert len(messages) == 1 and "f0_roll" not in messages[0] and "f1_roll" in messages[0] and "f2_roll" in messages[0]
    # written into the normalised URDF, so yourdfpy and pybullet read the same range
    robot = yourdfpy.URDF.load(_as_file(tmp_path, hand.urdf_text), build_scene_graph=False, load_meshes=False)
    limit = next(j.limit for j in robot.robot.joints if j.name == "f1_flex")
    assert (limit.lower, limit.upper) == (0.1, 0.9)
    assert hand.config.to_dict()["joint_limits"] == {"f0_roll": [-1.0, 1.0], "f1_flex": [0.1, 0.9]}


def _as_file(folder, text):
    path = folder / "normalised.urdf"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize(
    "limits, message",
    [
        ({"f9_roll": [-1, 1]}, "joint_limits names unknown joint 'f9_roll'"),
        ({"camera_mount": [-1, 1]}, "joint_limits names fixed joint 'camera_mount'"),
        ({"f0_roll": [1.0, -1.0]}, "joint_limits 'f0_roll' is inverted"),
        ({"f0_roll": [0.0]}, "must be two finite numbers"),
        ({"f0_roll": [0.0, ".inf"]}, "must be two finite numbers"),
    ],
)
def test_bad_joint_limits_are_one_line_config_errors(three_finger, tmp_path, limits, message):
    config = tmp_path / "bad.yaml"
    config.write_text(yaml.safe_dump({"name": "tri_continuous", "joint_limits": limits}).replace("'.inf'", ".inf"))
    with pytest.raises(ConfigError, match=message) as error:
        load_hand(str(three_finger), None, config)
    assert "\n" not in str(error.value)
    result = runner.invoke(app, ["assets", "check", str(three_finger), "--config", str(config)])
    assert result.exit_code == 2 and message.split("'")[0] in result.output and len(result.output.strip().splitlines()) == 1


# ------------------------------------------------------------------------------------------ CLI


def test_assets_check_reports_independent_dof_mimic_joints_and_warnings(four_bar, three_finger):
    result = runner.invoke(app, ["assets", "check", str(four_bar), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["dof"] == 1 and data["q_dim"] == 10 and [j["name"] for j in data["joints"]] == ["left_outer"]
    assert data["joints"][0]["followers"] == ["left_tip", "left_inner", "right_outer", "right_tip", "right_inner"]
    assert {m["name"]: m["master"] for m in data["mimic_joints"]} == dict.fromkeys(FOLLOWERS, "left_outer")
    assert data["morphology"]["num_nodes"] == 7
    text = runner.invoke(app, ["assets", "check", str(four_bar)])
    assert text.exit_code == 0 and "1 DoF" in text.output and "mimic joints" in text.output
    result = runner.invoke(app, ["assets", "show", str(three_finger), "--json"])
    assert result.exit_code == 0, result.output
    assert any("f0_roll" in message for message in json.loads(result.output)["warnings"])
