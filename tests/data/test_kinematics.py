"""FK of gmpp equals pybullet's and yourdfpy's link frames, for real, built-in and procedural hands."""

from __future__ import annotations

import re

import numpy as np
import pybullet as p
import pytest
import torch
import yourdfpy
from scipy.spatial.transform import Rotation

from conftest import REAL_HANDS
from gmpp_data.geometry.rotation import rot6d_from_matrix
from gmpp_data.hands import load_hand

BUILTIN_HANDS = ("pr2_gripper", "franka_hand")
PROCEDURAL_HANDS = ("proc_pinch2", "proc_tri3", "proc_penta5")
TOLERANCE = 1e-5  # m


def random_poses(hand, count: int, seed: int) -> np.ndarray:
    """In-limit joints, random root rotation (orthonormal r6) and translation within 20 cm."""
    rng = np.random.default_rng(seed)
    limits = hand.joint_limits
    joints = rng.uniform(limits[:, 0], limits[:, 1], size=(count, hand.dof))
    rotation = Rotation.random(count, random_state=seed).as_matrix()
    r6 = rot6d_from_matrix(torch.as_tensor(rotation)).numpy()
    translation = rng.uniform(-0.2, 0.2, size=(count, 3))
    return np.concatenate([translation, r6, joints], axis=1)


def pybullet_link_frames(hand, q: np.ndarray, urdf_path) -> np.ndarray:
    """(B, L, 4, 4) URDF link frames read back from pybullet, joints set by name."""
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(urdf_path), useFixedBase=True, physicsClientId=client)
        joint_of = {}
        link_of = {}
        for j in range(p.getNumJoints(body, physicsClientId=client)):
            info = p.getJointInfo(body, j, physicsClientId=client)
            joint_of[info[1].decode()] = j
            link_of[info[12].decode()] = j
        inertial_pos, inertial_orn = p.getDynamicsInfo(body, -1, physicsClientId=client)[3:5]
        frames = np.zeros((len(q), len(hand.link_names), 4, 4))
        for b, pose in enumerate(q):
            rotation = Rotation.from_matrix(np.stack([pose[3:6], pose[6:9], np.cross(pose[3:6], pose[6:9])], axis=1))
            # pybullet places the base's inertial frame; the URDF root frame is that times the inverse offset
            com_pos, com_orn = p.multiplyTransforms(pose[:3].tolist(), rotation.as_quat().tolist(), inertial_pos, inertial_orn)
            p.resetBasePositionAndOrientation(body, com_pos, com_orn, physicsClientId=client)
            for name, value in zip(hand.joint_names, pose[9:]):
                p.resetJointState(body, joint_of[name], float(value), physicsClientId=client)
            for index, link in enumerate(hand.link_names):
                if index == 0:
                    position, orientation = pose[:3], rotation.as_quat()
                else:
                    state = p.getLinkState(body, link_of[link], computeForwardKinematics=True, physicsClientId=client)
                    position, orientation = state[4], state[5]
                frames[b, index, :3, :3] = Rotation.from_quat(orientation).as_matrix()
                frames[b, index, :3, 3] = position
                frames[b, index, 3, 3] = 1.0
        return frames
    finally:
        p.disconnect(client)


def yourdfpy_link_frames(hand, q: np.ndarray) -> np.ndarray:
    """(B, L, 4, 4) link frames from yourdfpy, mimic tags removed so every joint is independent."""
    text = re.sub(r"<mimic[^>]*/>", "", hand.urdf_text)
    import io

    robot = yourdfpy.URDF.load(io.BytesIO(text.encode()), build_scene_graph=True, load_meshes=False)
    frames = np.zeros((len(q), len(hand.link_names), 4, 4))
    for b, pose in enumerate(q):
        robot.update_cfg({name: float(v) for name, v in zip(hand.joint_names, pose[9:])})
        root = np.eye(4)
        root[:3, :3] = np.stack([pose[3:6], pose[6:9], np.cross(pose[3:6], pose[6:9])], axis=1)
        root[:3, 3] = pose[:3]
        for index, link in enumerate(hand.link_names):
            frames[b, index] = root @ robot.get_transform(link, hand.root_link)
    return frames


def check_against_references(hand, tmp_path, seed=0, count=8):
    q = random_poses(hand, count, seed)
    ours = hand.link_transforms(q)
    urdf_path = tmp_path / f"{hand.name}.urdf"
    urdf_path.write_text(hand.urdf_text)
    for name, reference in (("pybullet", pybullet_link_frames(hand, q, urdf_path)), ("yourdfpy", yourdfpy_link_frames(hand, q))):
        position_error = np.abs(ours[..., :3, 3] - reference[..., :3, 3]).max()
        rotation_error = np.abs(ours[..., :3, :3] - reference[..., :3, :3]).max()
        assert position_error < TOLERANCE, f"{hand.name} vs {name}: link positions differ by {position_error:.2e} m"
        assert rotation_error < 1e-5, f"{hand.name} vs {name}: link rotations differ by {rotation_error:.2e}"


@pytest.mark.parametrize("name", REAL_HANDS)
def test_fk_matches_pybullet_and_yourdfpy_real_hands(name, assets, tmp_path):
    check_against_references(load_hand(name, assets), tmp_path)


@pytest.mark.parametrize("name", BUILTIN_HANDS + PROCEDURAL_HANDS)
def test_fk_matches_pybullet_and_yourdfpy_builtin_hands(name, tmp_path):
    check_against_references(load_hand(name), tmp_path)


def test_joint_order_is_pytorch_kinematics_dfs(assets):
    """The orders listed in the reference write-up (docs/decisions.md E1.3)."""
    ez = load_hand("ezgripper", assets)
    assert ez.joint_names == [
        "left_ezgripper_knuckle_palm_L1_1",
        "left_ezgripper_knuckle_L1_L2_1",
        "left_ezgripper_knuckle_palm_L1_2",
        "left_ezgripper_knuckle_L1_L2_2",
    ]
    barrett = load_hand("barrett", assets)
    assert barrett.joint_names == [
        "bh_j32_joint",
        "bh_j33_joint",
        "bh_j11_joint",
        "bh_j12_joint",
        "bh_j13_joint",
        "bh_j21_joint",
        "bh_j22_joint",
        "bh_j23_joint",
    ]
    shadow = load_hand("shadowhand", assets)
    assert shadow.joint_names[:6] == ["WRJ2", "WRJ1", "FFJ4", "FFJ3", "FFJ2", "FFJ1"]
    assert shadow.joint_names[14:19] == ["LFJ5", "LFJ4", "LFJ3", "LFJ2", "LFJ1"]
    assert shadow.joint_names[19:] == ["THJ5", "THJ4", "THJ3", "THJ2", "THJ1"]
    allegro = load_hand("allegro", assets)
    assert allegro.joint_names[:4] == ["joint_8.0", "joint_9.0", "joint_10.0", "joint_11.0"]
    assert [h.dof for h in (ez, barrett, load_hand("robotiq_3finger", assets), allegro, shadow)] == [4, 8, 11, 16, 24]


def test_fk_is_differentiable_and_matches_finite_differences(assets):
    hand = load_hand("barrett", assets)
    kinematics = hand._kinematics64
    q = torch.as_tensor(random_poses(hand, 2, seed=3), dtype=torch.float64).requires_grad_(True)
    index = torch.tensor([hand.link_index(k.link) for k in hand.keypoints])
    local = torch.tensor([k.xyz for k in hand.keypoints], dtype=torch.float64)
    value = kinematics.transform_points(q, index, local).sum()
    (gradient,) = torch.autograd.grad(value, q)
    step = 1e-6
    numeric = torch.zeros_like(q)
    with torch.no_grad():
        for b in range(q.shape[0]):
            for i in range(q.shape[1]):
                plus, minus = q.clone(), q.clone()
                plus[b, i] += step
                minus[b, i] -= step
                numeric[b, i] = (kinematics.transform_points(plus, index, local).sum() - kinematics.transform_points(minus, index, local).sum()) / (2 * step)
    assert torch.allclose(gradient, numeric, atol=1e-5)


def test_fk_rejects_wrong_q_length(assets):
    hand = load_hand("ezgripper", assets)
    with pytest.raises(Exception, match="q of length 13"):
        hand.link_transforms(np.zeros(12))
    with pytest.raises(Exception, match="NaN"):
        hand.link_transforms(np.full(13, np.nan))
