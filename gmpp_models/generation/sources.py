"""Contact sources: where a hand's contacts come from (a trained model, or a baseline), the contacts each gives for
one object, and `load_source` (a checkpoint or baseline name -> source and inputs)."""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from gmpp_data.contacts import PATCH_SIZE
from gmpp_data.errors import GmppError
from gmpp_models.generation.config import GenerationConfig
from gmpp_models.generation.inputs import AssetInputs, DatasetInputs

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
        weights = hashlib.sha256(b"".join(p.detach().cpu().numpy().tobytes() for p in self.model.state_dict().values())).hexdigest()
        return {"variant": self.model.variant, "weights": weights}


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
