"""The per-grasp features (`schema.GRASP_FEATURES` after q and the indices), computed in fixed chunks of one
hand's grasps, the same way in this process or in a worker, with one torch thread: the values do not depend on
the worker count."""

from __future__ import annotations

import multiprocessing
from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial import cKDTree

from gmpp_data.contacts import contact_map, keypoint_contacts, penetration
from gmpp_data.dataset.config import PreprocessConfig
from gmpp_data.dataset.features import HandData
from gmpp_data.hands.kinematics import HandKinematics
from gmpp_data.parallel import worker_initializer


@dataclass
class ChunkTask:
    hand: str
    start: int
    q: np.ndarray  # (C, Q) float32
    object_index: np.ndarray  # (C,)


_WORKER: dict = {}


def _init_worker(hands: dict[str, dict], objects: list[tuple[np.ndarray, np.ndarray]], config: PreprocessConfig) -> None:
    """Per-process state: kinematic chains (from URDF text, no meshes), object clouds, k-d trees."""
    torch.set_num_threads(1)
    _WORKER["config"] = config
    _WORKER["hands"] = {name: dict(entry, kinematics=HandKinematics(entry["urdf_text"], entry["link_names"])) for name, entry in hands.items()}
    _WORKER["object_points"] = torch.as_tensor(np.stack([p for p, _ in objects]))
    _WORKER["object_normals"] = torch.as_tensor(np.stack([n for _, n in objects]))
    _WORKER["objects"] = objects
    _WORKER["trees"] = {}


def _compute_chunk(task: ChunkTask) -> tuple[ChunkTask, dict[str, np.ndarray]]:
    """Every per-grasp quantity for one chunk, batched (the only place grasps are computed)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # same arithmetic in the main process and in workers
    try:
        config, hand = _WORKER["config"], _WORKER["hands"][task.hand]
        with torch.no_grad():
            q = torch.as_tensor(task.q)
            keypoints = hand["kinematics"].transform_points(q, hand["keypoint_link"], hand["keypoint_local"])
            surface = hand["kinematics"].transform_points(q, hand["link_index"], hand["points_local"])
            index = torch.as_tensor(task.object_index.astype(np.int64))
            points, normals = _WORKER["object_points"][index], _WORKER["object_normals"][index]
            labels = keypoint_contacts(keypoints, points, patch=config.patch, threshold=config.contact_threshold)
            soft = contact_map(surface, points, normals)
        depth_max = np.zeros(len(task.q), np.float32)
        depth_mean = np.zeros(len(task.q), np.float32)
        for obj in np.unique(task.object_index):
            rows = np.flatnonzero(task.object_index == obj)
            object_points, object_normals = _WORKER["objects"][obj]
            tree = _WORKER["trees"].setdefault(int(obj), cKDTree(object_points.astype(np.float64)))
            deepest, mean = penetration(surface[rows].numpy(), object_points.astype(np.float64), object_normals.astype(np.float64), tree)
            depth_max[rows], depth_mean[rows] = deepest, mean
        result = {
            "keypoints": keypoints.numpy().astype(np.float32),
            "contact_index": labels.patch_index.numpy().astype(np.int16),
            "contact_active": labels.active.numpy(),
            "keypoint_distance": labels.distance.numpy().astype(np.float32),
            "soft_contact": np.clip(np.rint(soft.numpy() * 255.0), 0, 255).astype(np.uint8),
            "penetration_max": depth_max,
            "penetration_mean": depth_mean,
        }
        return task, result
    finally:
        torch.set_num_threads(threads)


def worker_hand(hand: HandData) -> dict:
    """What a worker needs of a hand to pose it: URDF text and the points' links and local coordinates."""
    a = hand.arrays
    return {
        "urdf_text": hand.urdf_text,
        "link_names": list(a["link_names"]),
        "keypoint_link": a["keypoint_link"].astype(np.int64),
        "keypoint_local": a["keypoint_local"],
        "link_index": a["link_index"].astype(np.int64),
        "points_local": a["points_local"],
    }


def run_chunks(tasks: list[ChunkTask], hands: dict, objects: list, config: PreprocessConfig, workers: int):
    """Computed chunks in task order, in this process or in `workers` spawned processes."""
    if workers <= 1 or len(tasks) <= 1:
        _init_worker(hands, objects, config)
        threads = torch.get_num_threads()
        try:
            for task in tasks:
                yield _compute_chunk(task)
        finally:
            torch.set_num_threads(threads)
        return
    context = multiprocessing.get_context("spawn")
    initializer, initargs = worker_initializer(_init_worker, (hands, objects, config))  # workers end with this process
    with context.Pool(workers, initializer=initializer, initargs=initargs) as pool:
        yield from pool.imap(_compute_chunk, tasks)
