"""The discrimination report: does each protocol pass good grasps and fail bad ones, per hand?

    report = discrimination_report({"ezgripper": "gmpp_data/realhand_data/MultiDex/ezgripper"}, assets, DiscriminationConfig())
    write_discrimination(report, Path("docs/results/discrimination"))

Per hand, the same simulator runs, under every protocol, these conditions (`per_cell` grasps each):
- ``dataset``: the hand's own grasps (a MultiDex file or synthesis parts), spread over the objects in turn;
- ``perturbed``: those grasps moved by each level of joint noise, root shift and root rotation
  (gmpp_data.simulation.discrimination.PERTURBATIONS);
- ``random contacts``: every keypoint on a uniformly random object point, through each IK preset (gmpp
  generation's ``random`` baseline);
- ``random poses``: collision-free poses near the object without IK (`random_pose`).
The factor sweep (`factor_report`) runs the dataset grasps and the random contacts (first IK preset) under the
base protocol with one factor changed at a time (gmpp_data.simulation.discrimination.FACTORS).

Counts come with 95 % Wilson intervals. Every grasp's randomness is drawn from (seed, its index), so the same
inputs and seed give the same report (apart from `run`).
"""

from __future__ import annotations

import json
import math
import time
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from gmpp_data.dataset.splits import GENDEXGRASP_UNSEEN_OBJECTS
from gmpp_data.errors import GmppError, first_line
from gmpp_data.simulation.protocols import plain_data
from gmpp_data.simulation.discrimination import (
    FACTORS,
    PERTURBATIONS,
    Factor,
    RandomPoseSettings,
    perturb,
    perturbation_label,
    pick_round_robin,
    random_pose,
    read_grasp_source,
)
from gmpp_data.stats import wilson_interval

REPORT_FORMAT = "gmpp-discrimination"
FACTOR_FORMAT = "gmpp-protocol-factors"
DEFAULT_PROTOCOLS = ("gendexgrasp", "dro", "strict")
TARGET = {"dataset_at_least": 0.80, "random_contacts_at_most": 0.30}


@dataclass(frozen=True)
class DiscriminationConfig:
    """Args:
    protocols: protocol presets or YAML files, the paper-faithful one first (the tables keep this order).
    per_cell: grasps per (hand, condition): dataset grasps, each perturbation level, each IK preset, random poses.
    seed: seeds the choice of dataset grasps, the perturbations, random contacts, IK and poses, and the simulator.
    ik_presets: IK presets the random contacts go through.
    random_poses: include the random-pose condition.
    """

    protocols: tuple[str, ...] = DEFAULT_PROTOCOLS
    per_cell: int = 12
    seed: int = 0
    ik_presets: tuple[str, ...] = ("gmpp", "geomatch")
    random_poses: bool = True

    def __post_init__(self):
        if not self.protocols:
            raise GmppError("at least one protocol")
        if isinstance(self.per_cell, bool) or not isinstance(self.per_cell, int) or self.per_cell < 1:
            raise GmppError(f"per_cell must be an integer >= 1, got {self.per_cell!r}")
        from gmpp_models.generation.ik import IK_PRESETS

        unknown = [p for p in self.ik_presets if p not in IK_PRESETS]
        if unknown:
            raise GmppError(f"unknown IK preset '{unknown[0]}' (use {', '.join(IK_PRESETS)})")


@dataclass
class Condition:
    """One row of the table: a name, its group (dataset, perturbed, random contacts, random poses), the poses."""

    name: str
    group: str
    q: list[np.ndarray]
    objects: list[str]
    detail: dict = field(default_factory=dict)


def object_split(name: str) -> str:
    """'test' for GenDexGrasp's 10 unseen objects, else 'train'."""
    return "test" if name in GENDEXGRASP_UNSEEN_OBJECTS else "train"


def _rng(seed: int, *labels) -> np.random.Generator:
    """A generator from the seed and text labels (crc32: the same in every process and Python version)."""
    return np.random.default_rng([int(seed), *(zlib.crc32(str(label).encode()) for label in labels)])


def select_dataset(source: Path, hand: str, objects: Sequence[str] | None, count: int, seed: int):
    """(q list, object names, source description) of `count` of the hand's grasps from `source`, spread over the
    objects in turn; default objects: the source's training objects (GenDexGrasp's split)."""
    q, names, hands = read_grasp_source(source)
    rows = [i for i, h in enumerate(hands) if h == hand]
    if not rows:
        raise GmppError(f"{source}: no grasps of hand '{hand}'")
    q, names = [q[i] for i in rows], [names[i] for i in rows]
    present = sorted(set(names))
    wanted = list(objects) if objects else [n for n in present if object_split(n) == "train"]
    missing = [n for n in wanted if n not in present]
    if missing:
        raise GmppError(f"{source}: no grasps of '{hand}' on object '{missing[0]}'")
    if not wanted:
        raise GmppError(f"{source}: no grasps of '{hand}' on a training object (pass the objects)")
    chosen = pick_round_robin(names, count, _rng(seed, "dataset", hand), allowed=wanted)
    return [q[i] for i in chosen], [names[i] for i in chosen], wanted


def build_conditions(
    hand_name: str,
    source: Path,
    objects: Sequence[str] | None,
    assets: Path | None,
    config: DiscriminationConfig,
    on_stage: Callable[[str], None] | None = None,
) -> tuple[list[Condition], list[str]]:
    """Every condition of one hand (module docstring), and the objects they use."""
    from gmpp_data.hands import load_hand

    hand = load_hand(hand_name, assets)
    q, names, used = select_dataset(source, hand_name, objects, config.per_cell, config.seed)
    conditions = [Condition("dataset", "dataset", q, names, {"source": str(source)})]
    for kind, levels in PERTURBATIONS.items():
        for level in levels:
            rng = _rng(config.seed, "perturb", hand_name, kind, level)
            moved = [perturb(hand, grasp, kind, level, rng) for grasp in q]
            conditions.append(Condition(perturbation_label(kind, level), "perturbed", moved, list(names), {"kind": kind, "level": level}))
    for preset in config.ik_presets:
        if on_stage:
            on_stage(f"{hand_name}: random contacts, IK {preset}")
        conditions.append(random_contact_condition(hand_name, used, assets, preset, config))
    if config.random_poses:
        if on_stage:
            on_stage(f"{hand_name}: random poses")
        conditions.append(random_pose_condition(hand, used, assets, config))
    return conditions, used


def random_contact_condition(hand_name: str, objects: Sequence[str], assets: Path | None, preset: str, config: DiscriminationConfig) -> Condition:
    """`per_cell` grasps from random contacts through IK preset `preset`, spread over the objects."""
    from gmpp_data.dataset import PreprocessConfig
    from gmpp_models.generation import IKConfig
    from gmpp_models.generation import AssetInputs, GenerationConfig, Source, generate_grasps

    per_object = math.ceil(config.per_cell / len(objects))
    generation = GenerationConfig(ranks=tuple(range(per_object)), seed=config.seed, ik=IKConfig(preset=preset, seed=config.seed))
    block = generate_grasps(Source("random"), hand_name, list(objects), AssetInputs(assets, asdict(PreprocessConfig())), generation, assets)
    chosen = pick_round_robin(block.objects, config.per_cell, _rng(config.seed, "random", hand_name, preset))
    return Condition(
        f"random contacts, IK {preset}",
        "random contacts",
        [block.q[i] for i in chosen],
        [block.objects[i] for i in chosen],
        {"ik_preset": preset, "ik_rms_mm_median": float(np.median(block.rms[chosen]) * 1000)},
    )


def random_pose_condition(
    hand, objects: Sequence[str], assets: Path | None, config: DiscriminationConfig, settings: RandomPoseSettings = RandomPoseSettings()
) -> Condition:
    """`per_cell` collision-free random poses near the objects (in turn), no IK."""
    from gmpp_data.objects import load_object
    from gmpp_data.simulation import load_protocol
    from gmpp_data.simulation.metrics import ObjectInterior
    from gmpp_data.simulation.scene_urdf import build_object_urdf

    object_settings = load_protocol(config.protocols[0]).object
    interiors = {}
    for name in objects:
        asset = load_object(name, assets)
        interiors[name] = ObjectInterior(asset.mesh, build_object_urdf(asset, object_settings).pieces())
    q, names = [], []
    for k in range(config.per_cell):
        name = list(objects)[k % len(objects)]
        q.append(random_pose(hand, interiors[name], _rng(config.seed, "pose", hand.name, k), settings))
        names.append(name)
    return Condition("random poses", "random poses", q, names, {"max_gap_m": settings.max_gap})


def simulate_conditions(
    hand_name: str, conditions: list[Condition], protocol, assets: Path | None, seed: int, workers: int, on_grasp: Callable[[], None] | None
) -> list[list[dict]]:
    """Records per condition under one protocol (one run over every condition's grasps)."""
    from gmpp_data.simulation import GraspJob, RunSettings, run_grasps

    jobs, owner = [], []
    for c, condition in enumerate(conditions):
        for grasp, name in zip(condition.q, condition.objects):
            jobs.append(GraspJob(len(jobs), hand_name, name, tuple(float(v) for v in grasp)))
            owner.append(c)
    settings = RunSettings(protocol, None if assets is None else Path(assets).resolve(), int(seed))
    records = run_grasps(jobs, settings, workers, on_result=(lambda record: on_grasp()) if on_grasp else None)
    out: list[list[dict]] = [[] for _ in conditions]
    for c, record in zip(owner, records):
        out[c].append(record)
    return out


def cell(records: list[dict]) -> dict:
    """{grasps, succeeded, success, wilson95, penetrating} of one (condition, protocol)."""
    n, k = len(records), sum(bool(r["success"]) for r in records)
    low, high = wilson_interval(k, n)
    return {
        "grasps": n,
        "succeeded": k,
        "success": k / n if n else None,
        "wilson95": [low, high],
        "penetrating": sum(bool(r.get("penetration", {}).get("flagged")) for r in records),
    }


def count_grasps(hands: dict, config: DiscriminationConfig) -> int:
    """Simulations a report runs: hands x conditions x per_cell x protocols."""
    rows = 1 + sum(len(levels) for levels in PERTURBATIONS.values()) + len(config.ik_presets) + int(config.random_poses)
    return len(hands) * rows * config.per_cell * len(config.protocols)


def discrimination_report(
    sources: dict[str, Path],
    assets: Path | None,
    config: DiscriminationConfig = DiscriminationConfig(),
    objects: Sequence[str] | None = None,
    workers: int = 1,
    on_stage: Callable[[str], None] | None = None,
    on_grasp: Callable[[], None] | None = None,
) -> dict:
    """The discrimination table (module docstring) for each hand of `sources` (hand -> grasp file or parts folder)."""
    from gmpp_data.simulation import load_protocol
    from gmpp_data.versions import package_versions

    if not sources:
        raise GmppError("no hands: give at least one hand and its grasps")
    protocols = [load_protocol(p) for p in config.protocols]  # a bad protocol fails before any work
    started = time.time()
    hands = {}
    for hand_name, source in sources.items():
        conditions, used = build_conditions(hand_name, Path(source), objects, assets, config, on_stage)
        results = {}
        for protocol in protocols:
            if on_stage:
                on_stage(f"{hand_name}: {protocol.name}")
            results[protocol.name] = simulate_conditions(hand_name, conditions, protocol, assets, config.seed, workers, on_grasp)
        rows = []
        for c, condition in enumerate(conditions):
            rows.append(
                {
                    "name": condition.name,
                    "group": condition.group,
                    "detail": condition.detail,
                    "objects": sorted(set(condition.objects)),
                    "protocols": {name: cell(records[c]) for name, records in results.items()},
                }
            )
        hands[hand_name] = {
            "source": str(source),
            "objects": {name: object_split(name) for name in used},
            "conditions": rows,
            "gap": gaps(rows, [p.name for p in protocols]),
        }
    return {
        "format": REPORT_FORMAT,
        "format_version": 1,
        "config": plain_data(asdict(config)),
        "protocols": [{"name": p.name, "version": p.version, "source": p.source, "sha256": p.sha256} for p in protocols],
        "perturbations": {k: list(v) for k, v in PERTURBATIONS.items()},
        "target": TARGET,
        "hands": hands,
        "versions": package_versions(),
        "run": {"seconds": round(time.time() - started, 1)},
    }


def read_report(path: Path) -> dict:
    """An earlier discrimination.json (for `merge_reports`); one-line error when it cannot be read."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError) as error:
        raise GmppError(f"--merge: cannot read {path} ({first_line(error)})") from None


def merge_reports(earlier: dict, update: dict) -> dict:
    """`earlier` with the hands of `update` replaced or added (a rerun of some hands). Both must have the same
    config and the same protocols (names and sha256): the hands of one table are tested alike."""
    if earlier.get("format") != REPORT_FORMAT:
        raise GmppError("the existing report is not a gmpp-discrimination report")
    if earlier["config"] != update["config"]:
        raise GmppError(f"the existing report was made with other settings ({earlier['config']}); rerun every hand")
    if [(p["name"], p["sha256"]) for p in earlier["protocols"]] != [(p["name"], p["sha256"]) for p in update["protocols"]]:
        raise GmppError("the existing report was made with other protocol settings (sha256); rerun every hand")
    hands = dict(earlier["hands"])
    hands.update(update["hands"])
    return {**update, "hands": hands, "run": {"seconds": update["run"]["seconds"], "hands_rerun": list(update["hands"]), "earlier_run": earlier["run"]}}


def gaps(rows: list[dict], protocols: list[str]) -> dict:
    """Per protocol: dataset success, the highest random-contact and random-pose success, the gap between the
    dataset and the highest random row (points of success rate), and whether the strict target is met."""
    out = {}
    for name in protocols:
        by_group: dict[str, list[float]] = {}
        for row in rows:
            value = row["protocols"][name]["success"]
            if value is not None:
                by_group.setdefault(row["group"], []).append(value)
        dataset = (by_group.get("dataset") or [None])[0]
        contacts = max(by_group.get("random contacts") or [float("nan")])
        poses = max(by_group.get("random poses") or [float("nan")])
        random_best = np.nanmax([contacts, poses]) if not (math.isnan(contacts) and math.isnan(poses)) else None
        out[name] = {
            "dataset": dataset,
            "random_contacts_max": None if math.isnan(contacts) else contacts,
            "random_poses": None if math.isnan(poses) else poses,
            "gap": None if dataset is None or random_best is None else float(dataset - random_best),
            "meets_target": None
            if dataset is None or math.isnan(contacts)
            else bool(dataset >= TARGET["dataset_at_least"] and contacts <= TARGET["random_contacts_at_most"]),
        }
    return out


# ------------------------------------------------------------------------------------------ factors


def factor_report(
    sources: dict[str, Path],
    assets: Path | None,
    base: str = "gendexgrasp",
    factors: Sequence[Factor] = FACTORS,
    per_cell: int = 12,
    seed: int = 0,
    ik_preset: str = "gmpp",
    objects: Sequence[str] | None = None,
    workers: int = 1,
    on_stage: Callable[[str], None] | None = None,
    on_grasp: Callable[[], None] | None = None,
) -> dict:
    """Per hand: the dataset grasps' and the random contacts' success under `base` and under `base` with each
    factor changed alone, and each factor's effect (points) on both."""
    from gmpp_data.hands import load_hand
    from gmpp_data.simulation import load_protocol

    config = DiscriminationConfig(protocols=(base,), per_cell=per_cell, seed=seed, ik_presets=(ik_preset,), random_poses=False)
    variants = [("base", "the preset as it is", load_protocol(base))]
    variants += [(f.name, f.change, load_protocol(base, f.overrides)) for f in factors]
    hands = {}
    for hand_name, source in sources.items():
        load_hand(hand_name, assets)
        q, names, used = select_dataset(Path(source), hand_name, objects, per_cell, seed)
        if on_stage:
            on_stage(f"{hand_name}: random contacts, IK {ik_preset}")
        conditions = [Condition("dataset", "dataset", q, names), random_contact_condition(hand_name, used, assets, ik_preset, config)]
        rows = []
        for name, change, protocol in variants:
            if on_stage:
                on_stage(f"{hand_name}: {name}")
            records = simulate_conditions(hand_name, conditions, protocol, assets, seed, workers, on_grasp)
            rows.append(
                {"factor": name, "change": change, "protocol_sha256": protocol.sha256, "dataset": cell(records[0]), "random_contacts": cell(records[1])}
            )
        for row in rows:
            row["effect"] = {key: row[key]["success"] - rows[0][key]["success"] for key in ("dataset", "random_contacts")}
        hands[hand_name] = {"source": str(source), "objects": {name: object_split(name) for name in used}, "factors": rows}
    return {
        "format": FACTOR_FORMAT,
        "format_version": 1,
        "base": base,
        "per_cell": per_cell,
        "seed": seed,
        "ik_preset": ik_preset,
        "factors": [{"name": f.name, "change": f.change, "overrides": f.overrides} for f in factors],
        "hands": hands,
    }


# ------------------------------------------------------------------------------------------ tables
