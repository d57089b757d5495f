"""`preprocess`: MultiDex-format grasps -> one HDF5 dataset (schema.py), streaming, resumable and atomic.

The work is split in fixed chunks of grasps (`PreprocessConfig.chunk` rows of one hand). Each chunk is computed
the same way whether it runs in this process or a worker, with one torch thread, so the datasets do not depend
on the worker count, and an interrupted run continues from the last written chunk to a file identical to an
uninterrupted one. Everything is written to `<out>.partial` first; only a complete file is renamed to `<out>`.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Iterable

import h5py
import numpy as np
import torch
from scipy.spatial import cKDTree

import gmpp_data
from gmpp_data.contacts import CONTACT_THRESHOLD, PATCH_SIZE, contact_map, keypoint_contacts, penetration
from gmpp_data.dataset.schema import FORMAT_NAME, SCHEMA_VERSION
from gmpp_data.dataset.splits import build_splits
from gmpp_data.errors import AssetError, GmppError
from gmpp_data.hands import Hand, load_hand, rest_pose_cloud
from gmpp_data.hands.catalog import find_hand, hand_record, hand_reference
from gmpp_data.hands.kinematics import HandKinematics
from gmpp_data.morphology import FEATURE_NAMES, S_M, morphology_graph
from gmpp_data.multidex import load_pt, read_multidex
from gmpp_data.objects import list_objects, load_object, object_point_cloud
from gmpp_data.outputs import prepare_output
from gmpp_data.parallel import worker_initializer
from gmpp_data.paths import sha256_file

STRING = h5py.string_dtype()


@dataclass(frozen=True)
class PreprocessConfig:
    """Everything that decides the dataset's contents (stored in the file; a resume must match it).

    Args:
        object_points: S_O, points per object cloud.
        gripper_points: S_G, points per rest-pose gripper cloud.
        knn: neighbours per point in the stored kNN graphs.
        patch: object points per keypoint label (GeoMatch: 20).
        contact_threshold: a keypoint is active within this distance of the object cloud (m; GeoMatch: 0.04).
        rest_pose: "mid" (paper) or "quarter" (GeoMatch code).
        gripper_sampling: "fps" (exactly S_G points over all links) or "per_link" (GeoMatch parity).
        max_nodes: S_M, morphology graph padding.
        seed: seeds every sample.
        chunk: grasps per unit of work (also the HDF5 chunk length).
        compression: HDF5 filter for grasp datasets ("gzip", "lzf" or "none").
        store_meshes: keep object and link meshes in the file (viewing without the sources).
    """

    object_points: int = 2048
    gripper_points: int = 1000
    knn: int = 8
    patch: int = PATCH_SIZE
    contact_threshold: float = CONTACT_THRESHOLD
    rest_pose: str = "mid"
    gripper_sampling: str = "fps"
    max_nodes: int = S_M
    seed: int = 0
    chunk: int = 256
    compression: str = "gzip"
    store_meshes: bool = True

    def __post_init__(self):
        for name in ("object_points", "gripper_points", "knn", "patch", "max_nodes", "chunk"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise GmppError(f"preprocess config: {name} must be a positive integer, got {getattr(self, name)!r}")
        if self.object_points > 32767 or self.gripper_points > 32767:
            raise GmppError("preprocess config: at most 32767 points per cloud (indices are stored as int16)")
        if self.patch > self.object_points or self.knn >= min(self.object_points, self.gripper_points):
            raise GmppError("preprocess config: patch and knn must be smaller than the clouds")
        if not 0 < self.contact_threshold < 1:
            raise GmppError(f"preprocess config: contact_threshold {self.contact_threshold} m is not in (0, 1)")
        if self.rest_pose not in ("mid", "quarter"):
            raise GmppError(f"preprocess config: rest_pose must be mid or quarter, got {self.rest_pose!r}")
        if self.gripper_sampling not in ("fps", "per_link"):
            raise GmppError(f"preprocess config: gripper_sampling must be fps or per_link, got {self.gripper_sampling!r}")
        if self.compression not in ("gzip", "lzf", "none"):
            raise GmppError(f"preprocess config: compression must be gzip, lzf or none, got {self.compression!r}")

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)


# ---------------------------------------------------------------------------------------------- inputs
def find_grasp_files(multidex: Path, hands: Iterable[str] | None = None) -> list[Path]:
    """MultiDex grasp files: `<dir>/<hand>/<hand>.pt` for every hand folder (or the given ones), or one .pt."""
    multidex = Path(multidex)
    if multidex.is_file():
        return [multidex]
    if not multidex.is_dir():
        raise GmppError(f"{multidex}: MultiDex folder or .pt file not found")
    wanted = set(hands) if hands else None
    files = sorted(p for p in multidex.glob("*/*.pt") if p.stem == p.parent.name and (wanted is None or p.stem in wanted))
    if not files:
        raise GmppError(f"{multidex}: no MultiDex files (<hand>/<hand>.pt){' for ' + ', '.join(sorted(wanted)) if wanted else ''}")
    return files


@dataclass
class HandGrasps:
    """One hand's selected grasps, in source order."""

    hand: Hand
    q: np.ndarray  # (G, Q) float32
    object_names: list[str]
    source_index: np.ndarray  # (G,) int32
    source: Path


def read_grasps(files: list[Path], assets: Path | None, hands: Iterable[str] | None, objects: Iterable[str] | None, skip_unknown_objects: bool) -> tuple[list[HandGrasps], dict]:
    """Load, validate and filter every grasp record; returns per-hand grasps and a report of what was skipped."""
    wanted_hands = set(hands) if hands else None
    wanted_objects = set(objects) if objects else None
    known_objects = set(list_objects(assets))
    if wanted_objects and wanted_objects - known_objects:
        raise AssetError(f"unknown object(s) {', '.join(sorted(wanted_objects - known_objects))} (see gmpp assets list)")
    by_hand: dict[str, HandGrasps] = {}
    report = {"skipped_unknown_objects": {}, "records_read": 0}
    for path in files:
        data = load_pt(path)
        metadata = data.get("metadata", []) if isinstance(data, dict) else []
        names = {r[-1] for r in metadata if isinstance(r, (tuple, list)) and r and isinstance(r[-1], str)}
        kept = sorted(names if wanted_hands is None else names & wanted_hands)
        info = data.get("info", {}) if isinstance(data, dict) and isinstance(data.get("info"), dict) else {}
        references = {name: hand_reference(name, info.get(name) if isinstance(info.get(name), dict) else None, str(path)) for name in kept}
        q_dims = {}
        for name in kept:
            try:
                find_hand(references[name], assets)
            except AssetError:
                continue  # not a hand gmpp can find: reported per record by read_multidex as an unknown hand
            q_dims[name] = load_hand(references[name], assets).q_dim  # a hand that is found but broken says why
        grasps = read_multidex(path, q_dims=q_dims, objects=None if skip_unknown_objects else known_objects, hands=kept, data=data)
        report["records_read"] += len(grasps)
        for index, q, object_name, hand_name in zip(grasps.record_index, grasps.q, grasps.object_names, grasps.hand_names):
            if object_name not in known_objects:
                report["skipped_unknown_objects"][object_name] = report["skipped_unknown_objects"].get(object_name, 0) + 1
                continue
            if wanted_objects is not None and object_name not in wanted_objects:
                continue
            entry = by_hand.get(hand_name)
            if entry is None:
                entry = by_hand[hand_name] = HandGrasps(load_hand(references[hand_name], assets), [], [], [], path)
            entry.q.append(q)
            entry.object_names.append(object_name)
            entry.source_index.append(index)
    if not by_hand:
        raise GmppError("no grasps left after filtering by hand and object")
    out = []
    for name in sorted(by_hand):
        entry = by_hand[name]
        out.append(HandGrasps(entry.hand, np.asarray(entry.q, dtype=np.float32), entry.object_names, np.asarray(entry.source_index, dtype=np.int32), entry.source))
    return out, report


# ---------------------------------------------------------------------------------------------- static data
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
        name, points, normals, knn_indices(points, config.knn), np.asarray(asset.mesh.vertices, np.float32),
        np.asarray(asset.mesh.faces, np.int32), mesh_statistics(asset), asset.sha256, str(asset.source or ""),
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
        "points": cloud.points, "normals": cloud.normals, "link_index": cloud.link_index.astype(np.int16),
        "knn": knn_indices(cloud.points, config.knn), "points_local": points_local.astype(np.float32),
        "rest_q": cloud.rest_q, "joint_limits": hand.joint_limits.reshape(-1, 2),
        "joint_names": np.array(hand.joint_names, dtype=object), "link_names": np.array(hand.link_names, dtype=object),
        "keypoint_names": np.array([k.name for k in hand.keypoints], dtype=object),
        "keypoint_link": hand.keypoint_link_index.astype(np.int16),
        "keypoint_local": np.array([k.xyz for k in hand.keypoints], np.float32),
        "keypoint_rest": hand.keypoint_positions(cloud.rest_q)[0].astype(np.float32),
        "keypoint_point_index": cloud.keypoint_index.astype(np.int16),
        "node_features": graph.node_features, "adjacency": graph.adjacency, "node_mask": graph.node_mask, "has_mesh": graph.has_mesh,
        "link_mesh_offsets": np.array(offsets, np.int64).reshape(-1, 2),
        "link_mesh_vertices": np.concatenate(vertices) if vertices else np.zeros((0, 3), np.float32),
        "link_mesh_faces": np.concatenate(faces) if faces else np.zeros((0, 3), np.int32),
    }
    attributes = {
        "dof": hand.dof, "feature_names": list(FEATURE_NAMES), "config": json.dumps(hand.config.to_dict(), sort_keys=True),
        "urdf": hand.urdf_text, "urdf_source": str(hand.urdf_path), "rest_pose": config.rest_pose,
        "reference": json.dumps(hand_record(hand), sort_keys=True),  # a hand given by URDF path: where to find it again
    }
    return HandData(hand.name, arrays, attributes, hand.urdf_text)


# ---------------------------------------------------------------------------------------------- per-chunk work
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
    _WORKER["hands"] = {
        name: dict(entry, kinematics=HandKinematics(entry["urdf_text"], entry["link_names"])) for name, entry in hands.items()
    }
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


# ---------------------------------------------------------------------------------------------- writing
def _write_strings(group: h5py.Group, name: str, values) -> None:
    group.create_dataset(name, data=np.array(list(values), dtype=object), dtype=STRING)


def _write_static(file: h5py.File, objects: list[ObjectData], hands: list[HandData], grasps: list[HandGrasps], config: PreprocessConfig) -> None:
    file.attrs["config"] = config.to_json()
    _write_strings(file, "object_names", [o.name for o in objects])
    _write_strings(file, "hand_names", [h.name for h in hands])
    for obj in objects:
        group = file.create_group(f"objects/{obj.name}")
        group.create_dataset("points", data=obj.points)
        group.create_dataset("normals", data=obj.normals)
        group.create_dataset("knn", data=obj.knn)
        if config.store_meshes:
            group.create_dataset("mesh_vertices", data=obj.vertices, compression="gzip")
            group.create_dataset("mesh_faces", data=obj.faces, compression="gzip")
        for key, value in obj.statistics.items():
            group.attrs[key] = value if not isinstance(value, (list, tuple)) else np.asarray(value)
        group.attrs["sha256"], group.attrs["source"] = obj.sha256, obj.source
    for hand in hands:
        group = file.create_group(f"hands/{hand.name}")
        for key, value in hand.arrays.items():
            if key.startswith("link_mesh") and not config.store_meshes:
                continue
            if value.dtype == object:
                _write_strings(group, key, value)
            else:
                group.create_dataset(key, data=value, compression="gzip" if key.startswith("link_mesh") else None)
        for key, value in hand.attributes.items():
            group.attrs[key] = value
    filters = {} if config.compression == "none" else {"compression": config.compression}
    for entry, hand in zip(grasps, hands):
        group = file.create_group(f"grasps/{hand.name}")
        count, chunk = len(entry.q), max(1, min(config.chunk, len(entry.q)))
        n, q_dim = len(hand.arrays["keypoint_names"]), entry.q.shape[1]
        shapes = {
            "q": ((count, q_dim), np.float32), "object_index": ((count,), np.int16), "source_index": ((count,), np.int32),
            "keypoints": ((count, n, 3), np.float32), "contact_index": ((count, n, config.patch), np.int16),
            "contact_active": ((count, n), bool), "keypoint_distance": ((count, n), np.float32),
            "soft_contact": ((count, config.object_points), np.uint8), "penetration_max": ((count,), np.float32),
            "penetration_mean": ((count,), np.float32),
        }
        for key, (shape, dtype) in shapes.items():
            group.create_dataset(key, shape=shape, dtype=dtype, chunks=(chunk,) + shape[1:], **filters)
        object_rows = {name: i for i, name in enumerate(o.name for o in objects)}
        group["q"][...] = entry.q
        group["object_index"][...] = np.array([object_rows[o] for o in entry.object_names], np.int16)
        group["source_index"][...] = entry.source_index
        group.attrs["rows_done"] = 0
        group.attrs["source"] = str(entry.source)


def preprocess(
    multidex: Path,
    out: Path,
    assets: Path | None = None,
    hands: Iterable[str] | None = None,
    objects: Iterable[str] | None = None,
    config: PreprocessConfig = PreprocessConfig(),
    workers: int = 1,
    overwrite: bool = False,
    skip_unknown_objects: bool = False,
    on_start: Callable[[int, int], None] | None = None,
    on_chunk: Callable[[int], None] | None = None,
) -> dict:
    """Build the dataset file `out` from MultiDex grasps. Returns a summary.

    `on_start(total, done)` is called once the work is known (`done` > 0 when resuming) and `on_chunk(rows)`
    after each written chunk (progress bars). Interrupting (KeyboardInterrupt) leaves `<out>.partial`, which
    the next call with the same inputs and config continues.
    """
    out = Path(out)
    with prepare_output(out, overwrite=overwrite):  # checked and locked: the .partial beside it is ours alone
        return _preprocess(multidex, out, assets, hands, objects, config, workers, skip_unknown_objects, on_start, on_chunk)


def _preprocess(multidex, out, assets, hands, objects, config, workers, skip_unknown_objects, on_start, on_chunk) -> dict:
    files = find_grasp_files(multidex, hands)
    grasps, report = read_grasps(files, assets, hands, objects, skip_unknown_objects)
    object_names = sorted({name for entry in grasps for name in entry.object_names})
    fingerprint = _fingerprint(files, grasps, object_names, config)
    partial = out.with_name(out.name + ".partial")
    file = _open_partial(partial, fingerprint)
    try:
        objects_data = _load_objects(object_names, assets, config, workers) if "object_names" not in file else None
        hands_data = [hand_data(entry.hand, config) for entry in grasps]
        if objects_data is not None:
            _write_static(file, objects_data, hands_data, grasps, config)
            file.attrs["provenance"] = json.dumps(_provenance(files, grasps, objects_data, report), sort_keys=True)
            file.flush()
        object_clouds = [(file[f"objects/{n}/points"][...], file[f"objects/{n}/normals"][...]) for n in object_names]
        tasks, done = [], 0
        for entry, hand in zip(grasps, hands_data):
            group = file[f"grasps/{hand.name}"]
            rows_done = int(group.attrs["rows_done"])
            done += rows_done
            object_index = group["object_index"][...]
            for start in range(rows_done, len(entry.q), config.chunk):
                stop = min(start + config.chunk, len(entry.q))
                tasks.append(ChunkTask(hand.name, start, entry.q[start:stop], object_index[start:stop]))
        total = sum(len(entry.q) for entry in grasps)
        if on_start:
            on_start(total, done)
        worker_hands = {h.name: _worker_hand(h) for h in hands_data}
        for task, result in _run(tasks, worker_hands, object_clouds, config, workers):
            group = file[f"grasps/{task.hand}"]
            stop = task.start + len(task.q)
            for key, value in result.items():
                group[key][task.start:stop] = value
            group.attrs["rows_done"] = stop
            file.flush()
            if on_chunk:
                on_chunk(len(task.q))
        if "splits" not in file:
            for name, split in build_splits(object_names, [h.name for h in hands_data], config.seed).items():
                group = file.create_group(f"splits/{name}")
                for key in ("train_objects", "test_objects", "train_hands", "test_hands"):
                    _write_strings(group, key, split[key])
                group.attrs["kind"], group.attrs["rule"] = split["kind"], split["rule"]
        file.attrs["complete"] = True
    finally:
        file.close()
    os.replace(partial, out)
    return {"out": str(out), "hands": {e.hand.name: len(e.q) for e in grasps}, "objects": len(object_names), "grasps": total, "resumed_rows": done, **report}


def _worker_hand(hand: HandData) -> dict:
    a = hand.arrays
    return {
        "urdf_text": hand.urdf_text, "link_names": list(a["link_names"]), "keypoint_link": a["keypoint_link"].astype(np.int64),
        "keypoint_local": a["keypoint_local"], "link_index": a["link_index"].astype(np.int64), "points_local": a["points_local"],
    }


def _run(tasks: list[ChunkTask], hands: dict, objects: list, config: PreprocessConfig, workers: int):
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


def _load_objects(names: list[str], assets: Path | None, config: PreprocessConfig, workers: int) -> list[ObjectData]:
    if workers <= 1 or len(names) <= 1:
        return [object_data(name, assets, config) for name in names]
    context = multiprocessing.get_context("spawn")
    initializer, initargs = worker_initializer()
    with context.Pool(workers, initializer=initializer, initargs=initargs) as pool:
        return pool.starmap(object_data, [(name, assets, config) for name in names])


def _fingerprint(files: list[Path], grasps: list[HandGrasps], object_names: list[str], config: PreprocessConfig) -> str:
    """What a resumable partial file must match: inputs, selection and config."""
    digest = hashlib.sha256()
    digest.update(config.to_json().encode())
    for path in files:
        digest.update(sha256_file(path).encode())
    for entry in grasps:
        digest.update(entry.hand.name.encode())
        digest.update(entry.hand.urdf_text.encode())
        digest.update(json.dumps(entry.hand.config.to_dict(), sort_keys=True).encode())
        digest.update(entry.source_index.tobytes())
    digest.update("\n".join(object_names).encode())
    digest.update(gmpp_data.__version__.encode())
    return digest.hexdigest()


def _open_partial(partial: Path, fingerprint: str) -> h5py.File:
    """Reopen a matching partial file to resume, or start a new one. The caller holds the output's lock
    (gmpp_data.outputs), so no live process writes `partial`: one that cannot be opened was left by a killed run."""
    if partial.exists():
        try:
            file = h5py.File(partial, "r+")
            if file.attrs.get("fingerprint") == fingerprint and "object_names" in file:
                return file
            file.close()
        except OSError:
            pass  # unreadable (a killed run's, never a live one's: we hold the lock): start again
        partial.unlink()
    file = h5py.File(partial, "w")
    file.attrs["format"] = FORMAT_NAME
    file.attrs["schema_version"] = SCHEMA_VERSION
    file.attrs["complete"] = False
    file.attrs["gmpp_version"] = gmpp_data.__version__
    file.attrs["fingerprint"] = fingerprint
    return file


def _provenance(files: list[Path], grasps: list[HandGrasps], objects: list[ObjectData], report: dict) -> dict:
    meshes = {}
    for entry in grasps:
        for link in entry.hand.robot.links:
            for visual in link.visuals:
                if visual.geometry is not None and visual.geometry.mesh is not None:
                    path = visual.geometry.mesh.filename
                    meshes.setdefault(path, sha256_file(Path(path)))
    return {
        "grasp_files": {str(p): sha256_file(p) for p in files},
        "hands": {
            e.hand.name: {"urdf": str(e.hand.urdf_path), "urdf_sha256": sha256_file(e.hand.urdf_path), "config_source": e.hand.config.source}
            for e in grasps
        },
        "hand_meshes": meshes,
        "objects": {o.name: {"source": o.source, "sha256": o.sha256} for o in objects},
        "records_read": report["records_read"],
        "skipped_unknown_objects": report["skipped_unknown_objects"],
        "torch": torch.__version__, "numpy": np.__version__, "h5py": h5py.__version__,
    }
