"""The static features a dataset stores per object (cloud, normals, kNN graph, mesh) and per hand (rest-pose
cloud, keypoints, morphology graph, link meshes), as `schema.OBJECT_FEATURES` and `schema.HAND_FEATURES` list them."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from gmpp_data.dataset.config import PreprocessConfig
from gmpp_data.hands import Hand, rest_pose_cloud
from gmpp_data.hands.catalog import hand_record
from gmpp_data.morphology import FEATURE_NAMES, morphology_graph
from gmpp_data.objects import load_object, object_point_cloud


@dataclass
class ObjectData:
    """What the file stores per object (and the workers need)."""

    name: str
    points: np.ndarray  # (S_O, 3) float32
    normals: np.ndarray
    knn: np.ndarray  # (S_O, k) int16
    vertices: np.ndarray
    faces: np.ndarray
    statistics: dict
    sha256: str
    source: str


def knn_indices(points: np.ndarray, k: int) -> np.ndarray:
    """(n, k) int16 indices of each point's k nearest other points (exact, k-d tree), nearest first."""
    _, index = cKDTree(np.asarray(points, dtype=np.float64)).query(points, k=k + 1)
    return index[:, 1:].astype(np.int16)


def object_data(name: str, assets: Path | None, config: PreprocessConfig) -> ObjectData:
    from gmpp_data.objects import mesh_statistics

    asset = load_object(name, assets)
    points, normals = object_point_cloud(asset, count=config.object_points, seed=config.seed)
    return ObjectData(
        name,
        points,
        normals,
        knn_indices(points, config.knn),
        np.asarray(asset.mesh.vertices, np.float32),
        np.asarray(asset.mesh.faces, np.int32),
        mesh_statistics(asset),
        asset.sha256,
        str(asset.source or ""),
    )


@dataclass
class HandData:
    """What the file stores per hand, and the pieces a worker needs to pose it (no mesh files)."""

    name: str
    arrays: dict[str, np.ndarray]
    attributes: dict
    urdf_text: str


def hand_data(hand: Hand, config: PreprocessConfig) -> HandData:
    cloud = rest_pose_cloud(hand, count=config.gripper_points, seed=config.seed, rest_pose=config.rest_pose, mode=config.gripper_sampling)
    graph = morphology_graph(hand, rest_pose=config.rest_pose, max_nodes=config.max_nodes)
    rest_frames = hand.link_transforms(cloud.rest_q)[0]
    inverse = np.linalg.inv(rest_frames[cloud.link_index])  # (S_G, 4, 4)
    points_local = np.einsum("pij,pj->pi", inverse[:, :3, :3], cloud.points.astype(np.float64)) + inverse[:, :3, 3]
    vertices, faces, offsets = [], [], []
    for link in hand.link_names:
        mesh = hand.link_meshes[link]
        offsets.append((sum(len(v) for v in vertices), sum(len(f) for f in faces)))
        if mesh is not None:
            vertices.append(np.asarray(mesh.vertices, np.float32))
            faces.append(np.asarray(mesh.faces, np.int32))
    arrays = {
        "points": cloud.points,
        "normals": cloud.normals,
        "link_index": cloud.link_index.astype(np.int16),
        "knn": knn_indices(cloud.points, config.knn),
        "points_local": points_local.astype(np.float32),
        "rest_q": cloud.rest_q,
        "joint_limits": hand.joint_limits.reshape(-1, 2),
        "joint_names": np.array(hand.joint_names, dtype=object),
        "link_names": np.array(hand.link_names, dtype=object),
        "keypoint_names": np.array([k.name for k in hand.keypoints], dtype=object),
        "keypoint_link": hand.keypoint_link_index.astype(np.int16),
        "keypoint_local": np.array([k.xyz for k in hand.keypoints], np.float32),
        "keypoint_rest": hand.keypoint_positions(cloud.rest_q)[0].astype(np.float32),
        "keypoint_point_index": cloud.keypoint_index.astype(np.int16),
        "node_features": graph.node_features,
        "adjacency": graph.adjacency,
        "node_mask": graph.node_mask,
        "has_mesh": graph.has_mesh,
        "link_mesh_offsets": np.array(offsets, np.int64).reshape(-1, 2),
        "link_mesh_vertices": np.concatenate(vertices) if vertices else np.zeros((0, 3), np.float32),
        "link_mesh_faces": np.concatenate(faces) if faces else np.zeros((0, 3), np.int32),
    }
    attributes = {
        "dof": hand.dof,
        "feature_names": list(FEATURE_NAMES),
        "config": json.dumps(hand.config.to_dict(), sort_keys=True),
        "urdf": hand.urdf_text,
        "urdf_source": str(hand.urdf_path),
        "rest_pose": config.rest_pose,
        "reference": json.dumps(hand_record(hand), sort_keys=True),  # a hand given by URDF path: where to find it again
    }
    return HandData(hand.name, arrays, attributes, hand.urdf_text)
