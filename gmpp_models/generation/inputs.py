"""The model's static inputs (object and rest-pose gripper clouds, kNN graphs, morphology graph): read from a
gmpp dataset file (`DatasetInputs`) or computed from the assets with the model's own preprocessing settings
(`AssetInputs`), so a model never sees a cloud sampled differently from its training data."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import numpy as np

from gmpp_data.errors import GmppError

STATIC_HAND_KEYS = ("points", "normals", "knn", "link_index", "keypoint_link", "keypoint_point_index", "node_features", "adjacency", "node_mask")
STATIC_OBJECT_KEYS = ("points", "normals", "knn")


class DatasetInputs:
    """Static model inputs (hands/<name>, objects/<name>) read from a gmpp dataset file."""

    def __init__(self, path: Path):
        from gmpp_data.dataset import dataset_info

        self.path = Path(path)
        info = dataset_info(self.path)
        self.config = dict(info["config"])
        self.hands, self.objects = sorted(info["hands"]), sorted(info["objects"])
        self._object_order = list(info["objects"])  # /object_names, which grasps' object_index points into

    def hand(self, name: str) -> dict:
        return self._read("hands", name, STATIC_HAND_KEYS, self.hands)

    def hand_reference(self, name: str) -> str:
        """What `load_hand` takes for a stored hand: the URDF path the dataset recorded for a hand given by path
        (checked against its sha256), else the name. A hand the dataset lacks has no cloud or graph to predict
        from: an error that names the dataset's hands."""
        from gmpp_data.dataset import open_dataset
        from gmpp_data.hands.catalog import hand_reference

        if name not in self.hands:
            raise GmppError(f"{self.path}: no hand '{name}' in the dataset (it has: {', '.join(self.hands)})")
        with open_dataset(self.path) as file:
            record = file[f"hands/{name}"].attrs.get("reference")
        return hand_reference(name, json.loads(record) if record else None, str(self.path))

    def object(self, name: str) -> dict:
        return self._read("objects", name, STATIC_OBJECT_KEYS, self.objects)

    def grasp_contacts(self, hand: str, object_name: str) -> tuple[np.ndarray, np.ndarray]:
        """(index (G, N), active (G, N)): the top contact and contact flag of each keypoint of every stored grasp
        of `hand` on `object_name` (G may be 0)."""
        from gmpp_data.dataset import open_dataset

        if hand not in self.hands:
            raise GmppError(f"{self.path}: no hand '{hand}' (stored: {', '.join(self.hands)})")
        with open_dataset(self.path) as file:
            group = file[f"grasps/{hand}"]
            known = object_name in self._object_order
            rows = np.flatnonzero(group["object_index"][...] == self._object_order.index(object_name)) if known else np.zeros(0, dtype=int)
            if not len(rows):
                keypoints = group["contact_index"].shape[1]
                return np.zeros((0, keypoints), dtype=np.int64), np.zeros((0, keypoints), dtype=bool)
            return group["contact_index"][rows, :, 0].astype(np.int64), group["contact_active"][rows].astype(bool)

    def _read(self, group: str, name: str, keys: tuple, known: list[str]) -> dict:
        from gmpp_data.dataset import open_dataset

        if name not in known:
            raise GmppError(f"{self.path}: no {group[:-1]} '{name}' (stored: {', '.join(known)})")
        with open_dataset(self.path) as file:
            return {key: file[f"{group}/{name}/{key}"][...] for key in keys}


class AssetInputs:
    """Static model inputs computed from the assets with given preprocessing settings (a model's own)."""

    def __init__(self, assets: Path | None, preprocess: dict):
        from gmpp_data.dataset import PreprocessConfig

        names = {f.name for f in fields(PreprocessConfig)}
        self.assets = None if assets is None else Path(assets)
        self.config = dict(preprocess)
        self._preprocess = PreprocessConfig(**{k: v for k, v in preprocess.items() if k in names})

    def hand(self, name: str) -> dict:
        from gmpp_data.dataset.features import hand_data
        from gmpp_data.hands import load_hand

        arrays = hand_data(load_hand(name, self.assets), self._preprocess).arrays
        return {key: arrays[key] for key in STATIC_HAND_KEYS}

    def hand_reference(self, name: str) -> str:
        return name  # a name or a URDF path, as given

    def object(self, name: str) -> dict:
        from gmpp_data.dataset.features import object_data

        data = object_data(name, self.assets, self._preprocess)
        return {"points": data.points, "normals": data.normals, "knn": data.knn}
