"""A torch Dataset over a gmpp HDF5 file: lazy reads, safe with several DataLoader workers, padded morphology
with masks, optional rotation augmentation applied consistently to every geometric input.

Each DataLoader worker opens its own read-only handle on first use (h5py handles must not cross processes).
The per-object and per-hand arrays (a few MB) are read once per worker; each item then reads one grasp row.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from gmpp_data.dataset.inspect import _strings, open_dataset
from gmpp_data.errors import GmppError
from gmpp_data.morphology import FEATURE_NAMES

# morphology columns that are positions or directions in the hand frame (rotate with the gripper cloud);
# offsets are in parent-link frames, sizes are extents, limits are scalars: those are left alone
_HAND_FRAME_COLUMNS = [FEATURE_NAMES.index(f"{group}_{axis}") for group in ("centre", "origin") for axis in "xyz"]


def random_rotation(rng: np.random.Generator, sigma: float = 0.03, clip: float = 0.1) -> np.ndarray:
    """GeoMatch's perturbation: per-axis angles ~ N(0, sigma^2) clipped to +-clip (rad), R = Rz Ry Rx."""
    ax, ay, az = np.clip(rng.normal(0.0, sigma, 3), -clip, clip)
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


class GraspDataset(Dataset):
    """Grasps of a gmpp dataset, optionally restricted to a split.

    Args:
        path: the .h5 file.
        split: a stored split name ("objects", "holdout_<hand>") or None for every grasp.
        part: "train" or "test" side of the split (objects and hands of that side).
        hands / objects: further restrict to these names.
        augment: random small rotations (GeoMatch: sigma 0.03, clip 0.1 rad): one for the object cloud, its
            normals, the keypoints and the contact positions; another for the gripper cloud, its normals and the
            hand-frame morphology features (centres, origins); `augment_gripper=False` leaves the gripper alone.
        seed: seeds the augmentation (per item: seed + epoch-independent item index, so runs repeat).
        feature_set: morphology columns returned as `node_features` ("full", "joints", "links"); all 17 are
            always in `node_features_all`.

    Items are dicts of tensors (see `__getitem__`); `collate_grasps` batches them, padding q.
    """

    def __init__(
        self,
        path: Path,
        split: str | None = None,
        part: str = "train",
        hands=None,
        objects=None,
        augment: bool = False,
        augment_gripper: bool = True,
        seed: int = 0,
        feature_set: str = "full",
    ):
        from gmpp_data.morphology import FEATURE_SETS

        self.path = str(path)
        if part not in ("train", "test"):
            raise GmppError(f"part must be train or test, got {part!r}")
        if feature_set not in FEATURE_SETS:
            raise GmppError(f"unknown feature set '{feature_set}' (use {', '.join(FEATURE_SETS)})")
        self.augment, self.augment_gripper, self.seed = augment, augment_gripper, seed
        self.feature_columns = [FEATURE_NAMES.index(n) for n in FEATURE_SETS[feature_set]]
        with open_dataset(path) as file:
            self.object_names = _strings(file["object_names"])
            self.hand_names = _strings(file["hand_names"])
            keep_hands, keep_objects = set(self.hand_names), set(self.object_names)
            if split is not None:
                if split not in file.get("splits", {}):
                    raise GmppError(f"{path}: no split '{split}' (stored: {', '.join(file.get('splits', {}).keys())})")
                group = file[f"splits/{split}"]
                keep_hands &= set(_strings(group[f"{part}_hands"]))
                keep_objects &= set(_strings(group[f"{part}_objects"]))
            if hands is not None:
                keep_hands &= set(hands)
            if objects is not None:
                keep_objects &= set(objects)
            allowed = np.array([name in keep_objects for name in self.object_names])
            rows = []
            for hand_id, hand in enumerate(self.hand_names):
                if hand not in keep_hands:
                    continue
                object_index = file[f"grasps/{hand}/object_index"][...]
                selected = np.flatnonzero(allowed[object_index]) if len(object_index) else np.zeros(0, np.int64)
                rows.append(np.stack([np.full(len(selected), hand_id), selected], axis=1))
            self.index = np.concatenate(rows) if rows else np.zeros((0, 2), np.int64)
        self._file = None
        self._pid = None
        self._static: dict = {}

    def __len__(self) -> int:
        return len(self.index)

    def _handle(self):
        if self._file is None or self._pid != os.getpid():
            self._file = open_dataset(self.path)
            self._pid = os.getpid()
            self._static = {}
        return self._file

    def _object(self, name: str) -> dict:
        key = ("object", name)
        if key not in self._static:
            group = self._handle()[f"objects/{name}"]
            self._static[key] = {k: group[k][...] for k in ("points", "normals", "knn")}
        return self._static[key]

    def _hand(self, name: str) -> dict:
        key = ("hand", name)
        if key not in self._static:
            group = self._handle()[f"hands/{name}"]
            keys = ("points", "normals", "knn", "link_index", "keypoint_link", "keypoint_point_index", "node_features", "adjacency", "node_mask")
            self._static[key] = {k: group[k][...] for k in keys}
        return self._static[key]

    def __getitem__(self, item: int) -> dict:
        hand_id, row = (int(v) for v in self.index[item])
        hand_name = self.hand_names[hand_id]
        grasps = self._handle()[f"grasps/{hand_name}"]
        object_name = self.object_names[int(grasps["object_index"][row])]
        obj, hand = self._object(object_name), self._hand(hand_name)
        rotations = None
        if self.augment:
            rng = np.random.default_rng((self.seed, item))
            rotations = (random_rotation(rng), random_rotation(rng) if self.augment_gripper else None)
        sample = model_inputs(obj, hand, self.feature_columns, rotations)
        contact_index = grasps["contact_index"][row].astype(np.int64)  # (N, P)
        keypoints = grasps["keypoints"][row]
        if rotations is not None:
            keypoints = keypoints @ rotations[0].astype(np.float32).T
        top = contact_index[:, 0]
        sample.update(
            {
                "keypoints": torch.as_tensor(np.ascontiguousarray(keypoints, np.float32)),
                "contact_index": torch.as_tensor(contact_index),
                "contact_active": torch.as_tensor(grasps["contact_active"][row]),
                "top_contact": torch.as_tensor(top),
                "top_contact_points": sample["object_points"][torch.as_tensor(top)].clone(),
                "keypoint_distance": torch.as_tensor(grasps["keypoint_distance"][row]),
                "soft_contact": torch.as_tensor(grasps["soft_contact"][row].astype(np.float32) / 255.0),
                "q": torch.as_tensor(grasps["q"][row]),
                "hand": hand_name,
                "object": object_name,
                "row": row,
            }
        )
        return sample

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_file"], state["_pid"], state["_static"] = None, None, {}
        return state


def model_inputs(obj: dict, hand: dict, feature_columns: list[int], rotations: tuple | None = None) -> dict:
    """The grasp-independent model inputs of one (object, hand) pair, as tensors.

    Parameters
    ----------
    obj : {"points", "normals", "knn"} arrays of an object (as stored under objects/<name>)
    hand : {"points", "normals", "knn", "link_index", "keypoint_link", "keypoint_point_index", "node_features",
        "adjacency", "node_mask"} arrays of a hand (as stored under hands/<name>)
    feature_columns : morphology columns returned as `node_features`
    rotations : optional (object rotation, gripper rotation or None), (3, 3) each, for augmentation
    """
    object_points, object_normals = obj["points"], obj["normals"]
    gripper_points, gripper_normals = hand["points"], hand["normals"]
    features = np.array(hand["node_features"], dtype=np.float32, copy=True)
    if rotations is not None:
        rotate, rotate_g = (None if r is None else np.asarray(r, np.float32) for r in rotations)
        object_points, object_normals = object_points @ rotate.T, object_normals @ rotate.T
        if rotate_g is not None:
            gripper_points, gripper_normals = gripper_points @ rotate_g.T, gripper_normals @ rotate_g.T
            for start in range(0, len(_HAND_FRAME_COLUMNS), 3):
                columns = _HAND_FRAME_COLUMNS[start : start + 3]
                features[:, columns] = features[:, columns] @ rotate_g.T
            features[~np.asarray(hand["node_mask"], bool)] = 0.0
    return {
        "object_points": torch.as_tensor(np.ascontiguousarray(object_points, np.float32)),
        "object_normals": torch.as_tensor(np.ascontiguousarray(object_normals, np.float32)),
        "object_knn": torch.as_tensor(np.asarray(obj["knn"]).astype(np.int64)),
        "gripper_points": torch.as_tensor(np.ascontiguousarray(gripper_points, np.float32)),
        "gripper_normals": torch.as_tensor(np.ascontiguousarray(gripper_normals, np.float32)),
        "gripper_knn": torch.as_tensor(np.asarray(hand["knn"]).astype(np.int64)),
        "gripper_link_index": torch.as_tensor(np.asarray(hand["link_index"]).astype(np.int64)),
        "keypoint_point_index": torch.as_tensor(np.asarray(hand["keypoint_point_index"]).astype(np.int64)),
        "keypoint_node_index": torch.as_tensor(np.asarray(hand["keypoint_link"]).astype(np.int64)),
        "node_features": torch.as_tensor(features[:, feature_columns]),
        "node_features_all": torch.as_tensor(features),
        "adjacency": torch.as_tensor(np.asarray(hand["adjacency"]).astype(np.float32)),
        "node_mask": torch.as_tensor(np.asarray(hand["node_mask"]).astype(bool)),
    }


def collate_grasps(items: list[dict]) -> dict:
    """Stack fixed-shape tensors; pad q (hands differ in DoF) with zeros and return its lengths as `q_length`."""
    batch = {}
    for key in items[0]:
        values = [item[key] for item in items]
        if key == "q":
            length = torch.tensor([len(v) for v in values])
            padded = torch.zeros(len(values), int(length.max()), dtype=values[0].dtype)
            for i, v in enumerate(values):
                padded[i, : len(v)] = v
            batch["q"], batch["q_length"] = padded, length
        elif isinstance(values[0], torch.Tensor):
            batch[key] = torch.stack(values)
        else:
            batch[key] = list(values)
    return batch
