"""Synthetic batches with the dataset's keys and shapes (docs/data-format.md), for tests and benchmarks
(benchmarks/bench_train.py puts tests/ on sys.path) that should not need a dataset file: random clouds with scipy kNN graphs, random tree-shaped morphology graphs
padded to S_M, and GeoMatch labels (the patch of nearest object points around a random contact)."""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch
from scipy.spatial import cKDTree

from gmpp_models.defaults import GRIPPER_POINTS, OBJECT_POINTS


def _cloud(rng: np.random.Generator, count: int, scale: float) -> np.ndarray:
    """Points on a noisy sphere of radius `scale` (m)."""
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return (direction * scale * rng.uniform(0.9, 1.1, (count, 1))).astype(np.float32)


def _knn(points: np.ndarray, k: int) -> np.ndarray:
    """(S, k) each point's k nearest other points, nearest first."""
    return cKDTree(points).query(points, k + 1)[1][:, 1:]


def synthetic_batch(
    batch_size: int = 2,
    object_points: int = OBJECT_POINTS,
    gripper_points: int = GRIPPER_POINTS,
    knn: int = 8,
    num_keypoints: int = 6,
    node_counts: Sequence[int] | None = None,
    feature_dim: int = 9,
    max_nodes: int = 32,
    patch: int = 20,
    seed: int = 0,
) -> dict:
    """A batch like `collate_grasps` returns (the tensors models read, plus labels).

    Args:
        node_counts: real morphology nodes per sample (default cycles through 5, 13, 10: hands of different
            link counts in one batch).
        feature_dim: node feature width F (9 "full", 8 "joints", 9 "links").
    """
    rng = np.random.default_rng(seed)
    counts = list(node_counts) if node_counts is not None else [(5, 13, 10)[i % 3] for i in range(batch_size)]
    if len(counts) != batch_size or min(counts) < 1 or max(counts) > max_nodes:
        raise ValueError(f"node_counts must give 1..{max_nodes} nodes for each of the {batch_size} samples, got {counts}")
    keys = (
        "object_points",
        "object_normals",
        "object_knn",
        "gripper_points",
        "gripper_knn",
        "keypoint_point_index",
        "keypoint_node_index",
        "node_features",
        "adjacency",
        "node_mask",
        "contact_index",
        "contact_active",
        "top_contact",
        "top_contact_points",
    )
    out: dict[str, list] = {key: [] for key in keys}
    for count in counts:
        obj = _cloud(rng, object_points, 0.05)
        grip = _cloud(rng, gripper_points, 0.08)
        adjacency = np.zeros((max_nodes, max_nodes), np.float32)
        for node in range(count):
            adjacency[node, node] = 1.0
            if node:
                parent = int(rng.integers(0, node))
                adjacency[node, parent] = adjacency[parent, node] = 1.0
        features = np.zeros((max_nodes, feature_dim), np.float32)
        features[:count] = rng.normal(0.0, 0.05, (count, feature_dim))
        centres = obj[rng.choice(object_points, num_keypoints, replace=False)]
        contact_index = cKDTree(obj).query(centres, patch)[1].reshape(num_keypoints, patch)
        out["object_points"].append(obj)
        out["object_normals"].append(obj / np.linalg.norm(obj, axis=1, keepdims=True))  # the sphere's outward normals
        out["object_knn"].append(_knn(obj, knn))
        out["gripper_points"].append(grip)
        out["gripper_knn"].append(_knn(grip, knn))
        out["keypoint_point_index"].append(rng.choice(gripper_points, num_keypoints, replace=False))
        out["keypoint_node_index"].append(rng.integers(0, count, num_keypoints))
        out["node_features"].append(features)
        out["adjacency"].append(adjacency)
        out["node_mask"].append(np.arange(max_nodes) < count)
        out["contact_index"].append(contact_index)
        out["contact_active"].append(rng.random(num_keypoints) < 0.7)
        out["top_contact"].append(contact_index[:, 0])
        out["top_contact_points"].append(obj[contact_index[:, 0]])
    batch = {key: torch.as_tensor(np.stack(values)) for key, values in out.items()}
    for key in ("object_knn", "gripper_knn", "keypoint_point_index", "keypoint_node_index", "contact_index", "top_contact"):
        batch[key] = batch[key].long()
    return batch
