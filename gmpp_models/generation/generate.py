"""Grasp generation: a contact model (or the random-contact baseline) picks one object point per keypoint, IK
turns those contacts into hand poses, and the poses are written in MultiDex format.

GeoMatch's recipe (geomatch.md §6): 4 grasps per (hand, object) pair from ranks 0/20/50/100 of keypoint 0's
contact map, then autoregressive decoding of keypoints 1-5, then IK onto targets 5 mm out along the object
normals. All grasps of one object are solved in one IK batch.

The model's inputs are the same arrays a gmpp dataset stores (object and rest-pose gripper clouds, kNN graphs,
morphology graph): read from a dataset file (`DatasetInputs`) or computed from the assets with the model's own
preprocessing settings (`AssetInputs`), so a model never sees a cloud sampled differently from its training data.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import torch

from gmpp_data.contacts import PATCH_SIZE
from gmpp_data.errors import GmppError
from gmpp_models.generation.ik import IKConfig, solve_ik

GEOMATCH_RANKS = (0, 20, 50, 100)
BASELINES = {
    "random": "random contacts: every keypoint on a uniformly random object point",
    "dataset": "the dataset's own grasps' contacts (GeoMatch labels) of the same hand and object: the ceiling of IK and simulator",
}


@dataclass(frozen=True)
class Source:
    """Where a hand's contacts come from: `kind` "model" (a trained GraspModel, `model`) or a baseline of
    BASELINES ("random", "dataset")."""

    kind: str
    model: object | None = None

    def __post_init__(self):
        if self.kind == "model":
            if self.model is None:
                raise GmppError("a model contact source needs its model")
        elif self.kind not in BASELINES:
            raise GmppError(f"unknown contact source '{self.kind}' (a model, or one of {', '.join(BASELINES)})")
        elif self.model is not None:
            raise GmppError(f"the '{self.kind}' baseline takes no model")

    @classmethod
    def of(cls, value) -> Source:
        """A Source as given, a baseline by name, or a model."""
        if isinstance(value, Source):
            return value
        return cls(value) if isinstance(value, str) else cls("model", value)

    @property
    def is_model(self) -> bool:
        return self.kind == "model"

    @property
    def variant(self) -> str | None:
        """The model's registry variant (None if it has none), or the baseline's name: the report's `sources`."""
        return self.model.variant if self.is_model else self.kind

    @property
    def label(self) -> str:
        """The name generated grasps carry: the model's variant (else its class name), or the baseline's name."""
        return (getattr(self.model, "variant", None) or type(self.model).__name__) if self.is_model else self.kind

    def identity(self) -> object:
        """What decides this source's contacts, for an evaluation's settings key: the baseline's name, or the
        model's variant and a hash of its weights."""
        if not self.is_model:
            return self.kind
        import hashlib

        weights = hashlib.sha256(b"".join(p.detach().cpu().numpy().tobytes() for p in self.model.state_dict().values())).hexdigest()
        return {"variant": self.model.variant, "weights": weights}


STATIC_HAND_KEYS = ("points", "normals", "knn", "link_index", "keypoint_link", "keypoint_point_index", "node_features", "adjacency", "node_mask")
STATIC_OBJECT_KEYS = ("points", "normals", "knn")


@dataclass(frozen=True)
class GenerationConfig:
    """Args:
    ranks: keypoint 0's contact is the point at each of these ranks of its contact map: one grasp per rank
        (GeoMatch: 0, 20, 50, 100).
    sample: draw keypoints 1-5 from softmax(head logits / temperature) instead of the argmax.
    temperature: sampling temperature.
    inactive_weight: IK weight of keypoints the model predicts out of contact ("gmpp" preset; the "geomatch"
        preset targets all six keypoints with weight 1, as the paper does).
    candidates: contact sets tried per grasp: IK solves all of them and the grasp is the one with the lowest
        score (weighted keypoint RMS residual plus penetration depth, m). A model's candidates for rank r put
        keypoint 0 at ranks r .. r + candidates - 1; the baselines draw that many more contact sets. 1 =
        GeoMatch's one-shot decoding.
    seed: seeds sampling, the random baseline and IK restarts.
    ik: the IK settings (preset "geomatch" or "gmpp").
    """

    ranks: tuple[int, ...] = GEOMATCH_RANKS
    sample: bool = False
    temperature: float = 1.0
    inactive_weight: float = 0.1
    candidates: int = 1
    seed: int = 0
    ik: IKConfig = field(default_factory=IKConfig)

    def __post_init__(self):
        if not self.ranks or min(self.ranks) < 0:
            raise GmppError(f"ranks must be non-negative, got {list(self.ranks)}")
        if isinstance(self.candidates, bool) or not isinstance(self.candidates, int) or self.candidates < 1:
            raise GmppError(f"candidates must be an integer >= 1, got {self.candidates!r}")
        if not self.temperature > 0:
            raise GmppError(f"temperature must be > 0, got {self.temperature}")
        if not 0.0 <= self.inactive_weight <= 1.0:
            raise GmppError(f"inactive_weight must lie in [0, 1], got {self.inactive_weight}")

    def to_dict(self) -> dict:
        out = asdict(self)
        out["ranks"] = list(self.ranks)
        return out


# ------------------------------------------------------------------------------------------ model inputs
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
        from gmpp_data.dataset.build import hand_data
        from gmpp_data.hands import load_hand

        arrays = hand_data(load_hand(name, self.assets), self._preprocess).arrays
        return {key: arrays[key] for key in STATIC_HAND_KEYS}

    def hand_reference(self, name: str) -> str:
        return name  # a name or a URDF path, as given

    def object(self, name: str) -> dict:
        from gmpp_data.dataset.build import object_data

        data = object_data(name, self.assets, self._preprocess)
        return {"points": data.points, "normals": data.normals, "knn": data.knn}


# ------------------------------------------------------------------------------------------ contact sources
@dataclass
class Contacts:
    """Contacts of G grasps on one object: index (G, N) object point indices, active (G, N) bool, rank (G,)
    the keypoint-0 rank each grasp came from (-1 for the random baseline)."""

    index: np.ndarray
    active: np.ndarray
    rank: np.ndarray


def model_contacts(model, obj: dict, hand: dict, config: GenerationConfig) -> Contacts:
    """Decode contacts with a trained model: one grasp per rank of keypoint 0's contact map (with
    `config.candidates` = K, K per rank: keypoint 0 at ranks r .. r + K - 1, in that order)."""
    from gmpp_data.dataset.torch_dataset import model_inputs
    from gmpp_data.morphology import FEATURE_NAMES, FEATURE_SETS

    feature_set = (model.data or {}).get("feature_set", "full")
    columns = [FEATURE_NAMES.index(n) for n in FEATURE_SETS[feature_set]]
    batch = {k: v.unsqueeze(0) for k, v in model_inputs(obj, hand, columns).items()}
    points = batch["object_points"].shape[1]
    ranks = [r + k for r in config.ranks for k in range(config.candidates)]
    if max(ranks) >= points:
        raise GmppError(f"ranks {list(config.ranks)} (with {config.candidates} candidates each) exceed the object's {points} points")
    generator = torch.Generator().manual_seed(config.seed)
    patch = int(((model.data or {}).get("preprocess") or {}).get("patch", PATCH_SIZE))
    prediction = model.predict_contacts(batch, ranks=ranks, sample=config.sample, temperature=config.temperature, generator=generator, patch=patch)
    return Contacts(prediction.index[0].numpy(), prediction.active[0].numpy(), np.asarray(ranks))


def random_contacts(num_points: int, num_keypoints: int, count: int, rng: np.random.Generator) -> Contacts:
    """The random-contact baseline: every keypoint's contact a uniformly random object point, all active."""
    index = rng.integers(0, num_points, size=(count, num_keypoints))
    return Contacts(index, np.ones_like(index, dtype=bool), np.full(count, -1))


def dataset_contacts(inputs, hand: str, object_name: str, count: int, rng: np.random.Generator) -> Contacts:
    """The dataset baseline: the contacts of `count` of the stored grasps of this hand and object (drawn without
    replacement while there are enough); none when the dataset has no grasp of the pair."""
    if not hasattr(inputs, "grasp_contacts"):
        raise GmppError("the 'dataset' baseline reads the dataset's grasps: pass --data FILE.h5")
    index, active = inputs.grasp_contacts(hand, object_name)
    if len(index):
        rows = rng.choice(len(index), size=count, replace=len(index) < count)
        index, active = index[rows], active[rows]
    return Contacts(index, active, np.full(len(index), -1))


# ------------------------------------------------------------------------------------------ generation
@dataclass
class GeneratedGrasps:
    """Grasps of one hand over several objects, with how each was made.

    q (M, 9 + DoF) float64; objects (M,) names; rank (M,); contact_index (M, N); active (M, N);
    rms / max_error (M,) IK keypoint residuals (m); penetration (M,) IK's hand-in-object depth (m, NaN for the
    "geomatch" preset); timing {"contacts": s, "ik": s} summed over objects.
    """

    hand: str
    q: np.ndarray
    objects: list[str]
    rank: np.ndarray
    contact_index: np.ndarray
    active: np.ndarray
    rms: np.ndarray
    max_error: np.ndarray
    penetration: np.ndarray
    source: str
    config: GenerationConfig
    timing: dict
    reference: dict = field(default_factory=dict)  # hand_record(hand): where later commands find a hand given by path

    def __len__(self) -> int:
        return len(self.q)

    def summary(self) -> dict:
        per_object = {name: self.objects.count(name) for name in dict.fromkeys(self.objects)}
        count = max(len(self), 1)
        return {
            "hand": self.hand, "source": self.source, "grasps": len(self), "per_object": per_object,
            "ik_preset": self.config.ik.preset, "ik_rms_mm": {"median": _median_mm(self.rms), "p95": _quantile_mm(self.rms, 0.95)},
            "ik_under_2mm": float(np.mean(self.rms < 0.002)) if len(self) else None,
            "seconds_per_grasp": {k: round(v / count, 5) for k, v in self.timing.items()},
            "ik_solves_per_grasp": self.config.candidates,  # seconds_per_grasp is per kept grasp: all its candidates' IK
        }


def _median_mm(values: np.ndarray) -> float | None:
    return round(float(np.median(values)) * 1000, 3) if len(values) else None


def _quantile_mm(values: np.ndarray, q: float) -> float | None:
    return round(float(np.quantile(values, q)) * 1000, 3) if len(values) else None


def generate_grasps(source: Source, hand_name: str, object_names: Sequence[str], inputs, config: GenerationConfig = GenerationConfig(),
                    assets: Path | None = None, on_object: Callable[[str], None] | None = None) -> GeneratedGrasps:
    """Grasps of `hand_name` on each object: contacts from `source` (a Source; a GraspModel or a baseline name
    of BASELINES are taken as one), then one IK batch per object.

    inputs: DatasetInputs or AssetInputs (the model's clouds and graphs); assets: for the hand's and objects'
    meshes (IK's hand model and the "gmpp" preset's signed distance grid).
    """
    from gmpp_data.hands import load_hand
    from gmpp_data.hands.catalog import hand_record
    from gmpp_data.objects import load_object
    from gmpp_data.objects.sdf import object_sdf

    source = Source.of(source)
    if not object_names:
        raise GmppError("no objects to generate grasps for")
    hand = load_hand(inputs.hand_reference(hand_name), assets)
    if hand.dof == 0:
        raise GmppError(f"{hand.urdf_path}: hand '{hand.name}' has no movable joint (one link, or only fixed joints): "
                        "grasp generation (IK on its joints) needs at least one revolute, continuous or prismatic joint")
    hand_arrays = inputs.hand(hand_name)
    num_keypoints = len(hand.keypoints)
    rng = np.random.default_rng(config.seed)
    rows: dict[str, list] = {k: [] for k in ("q", "objects", "rank", "index", "active", "rms", "max_error", "penetration")}
    timing = {"contacts": 0.0, "ik": 0.0}
    count = len(config.ranks) * config.candidates
    for name in object_names:
        obj = inputs.object(name)
        started = time.perf_counter()
        if source.kind == "random":
            contacts = random_contacts(len(obj["points"]), num_keypoints, count, rng)
        elif source.kind == "dataset":
            contacts = dataset_contacts(inputs, hand_name, name, count, rng)
        else:
            contacts = model_contacts(source.model, obj, hand_arrays, config)
        timing["contacts"] += time.perf_counter() - started
        if not len(contacts.index):
            continue
        started = time.perf_counter()
        weights = np.ones(contacts.index.shape)
        if config.ik.preset == "gmpp":
            weights = np.where(contacts.active, 1.0, config.inactive_weight)
        sdf = object_sdf(load_object(name, assets)) if config.ik.preset == "gmpp" else None
        result = solve_ik(hand, obj["points"][contacts.index], obj["normals"][contacts.index], config.ik, weights=weights, sdf=sdf)
        keep = best_candidates(result, weights, config.candidates)
        timing["ik"] += time.perf_counter() - started
        rows["q"].append(result.q[keep])
        rows["objects"] += [name] * len(keep)
        rows["rank"].append(contacts.rank[keep])
        rows["index"].append(contacts.index[keep])
        rows["active"].append(contacts.active[keep])
        rows["rms"].append(result.rms[keep])
        rows["max_error"].append(result.max_error[keep])
        rows["penetration"].append(result.penetration[keep])
        if on_object:
            on_object(name)
    if not rows["q"]:
        raise GmppError(f"{source.label}: no grasps of {hand_name} on any of {', '.join(object_names)}")
    stacked = {k: np.concatenate(v) for k, v in rows.items() if k != "objects"}
    label = source.label
    return GeneratedGrasps(hand.name, stacked["q"], rows["objects"], stacked["rank"], stacked["index"], stacked["active"],
                           stacked["rms"], stacked["max_error"], stacked["penetration"], label, config, timing, hand_record(hand))


def best_candidates(result, weights: np.ndarray, candidates: int) -> np.ndarray:
    """Row of the best of each consecutive group of `candidates` IK solutions: the lowest weighted keypoint RMS
    residual plus penetration depth (m). Weighted as the IK weighted its keypoints, so that keypoints predicted
    out of contact count as little in the choice as in the fit."""
    rows = np.arange(len(result.q))
    if candidates == 1:
        return rows
    score = result.weighted_rms(weights) + np.nan_to_num(result.penetration, nan=0.0)
    groups = [rows[start:start + candidates] for start in range(0, len(rows), candidates)]
    return np.array([group[np.argmin(score[group])] for group in groups])


def write_generated(path: Path, generated: Sequence[GeneratedGrasps], provenance: dict | None = None) -> dict:
    """Write the grasps in MultiDex format to `path` and how they were made to `<stem>.generation.json` (per grasp:
    object, rank, contacts, IK residual and preset). Returns the side-car document."""
    from gmpp_data.multidex import write_multidex
    from gmpp_data.paths import atomic_write

    path = Path(path)
    q, objects, hands = [], [], []
    grasps = []
    for block in generated:
        for i in range(len(block)):
            q.append(block.q[i])
            objects.append(block.objects[i])
            hands.append(block.hand)
            grasps.append({
                "index": len(grasps), "hand": block.hand, "object": block.objects[i], "source": block.source,
                "rank": int(block.rank[i]), "contact_index": block.contact_index[i].tolist(), "active": block.active[i].tolist(),
                "ik_rms_m": float(block.rms[i]), "ik_max_m": float(block.max_error[i]),
                "ik_penetration_m": None if np.isnan(block.penetration[i]) else float(block.penetration[i]),
            })
    if not q:
        raise GmppError("no grasps to write")
    document = {
        "format": "gmpp-generated", "grasps_file": path.name, "provenance": provenance or {},
        "config": [dict(block.config.to_dict(), hand=block.hand, source=block.source) for block in generated],
        "summary": [block.summary() for block in generated], "grasps": grasps,
    }
    write_multidex(path, q, objects, hands, hand_records={block.hand: block.reference for block in generated})
    atomic_write(sidecar_path(path), (json.dumps(document, indent=1) + "\n").encode())
    return document


def sidecar_path(path: Path) -> Path:
    return Path(path).with_name(Path(path).stem + ".generation.json")


def with_seed(config: GenerationConfig, seed: int) -> GenerationConfig:
    """The same generation settings under another seed (IK restarts follow it)."""
    return replace(config, seed=seed, ik=replace(config.ik, seed=seed))


def load_source(model: str, data: Path | None = None, assets: Path | None = None) -> tuple[Source, object]:
    """(source, inputs) for generation: `model` is a checkpoint (folder, run folder, zoo:NAME) or a baseline
    name (BASELINES); inputs come from `data` (checked against the model's preprocessing) or else from the assets
    with the model's own preprocessing settings (the baselines: gmpp's defaults)."""
    from gmpp_models.pretrained import check_dataset_compatible, from_pretrained

    source = Source(model) if model in BASELINES else Source("model", from_pretrained(model))
    if data is not None:
        if source.is_model:
            check_dataset_compatible(source.model, data)
        return source, DatasetInputs(data)
    if not source.is_model:
        from gmpp_data.dataset import PreprocessConfig

        return source, AssetInputs(assets, asdict(PreprocessConfig()))
    preprocess = (source.model.data or {}).get("preprocess")
    if not preprocess:
        raise GmppError(f"{model}: the checkpoint records no preprocessing settings (untrained?); pass --data FILE.h5")
    return source, AssetInputs(assets, preprocess)
