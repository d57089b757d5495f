"""Random plausible hand poses near an object: test fixtures, benchmarks and starting poses for synthesis."""

from __future__ import annotations

import numpy as np
import torch
import trimesh
from scipy.spatial.transform import Rotation

from gmpp_data.geometry.rotation import rot6d_from_matrix
from gmpp_data.hands.hand import Hand


def poses_near_surface(hand: Hand, mesh: trimesh.Trimesh, count: int, seed: int, standoff: tuple[float, float] = (0.0, 0.03), anchor: int = 2) -> np.ndarray:
    """(count, 9 + DoF) poses: random root rotation, joints uniform in their limits, and the root placed so that
    keypoint `anchor` (2 = the palm in the shipped configurations) sits `standoff` metres (uniform) outside a
    random surface point of `mesh`, along its normal."""
    rng = np.random.default_rng(seed)
    points, faces = mesh.sample(count, return_index=True, seed=seed)
    target = points + mesh.face_normals[faces] * rng.uniform(*standoff, (count, 1))
    rotation = Rotation.random(count, random_state=seed).as_matrix()
    anchor_rest = hand.keypoint_positions(hand.rest_q())[0][anchor]
    q = np.zeros((count, hand.q_dim))
    q[:, 3:9] = rot6d_from_matrix(torch.as_tensor(rotation)).numpy()
    q[:, 9:] = rng.uniform(hand.joint_limits[:, 0], hand.joint_limits[:, 1], (count, hand.dof))
    q[:, :3] = target - np.einsum("bij,j->bi", rotation, anchor_rest)
    return q


def random_poses(hand: Hand, count: int, seed: int, translation_std: float = 0.05) -> np.ndarray:
    """(count, 9 + DoF) poses: uniform random root rotation, joints uniform in their limits, root translation
    normal with `translation_std` (m). IK targets made from them have an exact solution."""
    rng = np.random.default_rng(seed)
    q = np.tile(hand.rest_q(), (count, 1))
    q[:, 9:] = rng.uniform(hand.joint_limits[:, 0], hand.joint_limits[:, 1], (count, hand.dof))
    rotation = Rotation.random(count, random_state=seed).as_matrix()
    q[:, 3:6], q[:, 6:9], q[:, :3] = rotation[:, :, 0], rotation[:, :, 1], rng.normal(0, translation_std, (count, 3))
    return q
