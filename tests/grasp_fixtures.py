"""Constructed MultiDex files for tests (the real MultiDex grasps are not available offline)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from gmpp_data.geometry.rotation import rot6d_from_matrix
from gmpp_data.multidex import write_multidex
from gmpp_data.objects import load_object


def poses_near(hand, object_mesh, count: int, seed: int) -> np.ndarray:
    """(count, 9 + DoF) poses with the palm keypoint 0-3 cm outside a random surface point, random rotation
    and in-limit joints: plausible contact geometry without a grasp synthesizer."""
    rng = np.random.default_rng(seed)
    points, faces = object_mesh.sample(count, return_index=True, seed=seed)
    normals = object_mesh.face_normals[faces]
    rotation = Rotation.random(count, random_state=seed).as_matrix()
    palm = hand.keypoint_positions(hand.rest_q())[0][2]  # keypoint 2 is the palm in every shipped config
    target = points + normals * rng.uniform(0.0, 0.03, (count, 1))
    q = np.zeros((count, hand.q_dim))
    q[:, 3:9] = rot6d_from_matrix(torch.as_tensor(rotation)).numpy()
    q[:, 9:] = rng.uniform(hand.joint_limits[:, 0], hand.joint_limits[:, 1], (count, hand.dof))
    q[:, :3] = target - np.einsum("bij,j->bi", rotation, palm)
    return q


def write_fixture(folder: Path, hand, object_names: list[str], per_object: int, assets=None, seed: int = 0) -> Path:
    """`folder/<hand>/<hand>.pt` with `per_object` poses near each object."""
    q, names = [], []
    for index, name in enumerate(object_names):
        q.append(poses_near(hand, load_object(name, assets).mesh, per_object, seed + index))
        names += [name] * per_object
    return write_multidex(Path(folder) / hand.name / f"{hand.name}.pt", np.concatenate(q), names, [hand.name] * len(names))
