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
    """One chunk of one hand's grasps, with what a worker needs that has not seen this hand or these objects: the
    pool starts before the data is read (its workers import torch meanwhile), so the data travels with the tasks.
    Only this chunk's objects come along; a worker keeps what it has built (kinematics, k-d trees) for later chunks."""

    hand: str
    start: int
    q: np.ndarray  # (C, Q) float32
    object_index: np.ndarray  # (C,) indices into the run's object list
    hand_entry: dict  # worker_hand(...)
    objects: dict[int, tuple[np.ndarray, np.ndarray]]  # this chunk's objects: index -> (points, normals)
    config: PreprocessConfig


def chunk_tasks(hand: HandData, q: np.ndarray, object_index: np.ndarray, first: int, clouds: list, config: PreprocessConfig) -> list[ChunkTask]:
    """Tasks of `config.chunk` rows for the grasps q[first:] of one hand; clouds[i] = (points, normals) of object i."""
    entry = worker_hand(hand)
    tasks = []
    for start in range(first, len(q), config.chunk):
        rows = slice(start, min(start + config.chunk, len(q)))
        objects = {int(i): clouds[i] for i in np.unique(object_index[rows])}
        tasks.append(ChunkTask(hand.name, start, q[rows], object_index[rows], entry, objects, config))
    return tasks


_WORKER: dict = {"kinematics": {}, "trees": {}}  # this process's cache, across chunks (and runs)


def _hand(task: ChunkTask) -> dict:
    """The task's hand with its kinematic chain (from URDF text, no meshes), the chain built once per process."""
    entry = task.hand_entry
    key = (entry["urdf_text"], tuple(entry["link_names"]))
    if key not in _WORKER["kinematics"]:
        _WORKER["kinematics"][key] = HandKinematics(entry["urdf_text"], entry["link_names"])
    return dict(entry, kinematics=_WORKER["kinematics"][key])


def _compute_chunk(task: ChunkTask) -> tuple[tuple[str, int, int], dict[str, np.ndarray]]:
    """Every per-grasp quantity for one chunk, batched (the only place grasps are computed), with the chunk's
    (hand, first row, rows): the task's hand and objects need not travel back."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # same arithmetic in the main process and in workers
    try:
        config, hand = task.config, _hand(task)
        used = sorted(task.objects)
        local = np.searchsorted(used, task.object_index)  # the chunk's object index -> row of its stacked objects
        with torch.no_grad():
            q = torch.as_tensor(task.q)
            keypoints = hand["kinematics"].transform_points(q, hand["keypoint_link"], hand["keypoint_local"])
            surface = hand["kinematics"].transform_points(q, hand["link_index"], hand["points_local"])
            index = torch.as_tensor(local.astype(np.int64))
            points = torch.as_tensor(np.stack([task.objects[i][0] for i in used]))[index]
            normals = torch.as_tensor(np.stack([task.objects[i][1] for i in used]))[index]
            labels = keypoint_contacts(keypoints, points, patch=config.patch, threshold=config.contact_threshold)
            soft = contact_map(surface, points, normals)
        depth_max = np.zeros(len(task.q), np.float32)
        depth_mean = np.zeros(len(task.q), np.float32)
        for obj in used:
            rows = np.flatnonzero(task.object_index == obj)
            object_points, object_normals = (a.astype(np.float64) for a in task.objects[obj])
            tree = _WORKER["trees"].get(obj)
            if tree is None or not np.array_equal(tree.data, object_points):  # a new run in this process: new objects
                tree = _WORKER["trees"][obj] = cKDTree(object_points)
            deepest, mean = penetration(surface[rows].numpy(), object_points, object_normals, tree)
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
        return (task.hand, task.start, len(task.q)), result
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


def start_pool(workers: int):
    """A pool of `workers` spawned processes, or None for one worker. Started before the inputs are read, so that
    its workers import torch while this process reads; they end with this process."""
    if workers <= 1:
        return None
    initializer, initargs = worker_initializer()
    return multiprocessing.get_context("spawn").Pool(workers, initializer=initializer, initargs=initargs)


def run_chunks(tasks: list[ChunkTask], pool=None):
    """Computed chunks in task order, in `pool` (start_pool) or in this process when there is none."""
    if pool is None or len(tasks) <= 1:
        yield from map(_compute_chunk, tasks)
        return
    yield from pool.imap(_compute_chunk, tasks)
