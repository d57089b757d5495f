"""Grasp generation: a contact model (or the random-contact baseline) picks one object point per keypoint, IK
turns those contacts into hand poses, and the poses are written in MultiDex format.

GeoMatch's recipe (docs/decisions.md G6): 4 grasps per (hand, object) pair from ranks 0/20/50/100 of keypoint 0's
contact map, then autoregressive decoding of keypoints 1-5, then IK onto targets 5 mm out along the object
normals. All grasps of one object are solved in one IK batch.

The pieces: config.py (GenerationConfig), inputs.py (the model's clouds and graphs), sources.py (the model or
baseline giving the contacts), ik.py, output.py (the MultiDex file and its .generation.json); this module is
the loop.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from gmpp_data.errors import GmppError
from gmpp_models.generation.config import GenerationConfig
from gmpp_models.generation.ik import solve_ik
from gmpp_models.generation.sources import Source, dataset_contacts, model_contacts, random_contacts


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
            "hand": self.hand,
            "source": self.source,
            "grasps": len(self),
            "per_object": per_object,
            "ik_preset": self.config.ik.preset,
            "ik_rms_mm": {"median": _median_mm(self.rms), "p95": _quantile_mm(self.rms, 0.95)},
            "ik_under_2mm": float(np.mean(self.rms < 0.002)) if len(self) else None,
            "seconds_per_grasp": {k: round(v / count, 5) for k, v in self.timing.items()},
            "ik_solves_per_grasp": self.config.candidates,  # seconds_per_grasp is per kept grasp: all its candidates' IK
        }


def _median_mm(values: np.ndarray) -> float | None:
    return round(float(np.median(values)) * 1000, 3) if len(values) else None


def _quantile_mm(values: np.ndarray, q: float) -> float | None:
    return round(float(np.quantile(values, q)) * 1000, 3) if len(values) else None


def generate_grasps(
    source: Source,
    hand_name: str,
    object_names: Sequence[str],
    inputs,
    config: GenerationConfig = GenerationConfig(),
    assets: Path | None = None,
    on_object: Callable[[str], None] | None = None,
) -> GeneratedGrasps:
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
        raise GmppError(
            f"{hand.urdf_path}: hand '{hand.name}' has no movable joint (one link, or only fixed joints): "
            "grasp generation (IK on its joints) needs at least one revolute, continuous or prismatic joint"
        )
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
        result = solve_ik(hand, obj["points"][contacts.index], obj["normals"][contacts.index], config.ik, weights=weights, sdf=sdf, object_points=obj["points"])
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
    return GeneratedGrasps(
        hand.name,
        stacked["q"],
        rows["objects"],
        stacked["rank"],
        stacked["index"],
        stacked["active"],
        stacked["rms"],
        stacked["max_error"],
        stacked["penetration"],
        label,
        config,
        timing,
        hand_record(hand),
    )


def best_candidates(result, weights: np.ndarray, candidates: int) -> np.ndarray:
    """Row of the best of each consecutive group of `candidates` IK solutions: the lowest weighted keypoint RMS
    residual plus penetration depth (m). Weighted as the IK weighted its keypoints, so that keypoints predicted
    out of contact count as little in the choice as in the fit."""
    rows = np.arange(len(result.q))
    if candidates == 1:
        return rows
    score = result.weighted_rms(weights) + np.nan_to_num(result.penetration, nan=0.0)
    groups = [rows[start : start + candidates] for start in range(0, len(rows), candidates)]
    return np.array([group[np.argmin(score[group])] for group in groups])
