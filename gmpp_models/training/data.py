"""Training data: the split's train part, a seeded validation carve from it, per-epoch batches per process,
and the `data` record every checkpoint stores (what it was trained on).

Validation never touches the split's test objects or held-out hands (A17): it is carved from the training
part only, either as a seeded share of the training grasps (`grasps`) or of the training objects
(`objects`). The carve depends only on the dataset, the split and the seed.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import ConcatDataset, Dataset, Subset

from gmpp_data.dataset import GraspDataset, dataset_info
from gmpp_data.dataset.inspect import check_readable
from gmpp_data.errors import GmppError
from gmpp_models.pretrained import preprocess_differences


@dataclass
class TrainingData:
    """train / validation datasets (validation may be None) and the record of what they are."""

    train: Dataset
    validation: Dataset | None
    spec: dict
    info: dict

    def set_epoch(self, epoch: int, seed: int) -> None:
        """Redraw the augmentation for this epoch (items are seeded by (seed * 1000003 + epoch, index))."""
        parts = self.train.datasets if isinstance(self.train, ConcatDataset) else [self.train]
        for part in parts:
            dataset = part.dataset if isinstance(part, Subset) else part
            dataset.seed = seed * 1_000_003 + epoch


def _carve(count: int, fraction: float) -> int:
    """How many of `count` items validation takes: round(fraction * count), at least 1, leaving at least 1."""
    return 0 if fraction <= 0 or count < 2 else min(count - 1, max(1, round(fraction * count)))


def prepare_data(
    path: str, split: str, feature_set: str, val_fraction: float, val_by: str, seed: int, augment: bool, extra_data: str | None = None
) -> TrainingData:
    """Open the split's training part and carve the validation set (deterministic for a seed). A damaged file is
    refused here, before the run folder exists. `extra_data`: a second dataset whose every grasp joins the
    training part (morphology augmentation, e.g. the embedded procedural hands); it must be preprocessed with
    the same settings, and must not hold a hand or object that the split tests."""
    info = dataset_info(path)
    check_readable(path)
    if split not in info["splits"]:
        held = [name[len("holdout_") :] for name in info["splits"] if name.startswith("holdout_")]
        raise GmppError(f"{path}: no split '{split}' (stored: {', '.join(sorted(info['splits']))}; hands that can be held out: {', '.join(held) or 'none'})")
    chosen = info["splits"][split]
    train_objects = sorted(chosen["train_objects"])
    rng = np.random.default_rng(seed)
    common = dict(split=split, part="train", feature_set=feature_set)
    if val_by == "objects":
        count = _carve(len(train_objects), val_fraction)
        if val_fraction > 0 and count == 0:
            raise GmppError(f"{path}: split '{split}' has {len(train_objects)} training object(s): too few to carve validation objects (use --val-by grasps)")
        val_objects = sorted(rng.choice(train_objects, size=count, replace=False).tolist()) if count else []
        fit_objects = [o for o in train_objects if o not in val_objects]
        train = GraspDataset(path, objects=fit_objects, augment=augment, seed=seed, **common)
        validation = GraspDataset(path, objects=val_objects, augment=False, **common) if val_objects else None
        carve = {"by": "objects", "fraction": val_fraction, "seed": seed, "objects": val_objects}
    else:
        full = GraspDataset(path, augment=augment, seed=seed, **common)
        count = _carve(len(full), val_fraction)
        order = rng.permutation(len(full))
        val_index, fit_index = np.sort(order[:count]), np.sort(order[count:])
        train = Subset(full, fit_index.tolist())
        validation = Subset(GraspDataset(path, augment=False, **common), val_index.tolist()) if count else None
        fit_objects = train_objects
        carve = {"by": "grasps", "fraction": val_fraction, "seed": seed, "objects": []}
    if len(train) == 0:
        raise GmppError(
            f"{path}: split '{split}' leaves no training grasps (train hands {', '.join(chosen['train_hands'])}, objects {', '.join(fit_objects) or 'none'})"
        )
    spec = data_spec(path, info, split, feature_set)
    if extra_data:
        extra, spec["extra_data"] = _extra_training_data(extra_data, info, spec, feature_set, augment, seed)
        train = ConcatDataset([train, extra])
    spec["validation"] = carve
    spec["grasps"] = {"train": len(train), "validation": len(validation) if validation is not None else 0}
    return TrainingData(train, validation, spec, info)


def _extra_training_data(path: str, info: dict, spec: dict, feature_set: str, augment: bool, seed: int) -> tuple[Dataset, dict]:
    """Every grasp of `path` as training data, after checking that it fits the main dataset (same preprocessing)
    and leaks nothing the split tests (its held-out hands and test objects)."""
    extra_info = dataset_info(path)
    check_readable(path)
    differences = preprocess_differences(extra_info["config"], info["config"])
    if differences:
        key, theirs, ours = differences[0]
        raise GmppError(f"--extra-data {path}: preprocessed with {key} {theirs!r}, the dataset with {ours!r}: preprocess both alike")
    leaked = sorted(set(extra_info["hands"]) & set(spec["held_out_hands"])) + sorted(set(extra_info["objects"]) & set(spec["test_objects"]))
    if leaked:
        raise GmppError(f"--extra-data {path}: holds {leaked[0]}, which split '{spec['split']}' tests")
    extra = GraspDataset(path, augment=augment, seed=seed, feature_set=feature_set)
    record = {
        "dataset": Path(path).name,
        "provenance_sha256": _provenance_sha256(extra_info),
        "hands": sorted(extra_info["hands"]),
        "objects": sorted(extra_info["objects"]),
        "grasps": len(extra),
    }
    return extra, record


def _provenance_sha256(info: dict) -> str:
    """sha256 of a dataset's provenance record (its input files and versions): what identifies its contents."""
    return hashlib.sha256(json.dumps(info.get("provenance", {}), sort_keys=True).encode()).hexdigest()


def data_spec(path: str, info: dict, split: str, feature_set: str) -> dict:
    """What a model trained on `split` of this dataset saw: stored in config.json as `data`."""
    chosen = info["splits"][split]
    hands = sorted(info["hands"])
    config = info["config"]
    return {
        "dataset": Path(path).name,
        "schema_version": info["schema_version"],
        "dataset_gmpp_version": info["gmpp_version"],
        "provenance_sha256": _provenance_sha256(info),
        "preprocess": dict(config),
        "split": split,
        "split_rule": chosen.get("rule", ""),
        "train_hands": sorted(chosen["train_hands"]),
        "held_out_hands": sorted(set(hands) - set(chosen["train_hands"])),
        "train_objects": sorted(chosen["train_objects"]),
        "test_objects": sorted(chosen["test_objects"]),
        "feature_set": feature_set,
        "object_points": config.get("object_points"),
        "gripper_points": config.get("gripper_points"),
    }


def compatibility_problems(trained_on: dict | None, current: dict) -> list[str]:
    """Why encoders trained on `trained_on` must not be reused for `current` (A7, A15): differing
    preprocessing (rest pose, clouds, sampling, seed, ...) or split / held-out hands / objects."""
    if not trained_on:
        return ["it records no training data (an untrained model)"]
    differences = preprocess_differences(trained_on.get("preprocess", {}), current.get("preprocess", {}))
    problems = [f"preprocessing {key} {old!r} != {new!r}" for key, old, new in differences]
    for key in ("split", "held_out_hands", "train_hands", "train_objects", "test_objects", "schema_version"):
        if trained_on.get(key) != current.get(key):
            problems.append(f"{key} {trained_on.get(key)!r} != {current.get(key)!r}")
    return problems


def epoch_batches(count: int, batch_size: int, seed: int, epoch: int, rank: int = 0, world_size: int = 1, shuffle: bool = True) -> list[list[int]]:
    """This process's share of each global batch of one epoch.

    The global batches are the same in every process (a permutation seeded by (seed, epoch), cut in
    `batch_size` pieces); process r takes the r-th of `world_size` near-equal contiguous parts of each. A last
    batch with fewer items than processes is dropped. One process gets exactly the global batches.
    """
    order = np.random.default_rng((seed, epoch)).permutation(count) if shuffle else np.arange(count)
    batches = [order[i : i + batch_size] for i in range(0, count, batch_size)]
    batches = [b for b in batches if len(b) >= world_size]
    return [b[rank * len(b) // world_size : (rank + 1) * len(b) // world_size].tolist() for b in batches]


def validation_batches(count: int, batch_size: int, rank: int = 0, world_size: int = 1) -> list[list[int]]:
    """Contiguous shards of the validation set, one per process (a process may get none)."""
    start, stop = rank * count // world_size, (rank + 1) * count // world_size
    return [list(range(i, min(i + batch_size, stop))) for i in range(start, stop, batch_size)]


def to_device(batch: dict, device: torch.device) -> dict:
    return {k: v.to(device, non_blocking=True) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}
