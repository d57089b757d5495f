"""`gmpp synthesize`: MultiDex-format grasps for any URDF hand, per object, resumable.

For each object, batches of `config.restarts` grasps are annealed (optimizer.py) until `per_object` grasps are
kept or `max_batches` batches were tried. A grasp is kept when its contacts touch the surface, the hand does not
penetrate the object or itself, and (with a protocol) it passes the physics test under `physics_seeds` seeds:
a grasp that holds under one seed only is marginal (it re-simulates worse; docs/synthesis.md, "Real hands"). Each object's kept grasps are
written to `<out>/<hand>/parts/<object>.npz` as soon as the object is done, so an interrupted run resumes at the
next object; the MultiDex file `<out>/<hand>/<hand>.pt` is assembled from the parts at the end.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from gmpp_data.errors import GmppError
from gmpp_data.geometry.sampling import farthest_point_sampling
from gmpp_data.hands import load_hand
from gmpp_data.hands.catalog import hand_record
from gmpp_data.multidex import write_multidex
from gmpp_data.objects import load_object
from gmpp_data.objects.sdf import object_sdf
from gmpp_data.outputs import prepare_output
from gmpp_data.paths import atomic_write, read_npz
from gmpp_data.synthesis.energy import hand_geometry
from gmpp_data.synthesis.optimizer import SynthesisConfig, optimise


@dataclass(frozen=True)
class KeepRule:
    """Geometric acceptance before physics: every contact within `contact_distance` of the surface, no hand
    point deeper than `penetration` inside the object, self-penetration energy below `self_penetration`."""

    contact_distance: float = 0.005
    penetration: float = 0.0015
    self_penetration: float = 1e-3


@dataclass
class ObjectResult:
    object: str
    q: np.ndarray  # (kept, Q)
    tried: int
    passed_geometry: int
    seconds: float  # CPU seconds of this process (optimisation and physics), not wall time


PhysicsFilter = Callable[[str, np.ndarray, int], np.ndarray]
"""(object name, q (K, Q), seed) -> (K,) bool: which grasps pass the physics test."""


@dataclass(frozen=True)
class SimulationFilter:
    """A PhysicsFilter running a `gmpp simulate` protocol in this process (picklable, for worker processes): a
    grasp passes when it holds under each of `seeds` simulator seeds (seed, seed + 1, ...; later seeds only
    re-test the survivors)."""

    hand: str
    protocol: str
    assets: Path | None = None
    seeds: int = 1
    source: str | None = None  # the URDF path of a hand given by path (its name finds nothing)

    def __call__(self, object_name: str, q: np.ndarray, seed: int) -> np.ndarray:
        from gmpp_data.simulation import GraspJob, RunSettings, load_protocol, run_grasps

        passed = np.ones(len(q), dtype=bool)
        for offset in range(self.seeds):
            rows = np.flatnonzero(passed)
            if not len(rows):
                break
            sources = ((self.hand, self.source),) if self.source and self.source != self.hand else ()
            settings = RunSettings(load_protocol(self.protocol), self.assets, int(seed) + offset, stop_on_failure=True, hand_sources=sources)
            jobs = [GraspJob(int(i), self.hand, object_name, tuple(float(v) for v in q[i])) for i in rows]
            passed[rows] = [record["success"] for record in run_grasps(jobs, settings, workers=1)]
        return passed


def synthesize_object(
    hand,
    object_name: str,
    assets: Path | None,
    per_object: int,
    config: SynthesisConfig,
    rule: KeepRule,
    physics: PhysicsFilter | None = None,
    max_batches: int = 8,
    contacts_file: Path | None = None,
    on_batch=None,
    pool: int = 1,
    give_up: int | None = None,
) -> ObjectResult:
    """Anneal batches for one object until `pool * per_object` grasps pass (or `max_batches` are spent), and
    keep `per_object` of them: the first ones (pool 1), or the most spread in joint space (`diverse_subset`).
    With `give_up` = k, an object that has kept nothing after k batches is abandoned (a hand that cannot hold it
    would spend every remaining batch for nothing)."""
    start = time.process_time()
    asset = load_object(object_name, assets)
    sdf = object_sdf(asset)
    geometry = hand_geometry(hand, contacts_file=contacts_file, seed=config.seed)
    kept, tried, passed = [], 0, 0
    for batch in range(max_batches):
        seed = _batch_seed(config.seed, object_name, batch)
        result = optimise(geometry, sdf, asset.mesh, config, seed=seed)
        tried += len(result.q)
        e = result.energies
        good = (
            (e["contact_distance"] <= rule.contact_distance) & (e["depth"] <= rule.penetration) & (e["spen"] <= rule.self_penetration) & (e["joints"] <= 1e-6)
        )
        candidates = result.q[good]
        passed += len(candidates)
        if physics is not None and len(candidates):
            candidates = candidates[physics(object_name, candidates, seed)]
        kept.append(candidates)
        if on_batch:
            on_batch(object_name, batch, sum(len(k) for k in kept))
        if sum(len(k) for k in kept) >= pool * per_object:
            break
        if give_up is not None and batch + 1 >= give_up and not any(len(k) for k in kept):
            break
    q = np.concatenate(kept) if kept else np.zeros((0, hand.q_dim))
    q = q[:per_object] if pool == 1 else diverse_subset(q, per_object)
    return ObjectResult(object_name, q, tried, passed, time.process_time() - start)


def diverse_subset(q: np.ndarray, count: int) -> np.ndarray:
    """`count` grasps of `q` (K, 9 + joints), by farthest-point selection over the joint angles starting from the
    first grasp: the per-joint spread of the kept grasps (the diversity bar) grows with the pool they come from.
    With `count` >= K or no joints, the first `count` grasps."""
    if len(q) <= count or q.shape[1] <= 9:
        return q[:count]
    return q[np.sort(farthest_point_sampling(q[:, 9:], count))]


def _batch_seed(seed: int, object_name: str, batch: int) -> int:
    digest = hashlib.sha256(f"{seed}/{object_name}/{batch}".encode()).digest()
    return int.from_bytes(digest[:4], "little")


def fingerprint(
    hand,
    objects: list[str],
    per_object: int,
    config: SynthesisConfig,
    rule: KeepRule,
    protocol: str | None,
    max_batches: int,
    physics_seeds: int,
    pool: int = 1,
    give_up: int | None = None,
) -> str:
    settings = [hand.name, hand.content_sha256, per_object, asdict(config), asdict(rule), protocol, max_batches, physics_seeds, _start_geometry(hand, config)]
    # pool and give_up enter only when set (a recipe that does not use them keeps its key); the hand enters by its
    # content hash, not its file paths, so parts resume wherever the assets folder lies
    extra = ([pool] if pool != 1 else []) + ([{"give_up": give_up}] if give_up is not None else [])
    payload = json.dumps(settings + extra, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()


def _start_geometry(hand, config: SynthesisConfig) -> list:
    """What the hand's configuration feeds into synthesis, rounded: the links left out of the cloud, the rest pose,
    and the approach (palm keypoint -> mean of the others) that places the starting poses. A changed keypoint
    scheme that moves the approach recomputes; one that only reorders the keypoints does not."""
    geometry = hand_geometry(hand, seed=config.seed)
    approach = [round(float(v), 6) for v in (*geometry.approach, *geometry.palm_point, geometry.palm_to_centre)]
    return [sorted(hand.config.exclude_links), hand.config.rest_pose, approach]


def synthesize(
    hand_name: str,
    objects: list[str],
    per_object: int,
    out: Path,
    assets: Path | None = None,
    config: SynthesisConfig = SynthesisConfig(),
    rule: KeepRule = KeepRule(),
    protocol: str | None = None,
    max_batches: int = 8,
    contacts_file: Path | None = None,
    workers: int = 1,
    physics_seeds: int = 2,
    on_object: Callable[[ObjectResult, bool], None] | None = None,
    pool: int = 1,
    give_up: int | None = None,
    ray: str | None = None,
) -> dict:
    """Synthesise grasps of `hand_name` on every object (objects in parallel over `workers` processes), keep
    those that pass `protocol` (a `gmpp simulate` preset or file; None: geometry only) under `physics_seeds`
    seeds, write `<out>/<hand>/<hand>.pt`. With `pool` > 1 each object's kept grasps are the most spread in
    joint space of up to `pool * per_object` that pass (more batches, more diversity). `give_up`: see
    `synthesize_object`. `ray`: a Ray cluster address (gmpp_data.parallel); the objects run there as tasks
    instead of in `workers` processes, with the same parts and file (the address is not part of the resume key).
    Returns a summary."""
    if physics_seeds < 1:
        raise GmppError(f"physics_seeds must be at least 1, got {physics_seeds}")
    if pool < 1:
        raise GmppError(f"pool must be at least 1, got {pool}")
    if give_up is not None and give_up < 1:
        raise GmppError(f"give_up must be at least 1 batch, got {give_up}")
    hand = load_hand(hand_name, assets)
    if hand.dof == 0:
        raise GmppError(
            f"{hand.urdf_path}: hand '{hand.name}' has no movable joint (one link, or only fixed joints): "
            "grasp synthesis closes the hand's joints on the object and needs at least one revolute, continuous or prismatic joint"
        )
    for name in objects:
        load_object(name, assets)  # unknown objects fail before any work
    if protocol is not None:
        from gmpp_data.simulation import load_protocol

        load_protocol(protocol)  # an unknown protocol fails before any work
    if ray:
        from gmpp_data.parallel import connect

        connect(ray)  # an unreachable cluster fails before anything is written
    folder = Path(out) / hand.name
    with prepare_output(folder, resumable=True):  # checked and locked before any work (gmpp_data.outputs)
        parts = folder / "parts"
        parts.mkdir(parents=True, exist_ok=True)
        key = fingerprint(hand, objects, per_object, config, rule, protocol, max_batches, physics_seeds, pool, give_up)
        source = hand_record(hand).get("urdf")
        physics = SimulationFilter(hand.name, protocol, assets, physics_seeds, source) if protocol is not None else None
        results: dict[str, ObjectResult] = {}
        todo = []
        for name in objects:
            cached = _read_part(_part_path(parts, name), key)
            if cached is not None:
                results[name] = cached
                if on_object:
                    on_object(cached, True)
            else:
                todo.append(name)
        arguments = [(hand_name, name, assets, per_object, config, rule, physics, max_batches, contacts_file, pool, give_up) for name in todo]
        for result in _map(_synthesize_one, arguments, workers, ray):
            atomic_write(
                _part_path(parts, result.object),
                lambda handle, r=result: np.savez(handle, key=key, q=r.q, tried=r.tried, passed=r.passed_geometry, seconds=r.seconds, object=r.object),
            )
            results[result.object] = result
            if on_object:
                on_object(result, False)
        ordered = [results[name] for name in objects]
        q = np.concatenate([r.q for r in ordered]) if ordered else np.zeros((0, hand.q_dim))
        names = [r.object for r in ordered for _ in range(len(r.q))]
        path = write_multidex(folder / f"{hand.name}.pt", q, names, [hand.name] * len(names), hand_records={hand.name: hand_record(hand)})
    tried, kept, seconds = sum(r.tried for r in ordered), len(q), sum(r.seconds for r in ordered)
    return {
        "hand": hand.name,
        "out": str(path),
        "protocol": protocol,
        "physics_seeds": physics_seeds if protocol else None,
        "pool": pool,
        "objects": {r.object: len(r.q) for r in ordered},
        "tried": tried,
        "passed_geometry": sum(r.passed_geometry for r in ordered),
        "kept": kept,
        "yield": kept / tried if tried else 0.0,
        "cpu_seconds": seconds,
        "seconds_per_kept": seconds / kept if kept else float("inf"),
        "joint_diversity": float(np.std(q[:, 9:], axis=0, ddof=1).mean()) if kept > 1 else 0.0,
    }


def _part_path(parts: Path, object_name: str) -> Path:
    return parts / f"{object_name.replace('/', '_')}.npz"


def _synthesize_one(hand_name, object_name, assets, per_object, config, rule, physics, max_batches, contacts_file, pool, give_up) -> ObjectResult:
    torch.set_num_threads(1)
    return synthesize_object(
        load_hand(hand_name, assets), object_name, assets, per_object, config, rule, physics, max_batches, contacts_file, pool=pool, give_up=give_up
    )


def _map(function, arguments: list[tuple], workers: int, ray: str | None = None):
    """function(*args) for each, in this process, over `workers` spawned processes or as Ray tasks; results as
    they finish. A failed object does not stop the others: their parts are written, then its error is raised."""
    from gmpp_data.parallel import pmap

    for _, result in pmap(function, arguments, workers, ray):
        yield result


def _read_part(path: Path, key: str) -> ObjectResult | None:
    """A finished object's part, or None (absent, damaged, or made with other settings: the object is redone)."""
    data = read_npz(path, ("key", "object", "q", "tried", "passed", "seconds"))
    if data is None or str(data["key"]) != key:
        return None
    return ObjectResult(str(data["object"]), data["q"], int(data["tried"]), int(data["passed"]), float(data["seconds"]))
