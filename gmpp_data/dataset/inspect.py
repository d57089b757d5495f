"""Reading a dataset file safely, summarising it (`gmpp info`) and checking it (`gmpp validate`)."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from gmpp_data.dataset.schema import FORMAT_NAME, GRASP_FEATURES, HAND_FEATURES, OBJECT_FEATURES, ROOT_DATASETS, SCHEMA_VERSION, SPLIT_FEATURES
from gmpp_data.errors import GmppError, first_line

OPTIONAL = {"mesh_vertices", "mesh_faces", "link_mesh_offsets", "link_mesh_vertices", "link_mesh_faces"}


def open_dataset(path: Path) -> h5py.File:
    """Open a gmpp dataset read-only; a missing, corrupt, foreign, newer or unfinished file is a GmppError."""
    path = Path(path)
    if not path.is_file():
        raise GmppError(f"{path}: dataset file not found")
    try:
        file = h5py.File(path, "r")
    except OSError as error:
        raise GmppError(f"{path}: not a readable HDF5 file, corrupt or truncated ({first_line(error, 120)})") from None
    try:
        if file.attrs.get("format") != FORMAT_NAME:
            raise GmppError(f"{path}: an HDF5 file, but not a gmpp dataset (no format='{FORMAT_NAME}' attribute)")
        version = int(file.attrs.get("schema_version", -1))
        if version != SCHEMA_VERSION:
            raise GmppError(f"{path}: schema version {version}, this gmpp reads version {SCHEMA_VERSION}")
        if not bool(file.attrs.get("complete", False)):
            raise GmppError(f"{path}: incomplete dataset (preprocessing did not finish)")
    except GmppError:
        file.close()
        raise
    return file


def damaged(path: Path, error: Exception) -> GmppError:
    """The one-line error every reader gives for data HDF5 cannot read back (a damaged chunk, a missing key)."""
    return GmppError(f"{path}: damaged dataset ({first_line(error)}); check it with `gmpp validate`")


def unreadable_datasets(file: h5py.File) -> list[str]:
    """Read every chunk of every dataset once (a chunk at a time, so memory stays flat) and name the ones that
    fail: a damaged gzip chunk only shows when it is decompressed, so a check that skips a dataset misses it."""
    problems = []

    def read(name, node):
        if not isinstance(node, h5py.Dataset):
            return
        try:
            if node.chunks is None:
                node[...]
            else:
                for selection in node.iter_chunks():
                    node[selection]
        except (OSError, ValueError, KeyError) as error:
            problems.append(f"/{name}: unreadable ({first_line(error, 120)})")

    file.visititems(read)
    return problems


def check_readable(path: Path) -> None:
    """Raise the one-line `damaged` error unless every dataset of the file reads back (train calls it before it
    writes anything)."""
    with open_dataset(path) as file:
        problems = unreadable_datasets(file)
    if problems:
        raise damaged(path, ValueError(problems[0] + (f"; {len(problems) - 1} more" if len(problems) > 1 else "")))


def _modified(path: Path) -> str:
    """The file's modification time (UTC, ISO 8601): the file itself holds no clock time, so that the same
    inputs give the same bytes."""
    import datetime

    stamp = Path(path).stat().st_mtime
    return datetime.datetime.fromtimestamp(stamp, datetime.timezone.utc).isoformat(timespec="seconds")


def _strings(dataset) -> list[str]:
    return [v.decode() if isinstance(v, bytes) else str(v) for v in dataset[...]]


def dataset_info(path: Path) -> dict:
    """Hands, objects, grasps per hand, splits, schema and provenance of a dataset, as plain data."""
    with open_dataset(path) as file:
        hands = _strings(file["hand_names"])
        objects = _strings(file["object_names"])
        per_hand = {}
        for hand in hands:
            group = file[f"grasps/{hand}"]
            object_index = group["object_index"][...]
            per_hand[hand] = {
                "grasps": int(len(object_index)),
                "dof": int(file[f"hands/{hand}"].attrs["dof"]),
                "objects": int(len(np.unique(object_index))),
                "active_keypoints_mean": float(group["contact_active"][...].mean()) if len(object_index) else 0.0,
                "penetration_max_median_mm": float(np.median(group["penetration_max"][...]) * 1000) if len(object_index) else 0.0,
            }
        splits = {}
        for name, group in file.get("splits", {}).items():
            splits[name] = {key: _strings(group[key]) for key in ("train_objects", "test_objects", "train_hands", "test_hands")}
            splits[name]["rule"] = str(group.attrs.get("rule", ""))
        config = json.loads(file.attrs["config"]) if "config" in file.attrs else {}
        return {
            "path": str(path),
            "schema_version": int(file.attrs["schema_version"]),
            "gmpp_version": str(file.attrs.get("gmpp_version", "")),
            "modified": _modified(path),
            "size_mb": Path(path).stat().st_size / 1e6,
            "hands": per_hand,
            "objects": objects,
            "grasps": sum(h["grasps"] for h in per_hand.values()),
            "splits": splits,
            "config": config,
            "provenance": json.loads(file.attrs.get("provenance", "{}")),
        }


def validate_dataset(path: Path) -> list[str]:
    """Schema and sanity checks; returns the problems found (empty: valid). Unreadable files raise GmppError."""
    problems: list[str] = []
    with open_dataset(path) as file:
        problems = unreadable_datasets(file)
        if problems:  # the checks below would read the same data
            return problems
        config = json.loads(file.attrs.get("config", "{}")) if "config" in file.attrs else {}
        for feature in ROOT_DATASETS:
            if feature.path not in file:
                problems.append(f"missing /{feature.path}")
        if problems:
            return problems
        objects, hands = _strings(file["object_names"]), _strings(file["hand_names"])
        s_o = config.get("object_points")
        for name in objects:
            problems += _check_group(file, OBJECT_FEATURES, {"object": name})
            if f"objects/{name}/points" in file:
                points = file[f"objects/{name}/points"]
                s_o = s_o or points.shape[0]
                if points.shape != (s_o, 3):
                    problems.append(f"objects/{name}/points: shape {points.shape}, expected ({s_o}, 3)")
                problems += _finite(file, f"objects/{name}/points") + _finite(file, f"objects/{name}/normals")
                problems += _index_range(file, f"objects/{name}/knn", points.shape[0])
                normals = file[f"objects/{name}/normals"][...]
                if normals.size and np.abs(np.linalg.norm(normals, axis=1) - 1).max() > 1e-3:
                    problems.append(f"objects/{name}/normals: not unit length")
        for hand in hands:
            problems += _check_group(file, HAND_FEATURES, {"hand": hand}) + _check_group(file, GRASP_FEATURES, {"hand": hand})
            if problems:
                continue
            h, g = file[f"hands/{hand}"], file[f"grasps/{hand}"]
            dof, links = int(h.attrs["dof"]), len(h["link_names"])
            count = g["q"].shape[0]
            if g["q"].shape != (count, 9 + dof):
                problems.append(f"grasps/{hand}/q: shape {g['q'].shape}, expected ({count}, {9 + dof})")
            for key in GRASP_FEATURES:
                name = key.path.rsplit("/", 1)[1]
                if g[name].shape[0] != count:
                    problems.append(f"grasps/{hand}/{name}: {g[name].shape[0]} rows, q has {count}")
            if int(g.attrs.get("rows_done", -1)) != count:
                problems.append(f"grasps/{hand}: {g.attrs.get('rows_done')} of {count} rows computed")
            problems += _index_range(file, f"grasps/{hand}/object_index", len(objects))
            problems += _index_range(file, f"grasps/{hand}/contact_index", s_o or 1)
            problems += _index_range(file, f"hands/{hand}/link_index", links)
            problems += _index_range(file, f"hands/{hand}/keypoint_link", links)
            problems += _index_range(file, f"hands/{hand}/keypoint_point_index", h["points"].shape[0])
            problems += _index_range(file, f"hands/{hand}/knn", h["points"].shape[0])
            for name in ("q", "keypoints", "keypoint_distance", "penetration_max"):
                problems += _finite(file, f"grasps/{hand}/{name}")
            mask = h["node_mask"][...]
            if mask.sum() != links or not mask[:links].all():
                problems.append(f"hands/{hand}/node_mask: {int(mask.sum())} real nodes, {links} links")
            adjacency = h["adjacency"][...]
            if not np.array_equal(adjacency, adjacency.T) or adjacency[~mask].any():
                problems.append(f"hands/{hand}/adjacency: not symmetric, or padded nodes have edges")
            if np.any(h["node_features"][...][~mask]):
                problems.append(f"hands/{hand}/node_features: padded rows are not zero")
            if count and (g["penetration_max"][...] < 0).any():
                problems.append(f"grasps/{hand}/penetration_max: negative depths")
        known = set(objects)
        for name, group in file.get("splits", {}).items():
            problems += _check_group(file, SPLIT_FEATURES, {"split": name})
            if not problems:
                unknown = (set(_strings(group["train_objects"])) | set(_strings(group["test_objects"]))) - known
                if unknown:
                    problems.append(f"splits/{name}: unknown objects {sorted(unknown)[:3]}")
                if set(_strings(group["train_objects"])) & set(_strings(group["test_objects"])):
                    problems.append(f"splits/{name}: train and test objects overlap")
                if (set(_strings(group["train_hands"])) | set(_strings(group["test_hands"]))) - set(hands):
                    problems.append(f"splits/{name}: unknown hands")
        if "splits" not in file:
            problems.append("missing /splits")
    return problems


def _check_group(file: h5py.File, features, names: dict) -> list[str]:
    out = []
    for feature in features:
        key = feature.path.format(**names)
        leaf = key.rsplit("/", 1)[1]
        if key not in file:
            if leaf not in OPTIONAL:
                out.append(f"missing /{key}")
            continue
        dataset = file[key]
        expected = "object" if feature.dtype == "str" else feature.dtype
        actual = "object" if h5py.check_string_dtype(dataset.dtype) else str(dataset.dtype)
        if actual != expected:
            out.append(f"/{key}: dtype {actual}, expected {feature.dtype}")
        if len(dataset.shape) != len(feature.shape):
            out.append(f"/{key}: {len(dataset.shape)} dimensions, expected {len(feature.shape)} {feature.shape}")
    return out


def _finite(file: h5py.File, key: str) -> list[str]:
    values = file[key][...]
    return [] if np.all(np.isfinite(values)) else [f"/{key}: NaN or infinite values"]


def _index_range(file: h5py.File, key: str, size: int) -> list[str]:
    values = file[key][...]
    if values.size and (values.min() < 0 or values.max() >= size):
        return [f"/{key}: indices outside [0, {size})"]
    return []
